"""Batch engine: N rigid bodies under law (3.2)/(3.3), against the scalar simulator.

References: manipquat.simulate with RigidBody, mode="continuous" (one body at a
time), PlaneEulerTurn.at, and the closed form of (2.2).
"""

from __future__ import annotations

import numpy as np
import pytest

from manipquat import OrientationController, RigidBody, error_response, simulate
from manipquat import quaternion as Q
from manipquat.exceptions import ConfigError, InvalidGainError, ShapeError
from manipquat.kernels._jit import HAVE_NUMBA
from manipquat.programs import PlaneEulerTurn
from manipquat.sim.batch import BatchEngine, PlaneEulerTurnBatch, simulate_batch

TOL = 1e-12


def _bodies(n, seed=1):
    rng = np.random.default_rng(seed)
    progs = [
        PlaneEulerTurn.about_axis(
            rng.normal(size=3),
            rng.uniform(0.3, 2.5),
            rng.uniform(0.5, 2.0),
            start=Q.normalize(rng.normal(size=4)),
            t0=rng.uniform(0.0, 0.3),
        )
        for _ in range(n)
    ]
    lam0 = Q.normalize(rng.normal(size=(n, 4)))
    om0 = 0.3 * rng.normal(size=(n, 3))
    return progs, lam0, om0, rng.uniform(2, 6, n), rng.uniform(3, 12, n)


def test_program_batch_equals_scalar_programs():
    """Each row of PlaneEulerTurnBatch.eval_into equals PlaneEulerTurn.at (λ°, ω°_Z, ε°_Z)."""
    progs, *_ = _bodies(6)
    b = PlaneEulerTurnBatch.from_programs(progs)
    out = np.empty((10, 6))
    for t in (0.0, 0.1, 0.7, 1.3, 5.0):
        b.eval_into(t, out)
        for i, p in enumerate(progs):
            ps = p.at(t)
            np.testing.assert_allclose(out[0:4, i], ps.lam, atol=TOL)
            np.testing.assert_allclose(out[4:7, i], ps.omega_body, atol=TOL)
            np.testing.assert_allclose(out[7:10, i], ps.eps_body, atol=TOL)
        ps = b.program(2).at(t)
        np.testing.assert_allclose(ps.lam, progs[2].at(t).lam, atol=TOL)


def test_batch_equals_scalar_simulate_per_body():
    """Every body of the batch equals simulate(RigidBody, continuous, sign_rule="scal") to 1e-12.

    Bodies differ in program, gains, initial orientation and rate.
    """
    progs, lam0, om0, k, l = _bodies(5)
    r = simulate_batch(
        PlaneEulerTurnBatch.from_programs(progs), k, l, lam0, om0, duration=1.5, dt=1e-3,
        record_every=1,
    )  # fmt: skip
    for i in range(5):
        c = OrientationController(progs[i], float(k[i]), float(l[i]), sign_rule="scal")
        ref = simulate(RigidBody(), c, lam0[i], om0[i], duration=1.5, dt=1e-3)
        assert ref.meta["sign"] == r.sign[i]
        np.testing.assert_allclose(r.mu[:, :, i], ref.mu, atol=TOL, rtol=0)
        np.testing.assert_allclose(r.lam[:, i], Q.align(ref.lam[-1], r.lam[:, i]), atol=TOL)
        np.testing.assert_allclose(r.omega[:, i], ref.dq[-1], atol=TOL)
        np.testing.assert_allclose(r.tensor[i], ref.tensor[-1], atol=TOL)
        np.testing.assert_allclose(r.omega0[i], ref.omega0[-1], atol=TOL)
        peak = np.sqrt((ref.eps[:-1] ** 2).sum(axis=1)).max()
        np.testing.assert_allclose(r.peak_eps[i], peak, atol=1e-10)


