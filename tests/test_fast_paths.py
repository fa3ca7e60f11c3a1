"""The lean paths give the numbers of the clear reference paths (1e-12).

* Manipulator.end_link / joint_accelerations (lazy inertial parts, σ_min only
  when needed, plain-float solves) against end_link_reference /
  joint_accelerations_reference (direct Pinocchio calls in both frames,
  quaternion.from_matrix, numpy SVD and solves);
* fastsim.FastController against OrientationController.update;
* fastsim.simulate_fast against simulate(mode="sampled").
"""

from __future__ import annotations

import importlib.util
import warnings

import numpy as np
import pytest

from manipquat import Manipulator, OrientationController, RigidBody, simulate
from manipquat import quaternion as Q
from manipquat.exceptions import ConfigError, SingularityWarning
from manipquat.programs import ConstantOrientation, PlaneEulerTurn, precessing_spin
from manipquat.robot.manipulator import _sym_of
from manipquat.sim.fast import FastController, FastLoop, simulate_fast

TOL = 1e-12
FIELDS = (
    "rotation",
    "omega_body",
    "omega_inertial",
    "jac_body",
    "jac_inertial",
    "drift_body",
    "drift_inertial",
)


HAVE_NUMBA = importlib.util.find_spec("numba") is not None
BACKENDS = [
    pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")),
    "python",
]


def _robot(name, **kw):
    if name == "wrist":
        return Manipulator.wrist(**kw)
    return Manipulator.from_example_robot_data(name, **kw)


@pytest.fixture(scope="module")
def robots():
    return {name: _robot(name) for name in ("wrist", "ur5", "panda")}


@pytest.fixture(scope="module")
def robots_by_backend():
    return {
        (name, b): _robot(name, backend=b)
        for name in ("wrist", "ur5", "panda")
        for b in (("numba", "python") if HAVE_NUMBA else ("python",))
    }


def _states(m, rng, n, spread=0.8):
    q = np.clip(
        m.reference_q + rng.uniform(-spread, spread, (n, m.nq)), m.lower + 0.05, m.upper - 0.05
    )
    return q, rng.uniform(-1.5, 1.5, (n, m.nq))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ["wrist", "ur5", "panda"])
