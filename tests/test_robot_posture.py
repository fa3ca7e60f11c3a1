"""The null-space posture of redundant arms and the joint limits of joint_accelerations.

The default posture is "start" (the configuration of the first solve of an episode, or q0 of
``simulate``); a joint driven through a position limit is reported once per joint and
episode; the limit term keeps redundant arms inside their ranges. Checked on a hand-written
4-joint arm (two parallel y axes: a one-dimensional null space) and on Unitree z1.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import manipquat as mq
from manipquat import quaternion as Q
from manipquat.exceptions import InvalidJointStateError, InvalidValueError, JointLimitWarning
from manipquat.kernels._jit import HAVE_NUMBA
from manipquat.robot.loading import erd_share

BACKENDS = [
    pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")),
    "python",
]

_JOINT = """
  <joint name="{name}" type="revolute">
    <parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>
    <limit lower="{lo}" upper="{hi}" effort="10" velocity="6"/>
  </joint>"""
_LINK = '  <link name="{}"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" \
iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'

#: joints of the 4-joint arm: (name, axis, lower, upper); j2 and j3 are parallel
ARM4 = (("j1", "0 0 1", -2.8, 2.8), ("j2", "0 1 0", -2.0, 2.0), ("j3", "0 1 0", 0.2, 1.6),
        ("j4", "1 0 0", -2.8, 2.8))  # fmt: skip
Q0 = np.array([0.3, 0.4, 0.9, 0.2])
#: a posture that pulls j3 through its lower limit 0.2 (j2 + j3 is fixed by the task)
PAST_J3 = [0.3, 1.5, -0.5, 0.2]


@pytest.fixture(scope="module")
def arm4_urdf(tmp_path_factory):
    links = ["base", "l1", "l2", "l3", "l4"]
    body = [_LINK.format(n) for n in links]
    for i, (name, axis, lo, hi) in enumerate(ARM4):
        xyz = "0 0 0.1" if i == 0 else "0 0 0.3"
        body.append(_JOINT.format(name=name, parent=links[i], child=links[i + 1], xyz=xyz,
                                  axis=axis, lo=lo, hi=hi))  # fmt: skip
    body.append(_LINK.format("tool"))
    body.append(
        '  <joint name="tool_joint" type="fixed"><parent link="l4"/><child link="tool"/>'
        '<origin xyz="0.1 0 0" rpy="0 0 0"/></joint>'
    )
    path = tmp_path_factory.mktemp("arm4") / "arm4.urdf"
    path.write_text(
        '<?xml version="1.0"?>\n<robot name="arm4">\n' + "\n".join(body) + "\n</robot>\n"
    )
    return path


def _loop(m, q0, seconds=3.0, dt=1e-3, turn=0.8):
    """The README's user loop: a turn of ``turn`` rad from the start orientation."""
    q, dq = np.array(q0, dtype=float), np.zeros(m.nq)
    prog = mq.PlaneEulerTurn.about_axis([0.2, 1.0, 0.3], turn, 1.5, start=m.end_link(q, dq).lam)
    ctrl = mq.OrientationController(prog, 4.0, 8.0)
    t, qs, ddqs = 0.0, [], []
    for _ in range(round(seconds / dt)):
        s = m.end_link(q, dq)
        eps = ctrl.update(t, s.lam, s.omega_body, dt)
        ddq = m.joint_accelerations(q, dq, eps)
        qs.append(q)
        ddqs.append(ddq)
        q, dq, t = q + dq * dt + 0.5 * ddq * dt**2, dq + ddq * dt, t + dt
    err = Q.angle(Q.mul(m.end_link(q, dq).lam, Q.conj(prog.at(t).lam)))
    return np.array(qs), np.array(ddqs), math.degrees(err)


