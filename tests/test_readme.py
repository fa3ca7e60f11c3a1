"""The README's Python examples run as written and print what they claim."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_readme_has_examples():
    """The README carries the quick example and the user-loop example."""
    assert len(_python_blocks()) >= 2


def test_quick_example_runs_and_matches_closed_form():
    """The quick example runs and reports a deviation from the closed form below 1e-8."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_python_blocks()[0], "README-quick-example", "exec"), {})
    text = out.getvalue()
    m = re.search(r"max deviation from the closed form over the run: ([0-9.e+-]+)", text)
    assert m, text
    assert float(m.group(1)) < 1e-8


def test_user_loop_example_converges():
    """The hand-written 1 kHz loop on the wrist brings the orientation error below 1e-2 deg."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_python_blocks()[1], "README-user-loop", "exec"), {})
    m = re.search(r"orientation error after \d+ s: ([0-9.e+-]+) deg", out.getvalue())
    assert m, out.getvalue()
    assert float(m.group(1)) < 1e-2


def test_full_pose_example_follows_the_closed_form():
    """The full-pose example (marked ``# README: full pose``) runs on UR5 and prints a deviation
    of the pose error from its closed form below 1e-9 and a position error below 1 mm at 3 s."""
    blocks = [b for b in _python_blocks() if b.startswith("# README: full pose")]
    assert len(blocks) == 1
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(blocks[0], "README-full-pose", "exec"), {})
    text = out.getvalue()
    m = re.search(r"max \|M - closed form\| over the run: ([0-9.e+-]+)", text)
    assert m, text
    assert float(m.group(1)) < 1e-9
    m = re.search(r"mm at t = 0, ([0-9.e+-]+) mm at t = 3 s", text)
    assert m, text
    assert float(m.group(1)) < 1.0


def test_pose_loop_example_converges():
    """The fused pose loop (``# README: pose loop``) on UR5: below 1 mm after 3 s, and the
    sampled loop's deviation from the closed form (below 1e-4)."""
    blocks = [b for b in _python_blocks() if b.startswith("# README: pose loop")]
    assert len(blocks) == 1
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(blocks[0], "README-pose-loop", "exec"), {})
    m = re.search(r"position error after 3 s: ([0-9.e+-]+) mm; from the closed form: "
                  r"([0-9.e+-]+)", out.getvalue())  # fmt: skip
    assert m, out.getvalue()
    assert float(m.group(1)) < 1.0 and float(m.group(2)) < 1e-4


def _marked(marker: str) -> str:
    blocks = [b for b in _python_blocks() if b.startswith(marker)]
    assert len(blocks) == 1, f"one README block starts with {marker!r}"
    return blocks[0]


def test_torque_control_example_shows_the_faster_torque_loop_gain():
    """The torque example (marked ``# README: torque control``) prints the deviations from the
    closed form: the held torque deviates more than the held q̈, and the 4 kHz torque loop
    removes more than half of the difference."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_marked("# README: torque control"), "README-torque", "exec"), {})
    text = out.getvalue()
    m = re.search(r"held q̈ ([0-9.e+-]+), held torque ([0-9.e+-]+), 4 kHz torque loop ([0-9.e+-]+)",
                  text)  # fmt: skip
    assert m, text
    kin, held, inner = (float(x) for x in m.groups())
    assert kin < held < 1e-2
    assert inner < 0.5 * held


def test_mujoco_loop_example_follows_the_closed_form():
    """The MuJoCo loop (marked ``# README: MuJoCo loop``) prints a deviation from the closed form
    within the sampling error at 1 kHz (below 1e-3). Needs MuJoCo (installed in CI)."""
    import os

    import pytest

    try:
        import mujoco  # noqa: F401
    except ImportError:
        if os.environ.get("CI"):
            pytest.fail("CI: MuJoCo is missing; the test extra must install it", pytrace=False)
        pytest.skip("MuJoCo is not installed (pip install 'manipquat[mujoco]')")
    out = io.StringIO()
    ns: dict = {}
    with contextlib.redirect_stdout(out):
        exec(compile(_marked("# README: MuJoCo loop"), "README-mujoco", "exec"), ns)
    m = re.search(r"from the closed form: ([0-9.e+-]+)", out.getvalue())
    assert m, out.getvalue()
    assert float(m.group(1)) < 1e-3
    # the block after it: the same loop on MuJoCo's joint state through FastLoop ends where the
    # read loop ended (the library's kinematics of MuJoCo's joints equal MuJoCo's to 1e-12)
    (after,) = [b for b in _python_blocks() if b.startswith("from manipquat.sim.fast import")]
    with contextlib.redirect_stdout(out):
        exec(compile(after, "README-mujoco-joint-state", "exec"), ns)
    m2 = re.search(r"joint-state loop: deviation from the closed form ([0-9.e+-]+)",
                   out.getvalue())  # fmt: skip
    assert m2, out.getvalue()
    assert abs(float(m2.group(1)) - float(m.group(1))) <= 0.05 * float(m.group(1))


def test_your_own_robot_example_runs(tmp_path, monkeypatch):
    """The own-robot example (marked ``# README: your own robot``) loads z1 by name and from
    its URDF, converges (error below 1e-2 deg after 4 s), holds the start posture q0 and
    writes its HTML replay (here into tmp_path: it writes to the current folder)."""
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_marked("# README: your own robot"), "README-own-robot", "exec"), {})
    text = out.getvalue()
    m = re.search(r"error after 4 s: ([0-9.e+-]+) deg", text)
    assert m, text
    assert float(m.group(1)) < 1e-2
    assert "posture 'start', held at [ 0.   0.8 -0.9  0.2  0.1  0.3] (q0)" in text
    page = tmp_path / "z1-replay.html"
    assert page.is_file() and page.stat().st_size > 100_000