def test_end_link_equals_reference(robots_by_backend, name, backend):
    """Every field of the lean end_link equals the plain reference (both frames, λ, σ_min).

    The reference uses other Pinocchio calls (forwardKinematics, getFrameVelocity,
    getFrameClassicalAcceleration in both frames) and numpy's SVD.
    """
    m = robots_by_backend[name, backend]
    assert m.backend == backend
    qs, dqs = _states(m, np.random.default_rng(11), 60)
    for q, dq in zip(qs, dqs, strict=True):
        s = m.end_link(q, dq)
        r = m.end_link_reference(q, dq, lam_ref=s.lam)
        np.testing.assert_allclose(s.lam, r.lam, atol=TOL, rtol=0)
        for f in FIELDS:
            np.testing.assert_allclose(getattr(s, f), getattr(r, f), atol=TOL, rtol=0, err_msg=f)
        np.testing.assert_allclose(s.singularity, r.singularity, atol=1e-9 if m.nq > 3 else TOL)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ["wrist", "ur5", "panda"])
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_joint_accelerations_equal_reference(robots_by_backend, name, frame, backend):
    """Q̈ of the lean kernel = the numpy reference, undamped and damped (near singular)."""
    m = robots_by_backend[name, backend]
    rng = np.random.default_rng(12)
    qs, dqs = _states(m, rng, 40)
    if name == "wrist":  # include the damped band around gimbal lock (β -> π/2)
        qs[:15, 1] = np.pi / 2 + rng.uniform(-0.004, 0.004, 15)
    for q, dq in zip(qs, dqs, strict=True):
        eps = rng.uniform(-3, 3, 3)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SingularityWarning)
            got = m.joint_accelerations(q, dq, eps, frame=frame)
        ref = m.joint_accelerations_reference(q, dq, eps, frame=frame)
        # relative to the size of q̈ (large in the damped band near gimbal lock)
        scale = max(1.0, float(np.abs(ref).max()))
        np.testing.assert_allclose(got, ref, atol=TOL * scale, rtol=0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("frame", ["forearm_link", "wrist_2_link", "tool0"])
def test_end_link_of_an_inner_frame_and_strided_inputs(frame, backend):
    """A frame that not every joint moves (zero Jacobian columns), strided q / q̇ views,
    read-only arrays, and a replaced Pinocchio Data: all equal the reference."""
    m = Manipulator.from_example_robot_data("ur5", frame=frame, backend=backend)
    rng = np.random.default_rng(16)
    qs, dqs = _states(m, rng, 20)
    both = np.stack([qs, dqs], axis=2)  # (20, n, 2): both[:, :, 0] is strided
    for i in range(20):
        q, dq = both[i, :, 0], both[i, :, 1]
        if i % 2:
            q = q.copy()
            q.flags.writeable = False
        if i == 10:
            m.data = m.model.createData()
        s = m.end_link(q, dq)
        r = m.end_link_reference(q, dq, lam_ref=s.lam)
        for f in (*FIELDS, "lam"):
            np.testing.assert_allclose(getattr(s, f), getattr(r, f), atol=TOL, rtol=0, err_msg=f)
        eps = rng.uniform(-3, 3, 3)
        if frame == "tool0":  # a singular J (zero columns) has no exact solve: only here
            np.testing.assert_allclose(
                m.joint_accelerations(q, dq, eps), m.joint_accelerations_reference(q, dq, eps),
                atol=1e-10, rtol=0,
            )  # fmt: skip


def test_damping_bound_never_skips_a_needed_damping():
    """4 det A >= σ0² tr(A)² implies σ_min(J) >= σ0 (the cheap test of _rho2), random J."""
    rng = np.random.default_rng(13)
    s0 = 0.05
    for _ in range(3000):
        n = int(rng.integers(3, 8))
        j = rng.normal(size=(3, n)) * 10.0 ** rng.uniform(-2, 0.5)
        if rng.random() < 0.5:
            j[2] = j[0] + 10.0 ** rng.uniform(-4, 0) * rng.normal(size=n)
        a00, _, _, a11, _, a22, det_a = _sym_of(j)
        tr = a00 + a11 + a22
        if 4.0 * det_a >= s0 * s0 * tr * tr:
            assert np.linalg.svd(j, compute_uv=False).min() >= s0 * (1 - 1e-12)


def test_last_singularity_is_exact(robots):
    """last_singularity reports σ_min of the last solve even when the cheap test skipped it."""
    m = robots["ur5"]
    q, dq = _states(m, np.random.default_rng(14), 1)
    m.joint_accelerations(q[0], dq[0], np.ones(3))
    ref = np.linalg.svd(m.end_link_reference(q[0], dq[0]).jac_body, compute_uv=False).min()
    np.testing.assert_allclose(m.last_singularity, ref, rtol=1e-9)


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")
def test_compiled_controller_is_used_and_python_backend_is_not():
    """backend="auto" compiles update() for native programs; "python" keeps plain floats."""
    prog = PlaneEulerTurn.about_axis([0.2, 0.5, 1.0], 2.0, 1.0)
    lam0 = Q.normalize(np.array([1.0, 0.1, 0.2, 0.3]))
    engines = {}
    for b in ("auto", "numba", "python"):
        c = OrientationController(prog, 3.0, 9.0, backend=b)
        c.reset(0.0, lam0, np.zeros(3))
        c.update(0.0, lam0, np.zeros(3), 1e-3)
        engines[b] = c._fk.compiled
    assert engines == {"auto": True, "numba": True, "python": False}
    c = OrientationController(precessing_spin(), 3.0, 9.0)  # not native: plain floats
    c.reset(0.0, lam0, np.zeros(3))
    c.update(0.0, lam0, np.zeros(3), 1e-3)
    assert not c._fk.compiled
    with pytest.raises(ConfigError, match="backend"):
        OrientationController(prog, 3.0, 9.0, backend="fortran")
    with pytest.raises(ConfigError, match="backend"):
        Manipulator.wrist(backend="fortran")


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_fast_controller_equals_orientation_controller(frame):
    """FastController.update = OrientationController.update (ε and states), with a sign flip."""
    rng = np.random.default_rng(15)
    lam0 = Q.normalize(rng.normal(size=4))
    for prog in (
        PlaneEulerTurn.about_axis([0.2, 0.5, 1.0], 2.0, 1.0, start=-lam0, t0=0.05),
        precessing_spin(),
        ConstantOrientation(Q.normalize(rng.normal(size=4))),
    ):
        a = OrientationController(prog, 3.0, 9.0, frame)
        b = OrientationController(prog, 3.0, 9.0, frame)
        om0 = rng.normal(size=3)
        a.reset(0.0, lam0, om0)
        b.reset(0.0, lam0, om0)
        fc = FastController(b)
        lam, dt = lam0.copy(), 2e-3
        for i in range(300):
            t = i * dt
            om = om0 + 0.1 * np.sin(t + np.arange(3))
            lam = Q.normalize(lam + 0.01 * rng.normal(size=4))
            ea = a.update(t, lam, om, dt)
            eb = fc.update(t, lam.tolist(), om.tolist(), dt)
            np.testing.assert_allclose(eb, ea, atol=TOL, rtol=0)
        np.testing.assert_allclose([fc.tensor, fc.omega0], [a.tensor, a.omega0], atol=TOL)
        assert a.sign == b.sign


CASES = [("wrist", "body"), ("wrist", "inertial"), ("ur5", "body"), ("ur5", "inertial"),
         ("panda", "body"), ("rigid", "body"), ("rigid", "inertial")]  # fmt: skip


@pytest.mark.parametrize(("name", "frame"), CASES)
def test_simulate_fast_equals_sampled_simulate(robots, name, frame):
    """simulate_fast = simulate(mode="sampled", control_dt=dt) array by array (1e-12)."""
    rng = np.random.default_rng(16)
    if name == "rigid":
        plant, q0, dq0 = RigidBody(), Q.normalize(rng.normal(size=4)), 0.3 * rng.normal(size=3)
        lam0 = q0
    else:
        plant = robots[name]
        q0, dq0 = plant.reference_q + 0.1, np.full(plant.nq, 0.1)
        lam0 = plant.end_link_reference(q0, dq0).lam
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 0.6, start=lam0)
    a = simulate(plant, OrientationController(prog, 4.0, 8.0, frame), q0, dq0, duration=0.8,
                 dt=1e-3, mode="sampled")  # fmt: skip
    b = simulate_fast(plant, OrientationController(prog, 4.0, 8.0, frame), q0, dq0,
                      duration=0.8, dt=1e-3, backend="python")  # fmt: skip
    for f in ("t", "q", "dq", "ddq", "lam", "lam_prog", "mu", "mu_body", "omega", "eps",
              "tensor", "omega0"):  # fmt: skip
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), atol=TOL, rtol=0, err_msg=f)
    np.testing.assert_allclose(b.singularity, a.singularity, atol=1e-9, equal_nan=True)
    np.testing.assert_array_equal(b.limit_flags, a.limit_flags)
    assert b.meta["engine"] == "fast" and b.meta["sign"] == a.meta["sign"]


