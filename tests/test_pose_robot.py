"""The manipulator side of full-pose control: tool position and LOCAL linear velocity, the
screw-rate map [ε_X; a_X] -> q̈ (6 x n LOCAL Jacobian, classical drift), and the Pinocchio
SE3/Motion <-> dual quaternion/screw conversions.

References: central finite differences along joint trajectories, Pinocchio's frame
accelerations at the q̈ found, and the numpy reference written with other Pinocchio calls.
"""

from __future__ import annotations

import dataclasses
import pickle
import warnings

import numpy as np
import pinocchio as pin
import pytest

from manipquat import Manipulator
from manipquat import dualquat as dq8
from manipquat import quaternion as quat
from manipquat.exceptions import (
    RobotModelError,
    ShapeError,
    SingularityWarning,
)
from manipquat.kernels._jit import HAVE_NUMBA
from manipquat.robot import pose as rpose

BACKENDS = [
    pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")),
    "python",
]
_LOCAL = pin.ReferenceFrame.LOCAL


@pytest.fixture(scope="module", params=["ur5", "panda"])
def robot(request):
    return Manipulator.from_example_robot_data(request.param)


def _state(m, seed):
    rng = np.random.default_rng(seed)
    q = m.reference_q + rng.uniform(-0.4, 0.4, m.nq)
    return q, rng.uniform(-1.0, 1.0, m.nq), rng.uniform(-2.0, 2.0, m.nq)


def _fresh(m):
    """A second manipulator on the same robot (its own cache), for finite differences."""
    return Manipulator.from_example_robot_data(m.name)


@pytest.mark.parametrize("backend", BACKENDS)
def test_pose_fields_match_the_reference(robot, backend):
    """pos, v_body, v_inertial, J_X,lin and the classical drift equal Pinocchio's frame calls."""
    m = Manipulator.from_example_robot_data(robot.name, backend=backend)
    for seed in range(3):
        q, dq, _ = _state(m, seed)
        s, r = m.end_link(q, dq), m.end_link_reference(q, dq)
        for name in ("pos", "v_body", "v_inertial", "jac_linear_body", "drift_linear_body"):
            np.testing.assert_allclose(getattr(s, name), getattr(r, name), atol=1e-12, err_msg=name)


def test_position_and_linear_jacobian_by_finite_differences(robot):
    """The position's derivatives: ∂r/∂q_j = R J_X,lin[:, j], dr/dt = R v_X (central differences)."""
    m, f = robot, _fresh(robot)
    q, dq, _ = _state(m, 10)
    s = m.end_link(q, dq)
    h = 1e-6
    fd = (f.end_link(q + h * dq, dq).pos - f.end_link(q - h * dq, dq).pos) / (2 * h)
    np.testing.assert_allclose(fd, s.rotation @ s.v_body, atol=1e-9)
    np.testing.assert_allclose(s.v_inertial, s.rotation @ s.v_body, atol=1e-14)
    for j in range(m.nq):
        e = np.zeros(m.nq)
        e[j] = h
        col = (f.end_link(q + e, dq).pos - f.end_link(q - e, dq).pos) / (2 * h)
        np.testing.assert_allclose(col, s.rotation @ s.jac_linear_body[:, j], atol=1e-9)


def test_linear_velocity_rate_by_finite_differences(robot):
    """Along q(t) = q + q̇ t + ½ q̈ t²: d/dt v_X = J_X,lin q̈ + drift_linear_body − ω_X × v_X.

    The classical drift is Rᵀ r'' at q̈ = 0, so the component derivative of v_X (the
    LOCAL spatial acceleration) differs from it by ω_X × v_X (BIQUATERNION.md §1.4).
    """
    m, f = robot, _fresh(robot)
    q, dq, ddq = _state(m, 11)
    s = m.end_link(q, dq)
    h = 1e-5

    def v_at(t):
        return f.end_link(q + dq * t + 0.5 * ddq * t * t, dq + ddq * t).v_body

    fd = (v_at(h) - v_at(-h)) / (2 * h)
    want = s.jac_linear_body @ ddq + s.drift_linear_body - np.cross(s.omega_body, s.v_body)
    np.testing.assert_allclose(fd, want, atol=1e-8)
    # and the inertial acceleration of the origin, on tool axes, is the classical one
    pos_fd = (
        f.end_link(q + dq * h + 0.5 * ddq * h * h, dq).pos
        - 2 * s.pos
        + f.end_link(q - dq * h + 0.5 * ddq * h * h, dq).pos
    ) / (h * h)
    np.testing.assert_allclose(
        s.rotation.T @ pos_fd, s.jac_linear_body @ ddq + s.drift_linear_body, atol=2e-4
    )


