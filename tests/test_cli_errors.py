"""The command line's error contract: one line ``manipquat <command>: error: ...``, status 2,
worded in the user's terms, and outputs refused before any work starts.

Each case is a mistake a user makes; "before the work" is checked by replacing the work
(the demo's run, the study's run) with a function that records whether it was called.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from manipquat.cli import app as cli
from manipquat.cli import demos
from manipquat.cli import study as study_cli


def one_error_line(capsys, prefix: str) -> str:
    """The single line on stderr, which starts with ``prefix: error:``."""
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    assert err[0].startswith(f"{prefix}: error: "), err[0]
    return err[0]


@pytest.fixture
def no_work(monkeypatch):
    """Replace the demo's run and the study's run; the list records calls."""
    calls: list[str] = []

    def fake(*a, **k):
        calls.append("run")
        raise AssertionError("the work started before the outputs were checked")

    monkeypatch.setattr(demos, "run_demo", fake)
    monkeypatch.setattr(study_cli, "run_study", fake)
    return calls


STUDY_TINY = ["--k", "4", "--l", "8", "--errors", "0.5", "--seeds", "0", "--duration", "0.5",
              "--dt", "0.01", "--no-progress"]  # fmt: skip


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["study", *STUDY_TINY, "--out", "/proc/x.csv"], ["cannot write --out", "/proc"]),
        (["study", *STUDY_TINY, "--out", "/etc"], ["--out", "expected a .csv or .parquet"]),
        (["study", *STUDY_TINY, "--out", "/etc/"], ["--out"]),
        (["study", *STUDY_TINY, "--plot", "x.xyz"], ["--plot", "expected a .png"]),
        (["demo", "--no-browser", "--html", "/proc/x.html"], ["cannot write --html", "/proc"]),
        (["demo", "--no-browser", "--plot", "/proc/x.png"], ["cannot write --plot"]),
        (["demo", "--no-browser", "--out", "/proc/x.npz"], ["cannot write --out"]),
        (["demo", "--no-browser", "--html", "/etc"], ["--html", "is a folder"]),
    ],
)
def test_outputs_are_refused_before_the_work(argv, needles, no_work, capsys, tmp_path, monkeypatch):
    """An output that cannot be written: one line naming the option, before any simulation."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    line = one_error_line(capsys, f"manipquat {argv[0]}")
    for n in needles:
        assert n in line, line
    assert no_work == []


@pytest.mark.parametrize(
    ("argv", "needle", "banned"),
    [
        (["study", "--k", "4,abc"], "argument --k: expected a number, got 'abc' in '4,abc'",
         "_floats"),
        (["study", "--k", "-1"], "argument --k: expected a number > 0, got '-1'", "StudySpec"),
        (["study", "--gyro-bias", "nan"], "argument --gyro-bias: expected a finite number",
         "StudySpec"),
        (["study", "--seeds", "a:b"], "argument --seeds: expected seeds as 0:8", "invalid"),
        (["study", "--chunk-size", "0"], "argument --chunk-size: expected a whole number >= 1",
         "invalid"),
        (["demo", "--k", "-4"], "argument --k: expected a number > 0, got '-4'", "--k: --k"),
        (["demo", "--duration", "abc"], "argument --duration: expected a number", "invalid"),
        (["demo", "--error-deg", "inf"], "argument --error-deg: expected a finite number",
         "invalid"),
    ],
)  # fmt: skip
def test_bad_options_are_worded_in_the_users_terms(argv, needle, banned, capsys):
    """A bad option value: the option, what was expected and what was given; no internal
    names (argparse's type function name, the Python class behind the option).
    """
    assert cli.main(argv) == 2
    line = one_error_line(capsys, f"manipquat {argv[0]}")
    assert needle in line and banned not in line, line


