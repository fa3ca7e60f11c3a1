"""The fused loops give the numbers of the documented, readable paths (1e-12), on both backends.

* simulate_fast (manipulators and rigid bodies, body and inertial laws) against
  simulate(mode="sampled"): the numpy plant, the controller's update, joint_accelerations;
* FastLoop.step against the documented loop end_link -> OrientationController.update (its
  numpy reference path, fast=False) -> joint_accelerations;
* the compiled kernels against the same kernels interpreted (backend="python");
* the limits kernel against the limits written with numpy in this file;
* the kernels' error statuses as our exceptions.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipquat import Manipulator, OrientationController, RigidBody, simulate
from manipquat import quaternion as Q
from manipquat.exceptions import (
    ConfigError,
    InvalidJointStateError,
    ManipQuatError,
    SingularConfigurationError,
)
from manipquat.kernels._jit import HAVE_NUMBA
from manipquat.kernels.layout import (
    BAD_INPUT,
    NONFINITE_JOINTS,
    NONFINITE_STATE,
    SINGULAR_JACOBIAN,
    SINGULAR_SOLVE,
)
from manipquat.kernels.status import status_error
from manipquat.programs import ConstantOrientation, PlaneEulerTurn, RotationChain, Sinusoid
from manipquat.sim.fast import FastLoop, simulate_fast
from manipquat.sim.plants import ManipulatorPlant

TOL = 1e-12
BACKENDS = ["numba", "python"] if HAVE_NUMBA else ["python"]
FIELDS = ("t", "q", "dq", "ddq", "lam", "lam_prog", "mu", "mu_body", "omega", "eps", "tensor",
          "omega0")  # fmt: skip


def _robot(name, **kw):
    if name == "wrist":
        return Manipulator.wrist(**kw)
    return Manipulator.from_example_robot_data(name, **kw)


@pytest.fixture(scope="module")
def robots():
    return {name: _robot(name) for name in ("wrist", "ur5", "panda")}


def _same(a, b, fields=FIELDS, tol=TOL):
    for f in fields:
        x, y = getattr(a, f), getattr(b, f)
        scale = max(1.0, float(np.abs(y).max()))  # q̈ is large near a singularity
        np.testing.assert_allclose(x, y, atol=tol * scale, rtol=0, err_msg=f)


def _plant(robots, name, rng):
    if name == "rigid":
        q0 = Q.normalize(rng.normal(size=4))
        return RigidBody(), q0, 0.3 * rng.normal(size=3), q0
    m = robots[name]
    q0, dq0 = m.reference_q + 0.1, np.full(m.nq, 0.1)
    return m, q0, dq0, m.end_link_reference(q0, dq0).lam


CASES = [("wrist", "body"), ("wrist", "inertial"), ("ur5", "body"), ("ur5", "inertial"),
         ("panda", "body"), ("rigid", "body"), ("rigid", "inertial")]  # fmt: skip


@pytest.mark.parametrize(("name", "frame"), CASES)
def test_simulate_fast_equals_sampled_simulate(robots, name, frame):
    """simulate_fast = simulate(mode="sampled", control_dt=dt) array by array (1e-12), both
    backends, and the controller is left in the state of the reference run."""
    plant, q0, dq0, lam0 = _plant(robots, name, np.random.default_rng(16))
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 0.6, start=lam0)
    ref_ctrl = OrientationController(prog, 4.0, 8.0, frame)
    a = simulate(plant, ref_ctrl, q0, dq0, duration=0.8, dt=1e-3, mode="sampled")
    for backend in BACKENDS:
        ctrl = OrientationController(prog, 4.0, 8.0, frame)
        b = simulate_fast(plant, ctrl, q0, dq0, duration=0.8, dt=1e-3, backend=backend)
        assert b.meta["engine"] == "fast" and b.meta["backend"] == backend
        _same(b, a)
        np.testing.assert_allclose(b.singularity, a.singularity, atol=1e-9, equal_nan=True)
        np.testing.assert_array_equal(b.limit_flags, a.limit_flags)
        assert b.meta["sign"] == a.meta["sign"]
        st, st_ref = ctrl.state, ref_ctrl.state
        assert st.t == pytest.approx(st_ref.t, abs=1e-12)
        np.testing.assert_allclose([st.tensor, st.omega0], [st_ref.tensor, st_ref.omega0],
                                   atol=TOL)  # fmt: skip


def test_simulate_fast_rejects_what_it_does_not_model(robots):
    """Quaternion gains, strapdown mode, a bounded rigid body, an unknown plant, an unknown
    backend and backend="numba" for a program the kernel does not evaluate raise ConfigError."""
    prog = ConstantOrientation()
    q4 = np.array([4.0, 4, 4, 4]), np.array([8.0, 8, 8, 8])
    with pytest.raises(ConfigError):
        simulate_fast(RigidBody(), OrientationController(prog, *q4), [1.0, 0, 0, 0], duration=0.01)
    with pytest.raises(ConfigError):
        simulate_fast(RigidBody(), OrientationController(prog, 4.0, 8.0, mode="strapdown"),
                      [1.0, 0, 0, 0], duration=0.01)  # fmt: skip
    with pytest.raises(ConfigError):
        simulate_fast(RigidBody(max_accel=1.0), OrientationController(prog, 4.0, 8.0),
                      [1.0, 0, 0, 0], duration=0.01)  # fmt: skip
    with pytest.raises(ConfigError):
        simulate_fast(object(), OrientationController(prog, 4.0, 8.0), [1.0, 0, 0, 0])
    with pytest.raises(ConfigError):
        simulate_fast(RigidBody(), OrientationController(prog, 4.0, 8.0), [1.0, 0, 0, 0],
                      duration=0.01, backend="fortran")  # fmt: skip
    chain = RotationChain([[0, 0, 1]], [Sinusoid(0.3, 1.0)])
    with pytest.raises(ConfigError):
        simulate_fast(RigidBody(), OrientationController(chain, 4.0, 8.0), [1.0, 0, 0, 0],
                      duration=0.01, backend="numba")  # fmt: skip
    m = robots["wrist"]
    c = OrientationController(chain, 4.0, 8.0)
    c.reset(0.0, m.end_link(m.reference_q, np.zeros(3)).lam)
    with pytest.raises(ConfigError):
        FastLoop(m, c, backend="numba")


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")
@pytest.mark.filterwarnings("ignore::manipquat.exceptions.SingularityWarning")
@pytest.mark.parametrize(("name", "frame"), CASES)
def test_numba_kernel_equals_python_kernel(robots, name, frame):
    """The compiled fused loop gives the interpreted one's numbers (1e-12), the damped solve
    near the wrist's gimbal lock included."""
    plant, q0, dq0, lam0 = _plant(robots, name, np.random.default_rng(5))
    if name == "wrist":  # start near gimbal lock: the damped solve is exercised
        q0 = q0.copy()
        q0[1] = np.pi / 2 - 0.02
        lam0 = plant.end_link_reference(q0, dq0).lam
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 0.6, start=lam0)
    a, b = [
        simulate_fast(plant, OrientationController(prog, 4.0, 8.0, frame), q0, dq0,
                      duration=0.5, backend=backend)
        for backend in ("python", "numba")
    ]  # fmt: skip
    assert (a.meta["backend"], b.meta["backend"]) == ("python", "numba")
    _same(b, a, FIELDS[1:] + ("singularity",) if name != "rigid" else FIELDS[1:])
    np.testing.assert_array_equal(b.limit_flags, a.limit_flags)


