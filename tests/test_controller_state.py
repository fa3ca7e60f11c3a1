"""What the controller reports is read from its one packed state: the tagged command, the error
accessor, health (cheap, and equal to the closed form), the settings, the quintic profile, and the
interface a fused loop drives the kernel through."""

from __future__ import annotations

import math
import statistics
import timeit

import numpy as np
import pytest

from cases import K_QUAT, L_QUAT, LAM0, OMEGA0, K, L, programs
from manipquat import OrientationController
from manipquat import quaternion as Q
from manipquat.exceptions import ConfigError, InvalidGainError, ManipQuatError
from manipquat.frames import Command, frame_of
from manipquat.kernels import _jit, law
from manipquat.kernels import controller_layout as lay
from manipquat.kernels.layout import BAD_INPUT, OK, RECOVERY_DUE
from manipquat.kernels.profile import quintic
from manipquat.paper.response import error_response
from manipquat.programs import ConstantOrientation, PlaneEulerTurn

BACKENDS = [
    pytest.param("numba", marks=pytest.mark.skipif(not _jit.HAVE_NUMBA, reason="needs numba")),
    "python",
]
PATHS = [*BACKENDS, "reference"]


def _ctrl(prog, path, frame="body", k=K, l=L, **kw):
    if path == "reference":
        return OrientationController(prog, k, l, frame, fast=False, **kw)
    return OrientationController(prog, k, l, frame, backend=path, **kw)


def _follow(lam, om, eps, dt, frame, rng=None):
    """A body that roughly follows ε (plus some noise, so the error leaves the closed form)."""
    om = om + dt * (eps if frame == "body" else Q.rotate(Q.conj(lam), eps))
    if rng is not None:
        om = om + 2e-3 * rng.normal(size=3)
    return Q.normalize(Q.mul(lam, Q.from_rotvec(om * dt))), om


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_update_returns_a_command_tagged_with_the_law_frame(frame, path):
    """ε is a Command in the controller's frame on every path (kernel, reference, saturated);
    each call returns a new array."""
    c = _ctrl(programs()["euler_turn"], path, frame)
    e1 = c.update(0.0, LAM0, OMEGA0, 1e-3)
    e2 = c.update(1e-3, LAM0, OMEGA0, 1e-3)
    c.eps_limit = 1e-3
    e3 = c.update(2e-3, LAM0, OMEGA0, 1e-3)
    for e in (e1, e2, e3):
        assert type(e) is Command and e.frame == frame == frame_of(e) and e.shape == (3,)
    assert e1 is not e2 and not np.shares_memory(e1, e2)
    assert np.linalg.norm(e3) <= 1e-3 and c.health.saturated


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("frame", ["body", "inertial"])
@pytest.mark.parametrize("rule", ["predicted", "scal"])
def test_error_is_the_measured_error_at_the_last_update(rule, frame, path):
    """``error`` = μ = λ∘λ̄° (body) or μ* = λ̄°∘λ (inertial), rebuilt from the state before the
    update (|λ|), the λ⁺ the update used (``state.lam``) and the program with the sign s, to
    1e-12; at a reset it is the initial error. One case per rule has the sign s = −1."""
    prog = PlaneEulerTurn.about_axis([0.2, 0.3, 1.0], 2.0, 1.0, start=-LAM0, t0=0.1)
    c = _ctrl(prog, path, frame, sign_rule=rule)
    c.reset(0.0, LAM0, OMEGA0)
    np.testing.assert_array_equal(c.error, c.initial_error[0])
    rng = np.random.default_rng(3)
    lam, om, dt = LAM0.copy(), OMEGA0.copy(), 5e-3
    for i in range(60):
        ten = c.tensor
        eps = c.update(i * dt, (-1) ** i * lam, om, dt)
        ps = prog.at(i * dt)
        lam_prog = c.sign * ps.lam
        lam_full = ten * c.state.lam
        want = (Q.mul(lam_full, Q.conj(lam_prog)) if frame == "body"
                else Q.mul(Q.conj(lam_prog), lam_full))  # fmt: skip
        np.testing.assert_allclose(c.error, want, atol=1e-12, rtol=0, err_msg=f"step {i}")
        lam, om = _follow(lam, om, eps, dt, frame, rng)
    if rule == "scal":
        assert c.sign == -1  # LAM0 · λ°(0) < 0


