"""The fused pose step ``FastLoop(m, pose_controller).step`` against the documented pose loop.

Reference: the three documented calls ``end_link`` -> ``PoseController.update`` ->
``pose_joint_accelerations`` on a second manipulator and controller built the same way, in the
same closed loop (the joints integrated exactly under the held q̈). The fused step must give
the same q̈ and leave the controller in the same state, bit for bit where both run the same
compiled kernels, and raise, warn and recover as the three calls do.
"""

from __future__ import annotations

import copy
import pickle
import threading
import warnings

import numpy as np
import pytest

from manipquat import Manipulator, PoseController
from manipquat import quaternion as quat
from manipquat.exceptions import (
    ConfigError,
    InvalidJointStateError,
    InvalidTimeError,
    RobotModelError,
    SingularityWarning,
)
from manipquat.kernels._jit import HAVE_NUMBA
from manipquat.programs.pose import PoseLine, PoseWaypoints
from manipquat.sim.fast import FastLoop, PoseFastLoop

BACKENDS = [
    pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")),
    "python",
]
Q_UR5 = np.array([0.1, -1.1, 1.6, -1.5, -1.3, 0.4])


@pytest.fixture(scope="module")
def ur5():
    return Manipulator.from_example_robot_data("ur5")


def _program(s, kind="line"):
    """A pose program starting 20° and 6 cm off the tool (a line move, or waypoints)."""
    turn = quat.from_axis_angle
    start = quat.mul(turn([0.6, -0.3, 0.5], 0.35), s.lam)
    goal = quat.mul(turn([0.0, 0.0, 1.0], 0.5), start)
    p0, p1 = s.pos + [0.04, -0.03, 0.03], s.pos + [0.12, 0.04, -0.02]
    if kind == "line":
        return PoseLine(start, p0, goal, p1, 1.0)
    mid = quat.mul(turn([1.0, 0.0, 0.0], 0.2), start)
    pm = 0.5 * (p0 + p1) + [0.0, 0.0, 0.03]
    return PoseWaypoints([(start, p0), (mid, pm), (goal, p1)], max_speed=0.3, max_accel=2.0,
                         max_rate=1.0, max_ang_accel=4.0)  # fmt: skip


def _pair(name, q0, kind="line", frame="body", backend="auto", **kw):
    """(fused loop, manipulator, controller, manipulator and controller of the three calls)."""
    out = []
    for _ in range(2):
        m = Manipulator.from_example_robot_data(name)
        s = m.end_link(q0, np.zeros(m.nq))
        c = PoseController(_program(s, kind), 8.0, 16.0, 10.0, 25.0, frame=frame, **kw)
        c.reset(0.0, s.lam, s.pos, s.omega_body, s.v_body)
        out += [m, c]
    m1, c1, m2, c2 = out
    return FastLoop(m1, c1, backend), m1, c1, m2, c2


def _three_calls(m, c, t, q, dq, h):
    s = m.end_link(q, dq)
    cmd = c.update(t, s.lam, s.pos, s.omega_body, s.v_body, h)
    return m.pose_joint_accelerations(q, dq, cmd), cmd


def _hold(q, dq, ddq, h):
    return q + h * dq + 0.5 * h * h * ddq, dq + h * ddq


@pytest.mark.parametrize(
    ("name", "kind", "frame"),
    [("ur5", "line", "body"), ("ur5", "waypoints", "inertial"), ("panda", "line", "inertial")],
)
def test_fused_step_is_the_documented_loop(name, kind, frame):
    """Closed loop over 0.4 s at 1 kHz: the same q̈, command and controller state, bit for bit.

    UR5 with a program the kernel evaluates (line) and one evaluated in Python (waypoints),
    body and inertial laws; Panda (n = 7: the posture in the null space, taken at the start).
    """
    m0 = Manipulator.from_example_robot_data(name)
    q0 = Q_UR5 if name == "ur5" else m0.reference_q + 0.1
    loop, m1, c1, m2, c2 = _pair(name, q0, kind, frame)
    assert isinstance(loop, PoseFastLoop) and loop.backend == ("numba" if HAVE_NUMBA else "python")
    h = 1e-3
    qa, dqa = q0.copy(), np.zeros(m1.nq)
    qb, dqb = qa.copy(), dqa.copy()
    moved = 0.0
    for i in range(400):
        t = i * h
        a = loop.step(t, qa, dqa, h)
        b, cmd = _three_calls(m2, c2, t, qb, dqb, h)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(loop.cmd, cmd)
        qa, dqa = _hold(qa, dqa, a, h)
        qb, dqb = _hold(qb, dqb, b, h)
        moved = max(moved, float(np.abs(a).max()))
    np.testing.assert_array_equal(c1.S, c2.S)
    np.testing.assert_array_equal(c1.error, c2.error)
    assert moved > 0.1  # the loop did work: the error was being corrected
    # and the error shrank as the law says: ω0-free closed form within the sampled loop's error
    assert np.abs(c1.error - c1.predicted_error(0.4)).max() < 1e-3