def _documented_step(m, ctrl, t, q, dq, dt):
    s = m.end_link(q, dq)
    e = ctrl.update(t, s.lam, s.omega_body if ctrl.frame == "body" else s.omega_inertial, dt)
    return m.joint_accelerations(q, dq, e, frame=ctrl.frame), e


@pytest.mark.parametrize("name", ["wrist", "ur5", "panda"])
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_fast_loop_step_equals_the_documented_loop(robots, name, frame):
    """FastLoop.step = end_link → update (numpy reference path) → joint_accelerations (1e-12),
    both backends; its controller stays current (its state equals the reference's)."""
    m = robots[name]
    rng = np.random.default_rng(17)
    q0, dq0 = m.reference_q + 0.1, np.full(m.nq, 0.2)
    s = m.end_link(q0, dq0)
    om = s.omega_body if frame == "body" else s.omega_inertial
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 0.5, start=s.lam)
    ref = OrientationController(prog, 4.0, 8.0, frame, fast=False)
    ctrls = [OrientationController(prog, 4.0, 8.0, frame) for _ in BACKENDS]
    for c in [ref, *ctrls]:
        c.reset(0.0, s.lam, om)
    loops = [FastLoop(m, c, b) for c, b in zip(ctrls, BACKENDS, strict=True)]
    assert [lp.backend for lp in loops] == BACKENDS
    for i in range(60):
        q, dq, t = q0 + 0.02 * rng.normal(size=m.nq), dq0 + 0.02 * rng.normal(size=m.nq), i * 1e-3
        want, e = _documented_step(m, ref, t, q, dq, 1e-3)
        for loop in loops:
            got = loop.step(t, q, dq, 1e-3)
            np.testing.assert_allclose(got, want, atol=TOL * max(1.0, np.abs(want).max()), rtol=0)
            np.testing.assert_allclose(loop.eps, e, atol=TOL, rtol=0)
            assert loop.eps.frame == frame
    for c in ctrls:
        st = c.state
        assert st.t == pytest.approx(ref.state.t, abs=1e-15)
        np.testing.assert_allclose([st.tensor, st.omega0], [ref.tensor, ref.omega0], atol=TOL)
        assert c.min_tensor == pytest.approx(ref.min_tensor, abs=TOL)


