"""Full-pose closed loops through manipquat.simulate: the pose error follows its closed form.

The reference is the closed form of 2M'' + K M' + L(M − 1) = 0 (split gains: each part its own
real equation) from the controller's (M0, M0'), evaluated independently of the loop; the loop
integrates the arm's joints (q̈ from the 6 x n LOCAL Jacobian with the classical drift) and the
controller's four states with RK4.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipquat import Manipulator, RigidBody, simulate
from manipquat import quaternion as quat
from manipquat.control.pose import PoseController
from manipquat.exceptions import ConfigError, JointLimitWarning
from manipquat.paper import pose as pp
from manipquat.programs.pose import PoseLine
from manipquat.sim.pose import PoseSimResult

Q0 = {
    "ur5": np.array([0.0, -1.2, 1.5, -1.6, -1.4, 0.3]),
    "panda": np.array([0.0, -0.5, 0.0, -2.2, 0.0, 1.8, 0.8]),
}
GAINS = (8.0, 16.0, 10.0, 25.0)  # k_rot, l_rot, k_pos, l_pos


@pytest.fixture(scope="module", params=["ur5", "panda"])
def arm(request):
    return Manipulator.from_example_robot_data(request.param)


def _program(m, q0, rot=0.3, dpos=(0.05, -0.04, 0.03)):
    """A PoseLine starting off the tool's pose by (rot [rad], dpos [m]) and moving in 1 s."""
    s = m.end_link(q0, np.zeros(m.nq))
    lam0 = quat.mul(quat.from_axis_angle([0.6, -0.3, 0.5], rot), s.lam)
    pos0 = s.pos + np.asarray(dpos)
    lam1 = quat.mul(quat.from_axis_angle([0.0, 0.2, 1.0], 0.5), lam0)
    return PoseLine(lam0, pos0, lam1, pos0 + np.array([0.1, 0.08, -0.05]), 1.0, t0=0.1)


def _run(m, frame, duration=1.0, dt=2e-3, dq0=None):
    q0 = Q0[m.name]
    ctrl = PoseController(_program(m, q0), *GAINS, frame=frame)
    return simulate(m, ctrl, q0, dq0, duration=duration, dt=dt)


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_arm_pose_error_follows_the_closed_form(arm, frame):
    """UR5 (n = 6) and Panda (n = 7): max |M − closed form| <= 1e-9 over 1 s (body M, inertial M*)."""
    rng = np.random.default_rng(0)
    res = _run(arm, frame, dq0=0.1 * rng.standard_normal(arm.nq))
    assert isinstance(res, PoseSimResult)
    assert res.error.shape == res.predicted.shape == (len(res.t), 8)
    assert res.linear.all() and res.n_damped == 0
    assert res.deviation() <= 1e-9
    # the closed form is not trivially near 1: the error moves by far more than the bound
    assert np.abs(res.predicted - res.predicted[0]).max() > 1e-2


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_position_error_read_from_the_error(frame):
    """Δr from M as BIQUATERNION.md §6 says equals r − r°: base axes (body), tool axes (inertial)."""
    m = Manipulator.from_example_robot_data("ur5")
    res = _run(m, frame, duration=0.4)
    direct = res.position_error  # r − r° on base axes
    if frame == "body":
        got = pp.position_error(res.error, "body", res.pos_prog)
        want = direct
    else:
        got = pp.position_error(res.error, "inertial")
        rot = quat.to_matrix(res.lam)
        want = np.einsum("nji,nj->ni", rot, direct)  # Rᵀ Δr: on the tool's axes
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.abs(direct).max() > 1e-2


class _ClassicalAsSpatial:
    """The pitfall of BIQUATERNION.md §8.4: a_X treated as the classical acceleration (ω × v dropped)."""

    def __init__(self, m):
        self.m = m

    def __getattr__(self, name):
        return getattr(self.m, name)

    def pose_joint_accelerations(self, q, dq, cmd):
        s = self.m.end_link(q, dq)
        cmd = np.asarray(cmd, dtype=float).copy()
        cmd[3:] -= np.cross(s.omega_body, s.v_body)  # J q̈ = a_X − drift_cl: wrong by ω × v
        return self.m.pose_joint_accelerations(q, dq, cmd)


def test_the_classical_drift_matters():
    """Dropping ω × v (feeding a_X as the classical acceleration) loses the exactness (~1e-3)."""
    m = Manipulator.from_example_robot_data("ur5")
    q0 = Q0["ur5"]
    dq0 = np.array([0.3, -0.2, 0.4, 0.3, -0.3, 0.2])
    good = simulate(m, PoseController(_program(m, q0), *GAINS), q0, dq0, duration=1.0, dt=2e-3)
    bad = simulate(
        _ClassicalAsSpatial(m), PoseController(_program(m, q0), *GAINS), q0, dq0,
        duration=1.0, dt=2e-3,
    )  # fmt: skip
    assert good.deviation() <= 1e-9
    assert bad.deviation() > 1e-4


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_rigid_body_pose(frame):
    """A free rigid body (Λ⁺, W_X) with dual-number gains K = 4 + 1.2s, L = 8 − 2s: <= 1e-9."""
    prog = PoseLine([1, 0, 0, 0], [0, 0, 0], quat.from_axis_angle([0, 1, 0], 1.0), [1, 0, 0], 2.0)
    ctrl = PoseController(prog, frame=frame, K=(4.0, 1.2), L=(8.0, -2.0))
    lam0 = quat.from_axis_angle([1.0, 0.5, 0.0], 1.1)
    res = simulate(
        RigidBody(), ctrl, (lam0, [0.3, -0.2, 0.1]), [0.2, -0.1, 0.3, 0.1, 0.0, -0.2],
        duration=2.0, dt=1e-3,
    )  # fmt: skip
    assert res.deviation() <= 1e-9
    assert res.q.shape == (len(res.t), 8) and np.isnan(res.singularity).all()


def test_joint_limits_are_flagged():
    """A tight acceleration limit binds: flagged, not linear there, one JointLimitWarning."""
    m = Manipulator.from_example_robot_data("ur5", accel_limit=0.5)
    with pytest.warns(JointLimitWarning):
        res = _run(m, "body", duration=0.4)
    assert res.limit_flags[:, 2].any() and not res.linear.all()
    assert res.deviation() > 1e-6  # the designed dynamics do not hold while limited


def test_pose_options_are_checked():
    """Options a pose run does not have, and an arm with fewer than 6 joints, are refused."""
    m = Manipulator.from_example_robot_data("ur5")
    ctrl = PoseController(_program(m, Q0["ur5"]), *GAINS)
    with pytest.raises(ConfigError, match="mode"):
        simulate(m, ctrl, Q0["ur5"], duration=0.1, mode="stepped")
    w = Manipulator.from_example_robot_data(
        "ur5", controlled_joints=["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    )
    with pytest.raises(ConfigError, match="6 controlled joints"):
        simulate(w, ctrl, np.zeros(3), duration=0.1)