@pytest.mark.parametrize("backend", BACKENDS)
def test_default_posture_is_the_start_configuration(arm4_urdf, backend):
    """Without a posture the arm holds q of its first solve: q̈ over a whole loop equals, bit
    for bit, that of an arm given posture=q0; repr and posture_mode say "start"; the
    numpy reference agrees at the first (capturing) call."""
    m = mq.Manipulator.from_urdf(arm4_urdf, "tool", backend=backend)
    assert m.posture_mode == "start" and "posture='start'" in repr(m)
    assert not m.posture_taken
    ddq_ref = m.joint_accelerations_reference(Q0, np.zeros(4), [0.3, -0.2, 0.5])
    np.testing.assert_allclose(
        m.joint_accelerations(Q0, np.zeros(4), [0.3, -0.2, 0.5]), ddq_ref, atol=1e-12
    )
    assert m.posture_taken
    np.testing.assert_array_equal(m.posture, Q0)
    m.capture_posture()
    _, ddq_start, _ = _loop(m, Q0)
    fixed = mq.Manipulator.from_urdf(arm4_urdf, "tool", posture=Q0, backend=backend)
    assert fixed.posture_mode == "fixed" and f"posture={Q0.tolist()}" in repr(fixed)
    _, ddq_fixed, _ = _loop(fixed, Q0)
    np.testing.assert_array_equal(ddq_start, ddq_fixed)
    np.testing.assert_array_equal(m.posture, Q0)  # later calls do not move it


def test_capture_posture_and_the_posture_settings(arm4_urdf):
    """capture_posture(q) takes q now, capture_posture() at the next solve; "reference" and
    an array fix it (capture_posture keeps a fixed one); bad values raise our errors."""
    m = mq.Manipulator.from_urdf(arm4_urdf, "tool")
    q1 = Q0 + 0.1
    m.capture_posture(q1)
    np.testing.assert_array_equal(m.posture, q1)
    m.capture_posture()
    m.joint_accelerations(Q0, np.zeros(4), np.zeros(3))
    np.testing.assert_array_equal(m.posture, Q0)
    m.posture = "reference"
    np.testing.assert_array_equal(m.posture, m.reference_q)
    np.testing.assert_array_equal(m.reference_q, [0.0, 0.0, 0.2, 0.0])  # 0 clipped
    m.capture_posture(q1)
    np.testing.assert_array_equal(m.posture, m.reference_q)
    with pytest.raises(InvalidValueError, match="posture"):
        m.posture = "home"
    with pytest.raises(InvalidJointStateError):
        m.capture_posture([0.0, 1.0])
    with pytest.raises(InvalidValueError, match="limit_margin"):
        m.limit_margin = 0.5


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_joint_driven_through_its_limit_is_reported_once(arm4_urdf, backend):
    """A posture below j3's lower limit (0.2) with the limit term off (the former solve):
    the loop drives j3 through the limit and one JointLimitWarning names it (not one per
    step); capture_posture() re-arms it; a loop inside the limits warns nothing."""
    m = mq.Manipulator.from_urdf(arm4_urdf, "tool", limit_margin=0.0, backend=backend)
    m.posture = PAST_J3
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        qs, _, err = _loop(m, Q0)
        assert qs[:, 2].min() < 0.2 - 0.05  # through the limit (the plain double integrator)
        limit = [w for w in rec if issubclass(w.category, JointLimitWarning)]
        assert len(limit) == 1 and "'j3'" in str(limit[0].message)
        assert "lower limit 0.2" in str(limit[0].message)
        assert limit[0].filename == __file__  # points at the caller's joint_accelerations
        m.capture_posture()
        _loop(m, Q0, seconds=0.5)
        assert sum(issubclass(w.category, JointLimitWarning) for w in rec) == 2
    assert err < 0.05  # the task itself is exact (J q̈ = ε − J̇ q̇)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_limit_term_keeps_a_redundant_arm_inside(arm4_urdf, backend):
    """The same posture below j3's limit with the default limit term: j3 stays in [0.2, 1.6]
    over the loop, nothing is reported, the orientation error is that of the exact solve,
    and J q̈ = ε − J̇ q̇ still holds (the term lives in the null space)."""
    m = mq.Manipulator.from_urdf(arm4_urdf, "tool", backend=backend)
    m.posture = PAST_J3
    with warnings.catch_warnings():
        warnings.simplefilter("error", JointLimitWarning)
        qs, _, err = _loop(m, Q0)
    assert qs[:, 2].min() > 0.2 and qs[:, 2].max() < 1.6
    assert err < 0.05
    q, dq, eps = np.array([0.3, 0.4, 0.25, 0.2]), np.array([0.1, 0.2, -0.4, 0.0]), np.ones(3)
    ddq = m.joint_accelerations(q, dq, eps)  # j3 inside its margin: the term acts
    s = m.end_link(q, dq)
    np.testing.assert_allclose(s.jac_body @ ddq + s.drift_body, eps, atol=1e-12)
    np.testing.assert_allclose(ddq, m.joint_accelerations_reference(q, dq, eps), atol=1e-12)
    m.limit_kp = 0.0
    assert np.abs(m.joint_accelerations(q, dq, eps) - ddq).max() > 1e-3