def test_programs_the_kernel_does_not_evaluate_run_the_three_calls(robots):
    """A RotationChain program: simulate_fast = simulate(sampled) (1e-12) for an arm and a
    rigid body, FastLoop.step = the documented loop; meta and .backend say "python"."""
    chain = RotationChain([[0, 0, 1], [1, 0, 0]], [Sinusoid(0.4, 1.3), Sinusoid(0.2, 0.7, 0.3)])
    for plant, q0, dq0 in ((robots["ur5"], robots["ur5"].reference_q + 0.1, None),
                           (RigidBody(), Q.from_rotvec([0.3, -0.2, 0.1]), [0.1, 0.0, 0.2])):  # fmt: skip
        a = simulate(plant, OrientationController(chain, 4.0, 8.0), q0, dq0, duration=0.3,
                     mode="sampled")  # fmt: skip
        b = simulate_fast(plant, OrientationController(chain, 4.0, 8.0), q0, dq0, duration=0.3)
        assert b.meta["backend"] == "python"
        _same(b, a)
    m = robots["wrist"]
    q, dq = m.reference_q + 0.2, np.full(3, 0.1)
    s = m.end_link(q, dq)
    c, ref = OrientationController(chain, 4.0, 8.0), OrientationController(chain, 4.0, 8.0)
    for x in (c, ref):
        x.reset(0.0, s.lam, s.omega_body)
    loop = FastLoop(m, c)
    assert loop.backend == "python"
    for i in range(5):
        want, _ = _documented_step(m, ref, i * 1e-3, q, dq, 1e-3)
        np.testing.assert_allclose(loop.step(i * 1e-3, q, dq, 1e-3), want, atol=TOL, rtol=0)