def test_batch_error_follows_the_closed_form():
    """The recorded μ(t) of each body follows the closed form of (2.2) to integrator accuracy.

    The program's quintic is only C² at t0 and t0 + T, which limits RK4 to
    ~4e-7 at dt = 1e-3 here (simulate itself deviates by the same amount).
    """
    progs, lam0, om0, k, l = _bodies(4, seed=3)
    r = simulate_batch(
        PlaneEulerTurnBatch.from_programs(progs), k, l, lam0, om0, duration=3.0, dt=1e-3,
        record_every=10,
    )  # fmt: skip
    for i in range(4):
        mu0 = r.mu[0, :, i]
        ps = progs[i].at(0.0)
        lp = r.sign[i] * ps.lam
        dmu0 = 0.5 * Q.mul(Q.mul(lam0[i], Q.pure(om0[i] - ps.omega_body)), Q.conj(lp))
        cf = error_response(mu0, dmu0, float(k[i]), float(l[i]), r.t, side="left").mu
        np.testing.assert_allclose(r.mu[:, :, i], cf, atol=1e-6)


def test_metrics_on_a_known_response():
    """Settling time, overshoot and peak error agree with the closed form on a pure initial error."""
    n = 3
    lam0 = np.array([Q.from_axis_angle([0, 0, 1], a) for a in (0.2, 0.6, 1.2)])
    b = PlaneEulerTurnBatch(np.tile([1.0, 0, 0, 0], (n, 1)), np.tile([1.0, 0, 0], (n, 1)), 0.0, 1.0)
    k, l = 2.0, 8.0  # ζ = 0.25: overshoot exp(−πζ/√(1−ζ²)) of the closed form
    r = simulate_batch(b, k, l, lam0, None, duration=8.0, dt=1e-3, metric_dt=1e-3)
    np.testing.assert_allclose(r.peak_error, [0.2, 0.6, 1.2], atol=1e-12)
    tt = np.arange(0, 8.0 + 1e-9, 1e-3)
    for i in range(n):
        cf = error_response(lam0[i], np.zeros(4), k, l, tt, side="left").mu
        over = max(0.0, float((-cf[:, 3] / lam0[i, 3]).max()))
        np.testing.assert_allclose(r.overshoot[i], over, atol=1e-6)
        phi = 2 * np.arctan2(np.linalg.norm(cf[:, 1:], axis=1), np.abs(cf[:, 0]))
        above = np.nonzero(phi > 0.02 * lam_angle(lam0[i]))[0]
        np.testing.assert_allclose(r.settling_time[i], tt[above[-1]], atol=2e-3)
    zeta = k / (2 * np.sqrt(2 * l))
    assert r.overshoot[0] == pytest.approx(np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), rel=0.02)


def lam_angle(q):
    return float(2 * np.arctan2(np.linalg.norm(q[1:]), abs(q[0])))


def test_sensor_errors_shift_the_equilibrium():
    """A gyro bias b leaves a steady error; with b = 0 and δ = 1 the run is the plain one."""
    progs, lam0, om0, k, l = _bodies(3, seed=4)
    b = PlaneEulerTurnBatch.from_programs(progs)
    plain = simulate_batch(b, k, l, lam0, om0, duration=1.0, dt=1e-3)
    same = simulate_batch(
        b, k, l, lam0, om0, duration=1.0, dt=1e-3, gyro_bias=np.zeros((3, 3)),
        misalignment=np.tile([1.0, 0, 0, 0], (3, 1)),
    )  # fmt: skip
    np.testing.assert_allclose(same.lam, plain.lam, atol=TOL)
    biased = simulate_batch(b, k, l, lam0, om0, duration=15.0, dt=2e-3, gyro_bias=[0.05, 0, 0])
    assert (biased.final_error > 1e-3).all()


