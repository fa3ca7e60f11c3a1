"""The command line's last gaps: outputs of ``compare`` and ``bench`` checked before the work,
the quick report's figures, a scheduler without workers, option wording, a closed pipe and the
library's log warnings.
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from manipquat.cli import _args
from manipquat.cli import compare as cmp
from manipquat.cli._files import check_output
from manipquat.exceptions import ConfigError

ONE_CASE = (cmp.Case("angles", 90.0),)
ARGS = ["--quick", "--laws", "chelnokov", "--jobs", "1"]


def _no_run(*a, **k):
    raise AssertionError("the work started before the outputs were checked")


# ---------------------------------------------------------------------------
# compare (orientation): the rules of `compare --task pose`
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["report", "plot", "json"])
def test_compare_refuses_a_file_it_did_not_write_before_any_run(which, tmp_path, monkeypatch,
                                                                capsys):  # fmt: skip
    """A user's comparison.md, img/compare_angles.png or --json file stops the command before
    the benchmark runs (status 2, one line naming the file and --force); the file is intact."""
    monkeypatch.setattr(cmp, "CASES_QUICK", ONE_CASE)
    monkeypatch.setattr(cmp, "benchmark", _no_run)
    out = tmp_path / "o"
    target = {
        "report": out / "comparison.md",
        "plot": out / "img" / "compare_angles.png",
        "json": tmp_path / "mine.json",
    }[which]
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text('{"mine": 1}\n')
    assert cmp.main([*ARGS, "--out", str(out), "--json", str(tmp_path / "mine.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(target.name) in err[0] and "--force" in err[0], err
    assert target.read_text() == '{"mine": 1}\n'


def test_compare_force_replaces_and_its_own_files_are_rewritten(tmp_path, monkeypatch, capsys):
    """With --force the user's files are replaced (the report is not appended to); the JSON
    names manipquat, and a second run without --force rewrites what the first one wrote."""
    monkeypatch.setattr(cmp, "CASES_QUICK", ONE_CASE)
    out, js = tmp_path / "o", tmp_path / "mine.json"
    (out / "img").mkdir(parents=True)
    (out / "comparison.md").write_text("my notes\n")
    (out / "img" / "compare_angles.png").write_text("x")
    js.write_text("{}")
    assert cmp.main([*ARGS, "--out", str(out), "--json", str(js), "--force"]) == 0
    report = (out / "comparison.md").read_text()
    assert "my notes" not in report and report.count("BEGIN GENERATED") == 1
    assert json.loads(js.read_text())["written_by"] == "manipquat compare"
    assert (out / "img" / "compare_angles.png").read_bytes().startswith(b"\x89PNG")
    capsys.readouterr()
    assert cmp.main([*ARGS, "--out", str(out), "--json", str(js), "--no-plots"]) == 0
    assert (out / "comparison.md").read_text().count("BEGIN GENERATED") == 1


def test_compare_names_the_one_option_that_is_wrong(capsys):
    """--jobs 0 is reported as --jobs alone (not with --omega-n and --zeta)."""
    with pytest.raises(SystemExit) as e:
        cmp.main(["--jobs", "0", "--no-write"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--jobs" in err and "--omega-n" not in err and "--zeta" not in err, err


def test_quick_figures_have_no_empty_panel_and_no_legend_warning(tmp_path, monkeypatch, caplog):
    """Each panel of every figure of the quick report shows at least one trace, and matplotlib
    logs nothing (no 'No artists with labels found to put in legend')."""
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = cmp.benchmark(cmp.CASES_QUICK, ("chelnokov",), cmp.HarnessConfig(duration=2.0), jobs=1)
    figures = []
    subplots = plt.subplots

    def keep(*a, **k):
        fig, axs = subplots(*a, **k)
        figures.append(fig)
        return fig, axs

    monkeypatch.setattr(plt, "subplots", keep)
    with caplog.at_level(logging.WARNING, logger="matplotlib"):
        written = cmp.write_plots(res, tmp_path)
    assert {p.name for p in written} == set(cmp.plot_names(cmp.CASES_QUICK))
    assert len(figures) == len(written)
    for fig in figures:
        for ax in fig.axes:
            assert ax.lines, f"an empty panel: {ax.get_title()!r}"
    assert not [r for r in caplog.records if r.name.startswith("matplotlib")]


# ---------------------------------------------------------------------------
# bench --json: checked before the minutes of measuring
# ---------------------------------------------------------------------------


def test_bench_checks_its_json_output_before_measuring(tmp_path, monkeypatch):
    """An unwritable --json path (under a file, or /proc) and a user's file are refused before
    any measurement; the JSON it writes names manipquat, so it may be written again."""
    bench = pytest.importorskip("benchmarks.run", reason="needs the source checkout")
    monkeypatch.setattr(bench, "step_benchmarks", _no_run)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    bad = [blocker / "x.json"] + ([Path("/proc/x.json")] if Path("/proc/self").exists() else [])
    for path in bad:
        with pytest.raises(ConfigError, match="--json"):
            bench.main(["--quick", "--json", str(path)])
    mine = tmp_path / "mine.json"
    mine.write_text("{}")
    with pytest.raises(ConfigError, match="--force"):
        bench.main(["--quick", "--json", str(mine)])
    assert mine.read_text() == "{}"
    ours = tmp_path / "ours.json"
    ours.write_text(json.dumps({"written_by": "manipquat bench"}))
    assert bench._json_output(str(ours), False) == ours


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs Linux /proc")
def test_an_unwritable_folder_is_said_in_those_words():
    """/proc accepts no new file: the message says the folder cannot be written, not
    'No such file or directory'."""
    for path in ("/proc/x.json", "/proc/nodir/x.json"):
        with pytest.raises(ConfigError) as e:
            check_output(path, option="--json")
        msg = str(e.value)
        assert "'/proc' cannot be written" in msg and "No such file" not in msg, msg


# ---------------------------------------------------------------------------
# study: a scheduler without workers, --duration / --dt in their own terms
# ---------------------------------------------------------------------------


def test_a_scheduler_without_workers_fails_in_one_line_after_the_timeout():
    """A Dask scheduler that no worker joins: run_study raises a ConfigError saying so once
    worker_timeout has passed, instead of waiting for ever."""
    pytest.importorskip("distributed")
    import time

    from distributed import LocalCluster

    from manipquat.sim.study import StudySpec, run_study

    spec = StudySpec(k=(3.0,), l=(6.0,), error_angles=(0.2,), seeds=(0,), duration=0.1)
    with LocalCluster(
        n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1", dashboard_address=None
    ) as cluster:
        t0 = time.monotonic()
        with pytest.raises(ConfigError, match="no worker joined") as e:
            run_study(spec, scheduler=cluster.scheduler_address, worker_timeout=0.5)
        assert time.monotonic() - t0 < 10.0
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    "argv", [["--dt", "1e-7"], ["--duration", "1e9"], ["--dt", "2", "--duration", "1"]]
)
def test_study_speaks_of_duration_and_dt_as_options(argv, capsys, tmp_path):
    """Too many steps, or dt longer than the duration: one line naming --duration and --dt."""
    from manipquat.cli.study import main

    assert main([*argv, "--out", str(tmp_path / "s.csv"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--dt" in err[0] and "--duration" in err[0], err
    assert "StudySpec" not in err[0]
    assert not (tmp_path / "s.csv").exists()


def test_simulate_validates_the_duration_before_announcing_a_folder(tmp_path, capsys,
                                                                     monkeypatch):  # fmt: skip
    """A config with duration = 1e308: the error comes first; no fresh folder is announced (or left)."""
    from manipquat.cli.app import main

    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    cfg = tmp_path / "big.toml"
    cfg.write_text('robot = "wrist"\nduration = 1e308\n')
    assert main(["simulate", str(cfg)]) == 2
    cap = capsys.readouterr()
    assert "go to" not in cap.out and "duration" in cap.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.toml"]


# ---------------------------------------------------------------------------
# the error contract: a closed pipe, the library's log warnings
# ---------------------------------------------------------------------------


def test_a_closed_pipe_ends_the_command_quietly(tmp_path):
    """A command whose reader stops after one line (`| head -1`) exits with status 141 and
    nothing on stderr (no BrokenPipeError traceback)."""
    script = tmp_path / "talk.py"
    script.write_text(
        textwrap.dedent("""
        from manipquat.cli._args import guarded

        def run():
            for i in range(200000):
                print(f"line {i}")
            return 0

        raise SystemExit(guarded("manipquat talk", run))
    """)
    )
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)  # fmt: skip
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.readline() == b"line 0\n"
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141
    assert err == ""


def test_library_log_warnings_become_one_line_warnings_with_a_summary(capsys):
    """Warnings logged by the library (a controller recovery) read '<prog>: warning: ...'; a
    long series shows the first few and one summary line with the total."""
    log = logging.getLogger("manipquat.control.lifecycle")

    def run():
        for i in range(10):
            log.warning("controller recovery at t = %g s: runaway", i * 0.1)
        return 0

    assert _args.guarded("manipquat demo", run) == 0
    err = capsys.readouterr().err.strip().splitlines()
    shown = _args.LOG_WARNINGS_SHOWN
    assert len(err) == shown + 1, err
    assert all(e.startswith("manipquat demo: warning: controller recovery at t = ") for e in
               err[:shown])  # fmt: skip
    assert err[-1].startswith("manipquat demo: warning: ") and "10 in all" in err[-1]
    assert logging.getLogger("manipquat").propagate  # restored after the command