def test_the_wrist_at_its_limit_is_reported(recwarn):
    """The wrist (n = 3, no null space): β at its upper limit 2.5 with q̇_β > 0 warns once; moving
    back inside warns nothing."""
    m = mq.Manipulator.wrist()
    q = np.array([0.1, 2.5, 0.2])
    m.joint_accelerations(q, [0.0, 0.3, 0.0], np.zeros(3))
    m.joint_accelerations(q, [0.0, 0.4, 0.0], np.zeros(3))
    m.joint_accelerations(q - 0.1, [0.0, -0.4, 0.0], np.zeros(3))
    limit = [w for w in recwarn if issubclass(w.category, JointLimitWarning)]
    assert len(limit) == 1 and "'beta_joint'" in str(limit[0].message)


def test_z1_reaches_the_program_from_its_start(recwarn):
    """Unitree z1 from its URDF (7 joints, the jaw included), a 35° error and a 90° turn: with
    the former default (posture 0 clipped into the limits, no limit term) the run ends
    tens of degrees off with joint-limit warnings; with the defaults it converges and
    simulate takes the posture from q0."""
    z1 = mq.Manipulator.from_urdf(
        erd_share() / "example-robot-data/robots/z1_description/urdf/z1.urdf", "gripperMover"
    )
    q0 = np.array([0.0, 0.8, -0.9, 0.2, 0.1, 0.3, -0.5])
    lam = z1.end_link(q0, np.zeros(7)).lam
    start = Q.mul(Q.from_axis_angle([0.6, -0.3, 0.5], math.radians(35.0)), lam)

    def final_error():
        prog = mq.PlaneEulerTurn.about_axis([0.3, 0.5, 1.0], math.pi / 2, 4.0, start=start, t0=1.0)
        ctrl = mq.OrientationController(prog, 4.0, 8.0)
        run = mq.simulate(z1, ctrl, q0, duration=6.0, dt=1e-3, mode="sampled", engine="fast")
        return math.degrees(run.error_angle[-1])

    z1.posture, z1.limit_margin = "reference", 0.0
    assert final_error() > 10.0
    assert any(issubclass(w.category, JointLimitWarning) for w in recwarn)
    recwarn.clear()
    z1.posture, z1.limit_margin = "start", 0.1
    assert final_error() < 0.2
    np.testing.assert_array_equal(z1.posture, q0)
    assert not any(issubclass(w.category, JointLimitWarning) for w in recwarn)


@pytest.mark.parametrize("backend", ["numba", "python"])
def test_the_fused_step_warns_of_a_joint_pushed_past_its_limit_as_the_three_calls_do(backend):
    """FastLoop.step (one kernel for end_link, update and joint_accelerations) reports a joint
    at or beyond its limit that q̇ pushes further, once per joint, like joint_accelerations."""
    from manipquat import OrientationController
    from manipquat.programs import ConstantOrientation
    from manipquat.sim.fast import FastLoop

    m = mq.Manipulator.from_example_robot_data("ur5", backend=backend)
    q = np.asarray(m.reference_q, float).copy()
    q[2] = m.upper[2] + 0.01
    dq = np.zeros(6)
    dq[2] = 0.5
    s = m.end_link(q, dq)
    c = OrientationController(ConstantOrientation(s.lam), 4.0, 8.0, backend=backend)
    c.reset(0.0, s.lam, s.omega_body)
    loop = FastLoop(m, c, backend=backend)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for i in range(3):
            loop.step(i * 1e-3, q, dq, 1e-3)
    hits = [w for w in caught if issubclass(w.category, JointLimitWarning)]
    assert len(hits) == 1 and "'elbow_joint'" in str(hits[0].message)
    assert hits[0].filename == __file__
