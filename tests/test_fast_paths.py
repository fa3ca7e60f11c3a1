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

import numpy as np
import pytest

from manipquat import Manipulator, OrientationController, RigidBody, simulate
from manipquat import quaternion as Q
from manipquat.exceptions import ConfigError
from manipquat.programs import ConstantOrientation, PlaneEulerTurn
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