@pytest.mark.parametrize("plant_name", ["wrist", "rigid"])
def test_a_recovery_inside_the_fused_loop_is_the_controllers(robots, plant_name):
    """A runaway (ω0 < −omega0_limit) inside simulate_fast: the kernel hands the next update to
    the controller, which recovers as in simulate(sampled): same numbers (1e-12), same steps."""
    rng = np.random.default_rng(3)
    plant, q0, dq0, lam0 = _plant(robots, plant_name, rng)
    prog = PlaneEulerTurn.about_axis([0.0, 0.3, 1.0], 1.5, 0.8, start=Q.mul(lam0, Q.from_rotvec(
        [2.2, 0.0, 0.0])))  # fmt: skip
    kw = {"omega0_limit": 0.3, "sign_rule": "scal"}
    a = simulate(plant, OrientationController(prog, 4.0, 8.0, **kw), q0, dq0, duration=0.6,
                 mode="sampled")  # fmt: skip
    assert a.n_recoveries >= 1
    for backend in BACKENDS:
        b = simulate_fast(plant, OrientationController(prog, 4.0, 8.0, **kw), q0, dq0,
                          duration=0.6, backend=backend)  # fmt: skip
        _same(b, a)
        np.testing.assert_array_equal(b.recovered, a.recovered)


def _limits_numpy(m, q, dq, ddq):
    """The joint limits written with numpy (acceleration scaling, velocity and position stops)."""
    flags = np.zeros(3)
    amax = m.accel_limit
    ratio = np.max(np.abs(ddq) / amax)
    if ratio > 1.0:
        ddq = ddq / ratio
        flags[2] = 1.0
    vmax = m.velocity_limit
    at_v = ((dq >= vmax) & (ddq > 0)) | ((dq <= -vmax) & (ddq < 0))
    ddq = np.where(at_v, 0.0, ddq)
    flags[1] = float(at_v.any())
    at_p = ((q >= m.upper) & (ddq > 0)) | ((q <= m.lower) & (ddq < 0))
    flags[0] = float(at_p.any())
    return np.where(at_p, 0.0, ddq), flags


@pytest.mark.parametrize("backend", BACKENDS)
def test_limits_kernel_equals_the_numpy_limits(backend):
    """ManipulatorPlant.apply_limits (the limits kernel of the manipulator's backend) equals the
    numpy formulation on random states at and inside every limit; the input q̈ is not touched."""
    m = Manipulator.from_example_robot_data("ur5", backend=backend)
    plant = ManipulatorPlant(m)
    rng = np.random.default_rng(9)
    seen = np.zeros(3)
    for _ in range(300):
        q = np.where(rng.random(m.nq) < 0.2, np.where(rng.random(m.nq) < 0.5, m.lower, m.upper),
                     rng.uniform(m.lower, m.upper))  # fmt: skip
        vm = m.velocity_limit
        dq = np.where(rng.random(m.nq) < 0.2, np.sign(rng.normal(size=m.nq)) * vm,
                      rng.uniform(-vm, vm))  # fmt: skip
        ddq = rng.normal(size=m.nq) * m.accel_limit * rng.uniform(0.2, 2.0)
        keep = ddq.copy()
        got, flags = plant.apply_limits(q, dq, ddq)
        want, want_flags = _limits_numpy(m, q, dq, ddq)
        np.testing.assert_array_equal(ddq, keep)
        np.testing.assert_allclose(got, want, atol=1e-15, rtol=1e-15)
        np.testing.assert_array_equal(flags, want_flags)
        seen += flags
    assert (seen > 0).all()  # every limit bound in some case