@pytest.mark.parametrize(
    ("k", "l"),
    [(K, L), (8.0, 8.0), (8.0 * (1 + 1e-7), 8.0), (20.0, 8.0), (K_QUAT, L_QUAT)],
    ids=["under", "critical", "near-critical", "over", "quaternion"],
)
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_health_deviation_is_the_distance_to_the_closed_form(frame, k, l):
    """health.deviation = |error − μ_pred(t)| with μ_pred from error_response (the reference
    closed form) from the reset, to 1e-12, in every damping regime (scalar gains: the
    precomputed closed form; quaternion gains: the general path) on a noisy run."""
    c = OrientationController(programs()["euler_turn"], k, l, frame)
    c.reset(0.0, LAM0, OMEGA0)
    assert math.isnan(c.health.deviation)  # no update yet
    mu0, dmu0 = c.initial_error
    side = "left" if frame == "body" else "right"
    rng = np.random.default_rng(8)
    lam, om, dt, devs = LAM0.copy(), OMEGA0.copy(), 1e-2, []
    for i in range(300):
        eps = c.update(i * dt, lam, om, dt)
        if i % 23 == 0:
            pred = error_response(mu0, dmu0, k, l, [i * dt], side=side).mu[0]
            dev = float(np.linalg.norm(c.error - pred))
            assert c.health.deviation == pytest.approx(dev, abs=1e-12), i
            devs.append(dev)
        lam, om = _follow(lam, om, eps, dt, frame, rng)
    assert max(devs) > 1e-3  # the noise moved the error off the closed form


def test_health_deviation_reanchors_after_a_saturated_stretch():
    """After a saturated stretch the closed form restarts from the first clean update: its
    (t, μ, μ') built by initial_error from that update's |λ|, ω0, λ⁺, ω and program."""
    from manipquat.control.sign import initial_error

    prog = programs()["euler_turn"]
    c = OrientationController(prog, K, L, eps_limit=0.05)
    lam, om, dt = LAM0.copy(), OMEGA0.copy(), 1e-2
    for i in range(200):
        if i == 100:
            c.eps_limit = None
            ten, w0, t_a, om_a = c.tensor, c.omega0, i * dt, om.copy()
            lam_a = lam if lam @ c.state.lam >= 0.0 else -lam  # the sign-continuous λ⁺
        eps = c.update(i * dt, lam, om, dt)
        lam, om = _follow(lam, om, eps, dt, "body", np.random.default_rng(i))
    ps = prog.at(t_a)
    ps = ps if c.sign > 0 else ps.negated()
    mua, dmua = initial_error("body", lam_a, om_a, ps, ten, w0)
    pred = error_response(mua, dmua, K, L, [199 * dt - t_a]).mu[0]
    assert c.health.deviation == pytest.approx(float(np.linalg.norm(c.error - pred)), abs=1e-12)
    assert c.health.n_saturated > 0 and c.health.linear


def test_a_health_read_costs_a_few_microseconds():
    """A health read (scalar gains) is a handful of float operations: its median over 300
    reads is below 100 µs (measured ~5 µs; the closed form re-evaluated took 70-500 µs)."""
    c = OrientationController(programs()["euler_turn"], K, L)
    for i in range(20):
        c.update(i * 1e-3, LAM0, OMEGA0, 1e-3)
    runs = timeit.repeat(lambda: c.health, number=30, repeat=10)
    assert statistics.median(runs) / 30 < 100e-6


def test_configure_validates_everything_first_and_assignment_goes_through_it():
    """configure(...) and ``ctrl.<setting> = value`` validate; a bad value (or an unknown or
    fixed name) raises and leaves every setting and the parameters as they were."""
    c = OrientationController(programs()["euler_turn"], K, L)
    c.update(0.0, LAM0, OMEGA0, 1e-3)
    P0 = c.P.copy()
    for bad, err in [({"k": 5.0, "tensor_min": 2.0}, ConfigError), ({"k": -1.0}, InvalidGainError),
                     ({"gain": 1.0}, ConfigError), ({"frame": "body"}, ConfigError),
                     ({"eps_limit": 0.0}, InvalidGainError), ({"recovery": "on"}, ConfigError),
                     ({"program": object()}, TypeError)]:  # fmt: skip
        with pytest.raises(err):
            c.configure(**bad)
        assert (c.k, c.tensor_min, c.eps_limit, c.recovery) == (K, 1e-3, None, "reset")
        np.testing.assert_array_equal(c.P, P0)
    with pytest.raises(InvalidGainError):
        c.l = 0.0
    c.k = 5.0
    assert c.k == 5.0 and c.P[lay.P_K] == 5.0
    c.configure(k=6.0, omega0_limit=None)
    assert c.omega0_limit == pytest.approx(10.0 * (3.0 + 2.0))
    c.configure(program=ConstantOrientation(LAM0))
    assert c._engine.native and c.P[lay.P_PROGRAM + 15] == 1.0