def test_simulate_fast_rejects_what_it_does_not_model(robots):
    """Quaternion gains, strapdown mode and a bounded rigid body raise ConfigError."""
    prog = ConstantOrientation()
    with pytest.raises(ConfigError):
        simulate_fast(RigidBody(), OrientationController(prog, np.array([4.0, 4, 4, 4]),
                                                         np.array([8.0, 8, 8, 8])),
                      [1.0, 0, 0, 0], duration=0.01)  # fmt: skip
    with pytest.raises(ConfigError):
        simulate_fast(RigidBody(), OrientationController(prog, 4.0, 8.0, mode="strapdown"),
                      [1.0, 0, 0, 0], duration=0.01)  # fmt: skip
    with pytest.raises(ConfigError):
        simulate_fast(RigidBody(max_accel=1.0), OrientationController(prog, 4.0, 8.0),
                      [1.0, 0, 0, 0], duration=0.01)  # fmt: skip
    with pytest.raises(ConfigError):
        simulate_fast(object(), OrientationController(prog, 4.0, 8.0), [1.0, 0, 0, 0])


@pytest.mark.filterwarnings("ignore::manipquat.exceptions.SingularityWarning")
@pytest.mark.parametrize(("name", "frame"), [c for c in CASES if c[0] != "rigid"])
def test_numba_kernel_equals_python_path(robots, name, frame):
    """The compiled per-step kernel gives the plain-float path's numbers (1e-12), damping too."""
    pytest.importorskip("numba")
    plant = robots[name]
    q0, dq0 = plant.reference_q + 0.1, np.full(plant.nq, 0.1)
    if name == "wrist":  # start near gimbal lock: the damped solve is exercised
        q0[1] = np.pi / 2 - 0.02
    lam0 = plant.end_link_reference(q0, dq0).lam
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 0.6, start=lam0)
    runs = [
        simulate_fast(
            plant, OrientationController(prog, 4.0, 8.0, frame), q0, dq0, duration=0.8, backend=b
        )
        for b in ("python", "numba")
    ]
    a, b = runs
    assert (a.meta["backend"], b.meta["backend"]) == ("python", "numba")
    for f in ("q", "dq", "ddq", "lam", "lam_prog", "omega", "eps", "tensor", "omega0",
              "singularity"):  # fmt: skip
        # relative to the field's size: q̈ is amplified ~1/cos β near gimbal lock
        scale = max(1.0, float(np.abs(getattr(a, f)).max()))
        np.testing.assert_allclose(
            getattr(b, f), getattr(a, f), atol=TOL * scale, rtol=0, err_msg=f
        )
    np.testing.assert_array_equal(b.limit_flags, a.limit_flags)
    with pytest.raises(ConfigError):
        simulate_fast(RigidBody(), OrientationController(prog, 4.0, 8.0), lam0, backend="numba")


