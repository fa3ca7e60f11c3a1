"""The controller's update engine: chosen once, the same kernel on both backends, equal to the
numpy reference path for every program (the kernel's own and any other)."""

from __future__ import annotations

import numpy as np
import pytest

from manipquat import Manipulator, OrientationController
from manipquat import quaternion as Q
from manipquat.exceptions import ConfigError, InvalidTimeError
from manipquat.kernels import _jit
from manipquat.kernels import controller_layout as lay
from manipquat.programs import ConstantOrientation, PlaneEulerTurn, precessing_spin

TOL = 1e-12

BACKENDS = [
    pytest.param("numba", marks=pytest.mark.skipif(not _jit.HAVE_NUMBA, reason="needs numba")),
    "python",
]


def kernel_ran(c):
    """The last update() ran on the kernel: it leaves the measurement gate's prediction to be
    derived on demand (S[PRED_OK] = 0), where the reference path stores it."""
    return bool(c.S[lay.HOLD] > 0.0 and c.S[lay.PRED_OK] == 0.0)


def test_the_backend_is_chosen_once_at_construction(monkeypatch):
    """backend="auto" picks numba where it is installed, "python" the interpreted kernel; the
    engine works on the controller's own arrays; unknown names, and "numba" without numba,
    are ConfigErrors at construction."""
    prog = PlaneEulerTurn.about_axis([0.2, 0.5, 1.0], 2.0, 1.0)
    lam0 = Q.normalize(np.array([1.0, 0.1, 0.2, 0.3]))
    auto = "numba" if _jit.HAVE_NUMBA else "python"
    for b, want in (("auto", auto), ("python", "python")) + ((("numba", "numba"),) if
                                                             _jit.HAVE_NUMBA else ()):  # fmt: skip
        c = OrientationController(prog, 3.0, 9.0, backend=b)
        c.reset(0.0, lam0, np.zeros(3))
        c.update(0.0, lam0, np.zeros(3), 1e-3)
        assert (c._engine.backend, c._engine.native) == (want, True)
        assert c._engine.S is c.S and c._engine.P is c.P and kernel_ran(c)
    c = OrientationController(precessing_spin(), 3.0, 9.0)  # not native: program from Python
    c.reset(0.0, lam0, np.zeros(3))
    c.update(0.0, lam0, np.zeros(3), 1e-3)
    assert not c._engine.native and kernel_ran(c)
    with pytest.raises(ConfigError, match="backend"):
        OrientationController(prog, 3.0, 9.0, backend="fortran")
    with pytest.raises(ConfigError, match="backend"):
        Manipulator.wrist(backend="fortran")
    monkeypatch.setattr(_jit, "HAVE_NUMBA", False)
    with pytest.raises(ConfigError, match="numba"):
        OrientationController(prog, 3.0, 9.0, backend="numba")
    assert OrientationController(prog, 3.0, 9.0)._engine.backend == "python"


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_kernel_equals_reference_for_every_program(frame, backend):
    """The kernel (the program evaluated in it, or handed to it from Python) gives the reference
    path's ε and states to 1e-12, through a program sign of −1 and sign flips of the sample."""
    rng = np.random.default_rng(15)
    lam0 = Q.normalize(rng.normal(size=4))
    for prog in (
        PlaneEulerTurn.about_axis([0.2, 0.5, 1.0], 2.0, 1.0, start=-lam0, t0=0.05),
        precessing_spin(),
        ConstantOrientation(Q.normalize(rng.normal(size=4))),
    ):
        a = OrientationController(prog, 3.0, 9.0, frame, backend=backend)
        b = OrientationController(prog, 3.0, 9.0, frame, fast=False)
        om0 = rng.normal(size=3)
        a.reset(0.0, lam0, om0)
        b.reset(0.0, lam0, om0)
        lam, dt, ran = lam0.copy(), 2e-3, 0
        for i in range(150):
            t = i * dt
            om = om0 + 0.1 * np.sin(t + np.arange(3))
            lam = Q.normalize(lam + 0.01 * rng.normal(size=4))
            ea = a.update(t, (-1) ** i * lam, om, dt)
            ran += kernel_ran(a)
            np.testing.assert_allclose(ea, b.update(t, lam, om, dt), atol=TOL, rtol=0)
        np.testing.assert_allclose(
            [a.tensor, a.omega0, a.state.t], [b.tensor, b.omega0, b.state.t], atol=TOL, rtol=0
        )
        np.testing.assert_allclose(a.state.lam, b.state.lam, atol=TOL, rtol=0)
        assert a.sign == b.sign and ran == 150, (type(prog).__name__, ran)
        assert a._engine.native is not isinstance(prog, type(precessing_spin()))


def test_update_with_lists_and_huge_times_goes_to_the_reference_path():
    """Inputs the kernel does not take (lists, float32 arrays, a huge int time) run the
    reference path, and give its answers and errors."""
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
        assert not kernel_ran(a)
    for c in (a, b):
        with pytest.raises(InvalidTimeError):
            c.update(10**400, lam0, np.zeros(3), 1e-3)
        with pytest.raises(InvalidTimeError):
            c.update(1.0, lam0, np.zeros(3), 10**400)


@pytest.mark.parametrize("backend", BACKENDS)
def test_strided_and_read_only_samples_take_the_kernel(backend):
    """A λ⁺ or ω that is a strided or read-only view is read correctly by the kernel (the
    same ε as from a contiguous copy on the reference path)."""
    prog = PlaneEulerTurn.about_axis([0.2, 0.5, 1.0], 2.0, 1.0)
    a = OrientationController(prog, 3.0, 9.0, backend=backend)
    b = OrientationController(prog, 3.0, 9.0, fast=False)
    lam0 = Q.normalize(np.array([1.0, 0.1, 0.2, 0.3]))
    buf = np.zeros((4, 2))
    buf[:, 0] = lam0
    om = np.array([0.1, 0.2, -0.3, 7.0, 8.0, 9.0])[:3]
    om.flags.writeable = False
    for c in (a, b):
        c.reset(0.0, lam0, np.zeros(3))
    for i in range(5):
        ea = a.update(i * 1e-3, buf[:, 0], om, 1e-3)
        assert kernel_ran(a)
        np.testing.assert_allclose(ea, b.update(i * 1e-3, lam0.copy(), om.copy(), 1e-3),
                                   atol=TOL, rtol=0)  # fmt: skip


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_program_changed_between_updates_is_read_at_every_update(backend):
    """A user program whose at(t) depends on more than t (a setpoint moved between ticks): the
    kernel path reads it at every update, as the reference path does (same ε to 1e-12)."""

    class Setpoint:
        def __init__(self):
            self.target = ConstantOrientation([1.0, 0.0, 0.0, 0.0])

        def at(self, t):
            return self.target.at(t)

    lam = np.array([1.0, 0.0, 0.0, 0.0])
    om = np.zeros(3)
    progs = (Setpoint(), Setpoint())
    fast = OrientationController(progs[0], 4.0, 8.0, backend=backend)
    ref = OrientationController(progs[1], 4.0, 8.0, fast=False)
    for i in range(5):
        if i == 2:
            for p in progs:
                p.target = ConstantOrientation(Q.from_axis_angle([1.0, 0.0, 0.0], 0.4))
        e_fast = fast.update(i * 1e-3, lam, om, 1e-3)
        e_ref = ref.update(i * 1e-3, lam, om, 1e-3)
        assert np.abs(e_fast - e_ref).max() <= 1e-12, i
    assert np.abs(e_ref).max() > 1.0  # the new setpoint is commanded