@pytest.mark.parametrize("backend", BACKENDS)
def test_kernel_errors_are_our_exceptions(backend):
    """Det J = 0 with damping off raises SingularConfigurationError from simulate_fast and
    FastLoop; a non-finite joint state InvalidJointStateError; every error status maps to a
    ManipQuatError subclass."""
    # three parallel joints of the UR5: the columns of J are equal, det J = 0 exactly
    m = Manipulator.from_example_robot_data(
        "ur5", controlled_joints=["shoulder_lift_joint", "elbow_joint", "wrist_1_joint"],
        singularity_threshold=0.0, damping=0.0,
    )  # fmt: skip
    q0 = m.reference_q + 0.3
    s = m.end_link(q0, np.zeros(3))
    assert np.linalg.det(s.jac_body) == 0.0
    prog = ConstantOrientation(Q.mul(s.lam, Q.from_rotvec([0.0, 0.2, 0.0])))
    with pytest.raises(SingularConfigurationError):
        simulate_fast(m, OrientationController(prog, 4.0, 8.0), q0, None, duration=0.01,
                      backend=backend)  # fmt: skip
    c = OrientationController(prog, 4.0, 8.0)
    c.reset(0.0, s.lam, s.omega_body)
    loop = FastLoop(m, c, backend)
    with pytest.raises(SingularConfigurationError):
        loop.step(0.0, q0, np.zeros(3), 1e-3)
    with pytest.raises(InvalidJointStateError):
        loop.step(1e-3, np.array([0.1, np.nan, 0.0]), np.zeros(3), 1e-3)
    for code in (BAD_INPUT, NONFINITE_STATE, SINGULAR_JACOBIAN, NONFINITE_JOINTS, SINGULAR_SOLVE):
        err = status_error(code, "here")
        assert isinstance(err, ManipQuatError) and type(err) is not ManipQuatError
        assert str(err).startswith("here: ")


def test_simulate_engine_fast_equals_reference():
    """simulate(engine="fast") = simulate(mode="sampled") on the wrist to 1e-12; misuse is a
    ConfigError."""
    from manipquat.cli.demos import build_scenario

    runs = {}
    for eng in ("reference", "fast"):
        plant, ctrl, q0, dq0 = build_scenario("wrist", "turn")
        runs[eng] = simulate(
            plant, ctrl, q0, dq0, duration=1.0, dt=1e-3, mode="sampled", engine=eng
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
        assert run.meta["backend"] == "numba"
        out[b] = (ddq, run.q[-1])
    np.testing.assert_allclose(out["python"][0], out["numba"][0], atol=TOL, rtol=0)
    np.testing.assert_allclose(out["python"][1], out["numba"][1], atol=TOL, rtol=0)


def test_fast_loop_follows_a_changed_program(robots):
    """A new program set on the controller (configure) after FastLoop was built: the loop runs
    what the controller now runs; a RotationChain goes through the three documented calls."""
    m = robots["wrist"]
    q, dq = m.reference_q + 0.2, np.full(3, 0.1)
    s = m.end_link(q, dq)
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 0.5, start=s.lam)
    chain = RotationChain([[0, 0, 1]], [Sinusoid(0.3, 1.0)], lam_const=s.lam)
    c, ref = OrientationController(prog, 4.0, 8.0), OrientationController(prog, 4.0, 8.0)
    for x in (c, ref):
        x.reset(0.0, s.lam, s.omega_body)
    loop = FastLoop(m, c)
    for i in range(6):
        if i == 3:
            c.configure(program=chain)
            ref.configure(program=chain)
        want, _ = _documented_step(m, ref, i * 1e-3, q, dq, 1e-3)
        np.testing.assert_allclose(loop.step(i * 1e-3, q, dq, 1e-3), want, atol=TOL, rtol=0)


@pytest.mark.parametrize("setting", [{"eps_limit": 0.3}, {"fast": False},
                                     {"on_bad_measurement": "hold"}])  # fmt: skip
def test_settings_the_kernel_does_not_run_take_the_controllers_update(setting):
    """A controller whose update runs its reference path (a bound on |ε|, fast=False, the
    tolerant mode) is run through its own update: simulate_fast = simulate(sampled) (1e-12),
    the bound on |ε| included."""
    lam0 = Q.from_rotvec([0.4, -0.3, 0.2])
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 0.6)
    a = simulate(RigidBody(), OrientationController(prog, 4.0, 8.0, **setting), lam0, None,
                 duration=0.4, mode="sampled")  # fmt: skip
    b = simulate_fast(RigidBody(), OrientationController(prog, 4.0, 8.0, **setting), lam0, None,
                      duration=0.4)  # fmt: skip
    assert b.meta["backend"] == "python"
    _same(b, a)
    if "eps_limit" in setting:
        assert np.linalg.norm(b.eps, axis=1).max() <= 0.3
        assert a.n_saturated > 0
