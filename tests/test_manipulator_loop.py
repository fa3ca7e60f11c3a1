"""Closed loops on manipulators: the wrist is exact, UR5 settles as predicted, gimbal lock is survived."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import manipquat as mq
from manipquat import quaternion as Q
from manipquat.cli.demos import build_scenario
from manipquat.exceptions import SingularityWarning
from manipquat.paper.response import settling_time
from manipquat.programs import RotationChain


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_wrist_closed_loop_is_exact(frame):
    """Wrist, law (2.14) (Variant 1) or (2.15) (Variant 2), joint sensors through Pinocchio:
    max |μ − closed form of (2.2)| (or |μ* − (2.3)|) <= 1e-8 over 10 s, with |cos β| > 0.3.
    RK4 at 2 ms: its error here is ~5e-13 (~3e-14 at 1 ms), far below the bound either way."""
    plant, ctrl, q0, dq0 = build_scenario("wrist", "turn", frame=frame)
    r = mq.simulate(plant, ctrl, q0, dq0, duration=10.0, dt=2e-3)
    assert np.abs(np.cos(r.q[:, 1])).min() > 0.3
    assert r.deviation() <= 1e-8
    assert not r.limit_flags.any()
    assert r.error_angle[0] > 0.5 and r.error_angle[-1] < 1e-4


def test_wrist_closed_loop_with_gyro_is_exact():
    """Wrist with a simulated end-link gyro: (3.1)-(3.3) with the joint rates from Remark 6
    follow the closed form to 1e-8 over 3 s (the largest deviation, ~3e-14, comes at
    t ≈ 2.6 s; a 6-s run gives the same figure).
    """
    plant, ctrl0, q0, dq0 = build_scenario("wrist", "turn")
    ctrl = mq.OrientationController(ctrl0.program, 4.0, 8.0, mode="strapdown")
    r = mq.simulate(plant, ctrl, q0, dq0, duration=3.0, dt=1e-3, sensor="gyro")
    assert r.deviation() <= 1e-8


def _error_after(r, t_s):
    return float(r.error_angle[r.t - r.t[0] >= t_s].max())


@pytest.mark.parametrize("robot", ["ur5", "ur5-wrist"])
def test_ur5_settles_as_predicted(robot):
    """UR5 (all joints, posture in the null space) and UR5 wrist-only: the orientation error is
    below 1e-6 rad after the settling time predicted from k, l for that tolerance; q̈ is finite
    and within the acceleration limits."""
    k, l = 8.0, 16.0  # ζ = 0.71, ω_n = 2.83 rad/s
    plant, ctrl, q0, dq0 = build_scenario(robot, "hold", k=k, l=l, error_deg=30.0)
    theta0 = math.radians(30.0)
    t_s = settling_time(k, l, tol=1e-6 / theta0)
    r = mq.simulate(plant, ctrl, q0, dq0, duration=t_s + 1.0, dt=2e-3)
    assert np.isfinite(r.ddq).all()
    assert (np.abs(r.ddq) <= np.asarray(plant.accel_limit) + 1e-12).all()
    assert r.error_angle[0] == pytest.approx(theta0, rel=1e-9)
    assert _error_after(r, t_s) < 1e-6
    assert r.deviation() < 1e-8  # and the error followed the closed form all along


class _Bump:
    """θ(t) = A sin²(πt/T) on [0, T], then 0: a smooth excursion and return [rad]."""

    def __init__(self, amplitude: float, period: float) -> None:
        self.a, self.T = amplitude, period

    def __call__(self, t: float) -> tuple[float, float, float]:
        if t >= self.T or t <= 0.0:
            return 0.0, 0.0, 0.0
        w = math.pi / self.T
        return (
            self.a * math.sin(w * t) ** 2,
            self.a * w * math.sin(2 * w * t),
            2 * self.a * w * w * math.cos(2 * w * t),
        )


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_wrist_through_gimbal_lock_is_survived(mode, tmp_path):
    """A program that drives β to 89.9° and back within 5 s, in the continuous and the sampled
    loop. Survived: every value finite, |q̈| within the acceleration limits, a
    SingularityWarning, and the error below 1e-3 rad at 6 s, once the program has left.
    Flagged: through gimbal lock the ε → q̈ map is damped, so those steps are flagged
    ``damped`` and not ``linear`` (the designed error dynamics do not hold), and the flags
    survive save/load.

    One run per mode shows both properties.
    """
    m = mq.Manipulator.wrist()
    prog = RotationChain([[0.0, 1.0, 0.0]], [_Bump(math.radians(89.9), 5.0)])
    ctrl = mq.OrientationController(prog, 4.0, 8.0)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = mq.simulate(m, ctrl, np.zeros(3), None, duration=6.0, dt=2e-3, mode=mode)
    assert [x for x in w if issubclass(x.category, SingularityWarning)]
    for name in ("q", "dq", "ddq", "eps", "mu", "tensor", "omega0"):
        assert np.isfinite(getattr(r, name)).all(), name
    assert (np.abs(r.ddq) <= np.asarray(m.accel_limit) + 1e-12).all()
    assert np.abs(r.q[:, 1]).max() > math.radians(89.0)  # it really went to β ≈ 90°
    assert r.error_angle[-1] < 1e-3
    np.testing.assert_allclose(Q.angle(Q.mul(r.lam[-1], Q.conj(r.lam_prog[-1]))), r.error_angle[-1])
    assert r.singularity.min() < m.singularity_threshold
    assert r.damped.any() and r.n_damped == r.meta["n_damped"] > 0
    assert not r.linear[r.damped].any()
    assert not r.linear.all()
    back = mq.SimResult.load(r.save(tmp_path / "run.npz"))
    np.testing.assert_array_equal(back.damped, r.damped)


def test_joint_limit_warning_is_issued_once_per_run():
    """A run in which the acceleration limit binds issues exactly one JointLimitWarning
    naming the limit and when it first bound; a run within the limits issues none."""
    from manipquat.exceptions import JointLimitWarning

    plant, ctrl, q0, dq0 = build_scenario("wrist", "turn", k=40.0, l=800.0)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = mq.simulate(plant, ctrl, q0, dq0, duration=1.0, dt=1e-3)
    lim = [x for x in w if issubclass(x.category, JointLimitWarning)]
    assert r.limit_flags.any() and len(lim) == 1
    assert "limit first at t =" in str(lim[0].message)
    plant, ctrl, q0, dq0 = build_scenario("wrist", "turn")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = mq.simulate(plant, ctrl, q0, dq0, duration=1.0, dt=1e-3)
    assert not r.limit_flags.any()
    assert not [x for x in w if issubclass(x.category, JointLimitWarning)]


def test_demo_summary_labels_the_error_angle_settling_time():
    """The demo's settling rows say they are the error-angle 2 % time (not settling_time's)."""
    from manipquat.cli.demos import format_summary, run_demo

    run, s, _ = run_demo("rigid-body", "hold", duration=2.0, dt=1e-2)
    text = format_summary("rigid-body", run, s)
    assert "error-angle settling time (2 %), predicted by the closed form" in text
    assert "error-angle settling time (2 %), measured" in text