@pytest.mark.parametrize("backend", BACKENDS)
def test_both_backends_give_the_three_calls(backend, ur5):
    """The interpreted fused kernel and the compiled one: the documented loop's q̈ (1e-12)."""
    loop, _m1, c1, m2, c2 = _pair("ur5", Q_UR5, backend=backend)
    assert loop.backend == backend
    h, q, dq = 1e-3, Q_UR5.copy(), np.full(6, 0.05)
    for i in range(20):
        a = loop.step(i * h, q, dq, h)
        b, _ = _three_calls(m2, c2, i * h, q, dq, h)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        q, dq = _hold(q, dq, a, h)
    np.testing.assert_allclose(c1.S, c2.S, rtol=0, atol=1e-12)


def test_refused_and_unusual_steps_take_the_three_calls(ur5):
    """Time backwards: the update's InvalidTimeError, state untouched; a non-finite q: the
    manipulator's error; lists for q, q̇ and an int time are taken; a controller not yet reset
    is reset by the first step; acc_limit (Python-side limits) runs the three calls."""
    loop, _m1, c1, m2, c2 = _pair("ur5", Q_UR5)
    dq = np.zeros(6)
    loop.step(0.0, Q_UR5, dq, 1e-3)
    before = c1.S.copy()
    with pytest.raises(InvalidTimeError):
        loop.step(-1.0, Q_UR5, dq, 1e-3)
    np.testing.assert_array_equal(c1.S, before)
    bad = Q_UR5.copy()
    bad[2] = np.nan
    with pytest.raises(InvalidJointStateError):
        loop.step(1e-3, bad, dq, 1e-3)
    np.testing.assert_array_equal(c1.S, before)
    a = loop.step(1, list(Q_UR5), [0.0] * 6, 1e-3)  # int time, lists
    _three_calls(m2, c2, 0.0, Q_UR5, dq, 1e-3)
    b, _ = _three_calls(m2, c2, 1, Q_UR5, dq, 1e-3)
    np.testing.assert_array_equal(a, b)
    # not reset: the first step resets (as update does)
    m = Manipulator.from_example_robot_data("ur5")
    s = m.end_link(Q_UR5, dq)
    c = PoseController(_program(s), 8.0, 16.0, 10.0, 25.0)
    fl = FastLoop(m, c)
    assert np.isfinite(fl.step(0.0, Q_UR5, dq, 1e-3)).all() and c.initialized
    # a limit the kernel does not apply: the three calls, the same numbers as the three calls
    loop, _m1, c1, m2, c2 = _pair("ur5", Q_UR5, acc_limit=0.05)
    for i in range(3):
        a = loop.step(i * 1e-3, Q_UR5, dq, 1e-3)
        b, _ = _three_calls(m2, c2, i * 1e-3, Q_UR5, dq, 1e-3)
        np.testing.assert_array_equal(a, b)
    assert np.linalg.norm(loop.cmd[3:]) <= 0.05 * (1 + 1e-12)


def test_singular_step_is_damped_and_warned_once():
    """UR5 wrist singular (q5 = 0): the fused step damps, flags and warns once, on the
    caller's line, with the numbers of pose_joint_accelerations."""
    q = np.array([0.0, -1.2, 1.5, -1.6, 0.0, 0.3])
    loop, m1, _c1, m2, c2 = _pair("ur5", q)
    dq = np.full(6, 0.1)
    with pytest.warns(SingularityWarning, match="damped least squares") as rec:
        a = loop.step(0.0, q, dq, 1e-3)
    assert rec[0].filename == __file__
    assert m1.last_damped
    with pytest.warns(SingularityWarning):
        b, _ = _three_calls(m2, c2, 0.0, q, dq, 1e-3)
    np.testing.assert_array_equal(a, b)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once: not again while still singular
        loop.step(1e-3, q, dq, 1e-3)