def test_too_long_a_run_is_refused_before_it_starts(no_work, capsys):
    """A --duration of 1e308 for demo: one line about the number of steps, no OverflowError."""
    assert cli.main(["demo", "--no-browser", "--duration", "1e308", "--html", "x.html"]) == 2
    line = one_error_line(capsys, "manipquat demo")
    assert "steps" in line and "shorten the duration" in line
    assert no_work == []


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("name", "text", "needle"),
    [
        ("big.toml", "duration = 1e308\n", "steps"),
        ("big.json", '{"k": ' + "9" * 400 + "}", "too large for a number"),
        ("deep.json", "[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ("deep.toml", "a = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
        ("list.json", "[1, 2]", "expected a table of settings"),
    ],
)
def test_bad_config_values_are_one_line(name, text, needle, tmp_path, capsys, no_work):
    """Huge numbers, huge integers and deep nesting in a config: one line, status 2."""
    cfg = write(tmp_path / name, text)
    assert cli.main(["simulate", str(cfg)]) == 2
    line = one_error_line(capsys, "manipquat simulate")
    assert needle in line, line
    assert len(line) < 400  # a 400-digit number is not echoed in full
    assert no_work == []


def test_config_must_be_a_regular_small_file(tmp_path, capsys):
    """/dev/zero and a folder are refused without reading; so is a file over the size cap."""
    for path, needle in (("/dev/zero", "not a regular file"), (str(tmp_path), "is a folder")):
        assert cli.main(["simulate", path]) == 2
        assert needle in one_error_line(capsys, "manipquat simulate")
    big = write(tmp_path / "big.toml", "# " + "x" * 1_100_000 + "\n")
    assert cli.main(["simulate", str(big)]) == 2
    assert "at most" in one_error_line(capsys, "manipquat simulate")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_a_fifo_config_is_refused_without_waiting(tmp_path):
    """A FIFO with no writer would block a plain open(); it is refused at once (subprocess
    with a timeout: a hang fails the test instead of stalling the suite).
    """
    fifo = tmp_path / "run.toml"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    r = subprocess.run(
        [sys.executable, "-m", "manipquat.cli", "simulate", str(fifo)],
        capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == (
        f"manipquat simulate: error: config file {str(fifo)!r} is not a regular file; "
        "give a .toml or .json file"
    )
    assert time.monotonic() - t0 < 30


def test_plot_of_a_file_that_is_not_a_run(tmp_path, capsys):
    """The plot command on a config file, a truncated .npz and an empty .npz: one line naming the file
    (never a traceback, or a hint about allow_pickle), and no plot written.
    """
    cfg = write(tmp_path / "run.toml", 'robot = "wrist"\n')
    assert cli.main(["plot", str(cfg)]) == 2
    line = one_error_line(capsys, "manipquat plot")
    assert "run.toml" in line and "not a saved run" in line and "pickle" not in line
    good = tmp_path / "good.npz"
    assert cli.main(["demo", "--robot", "rigid-body", "--duration", "0.05", "--no-browser",
                     "--out", str(good)]) == 0  # fmt: skip
    capsys.readouterr()
    data = good.read_bytes()
    for name, content in (("cut.npz", data[: len(data) // 2]), ("empty.npz", b"")):
        bad = tmp_path / name
        bad.write_bytes(content)
        assert cli.main(["plot", str(bad), "-o", str(tmp_path / "x.png")]) == 2
        line = one_error_line(capsys, "manipquat plot")
        assert name in line and "pickle" not in line, line
        assert not (tmp_path / "x.png").exists()


def test_a_warning_is_one_clean_line(capsys, tmp_path):
    """Stiff gains drive the wrist into its acceleration limit: the JointLimitWarning is one
    line with the command's prefix, without the file path and source line of Python's default
    display, and it is shown once (not for the kernels' warm-up run too).
    """
    assert cli.main(["demo", "--duration", "0.1", "--k", "40", "--l", "800", "--no-browser",
                     "--out", str(tmp_path / "w.npz")]) == 0  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    warn = [x for x in err if "warning" in x]
    assert len(warn) == 1, err
    assert warn[0].startswith("manipquat demo: warning: wrist3r: joint limits bound"), warn
    assert ".py" not in warn[0] and "simulate(" not in warn[0]
    assert all(x.startswith("manipquat demo:") or x.startswith("loading") for x in err), err


def test_config_json_is_json(tmp_path, capsys):
    """A JSON file with a 400-digit integer for a string setting: the message is short."""
    cfg = write(tmp_path / "a.json", json.dumps({"robot": int("7" * 400)}))
    assert cli.main(["simulate", str(cfg)]) == 2
    line = one_error_line(capsys, "manipquat simulate")
    assert "robot must be a string" in line and len(line) < 300
