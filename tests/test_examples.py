"""Every script in examples/ runs to completion as written (short options keep this fast),
using only the public API."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

CASES = {
    "rigid_body_strapdown.py": ["--duration", "0.3"],
    "wrist_meshcat.py": ["--duration", "0.3", "--no-browser", "--out-dir", "{tmp}"],
    "ur5_and_wrist.py": [],  # the default 10 s: the fused engine runs it in well under 1 s
    "control_loop_1khz.py": ["--duration", "0.3"],
    "compare_pinocchio_analytic.py": ["--samples", "50"],
}


def test_every_example_is_listed():
    """Each script of examples/ is exercised here and indexed in examples/README.md."""
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert scripts == sorted(CASES)
    index = (EXAMPLES / "README.md").read_text(encoding="utf-8")
    for s in scripts:
        assert s in index


@pytest.mark.parametrize("script", sorted(CASES))
def test_example_runs(script, tmp_path):
    """The example exits 0 from another working directory, without a display or a TTY."""
    args = [a.replace("{tmp}", str(tmp_path)) for a in CASES[script]]
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args],
        cwd=tmp_path,
        env=env,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip()
    if script == "wrist_meshcat.py":
        assert (tmp_path / "wrist.html").stat().st_size > 500_000
    if script == "ur5_and_wrist.py":  # long enough to converge, and it says so
        assert "both follow the closed form" in r.stdout and "both converged" in r.stdout
    assert list(p.name for p in tmp_path.iterdir()) in ([], ["wrist.html"])


#: What an example may import from manipquat: the front door and its public modules.
PUBLIC = {"manipquat", "manipquat.quaternion", "manipquat.viz", "manipquat.wrist",
          "manipquat.exceptions", "manipquat.frames"}  # fmt: skip


@pytest.mark.parametrize("script", sorted(CASES))
def test_example_uses_only_the_public_api(script):
    """No example imports an internal module (manipquat.cli.demos, manipquat.sim.*, ...), and
    none reaches one through an attribute of the package (mq.cli, mq.demos, ...).
    """
    tree = ast.parse((EXAMPLES / script).read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("manipquat"):
            assert node.module in PUBLIC, (script, node.module)
            for a in node.names:
                assert a.name not in ("cli", "demos", "sim", "control", "robot"), (script, a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("manipquat"):
                    assert a.name in PUBLIC, (script, a.name)
        elif isinstance(node, ast.Attribute) and node.attr in ("cli", "demos", "run_demo", "sim"):
            pytest.fail(f"{script} uses the internal {node.attr!r}")