@pytest.mark.parametrize("backend", BACKENDS)
def test_pose_solve_realizes_the_command(robot, backend):
    """At the q̈ found, Pinocchio's LOCAL spatial acceleration is [ε_X; a_X] (classical: + ω × v).

    n = 6 (UR5) and n = 7 (Panda, posture in the null space) away from singularity: the
    solve is exact, and equals the numpy reference built on the spatial drift J̇ q̇.
    """
    m = Manipulator.from_example_robot_data(robot.name, backend=backend)
    rng = np.random.default_rng(3)
    for seed in range(3):
        q, dq, _ = _state(m, 20 + seed)
        cmd = rng.uniform(-2.0, 2.0, 6)
        ddq = m.pose_joint_accelerations(q, dq, cmd)
        assert not m.last_damped
        d = m.model.createData()
        pin.forwardKinematics(m.model, d, q, dq, ddq)
        pin.updateFramePlacements(m.model, d)
        acc = pin.getFrameAcceleration(m.model, d, m.frame_id, _LOCAL)
        np.testing.assert_allclose(acc.angular, cmd[:3], atol=1e-11)
        np.testing.assert_allclose(acc.linear, cmd[3:], atol=1e-11)
        cl = pin.getFrameClassicalAcceleration(m.model, d, m.frame_id, _LOCAL)
        s = m.end_link(q, dq)
        np.testing.assert_allclose(
            cl.linear, cmd[3:] + np.cross(s.omega_body, s.v_body), atol=1e-11
        )
        ref = m.pose_joint_accelerations_reference(q, dq, cmd)
        np.testing.assert_allclose(ddq, ref, atol=1e-10)


def test_pose_solve_by_finite_differences(robot):
    """The q̈ found makes d/dt of the LOCAL screw components equal the command (differences)."""
    m, f = robot, _fresh(robot)
    q, dq, _ = _state(m, 30)
    cmd = np.array([0.3, -0.7, 1.1, -0.5, 0.8, 0.2])
    ddq = m.pose_joint_accelerations(q, dq, cmd)
    h = 1e-5

    def screw_at(t):
        s = f.end_link(q + dq * t + 0.5 * ddq * t * t, dq + ddq * t)
        return np.concatenate((s.omega_body, s.v_body))

    np.testing.assert_allclose((screw_at(h) - screw_at(-h)) / (2 * h), cmd, atol=1e-8)


def test_panda_posture_lives_in_the_null_space():
    """Panda: changing the posture target changes q̈ but not the realized screw rate."""
    m = Manipulator.from_example_robot_data("panda")
    q, dq, _ = _state(m, 40)
    cmd = np.array([0.2, 0.1, -0.3, 0.4, -0.2, 0.1])
    a = m.pose_joint_accelerations(q, dq, cmd)
    post = m.posture
    m.posture = post + 0.3
    try:
        b = m.pose_joint_accelerations(q, dq, cmd)
    finally:
        m.posture = post
    assert np.abs(a - b).max() > 1e-3
    s = m.end_link(q, dq)
    jac = np.vstack((s.jac_body, s.jac_linear_body))
    np.testing.assert_allclose(jac @ a, jac @ b, atol=1e-11)


