"""Saturation and the ω0 runaway (issue 5, items 2 and 3).

References: the unsaturated law (:func:`manipquat.paper.laws.body_frame`) for the
direction of a scaled command, the closed form of (2.2) for the error after
the limits stop binding, and the same run with recovery switched off.
"""

from __future__ import annotations

import numpy as np
import pytest

from cases import LAM0, OMEGA0, K, L, programs
from manipquat import (
    ConstantOrientation,
    Manipulator,
    OrientationController,
    RigidBody,
    laws,
    simulate,
)
from manipquat import quaternion as Q
from manipquat.exceptions import InvalidValueError
from manipquat.programs import Linear, RotationChain, Sinusoid

TARGET = Q.from_axis_angle([0.0, 0.0, 1.0], 0.3)
#: A program spinning at 2 rad/s about z: from rest, a body limited to 0.5 rad/s² falls
#: behind by more than 180° before it catches up (the plant does not follow).
SPIN = RotationChain([[0.0, 0.0, 1.0]], [Linear(2.0)])


def test_scaled_command_keeps_the_direction():
    """With eps_limit the command is the law's ε scaled to the limit (same direction), not
    clipped per component; the flag and count say so.
    """
    prog = programs()["paper_chain"]
    ctrl = OrientationController(prog, K, L, eps_limit=1.0)
    eps = ctrl.update(0.0, LAM0, OMEGA0, 1e-3)
    ref = laws.body_frame(
        program_state=prog.at(0.0), lam=LAM0, omega=OMEGA0, tensor=1.0, omega0=0.0, k=K, l=L
    ).eps
    assert np.linalg.norm(ref) > 1.0
    assert np.linalg.norm(eps) <= 1.0
    np.testing.assert_allclose(eps, ref / np.linalg.norm(ref), rtol=1e-12)
    h = ctrl.health
    assert h.saturated and not h.linear and h.n_saturated == 1


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_binding_eps_limit_is_respected_and_converges(mode):
    """|ε| <= eps_limit at every step, the per-step flag and count report it, the linear flag
    is False exactly there, and the error still converges; once the limit stops binding the
    error follows the closed form again (health <= 1e-6 continuous, 5e-3 sampled).
    """
    lim = 1.5
    ctrl = OrientationController(ConstantOrientation(TARGET), K, L, eps_limit=lim)
    r = simulate(
        RigidBody(),
        ctrl,
        Q.mul(Q.from_axis_angle([1.0, 1.0, 0.0], 2.5), TARGET),
        [1.0, 0.0, -1.0],
        duration=12.0,
        dt=4e-3,
        mode=mode,
        control_dt=8e-3 if mode == "sampled" else None,
    )
    n = np.linalg.norm(r.eps, axis=1)
    assert n.max() <= lim
    assert r.n_saturated > 50 and r.n_saturated == r.meta["n_saturated"]
    assert (r.saturated == (n >= lim * (1 - 1e-12))).all()
    assert not r.linear[r.saturated].any()
    assert r.error_angle[-1] < 1e-3
    last = np.flatnonzero(r.saturated).max()
    tail = slice(last + 2, None)
    assert np.nanmax(r.health[tail]) <= (1e-6 if mode == "continuous" else 5e-3)


def test_manipulator_acceleration_limits_scale_the_joint_vector():
    """Wrist with |q̈_i| <= 3 rad/s²: the limit is never exceeded, a binding step keeps the
    direction of the unlimited q̈ (scaled, not clipped), it is flagged, and the run converges.
    """
    m = Manipulator.wrist(accel_limit=3.0)
    prog = RotationChain(
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [Sinusoid(0.6, 0.8), Sinusoid(0.4, 1.1)]
    )
    q0 = np.array([0.9, -0.5, 0.4])
    ctrl = OrientationController(prog, K, L)
    r = simulate(m, ctrl, q0, None, duration=8.0, dt=4e-3, mode="sampled", control_dt=8e-3)
    assert np.abs(r.ddq).max() <= 3.0 + 1e-12
    assert r.n_saturated > 0 and r.limit_flags[:, 2].any()
    assert r.error_angle[-1] < 0.01
    # direction: at the first binding step the realized q̈ ∥ the unlimited q̈
    i = int(np.flatnonzero(r.limit_flags[:, 2])[0])
    raw = m.joint_accelerations(r.q[i], r.dq[i], r.eps[i])
    cos = raw @ r.ddq[i] / (np.linalg.norm(raw) * np.linalg.norm(r.ddq[i]))
    assert cos == pytest.approx(1.0, abs=1e-9)
    assert np.abs(r.ddq[i]).max() == pytest.approx(3.0, rel=1e-12)


def test_hard_saturation_runaway_is_detected_and_recovered():
    """Hard saturation (0.5 rad/s² against a 2 rad/s program from rest): ω0 runs towards −∞
    once the error passes 180°. With recovery (default) the run completes, |ε| <= limit,
    every value is finite, the recovery is reported, and the body converges to the program;
    with recovery="off" the same run raises InvalidValueError.
    """
    ctrl = OrientationController(SPIN, K, L, eps_limit=0.5)
    r = simulate(
        RigidBody(),
        ctrl,
        [1.0, 0, 0, 0],
        None,
        duration=20.0,
        dt=5e-3,
        mode="sampled",
        control_dt=1e-2,
    )
    assert np.isfinite(r.eps).all() and np.isfinite(r.tensor).all()
    assert np.linalg.norm(r.eps, axis=1).max() <= 0.5
    assert r.n_recoveries >= 1
    assert r.n_recoveries == len([e for e in ctrl.events if e[1] == "recovery"])
    assert r.omega0.min() > -ctrl.omega0_limit - 10.0  # bounded, not −∞
    assert r.error_angle[-1] < 1e-3
    assert r.health[-1] < 1e-4  # back on the designed error dynamics
    off = OrientationController(SPIN, K, L, eps_limit=0.5, recovery="off")
    with pytest.raises(InvalidValueError):
        simulate(
            RigidBody(),
            off,
            [1.0, 0, 0, 0],
            None,
            duration=20.0,
            dt=5e-3,
            mode="sampled",
            control_dt=1e-2,
        )


def test_continuous_mode_recovers_too():
    """The same hard saturation in the continuous loop (RK4 of plant + law): recovered, finite."""
    ctrl = OrientationController(SPIN, K, L, eps_limit=0.5)
    r = simulate(RigidBody(), ctrl, [1.0, 0, 0, 0], None, duration=20.0, dt=5e-3)
    assert r.n_recoveries >= 1 and np.isfinite(r.eps).all()
    assert r.error_angle[-1] < 1e-3


def test_no_limits_means_linear_everywhere():
    """Without limits every step is flagged linear and health stays at the integrator level
    (2.5 s: the transient, where the deviation from the closed form peaks at t ≈ 1.2 s).
    """
    ctrl = OrientationController(programs()["paper_chain"], K, L)
    r = simulate(RigidBody(), ctrl, LAM0, OMEGA0, duration=2.5, dt=2e-3)
    assert r.linear.all() and r.n_saturated == 0 and r.n_recoveries == 0
    assert np.nanmax(r.health) < 1e-9
    assert len(r.meta["anchors"]) == 1