def test_bad_inputs_raise():
    """Shapes, gains and signs are checked with ManipQuatError subclasses."""
    progs, lam0, _om0, k, l = _bodies(2)
    b = PlaneEulerTurnBatch.from_programs(progs)
    with pytest.raises(ShapeError):
        BatchEngine(b, k, l, lam0[:1].repeat(3, axis=0))
    with pytest.raises(InvalidGainError):
        BatchEngine(b, [1.0, -1.0], l, lam0)
    with pytest.raises(ConfigError):
        BatchEngine(b, k, l, lam0, sign=[1.0, 0.5])
    with pytest.raises(ConfigError):
        PlaneEulerTurnBatch(lam0, np.zeros((2, 3)), 1.0, 1.0)
    with pytest.raises(ConfigError):
        simulate_batch(b, k, l, lam0, duration=1e-4, dt=1e-3)


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")
def test_numba_backend_equals_numpy_backend():
    """The compiled per-body kernel gives the numpy engine's numbers (1e-12), with sensor errors."""
    progs, lam0, om0, k, l = _bodies(6, seed=7)
    b = PlaneEulerTurnBatch.from_programs(progs)
    kw = {"gyro_bias": 0.01 * np.ones((6, 3)), "misalignment": Q.from_rotvec(0.01 * om0)}
    for extra in ({}, kw):
        a = simulate_batch(b, k, l, lam0, om0, duration=1.5, backend="numpy", **extra)
        c = simulate_batch(b, k, l, lam0, om0, duration=1.5, backend="numba", **extra)
        for f in ("lam", "omega", "tensor", "omega0", "peak_error", "settling_time",
                  "overshoot", "peak_eps", "final_error"):  # fmt: skip
            np.testing.assert_allclose(getattr(c, f), getattr(a, f), atol=TOL, rtol=0, err_msg=f)
        assert c.t_end == a.t_end
    with pytest.raises(ConfigError):
        simulate_batch(b, k, l, lam0, om0, duration=0.1, backend="numba", record_every=1)
    with pytest.raises(ConfigError):
        simulate_batch(b, k, l, lam0, om0, duration=0.1, backend="fortran")


def test_the_law_kernel_runs_elementwise_on_arrays():
    """The numpy engine's law is kernels.law.law interpreted on rows (N,): it equals the law on
    each body's floats (compiled where numba is), for both frames; the batch program equals
    program_at of each body's own parameters."""
    from manipquat.control.engine import _program_params
    from manipquat.kernels import batch as kb
    from manipquat.kernels._jit import interpreted
    from manipquat.kernels.law import law
    from manipquat.kernels.profile import program_at

    rng = np.random.default_rng(11)
    n = 7
    a = Q.normalize(rng.normal(size=(n, 4)))
    w = rng.normal(size=(n, 3))
    ps = rng.normal(size=(n, 16))
    ps[:, :4] = Q.normalize(ps[:, :4])
    ten, w0 = rng.uniform(0.5, 1.5, n), rng.normal(size=n)
    for body in (True, False):
        rows = interpreted(law)(*a.T, *w.T, tuple(ps.T), ten, w0, 4.0, 8.0, body)
        for i in range(n):
            one = law(*a[i], *w[i], tuple(ps[i]), ten[i], w0[i], 4.0, 8.0, body)
            np.testing.assert_allclose([r[i] for r in rows], one, atol=1e-13, rtol=1e-13)
    progs, *_ = _bodies(4, seed=2)
    sign = np.array([1.0, -1.0, 1.0, -1.0])
    pr = tuple(PlaneEulerTurnBatch.from_programs(progs)._params(sign))
    for t in (0.0, 0.2, 0.9, 3.0):  # before, during and after the turns
        rows = interpreted(kb.turn)(t, pr, False)
        for i, p in enumerate(progs):
            P = np.array([0.0] * 8 + _program_params(p, int(sign[i])))
            want = program_at(P, t)[:10]
            got = [r[i] if np.ndim(r) else r for r in rows[:10]]
            np.testing.assert_allclose(got, want, atol=1e-14)
            # the compiled loop's shortcut for a body at rest gives the same numbers
            one = kb.turn(t, tuple(float(x[i]) for x in pr), True)[:10]
            np.testing.assert_allclose(one, want, atol=1e-15)