def test_construction_errors_and_threads():
    """A controller of another kind, an arm of fewer than 6 joints, another thread: our errors."""
    w = Manipulator.from_example_robot_data(
        "ur5", controlled_joints=["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    )
    s = Manipulator.from_example_robot_data("ur5").end_link(Q_UR5, np.zeros(6))
    c = PoseController(_program(s), 8.0, 16.0)
    with pytest.raises(RobotModelError, match="at least 6"):
        FastLoop(w, c)
    with pytest.raises(ConfigError, match="PoseController"):
        PoseFastLoop(w, object())  # type: ignore[arg-type]
    loop, *_ = _pair("ur5", Q_UR5)
    errors = []

    def other():
        try:
            loop.step(0.0, Q_UR5, np.zeros(6), 1e-3)
        except ConfigError as e:
            errors.append(e)

    th = threading.Thread(target=other)
    th.start()
    th.join()
    assert len(errors) == 1


def test_controller_arrays_stay_one_after_copies():
    """S, P, G, PR are views of one array (the kernels' one argument), also in a copy or an
    unpickled controller, which then runs on its own arrays with the original's numbers."""
    m = Manipulator.from_example_robot_data("ur5")
    s = m.end_link(Q_UR5, np.zeros(6))
    c = PoseController(_program(s, "waypoints"), 8.0, 16.0, 10.0, 25.0)
    c.reset(0.0, s.lam, s.pos, s.omega_body, s.v_body)
    c.update(0.0, s.lam, s.pos, s.omega_body, s.v_body, 1e-3)
    for i, make in enumerate((copy.deepcopy, lambda x: pickle.loads(pickle.dumps(x)))):
        d = make(c)
        assert not np.shares_memory(d._C, c._C)
        for name in ("S", "P", "_G", "PR"):
            assert np.shares_memory(getattr(d, name), d._C)
        t = (i + 1) * 1e-3
        a = c.update(t, s.lam, s.pos, s.omega_body, s.v_body, 1e-3)
        b = d.update(t, s.lam, s.pos, s.omega_body, s.v_body, 1e-3)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(c.S, d.S)


@pytest.mark.parametrize("kind", ["pose", "orientation"])
def test_a_copied_or_pickled_loop_runs_on_its_own(kind):
    """copy.deepcopy and pickle give a loop on copies of the arm and controller that continues
    as the original does (it returned the q̈ of the step before the copy, its work arrays no
    longer the kernel's)."""
    from manipquat import OrientationController

    m = Manipulator.from_example_robot_data("ur5")
    s = m.end_link(Q_UR5, np.zeros(6))
    if kind == "pose":
        c = PoseController(_program(s), 8.0, 16.0, 10.0, 25.0)
        c.reset(0.0, s.lam, s.pos, s.omega_body, s.v_body)
    else:
        c = OrientationController(_program(s).turn, 4.0, 8.0)
        c.reset(0.0, s.lam, s.omega_body)
    loop = FastLoop(m, c)
    h, q, dq = 1e-3, Q_UR5.copy(), np.full(6, 0.05)
    loop.step(0.0, q, dq, h)
    for twin in (copy.deepcopy(loop), pickle.loads(pickle.dumps(loop))):
        assert twin.controller is not c and twin.m is not m
        a = twin.step(h, q, dq, h)
        b = copy.deepcopy(loop).step(h, q, dq, h)  # the original's next step, on a copy
        np.testing.assert_array_equal(a, b)
        assert np.abs(a).max() > 1e-3  # a real command


def test_times_the_kernel_cannot_take_get_the_updates_errors():
    """A huge int time and a non-finite dt: InvalidTimeError naming t / dt from the fused step as
    from update (before: numba's TypeError, an OverflowError, or 't:' for a bad dt when the
    program is evaluated in Python)."""
    for kind in ("line", "waypoints"):
        loop, _, _, m2, c2 = _pair("ur5", Q_UR5, kind)
        q, dq = Q_UR5, np.zeros(6)
        s = m2.end_link(q, dq)

        def fused(t, h, loop=loop, q=q, dq=dq):
            return loop.step(t, q, dq, h)

        def update(t, h, c2=c2, s=s):
            return c2.update(t, s.lam, s.pos, s.omega_body, s.v_body, h)

        for call in (fused, update):
            with pytest.raises(InvalidTimeError, match=r"^t:"):
                call(10**400, 1e-3)
            for bad in (np.nan, np.inf, -1e-3):
                with pytest.raises(InvalidTimeError, match=r"^dt:"):
                    call(0.0, bad)


def test_last_singularity_is_the_pose_jacobians_after_a_pose_solve():
    """After pose_joint_accelerations or a fused pose step, last_singularity is σ_min of the
    6 x n LOCAL Jacobian (SVD of Pinocchio's frame Jacobian); after joint_accelerations, of the
    3 x n angular one. Before: the angular one after a pose solve, nan after a fused step."""
    import pinocchio as pin

    q = np.array([0.0, -1.2, 1.5, -1.6, 0.02, 0.3])  # near the wrist singularity
    dq = np.full(6, 0.1)
    loop, m1, _, m2, c2 = _pair("ur5", q)
    m = Manipulator.from_example_robot_data("ur5")
    d = m.model.createData()
    pin.computeJointJacobians(m.model, d, q)
    pin.updateFramePlacements(m.model, d)
    jac = pin.getFrameJacobian(m.model, d, m.frame_id, pin.ReferenceFrame.LOCAL)
    sigma6 = np.linalg.svd(jac, compute_uv=False)[-1]
    sigma3 = np.linalg.svd(jac[3:], compute_uv=False)[-1]
    assert sigma6 < 0.5 * sigma3  # the two differ here
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)
        loop.step(0.0, q, dq, 1e-3)
        _three_calls(m2, c2, 0.0, q, dq, 1e-3)
    assert m1.last_singularity == pytest.approx(sigma6, rel=1e-9)
    assert m2.last_singularity == pytest.approx(sigma6, rel=1e-9)
    m2.joint_accelerations(q, dq, np.zeros(3))
    assert m2.last_singularity == pytest.approx(sigma3, rel=1e-9)


def test_copies_ask_for_the_backend_asked_for_and_last_singularity_follows_the_fused_step():
    """A FastLoop copied after its controller changed set-up (configure: the three calls now)
    still copies (it asked for backend='numba' again and was refused); a pickle made with numba
    loads where numba is switched off (backend 'python'); after an orientation fused step
    last_singularity is σ_min of that step's 3 x n angular Jacobian (it kept an older one)."""
    import subprocess
    import sys

    from manipquat import ConstantOrientation, OrientationController

    m = Manipulator.from_example_robot_data("ur5")
    s = m.end_link(Q_UR5, np.zeros(6))
    c = OrientationController(ConstantOrientation(s.lam), 4.0, 8.0)
    c.reset(0.0, s.lam, s.omega_body)
    loop = FastLoop(m, c)
    loop.step(0.0, Q_UR5, np.zeros(6), 1e-3)
    q2 = Q_UR5 + 0.3
    m.pose_joint_accelerations(Q_UR5, np.zeros(6), np.zeros(6))  # a pose solve first
    loop.step(1e-3, q2, np.zeros(6), 1e-3)
    fresh = Manipulator.from_example_robot_data("ur5")
    assert m.last_singularity == pytest.approx(fresh.end_link(q2, np.zeros(6)).singularity,
                                               rel=1e-12)  # fmt: skip
    c.configure(eps_limit=5.0)  # the kernel no longer runs this controller
    copy.deepcopy(loop).step(2e-3, q2, np.zeros(6), 1e-3)
    blob = pickle.dumps(_pair("ur5", Q_UR5)[0])
    code = ("import pickle, sys, numpy as np; loop = pickle.loads(sys.stdin.buffer.read()); "
            "print(loop.backend, np.isfinite(loop.step(0.0, loop.m.reference_q, "
            "np.zeros(6), 1e-3)).all())")  # fmt: skip
    env = {**__import__("os").environ, "MANIPQUAT_DISABLE_NUMBA": "1"}
    r = subprocess.run([sys.executable, "-c", code], input=blob, capture_output=True, env=env,
                       timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr.decode()[-2000:]
    assert r.stdout.decode().split() == ["python", "True"]
