"""A fresh run of every sub-command of ``manipquat --help``, as a new user types it.

Each runs in a subprocess from an empty folder (no display, no terminal), in its quickest
form; it must finish without a traceback, write nothing into the current folder, and leave
every tracked file of the checkout as it was (``git status --porcelain``; skipped outside a
git checkout).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

CONFIG = 'robot = "rigid-body"\nduration = 0.2\n'

#: sub-command -> (arguments of its quickest form, expected exit status)
QUICKEST: dict[str, tuple[list[str], int]] = {
    "demo": (["demo", "--duration", "0.2"], 0),
    "simulate": (["simulate", "run.toml"], 0),
    "check": (["check", "--samples", "5"], 0),
    "plot": (["plot", "{npz}"], 0),
    "compare": (["compare", "--quick", "--laws", "chelnokov", "--jobs", "1", "--no-plots"], 0),
    "study": (["study", "--k", "4", "--l", "8", "--duration", "0.5", "--dt", "0.01"], 0),
    # outside a source checkout bench says where to run it (its run: test_cli_bench.py)
    "bench": (["bench", "--quick"], 2),
}


def manipquat(args: list[str], cwd: Path, tmp: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["TMPDIR"] = str(tmp)  # the fresh output folders land here
    return subprocess.run(
        [sys.executable, "-m", "manipquat.cli", *args],
        cwd=cwd, env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip


def git_status() -> str | None:
    git = shutil.which("git")
    if git is None or not (ROOT / ".git").exists():
        return None
    r = subprocess.run(
        [git, "status", "--porcelain", "--untracked-files=no"],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    return r.stdout if r.returncode == 0 else None


def test_the_table_lists_every_sub_command(tmp_path):
    """Every sub-command that ``manipquat --help`` shows has its quickest form here."""
    r = manipquat(["--help"], tmp_path, tmp_path)
    assert r.returncode == 0
    block = r.stdout.split("COMMAND\n", 2)[-1].split("\noptions:")[0]
    listed = re.findall(r"^ {4}([a-z][a-z-]*) ", block, flags=re.M)
    assert listed, r.stdout
    assert sorted(listed) == sorted(QUICKEST)


@pytest.mark.parametrize("command", sorted(QUICKEST))
def test_a_fresh_run_of_each_sub_command(command, tmp_path):
    """No traceback, the documented exit status, nothing written into the current folder or
    into the checkout's tracked files.
    """
    cwd, tmp = tmp_path / "cwd", tmp_path / "tmp"
    cwd.mkdir()
    tmp.mkdir()
    args, status = QUICKEST[command]
    keep: set[str] = set()
    if command == "simulate":
        (cwd / "run.toml").write_text(CONFIG, encoding="utf-8")
        keep = {"run.toml"}
    if command == "plot":
        npz = tmp_path / "run.npz"
        r = manipquat(["demo", "--robot", "rigid-body", "--duration", "0.2", "--no-browser",
                       "--out", str(npz)], cwd, tmp)  # fmt: skip
        assert r.returncode == 0, r.stderr
        args = [a.replace("{npz}", str(npz)) for a in args]
    before = git_status()
    r = manipquat(args, cwd, tmp)
    assert r.returncode == status, r.stderr[-2000:]
    assert "Traceback" not in r.stderr + r.stdout
    if status == 2:
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert {p.name for p in cwd.iterdir()} == keep
    if before is not None:
        assert git_status() == before
