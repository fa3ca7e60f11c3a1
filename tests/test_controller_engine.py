"""The controller's update engines (compiled and interpreted) equal the reference path."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from manipquat import Manipulator, OrientationController
from manipquat import quaternion as Q
from manipquat.exceptions import ConfigError
from manipquat.programs import ConstantOrientation, PlaneEulerTurn, precessing_spin
from manipquat.sim.fast import FastController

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