def test_singular_configuration_is_damped_and_flagged():
    """UR5 with the wrist singular (q5 = 0): damped, bounded, flagged, one warning."""
    m = Manipulator.from_example_robot_data("ur5")
    q = np.array([0.0, -1.2, 1.5, -1.6, 0.0, 0.3])
    dq = np.full(6, 0.1)
    cmd = np.array([0.1, 0.2, 0.3, 0.1, -0.1, 0.2])
    s = m.end_link(q, dq)
    assert rpose.pose_singularity(m, s) < 1e-8
    with pytest.warns(SingularityWarning, match="pose_joint_accelerations") as rec:
        ddq = m.pose_joint_accelerations(q, dq, cmd)
    assert rec[0].filename == __file__  # the warning names the caller's line
    assert m.last_damped and np.isfinite(ddq).all()
    np.testing.assert_allclose(ddq, m.pose_joint_accelerations_reference(q, dq, cmd), atol=1e-8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once: not again while still singular
        m.pose_joint_accelerations(q, dq, cmd)
    # the bound of damped least squares: |q̈| <= |b| max_σ σ/(σ² + ρ²) <= |b|/(2ρ)
    s = m.end_link(q, dq)
    jac = np.vstack((s.jac_body, s.jac_linear_body))
    b = cmd - np.concatenate((s.drift_body, s.drift_linear_body - np.cross(s.omega_body, s.v_body)))
    assert np.linalg.norm(ddq) <= np.linalg.norm(b) / (2 * m.damping) + 1e-12
    assert np.abs(jac @ ddq - b).max() > 1e-6  # damped: J q̈ ≠ b


def test_bad_input_is_refused():
    """Fewer than 6 joints, a wrong-length or a non-finite command: our own errors."""
    w = Manipulator.from_example_robot_data(
        "ur5", controlled_joints=["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    )
    with pytest.raises(RobotModelError, match="at least 6"):
        w.pose_joint_accelerations(np.zeros(3), np.zeros(3), np.zeros(6))
    m = Manipulator.from_example_robot_data("ur5")
    q = np.array([0.0, -1.2, 1.5, -1.6, -1.4, 0.3])
    with pytest.raises(ShapeError):
        m.pose_joint_accelerations(q, np.zeros(6), np.zeros(3))
    with pytest.raises(ValueError):
        m.pose_joint_accelerations(q, np.zeros(6), [0, 0, np.nan, 0, 0, 0])


def test_packed_state_pickles_with_its_pose():
    """A pickled EndLinkState keeps pos, v_body and the linear Jacobian."""
    m = Manipulator.from_example_robot_data("ur5")
    q, dq, _ = _state(m, 50)
    s = m.end_link(q, dq)
    c = pickle.loads(pickle.dumps(s))
    for name in ("pos", "v_body", "jac_linear_body", "drift_linear_body"):
        np.testing.assert_array_equal(getattr(c, name), getattr(s, name))


def test_se3_and_motion_conversions():
    """SE3 <-> Λ (random generic rotations), composition = product, LOCAL screw -> WORLD."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        a, b = pin.SE3.Random(), pin.SE3.Random()
        la, lb = rpose.se3_to_dual_quaternion(a), rpose.se3_to_dual_quaternion(b)
        np.testing.assert_allclose(quat.to_matrix(la[:4]), a.rotation, atol=1e-12)
        back = rpose.dual_quaternion_to_se3(la)
        np.testing.assert_allclose(back.homogeneous, a.homogeneous, atol=1e-12)
        lab = rpose.se3_to_dual_quaternion(a * b)
        prod = dq8.mul(la, lb)
        sign = 1.0 if float(prod[:4] @ lab[:4]) >= 0 else -1.0
        np.testing.assert_allclose(sign * prod, lab, atol=1e-12)
        w = rng.normal(size=6)
        mo = rpose.screw_to_motion(w)
        np.testing.assert_array_equal(rpose.motion_to_screw(mo), w)
    m = Manipulator.from_example_robot_data("ur5")
    q, dq, _ = _state(m, 60)
    d = m.model.createData()
    pin.forwardKinematics(m.model, d, q, dq)
    pin.updateFramePlacements(m.model, d)
    lam = rpose.se3_to_dual_quaternion(d.oMf[m.frame_id])
    w_local = rpose.motion_to_screw(pin.getFrameVelocity(m.model, d, m.frame_id, _LOCAL))
    w_world = rpose.motion_to_screw(
        pin.getFrameVelocity(m.model, d, m.frame_id, pin.ReferenceFrame.WORLD)
    )
    np.testing.assert_allclose(dq8.sandwich(lam, w_local), w_world, atol=1e-12)


def test_pose_solve_in_another_thread():
    """Another thread gets its own per-step state: the same q̈ as the owner, bit for bit."""
    import threading

    m = Manipulator.from_example_robot_data("panda")
    q, dq, _ = _state(m, 70)
    cmd = np.array([0.2, -0.1, 0.3, 0.1, 0.2, -0.3])
    mine = m.pose_joint_accelerations(q, dq, cmd)
    got = {}

    def work():
        m.end_link(q + 0.1, dq)  # its own cache: the owner's state is not touched
        got["ddq"] = m.pose_joint_accelerations(q, dq, cmd)

    th = threading.Thread(target=work)
    th.start()
    th.join()
    np.testing.assert_array_equal(got["ddq"], mine)
    np.testing.assert_array_equal(m.pose_joint_accelerations(q, dq, cmd), mine)


@pytest.mark.parametrize("backend", BACKENDS)
def test_strided_joint_vectors_give_the_same_solve(backend):
    """q, q̇ and the command as strided views give the kinematics and the q̈ of contiguous copies,
    bit for bit (two manipulators: each computes its own state)."""
    a = Manipulator.from_example_robot_data("ur5", backend=backend)
    b = Manipulator.from_example_robot_data("ur5", backend=backend)
    for seed in range(3):
        q, dq, _ = _state(a, 80 + seed)
        cmd = np.array([0.2, -0.1, 0.3, 0.1, 0.2, -0.3]) * (seed + 1)
        qv, dqv, cv = (np.repeat(x, 2)[::2] for x in (q, dq, cmd))
        sa, sb = a.end_link(q, dq), b.end_link(qv, dqv)
        for name in ("lam", "omega_body", "pos", "v_body", "jac_linear_body", "drift_linear_body"):
            np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name), err_msg=name)
        np.testing.assert_array_equal(a.pose_joint_accelerations(q, dq, cmd),
                                      b.pose_joint_accelerations(qv, dqv, cv))  # fmt: skip


def test_pose_fields_of_a_state_built_by_hand():
    """A state built by hand keeps the pose fields it was given, and has None for the others;
    a packed state's pos and v_body stay the same objects once read."""
    m = Manipulator.from_example_robot_data("ur5")
    q, dq, _ = _state(m, 90)
    r = m.end_link_reference(q, dq)
    kw = {f.name: getattr(r, f.name) for f in dataclasses.fields(r)}
    pos = np.array([1.0, 2.0, 3.0])
    s = type(r)(**{**kw, "pos": pos, "v_body": None})
    assert s.pos is pos and s.v_body is None
    np.testing.assert_array_equal(s.jac_linear_body, r.jac_linear_body)
    p = m.end_link(q, dq)
    assert p.v_body is p.v_body and p.pos is p.pos
    np.testing.assert_allclose(p.pos, r.pos, atol=1e-12)
    np.testing.assert_allclose(p.v_body, r.v_body, atol=1e-12)
