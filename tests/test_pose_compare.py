"""The pose alternatives (decoupled PD, SE(3) log-PD), the pose comparison and the pose demo.

References: the closed-form solution of the PD's linear position equation, Pinocchio's log6,
the exactness of the biquaternion law, and the command line's own output.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from manipquat import RigidBody, simulate
from manipquat import dualquat as dq8
from manipquat import quaternion as quat
from manipquat.cli import app, compare_pose
from manipquat.control.pose_alternatives import DecoupledPD, SE3LogPD, log6
from manipquat.exceptions import InvalidGainError
from manipquat.programs.pose import PoseHold, PoseLine


def test_log6_matches_pinocchio():
    """log₆ of random generic poses equals pinocchio.log6 (reordered to [angular, linear])."""
    rng = np.random.default_rng(1)
    for _ in range(10):
        lam = quat.normalize(rng.normal(size=4))
        pos = rng.normal(size=3)
        got = log6(dq8.from_pose(lam, pos))
        m = pin.log6(pin.SE3(quat.to_matrix(lam), pos))
        np.testing.assert_allclose(got, np.concatenate((m.angular, m.linear)), atol=1e-12)
    small = log6(dq8.from_pose(quat.from_rotvec([1e-9, 0.0, 0.0]), [0.1, 0.2, 0.3]))
    np.testing.assert_allclose(small[3:], [0.1, 0.2 + 1.5e-10, 0.3 - 1e-10], atol=1e-12)


def test_decoupled_pd_position_error_is_exactly_linear():
    """DecoupledPD on a rigid body: Δr'' + K_d Δr' + K_p Δr = 0 on base axes (closed form)."""
    prog = PoseLine([1, 0, 0, 0], [0, 0, 0], quat.from_axis_angle([0, 1, 0], 1.0), [1, 0, 0], 2.0)
    ctrl = DecoupledPD.from_frequency(prog, 2.0, 0.7, 3.0, 0.5)
    v0 = np.array([0.1, -0.2, 0.3])
    res = simulate(
        RigidBody(), ctrl, (quat.from_axis_angle([1, 0, 0], 0.4), [0.2, -0.1, 0.05]),
        np.concatenate(([0.1, 0.0, -0.1], v0)), duration=2.0, dt=2e-3,
    )  # fmt: skip
    w, z = 3.0, 0.5
    wd = w * math.sqrt(1 - z * z)
    x0 = res.position_error[0]
    xd0 = quat.to_matrix(res.lam[0]) @ v0  # dr/dt at t = 0 (the program starts at rest)
    t = (res.t - res.t[0])[:, None]
    want = np.exp(-z * w * t) * (x0 * np.cos(wd * t) + (xd0 + z * w * x0) / wd * np.sin(wd * t))
    np.testing.assert_allclose(res.position_error, want, atol=1e-9)


def test_alternatives_check_their_gains():
    """Non-positive gains are refused with our own error."""
    with pytest.raises(InvalidGainError):
        DecoupledPD(PoseHold(), 1.0, 1.0, 0.0, 1.0)
    with pytest.raises(InvalidGainError):
        SE3LogPD(PoseHold(), 1.0, -1.0, 1.0, 1.0)


def test_invariance_case_separates_the_laws():
    """Two programs, the same (M*0, M*0'): the biquaternion law gives the same M*(t) (and so
    does the SE(3) log-PD, a function of the error only); the decoupled PD does not."""
    cfg = compare_pose.PoseCompareConfig(dt=1e-2, short=1.0)
    inv = compare_pose.case_invariance(cfg)
    assert inv["biquaternion"] < 1e-7
    assert inv["se3-log-pd"] < 1e-7
    assert inv["decoupled-pd"] > 1e-3


def test_transient_case_only_the_biquaternion_law_is_linear():
    """From 60° and 0.3 m, only the biquaternion law's error follows the designed response."""
    dev = compare_pose.case_transient(compare_pose.PoseCompareConfig(dt=5e-3, short=1.0))
    assert dev["biquaternion"] < 1e-8
    assert dev["decoupled-pd"] > 1e-3 and dev["se3-log-pd"] > 1e-3


def test_compare_command_dispatches_the_pose_task(capsys):
    """``manipquat compare --task pose --help`` reaches the pose comparison's options."""
    from manipquat.cli import compare

    with pytest.raises(SystemExit) as exc:
        compare.main(["--task", "pose", "--help"])
    assert exc.value.code == 0
    assert "--omega-rot" in capsys.readouterr().out


def test_pose_demo_command(tmp_path, capsys):
    """``manipquat demo --task pose`` on UR5 prints the summary and writes the run and replay
    (the continuous loop: the closed form to 1e-8; the default sampled loop: test_cli_pose)."""
    pytest.importorskip("meshcat")
    html, npz = tmp_path / "pose.html", tmp_path / "pose.npz"
    code = app.main(["demo", "--task", "pose", "--no-browser", "--duration", "0.4",
                     "--dt", "0.004", "--mode", "continuous", "--html", str(html),
                     "--out", str(npz)])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert "max |M − closed form|" in out
    dev = float(out.split("max |M − closed form| (8 components, rad and m)")[1].split()[0])
    assert dev < 1e-8
    assert html.stat().st_size > 1000 and npz.stat().st_size > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pose.html", "pose.npz"]


def test_pose_demo_refuses_a_three_joint_robot(capsys):
    """The wrist cannot hold a full pose: a clear error, exit code 2."""
    code = app.main(["demo", "--task", "pose", "--robot", "wrist", "--no-browser"])
    assert code != 0
    assert "at least 6 joints" in capsys.readouterr().err


def test_large_error_case_where_the_pd_wins_and_loses():
    """170° and 1 m: the decoupled PD moves the origin on a straight line (to rounding), the
    biquaternion law does not (its position error lives on the turning tool axes), but the
    biquaternion law needs the smaller peak linear acceleration."""
    big = compare_pose.case_large(compare_pose.PoseCompareConfig(quick=True, dt=5e-3))
    assert big["decoupled-pd"]["path_off_line_m"] < 1e-9
    assert big["biquaternion"]["path_off_line_m"] > 1e-2
    assert big["biquaternion"]["peak_a"] < big["decoupled-pd"]["peak_a"]
