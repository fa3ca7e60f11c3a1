"""The ``manipquat`` command line: demo outputs, config runs, check, plot, one-line errors."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from manipquat.cli import app as cli
from manipquat.cli import demos
from manipquat.sim import SimResult
from manipquat.viz import plots

DURATION = 0.25  # [s] short runs keep the suite fast


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from the PNG signature and IHDR chunk."""
    data = path.read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG file"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.mark.parametrize("robot", ["wrist", "ur5", "ur5-wrist", "panda", "rigid-body"])
def test_demo_writes_what_it_claims(robot, tmp_path, capsys):
    """Demo --no-browser --html --plot --out: exit 0; the npz equals an independent re-run of the
    same scenario (SimResult.equals), the PNG is DEFAULT_SIZE pixels, the HTML is a meshcat page
    with an animation, and the summary table is printed.
    """
    html, png, npz = tmp_path / "r.html", tmp_path / "r.png", tmp_path / "r.npz"
    rc = cli.main(
        [
            "demo",
            "--robot",
            robot,
            "--no-browser",
            "--duration",
            str(DURATION),
            "--html",
            str(html),
            "--plot",
            str(png),
            "--out",
            str(npz),
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0
    assert "settling time (2 %), predicted" in out
    assert ("peak |ω_X'|" if robot == "rigid-body" else "peak |q̈|, norm over the joints") in out
    for p in (html, png, npz):
        assert str(p.resolve()) in out
    loaded = SimResult.load(npz)
    again, _, _ = demos.run_demo(robot, duration=DURATION)
    assert loaded.equals(again)
    assert png_size(png) == plots.DEFAULT_SIZE
    text = html.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in text and "viewer.animator.play()" in text
    assert html.stat().st_size > 500_000  # the viewer JavaScript is inlined


def test_default_demo_headless_subprocess(tmp_path):
    """`manipquat demo` with no display and no TTY (CI) runs to completion on the fused
    engine, writes the HTML replay and the plot into a fresh folder under the temporary folder
    (never the current one), prints their paths and exits 0.
    """
    cwd, tmp = tmp_path / "cwd", tmp_path / "tmp"
    cwd.mkdir()
    tmp.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["TMPDIR"] = str(tmp)
    r = subprocess.run(
        [sys.executable, "-m", "manipquat.cli", "demo", "--duration", str(DURATION)],
        cwd=cwd,
        env=env,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert list(cwd.iterdir()) == []
    (folder,) = tmp.iterdir()
    assert folder.name.startswith(cli.DEMO_FOLDER_PREFIX)
    files = sorted(p.name for p in folder.iterdir())
    assert files == ["wrist-turn-body.html", "wrist-turn-body.png"]
    for f in files:
        assert str((folder / f).resolve()) in r.stdout
    assert "sampled at 1000 Hz" in r.stdout


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


def test_unknown_robot_is_one_line_exit_2(capsys):
    """An unknown robot: exit status 2, one line naming the bad value and the choices."""
    assert cli.main(["demo", "--robot", "r2d2", "--no-browser"]) == 2
    line = one_error_line(capsys)
    assert "r2d2" in line and "wrist" in line and "panda" in line


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ('robot = "wrist\n', "not valid TOML"),
        ('robot = "wrist"\nspeed = 3\n', "unknown key 'speed'"),
        ('k = "fast"\n', "k must be a number"),
        ('robot = "r2d2"\n', "r2d2"),
        ("duration = -1.0\n", "duration"),
    ],
)
def test_bad_config_is_one_line_exit_2(tmp_path, capsys, content, needle):
    """A bad config file (syntax, unknown key, wrong type, bad choice, bad range): exit 2, one line."""
    cfg = tmp_path / "bad.toml"
    cfg.write_text(content, encoding="utf-8")
    assert cli.main(["simulate", str(cfg)]) == 2
    assert needle in one_error_line(capsys)


def test_missing_config_is_one_line_exit_2(tmp_path, capsys):
    """A config file that does not exist: exit 2, one line naming it."""
    assert cli.main(["simulate", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml" in one_error_line(capsys)


def test_unwritable_output_is_one_line_exit_2(tmp_path, capsys):
    """An output path under a regular file cannot be written: exit 2, one line, before simulating."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert cli.main(["demo", "--no-browser", "--html", str(blocker / "x.html")]) == 2
    line = one_error_line(capsys)
    assert line.startswith("manipquat demo: error: cannot write --html")
    assert "x.html" in line and "is a file, not a folder" in line


def test_simulate_toml_and_json_and_plot(tmp_path, capsys):
    """Simulate reads TOML and JSON equally (identical runs), outputs are relative to the config
    file; plot RUN.npz writes a PNG of DEFAULT_SIZE.
    """
    base = {"robot": "rigid-body", "frame": "inertial", "duration": 0.3, "k": 3.0, "l": 5.0}
    (tmp_path / "a.toml").write_text(
        "\n".join(f"{k} = {json.dumps(v)}" for k, v in base.items())
        + '\n[output]\nnpz = "a.npz"\n',
        encoding="utf-8",
    )
    (tmp_path / "b.json").write_text(json.dumps({**base, "output": {"npz": "b.npz"}}))
    assert cli.main(["simulate", str(tmp_path / "a.toml")]) == 0
    assert cli.main(["simulate", str(tmp_path / "b.json")]) == 0
    a, b = SimResult.load(tmp_path / "a.npz"), SimResult.load(tmp_path / "b.npz")
    assert a.equals(b)
    assert a.meta["frame"] == "inertial" and a.meta["k"] == 3.0
    assert cli.main(["plot", str(tmp_path / "a.npz")]) == 0
    assert png_size(tmp_path / "a.png") == plots.DEFAULT_SIZE
    capsys.readouterr()


def test_check_passes_and_fails(capsys):
    """Check prints a table with every quantity and exits 0; with an impossible tolerance it
    exits non-zero.
    """
    assert cli.main(["check", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    for key in ("lam", "omega_body", "omega_inertial", "ddq_body", "ddq_inertial"):
        assert f"[{key}]" in out
    assert "all agree" in out
    assert cli.main(["check", "--samples", "20", "--tol", "1e-300"]) == 1


def test_help_shows_examples(capsys):
    """--help of the command and of demo shows usage examples; exit 0."""
    assert cli.main(["--help"]) == 0
    assert "manipquat demo --robot ur5" in capsys.readouterr().out
    assert cli.main(["demo", "--help"]) == 0
    assert "examples:" in capsys.readouterr().out


def test_progress_bar_only_for_long_runs():
    """The progress bar stays silent for runs under its delay, and writes one line on a non-TTY."""
    import io

    s = io.StringIO()
    bar = cli._Progress("x", stream=s, delay=10.0)
    bar(0.5)
    bar(1.0)
    assert s.getvalue() == ""
    s2 = io.StringIO()
    bar2 = cli._Progress("x", stream=s2, delay=0.0)
    for f in (0.1, 0.5, 1.0):
        bar2(f)
    assert s2.getvalue().count("\n") == 1 and "\r" not in s2.getvalue()


def test_compare_is_delegated_to_its_module(capsys):
    """`manipquat compare` reaches manipquat.cli.compare.main: its --help works, bad options exit 2."""
    from manipquat.cli import main

    assert main(["compare", "--help"]) == 0
    assert "--quick" in capsys.readouterr().out
    assert main(["compare", "--no-such-option"]) == 2