@pytest.mark.parametrize("name", ["wrist", "ur5", "panda"])
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_fast_loop_step_equals_the_documented_loop(robots, name, frame):
    """FastLoop.step = end_link → FastController.update → joint_accelerations (1e-12), both backends."""
    m = robots[name]
    rng = np.random.default_rng(17)
    q0, dq0 = m.reference_q + 0.1, np.full(m.nq, 0.2)
    s = m.end_link(q0, dq0)
    om = s.omega_body if frame == "body" else s.omega_inertial
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 0.5, start=s.lam)
    ctrls = [OrientationController(prog, 4.0, 8.0, frame) for _ in range(3)]
    for c in ctrls:
        c.reset(0.0, s.lam, om)
    backends = ["python"] + (["numba"] if importlib.util.find_spec("numba") else [])
    loops = [FastLoop(m, c, b) for c, b in zip(ctrls, backends, strict=False)]
    ref = FastController(ctrls[2])
    for i in range(150):
        q, dq, t = q0 + 0.02 * rng.normal(size=m.nq), dq0 + 0.02 * rng.normal(size=m.nq), i * 1e-3
        s = m.end_link(q, dq)
        om = s.omega_body if frame == "body" else s.omega_inertial
        e = ref.update(t, s.lam.tolist(), om.tolist(), 1e-3)
        want = m.joint_accelerations(q, dq, np.array(e), frame=frame)
        for loop in loops:
            got = loop.step(t, q, dq, 1e-3)
            np.testing.assert_allclose(got, want, atol=TOL * max(1.0, np.abs(want).max()), rtol=0)
    for loop in loops:
        loop.sync()
    np.testing.assert_allclose(ctrls[0].tensor, ref.tensor, atol=TOL)