def test_state_snapshots_compare_by_value_and_are_copies():
    """Two snapshots of the same state are equal; mutating one changes nothing."""
    c = OrientationController(programs()["euler_turn"], K, L)
    c.update(0.0, LAM0, OMEGA0, 1e-3)
    a, b = c.state, c.state
    assert a == b and a is not b
    a.lam[:] = 0.0
    assert c.state == b and c.state != a


def test_quintic_profile_is_the_rest_to_rest_polynomial():
    """s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ with s', s'' its derivatives (central differences), held at
    rest outside [0, 1] exactly; elementwise on arrays, NaN kept; PlaneEulerTurn.profile is
    Θ s, Θ s'/T, Θ s''/T² in plain floats."""
    tau = np.linspace(-0.5, 1.5, 2001)
    s, ds, dds = quintic(tau)
    inside = (tau >= 0) & (tau <= 1)
    x = tau[inside]
    np.testing.assert_allclose(s[inside], 10 * x**3 - 15 * x**4 + 6 * x**5, atol=1e-15)
    h = 1e-5
    for f, df in ((0, ds), (1, dds)):
        fp = np.asarray(quintic(x + h)[f])
        fm = np.asarray(quintic(x - h)[f])
        np.testing.assert_allclose(df[inside][5:-5], ((fp - fm) / (2 * h))[5:-5], atol=1e-8)
    assert np.all(s[tau <= 0] == 0.0) and np.all(s[tau >= 1] == 1.0)
    assert np.all(ds[~inside] == 0.0) and np.all(dds[~inside] == 0.0)
    for i in (0, 700, 1000, 1600):
        assert tuple(float(q) for q in quintic(float(tau[i]))) == (s[i], ds[i], dds[i])
    assert all(math.isnan(q) for q in quintic(math.nan))
    prog = PlaneEulerTurn.about_axis([0.0, 0.0, 1.0], 1.2, 2.0, t0=0.5)
    for t in (0.0, 0.5, 0.9, 2.5, 3.0):
        th = prog.profile(t)
        q = quintic((t - 0.5) / 2.0)
        assert all(type(v) is float for v in th) or not _jit.HAVE_NUMBA
        assert th == (prog.angle * q[0], prog.angle * q[1] / 2.0, prog.angle * q[2] / 4.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_fused_loop_drives_the_kernel_on_the_controllers_own_arrays(backend):
    """controller_update on ``ctrl._engine.S, P`` (then ``_kernel_done``) leaves the controller
    exactly where update() leaves a twin: state, health, last, error; a runaway flagged by the
    kernel (RECOVERY_DUE) is recovered by the next update() like the twin's; the kernel refuses
    (BAD_INPUT) the calls it must leave to the reference path."""
    prog = PlaneEulerTurn.about_axis([0.2, 0.3, 1.0], 2.0, 1.0, start=LAM0, t0=0.1)
    a, b = (OrientationController(prog, K, L, backend=backend, omega0_limit=1.0) for _ in range(2))
    lam = Q.normalize(Q.mul(LAM0, Q.from_rotvec([0.4, 0.0, 0.0])))
    for c in (a, b):
        c.reset(0.0, lam, OMEGA0)
    eng = a._engine
    kernel = _jit.select(law.controller_update, backend)
    assert eng.native and eng.backend == backend
    codes, dt = [], 5e-3
    for i in range(400):
        out = np.empty(3)
        if a.S[lay.PENDING] == 0.0:
            code = kernel(i * dt, dt, lam, OMEGA0, eng.S, eng.P, out)
            a._kernel_done(code)
            codes.append(code)
        else:  # a recovery is due: the kernel refuses, update() recovers
            assert kernel(i * dt, dt, lam, OMEGA0, eng.S, eng.P, out) == BAD_INPUT
            out = a.update(i * dt, lam, OMEGA0, dt)
        np.testing.assert_array_equal(out, b.update(i * dt, lam, OMEGA0, dt))
        assert a.state == b.state and a.health == b.health
        np.testing.assert_array_equal(a.error, b.error)
        np.testing.assert_array_equal(a.last.eps, b.last.eps)
    assert RECOVERY_DUE in codes and OK in codes and a.health.n_recoveries > 0
    assert list(a.events) == list(b.events)
    a.eps_limit = 1.0  # a setting the kernel does not implement: it refuses
    assert kernel(1.0, dt, lam, OMEGA0, eng.S, eng.P, np.empty(3)) == BAD_INPUT
    with pytest.raises(ManipQuatError, match="code"):
        a._kernel_done(BAD_INPUT)