def test_simulate_engine_fast_equals_reference():
    """simulate(engine="fast") = simulate(mode="sampled") on the wrist to 1e-12; misuse is a
    ConfigError."""
    from manipquat import simulate
    from manipquat.cli.demos import build_scenario
    from manipquat.exceptions import ConfigError

    runs = {}
    for eng in ("reference", "fast"):
        plant, ctrl, q0, dq0 = build_scenario("wrist", "turn")
        runs[eng] = simulate(
            plant, ctrl, q0, dq0, duration=2.0, dt=1e-3, mode="sampled", engine=eng
        )
    np.testing.assert_allclose(runs["fast"].q, runs["reference"].q, atol=1e-12, rtol=0)
    np.testing.assert_allclose(runs["fast"].mu, runs["reference"].mu, atol=1e-12, rtol=0)
    plant, ctrl, q0, dq0 = build_scenario("wrist", "turn")
    with pytest.raises(ConfigError):
        simulate(plant, ctrl, q0, dq0, duration=1.0, dt=1e-3, engine="fast")  # continuous


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")
def test_fused_loops_take_a_python_backend_manipulator():
    """FastLoop and simulate_fast compile their loop even for a Manipulator(backend="python"),
    with the numbers of the same loop on a numba-backed manipulator."""
    out = {}
    for b in ("python", "numba"):
        m = Manipulator.from_example_robot_data("ur5", backend=b)
        q0 = m.reference_q + 0.1
        s = m.end_link(q0, np.zeros(m.nq))
        prog = PlaneEulerTurn.about_axis([0.2, 0.5, 1.0], 1.0, 1.0, start=s.lam)
        c = OrientationController(prog, 4.0, 8.0)
        c.reset(0.0, s.lam, s.omega_body)
        loop = FastLoop(m, c)
        assert loop.backend == "numba"
        ddq = loop.step(0.0, q0, np.zeros(m.nq), 1e-3)
        c2 = OrientationController(prog, 4.0, 8.0)
        run = simulate_fast(m, c2, q0, None, duration=0.2, dt=1e-3)
        out[b] = (ddq, run.q[-1])
    np.testing.assert_allclose(out["python"][0], out["numba"][0], atol=TOL, rtol=0)
    np.testing.assert_allclose(out["python"][1], out["numba"][1], atol=TOL, rtol=0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_manipulator_pickles_and_copies_independently(backend):
    """pickle, deepcopy and copy of a Manipulator give the same kinematics and solves, and a
    copy's settings (posture, gains) do not leak into the original's compiled kernels."""
    import copy
    import pickle

    m = Manipulator.from_example_robot_data("ur5", backend=backend)
    rng = np.random.default_rng(17)
    qs, dqs = _states(m, rng, 5)
    eps = rng.uniform(-2, 2, 3)
    m.end_link(qs[0], dqs[0])
    want = [m.joint_accelerations(q, dq, eps) for q, dq in zip(qs, dqs, strict=True)]
    for other in (pickle.loads(pickle.dumps(m)), copy.deepcopy(m), copy.copy(m)):
        assert other.backend == m.backend
        got = [other.joint_accelerations(q, dq, eps) for q, dq in zip(qs, dqs, strict=True)]
        np.testing.assert_allclose(got, want, atol=TOL, rtol=0)
        other.posture_kp = 2.0 * m.posture_kp
        other.posture = m.posture + 0.3
        again = [m.joint_accelerations(q, dq, eps) for q, dq in zip(qs, dqs, strict=True)]
        np.testing.assert_allclose(again, want, atol=TOL, rtol=0)  # the original is unchanged
        changed = [other.joint_accelerations(q, dq, eps) for q, dq in zip(qs, dqs, strict=True)]
        assert np.abs(np.array(changed) - np.array(want)).max() > 1e-3  # the copy did change


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")
def test_update_with_lists_and_huge_times_goes_to_the_reference_path():
    """Inputs the fast paths do not take (lists, float32 arrays, a huge int time) run the
    reference path without building a kernel per call, and give its answers and errors."""
    from manipquat.exceptions import InvalidTimeError

    prog = PlaneEulerTurn.about_axis([0.2, 0.5, 1.0], 2.0, 1.0)
    lam0 = Q.normalize(np.array([1.0, 0.1, 0.2, 0.3]))
    a = OrientationController(prog, 3.0, 9.0)
    b = OrientationController(prog, 3.0, 9.0, fast=False)
    for c in (a, b):
        c.reset(0.0, lam0, np.zeros(3))
    for i in range(20):
        lam = lam0.tolist() if i % 2 else lam0.astype(np.float32)
        ea = a.update(i * 1e-3, lam, [0.1, 0.0, 0.0], 1e-3)
        eb = b.update(i * 1e-3, lam, [0.1, 0.0, 0.0], 1e-3)
        np.testing.assert_allclose(ea, eb, atol=1e-12, rtol=0)
        assert a._fk is None  # no kernel was built for these calls
    for c in (a, b):
        with pytest.raises(InvalidTimeError):
            c.update(10**400, lam0, np.zeros(3), 1e-3)
