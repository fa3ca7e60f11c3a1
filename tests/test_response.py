"""Tests of manipquat.paper.response: closed form of (2.2)/(2.3), initial error, gain helpers.

References: scipy's solve_ivp (DOP853, rtol 1e-12) and scipy.linalg.expm on 8-state
matrices built here from an independent Hamilton product, a 50-digit ``decimal``
evaluation of the scalar closed form, and finite differences.
"""

from __future__ import annotations

from decimal import Decimal, localcontext

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from manipquat.exceptions import (
    InvalidGainError,
    InvalidQuaternionError,
    InvalidTimeError,
    InvalidValueError,
    ManipQuatError,
    ShapeError,
)
from manipquat.paper import response as rs

ONE = np.array([1.0, 0.0, 0.0, 0.0])


def qmul(p, q):
    """Hamilton product from p∘q = p0q0 − p·q + p0 q + q0 p + p × q."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    s = p[..., :1] * q[..., :1] - np.sum(p[..., 1:] * q[..., 1:], axis=-1, keepdims=True)
    vec = p[..., :1] * q[..., 1:] + q[..., :1] * p[..., 1:] + np.cross(p[..., 1:], q[..., 1:])
    return np.concatenate((s, vec), axis=-1)


def qconj(q):
    return np.asarray(q, float) * np.array([1.0, -1.0, -1.0, -1.0])


def qexp_pure(v):
    """Exponential of the pure quaternion 0 + v."""
    n = np.linalg.norm(v)
    sinc = np.sinc(n / np.pi)  # sin(n)/n, 1 at n = 0
    return np.concatenate(([np.cos(n)], sinc * np.asarray(v, float)))


def as_quat(g):
    return np.asarray(g, float) * (ONE if np.ndim(g) == 0 else 1.0)


def ode_rhs(k, l, side):
    """Right-hand side of (2.2) (left) or (2.3) (right) for y = (μ, μ')."""
    kq, lq = as_quat(k), as_quat(l)

    def f(_t, y):
        m, dm = y[:4], y[4:]
        if side == "left":
            acc = -0.5 * (qmul(kq, dm) + qmul(lq, m - ONE))
        else:
            acc = -0.5 * (qmul(dm, kq) + qmul(m - ONE, lq))
        return np.concatenate((dm, acc))

    return f


def ref_matrix(k, l, side):
    """8×8 matrix of (2.2)/(2.3) built column by column from the reference product."""
    rhs = ode_rhs(k, l, side)
    a = np.empty((8, 8))
    for j in range(8):
        e = np.zeros(8)
        e[j] = 1.0
        z = e.copy()
        z[:4] += ONE  # evaluate at μ − 1 = e[:4]
        a[:, j] = rhs(0.0, z)
    return a


def ref_solve_ivp(mu0, dmu0, k, l, t, side="left"):
    sol = solve_ivp(
        ode_rhs(k, l, side),
        (0.0, float(np.max(t))),
        np.concatenate((mu0, dmu0)),
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        t_eval=t,
    )
    assert sol.success
    return sol.y[:4].T, sol.y[4:].T


def ref_expm(mu0, dmu0, k, l, t, side="left"):
    a = ref_matrix(k, l, side)
    z0 = np.concatenate((mu0 - ONE, dmu0))
    z = np.array([sla.expm(a * ti) @ z0 for ti in t])
    return ONE + z[:, :4], z[:, 4:]


def random_initial(rng):
    """An admissible (|μ0| = 1, μ0·μ0' = 0) initial error, 20°..170° with a rate error."""
    mu0 = rng.normal(size=4)
    mu0 /= np.linalg.norm(mu0)
    dmu0 = 0.5 * qmul(mu0, np.concatenate(([0.0], rng.normal(scale=0.6, size=3))))
    return mu0, dmu0


T_GRID = np.linspace(0.0, 12.0, 241)
ZETAS = [0.3, 1.0, 3.0, 1.0 - 1e-7, 1.0 + 1e-7]


# ---------------------------------------------------------------------------
# Scalar gains
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("zeta", ZETAS)
def test_scalar_closed_form_solves_ode(zeta):
    """The scalar closed form equals solve_ivp of (2.2) (rtol 1e-12).

    Under-, critically and over-damped gains, and gains within 1e-7 of critical damping.
    """
    rng = np.random.default_rng(11)
    k, l = rs.gains_from_frequency(2.0, zeta)
    mu0, dmu0 = random_initial(rng)
    res = rs.error_response(mu0, dmu0, k, l, T_GRID)
    mu_ref, dmu_ref = ref_solve_ivp(mu0, dmu0, k, l, T_GRID)
    np.testing.assert_allclose(res.mu, mu_ref, rtol=0, atol=5e-11)
    np.testing.assert_allclose(res.dmu, dmu_ref, rtol=0, atol=2e-10)


@pytest.mark.parametrize("zeta", ZETAS)
def test_scalar_closed_form_matches_expm(zeta):
    """The scalar closed form equals expm(A t) z0 of the 8-state system to 1e-13."""
    rng = np.random.default_rng(12)
    k, l = rs.gains_from_frequency(1.3, zeta)
    mu0, dmu0 = random_initial(rng)
    t = np.linspace(0.0, 8.0, 81)
    res = rs.error_response(mu0, dmu0, k, l, t)
    mu_ref, dmu_ref = ref_expm(mu0, dmu0, k, l, t)
    np.testing.assert_allclose(res.mu, mu_ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(res.dmu, dmu_ref, rtol=0, atol=1e-13)


def _decimal_f_g(t, k, l):
    """f(t), g(t) of x'' + (k/2)x' + (l/2)x = 0, in 50-digit decimal arithmetic."""
    with localcontext() as ctx:
        ctx.prec = 50
        k, l, t = Decimal(k), Decimal(l), Decimal(t)
        a = k / 4
        d = l / 2 - a * a
        y = d * t * t  # C = Σ (−y)^n/(2n)!, S/t = Σ (−y)^n/(2n+1)!: entire in y, any sign
        c = s = Decimal(0)
        term_c, term_s, n = Decimal(1), Decimal(1), 0
        while abs(term_c) > Decimal(10) ** -45 or n < 3:
            c += term_c
            s += term_s
            term_c = -term_c * y / ((2 * n + 1) * (2 * n + 2))
            term_s = -term_s * y / ((2 * n + 2) * (2 * n + 3))
            n += 1
        e = (-a * t).exp()
        return float(e * (c + a * s * t)), float(e * s * t)


@pytest.mark.parametrize("dz", [0.0, 1e-15, -1e-15, 1e-12, -1e-12, 1e-9, -1e-9, 1e-5, -1e-5, 0.3])
def test_scalar_closed_form_near_critical_is_exact(dz):
    """Near critical damping f and g agree with a 50-digit evaluation to 1e-15.

    ζ = 1 + dz; absolute error: no cancellation where ω_d → 0.
    """
    k, l = rs.gains_from_frequency(1.7, 1.0 + dz)
    t = np.linspace(0.0, 15.0, 61)
    x0 = np.array([0.3, 0.0, 0.0, 0.0])
    f = rs.error_response(ONE + x0, np.zeros(4), k, l, t).mu[:, 0] - 1.0
    g = rs.error_response(ONE, np.array([1.0, 0, 0, 0]), k, l, t).mu[:, 0] - 1.0
    ref = np.array([_decimal_f_g(ti, k, l) for ti in t])
    np.testing.assert_allclose(f / 0.3, ref[:, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(g, ref[:, 1], rtol=0, atol=1e-15)


def test_strongly_overdamped_has_no_overflow():
    """ζ = 1e4: the slow mode is followed over long times without overflow or NaN."""
    k, l = rs.gains_from_frequency(1.0, 1e4)
    t = np.array([0.0, 1.0, 1e3, 1e5, 1e6])
    res = rs.error_response(np.array([0.0, 1.0, 0.0, 0.0]), np.zeros(4), k, l, t)
    assert np.isfinite(res.mu).all()
    # slow root s1 = −ω_n²/(a + r) with a = k/4 = 2ζ ω_n... so x ≈ e^{s1 t} (1 + O(ζ^-2))
    a = k / 4
    s1 = -(l / 2) / (a + np.sqrt(a * a - l / 2))
    np.testing.assert_allclose(res.mu[:, 0] - 1.0, -np.exp(s1 * t), rtol=1e-7, atol=1e-16)


# ---------------------------------------------------------------------------
# Quaternion gains
# ---------------------------------------------------------------------------

K_Q = np.array([4.0, 1.0, -2.0, 0.5])
L_Q = np.array([8.0, -3.0, 1.0, 2.0])


@pytest.mark.parametrize("side", ["left", "right"])
def test_quaternion_gains_solve_ode(side):
    """Quaternion k, l: the response equals solve_ivp of (2.2) or (2.3).

    (2.2) with k∘μ', l∘(μ−1) for side="left", (2.3) with μ*'∘k*, (μ*−1)∘l* for
    side="right"; the two sides differ.
    """
    rng = np.random.default_rng(21)
    mu0, dmu0 = random_initial(rng)
    res = rs.error_response(mu0, dmu0, K_Q, L_Q, T_GRID, side=side)
    mu_ref, dmu_ref = ref_solve_ivp(mu0, dmu0, K_Q, L_Q, T_GRID, side)
    np.testing.assert_allclose(res.mu, mu_ref, rtol=0, atol=5e-11)
    np.testing.assert_allclose(res.dmu, dmu_ref, rtol=0, atol=2e-10)
    other = rs.error_response(
        mu0, dmu0, K_Q, L_Q, T_GRID, side="right" if side == "left" else "left"
    )
    assert np.abs(other.mu - res.mu).max() > 1e-2


@pytest.mark.parametrize("side", ["left", "right"])
def test_quaternion_gains_match_expm(side):
    """Quaternion k (scalar l too): the response equals scipy expm(A t) z0 to 1e-13."""
    rng = np.random.default_rng(22)
    mu0, dmu0 = random_initial(rng)
    t = np.linspace(0.0, 6.0, 31)
    for k, l in ((K_Q, L_Q), (K_Q, 8.0), (3.0, L_Q)):
        res = rs.error_response(mu0, dmu0, k, l, t, side=side)
        mu_ref, dmu_ref = ref_expm(mu0, dmu0, k, l, t, side)
        np.testing.assert_allclose(res.mu, mu_ref, rtol=0, atol=1e-13)
        np.testing.assert_allclose(res.dmu, dmu_ref, rtol=0, atol=1e-13)


@pytest.mark.parametrize("zeta", [0.4, 1.0, 2.5])
def test_real_quaternion_gains_equal_scalar(zeta):
    """Real quaternion gains (k, 0, 0, 0), (l, 0, 0, 0) give the scalar closed form.

    Through the 8-state exponential, also at exact critical damping (a defective matrix).
    """
    rng = np.random.default_rng(23)
    k, l = rs.gains_from_frequency(1.5, zeta)
    mu0, dmu0 = random_initial(rng)
    a = rs.error_response(mu0, dmu0, k, l, T_GRID)
    for side in ("left", "right"):
        b = rs.error_response(mu0, dmu0, k * ONE, l * ONE, T_GRID, side=side)
        np.testing.assert_allclose(b.mu, a.mu, rtol=0, atol=1e-13)
        np.testing.assert_allclose(b.dmu, a.dmu, rtol=0, atol=1e-13)


def test_internal_expm_matches_scipy():
    """The numpy Padé-13 scaling-and-squaring exponential equals scipy.linalg.expm.

    Checked on a stack whose members need different scalings.
    """
    rng = np.random.default_rng(31)
    mats = np.stack([rng.normal(size=(8, 8)) * s for s in (0.0, 1e-3, 0.5, 3.0, 20.0)])
    got = rs._expm(mats)
    for m, g in zip(mats, got, strict=True):
        ref = sla.expm(m)
        assert np.abs(g - ref).max() <= 1e-13 * max(1.0, np.abs(ref).max())
    np.testing.assert_allclose(rs._expm(mats[3]), got[3], rtol=1e-15, atol=0)


# ---------------------------------------------------------------------------
# Properties of the response
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(("k", "l"), [(4.0, 8.0), (K_Q, L_Q)])
def test_initial_conditions_and_derivatives(k, l):
    """Initial conditions hold, dmu = d/dt mu, omega0 = 2 d/dt ln|μ|, and μ → 1.

    μ(0) = μ0, μ'(0) = μ0'; dmu and omega0 against central FDs; tensor = |μ|.
    """
    rng = np.random.default_rng(41)
    mu0, dmu0 = random_initial(rng)
    r0 = rs.error_response(mu0, dmu0, k, l, 0.0)
    np.testing.assert_allclose(r0.mu, mu0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r0.dmu, dmu0, rtol=0, atol=1e-15)
    assert r0.mu.shape == (4,) and r0.tensor.shape == () and r0.omega0.shape == ()
    t = np.linspace(0.5, 6.0, 12)
    h = 1e-5
    mid, plus, minus = (rs.error_response(mu0, dmu0, k, l, t + d) for d in (0.0, h, -h))
    np.testing.assert_allclose(mid.dmu, (plus.mu - minus.mu) / (2 * h), rtol=0, atol=1e-8)
    np.testing.assert_allclose(mid.tensor, np.linalg.norm(mid.mu, axis=-1), rtol=1e-15)
    dlog = (np.log(plus.tensor) - np.log(minus.tensor)) / (2 * h)
    np.testing.assert_allclose(mid.omega0, 2.0 * dlog, rtol=0, atol=1e-8)
    late = rs.error_response(mu0, dmu0, k, l, 100.0)
    np.testing.assert_allclose(late.mu, ONE, atol=1e-8)


def test_unsorted_times():
    """Times in any order give the same samples as sorted times, in the given order."""
    rng = np.random.default_rng(42)
    mu0, dmu0 = random_initial(rng)
    t = rng.uniform(0.0, 5.0, size=17)
    order = np.argsort(t)
    for k, l in ((4.0, 8.0), (K_Q, L_Q)):
        a = rs.error_response(mu0, dmu0, k, l, t)
        b = rs.error_response(mu0, dmu0, k, l, t[order])
        np.testing.assert_allclose(a.mu[order], b.mu, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(a.t, t)


def test_straight_line_minimum_tensor():
    """Zero rate error: μ moves on a straight line and min |λ| = |cos(θ/4)| (docs/equations.md §4.2)."""
    theta = np.deg2rad(270.0)
    mu0 = np.array([np.cos(theta / 2), 0.0, np.sin(theta / 2), 0.0])
    res = rs.error_response(mu0, np.zeros(4), 4.0, 8.0, np.linspace(0, 3, 30001))
    assert abs(res.tensor.min() - abs(np.cos(theta / 4))) < 1e-8


# ---------------------------------------------------------------------------
# Initial error
# ---------------------------------------------------------------------------


def _setup(rng):
    lam = rng.normal(size=4) * 1.7  # non-unit on purpose: it is normalized
    lp = rng.normal(size=4)
    lp /= np.linalg.norm(lp)
    return lam, rng.normal(size=3), lp, rng.normal(size=3)


def test_initial_error_body_is_fd_of_mu():
    """Body frame: μ0 = λ+∘λ̄° and μ0' = d/dt (λ∘λ̄°) at t0.

    Motions 2λ' = λ∘ω_vX, 2λ°' = λ°∘ω°_Z (constant rates, ω0 = 0); |μ0| = 1, μ0·μ0' = 0.
    """
    rng = np.random.default_rng(51)
    lam, w, lp, wp = _setup(rng)
    lam_plus = lam / np.linalg.norm(lam)
    mu0, dmu0 = rs.initial_error(lam, w, lp, wp, frame="body")

    def mu_t(t):
        return qmul(
            qmul(lam_plus, qexp_pure(0.5 * w * t)), qconj(qmul(lp, qexp_pure(0.5 * wp * t)))
        )

    h = 1e-5
    np.testing.assert_allclose(mu0, mu_t(0.0), atol=1e-15)
    np.testing.assert_allclose(dmu0, (mu_t(h) - mu_t(-h)) / (2 * h), atol=1e-9)
    assert abs(np.linalg.norm(mu0) - 1.0) < 1e-15 and abs(mu0 @ dmu0) < 1e-15


def test_initial_error_inertial_is_fd_of_mu_body():
    """Inertial frame: μ*0 = λ̄°∘λ+ and μ*0' = d/dt (λ̄°∘λ) at t0.

    Motions 2λ' = ω_vξ∘λ, 2λ°' = λ°∘ω°_Z (constant rates, ω0 = 0); μ*0·μ*0' = 0.
    """
    rng = np.random.default_rng(52)
    lam, w, lp, wp = _setup(rng)
    lam_plus = lam / np.linalg.norm(lam)
    mu0, dmu0 = rs.initial_error(lam, w, lp, wp, frame="inertial")

    def mu_t(t):
        return qmul(
            qconj(qmul(lp, qexp_pure(0.5 * wp * t))), qmul(qexp_pure(0.5 * w * t), lam_plus)
        )

    h = 1e-5
    np.testing.assert_allclose(mu0, mu_t(0.0), atol=1e-15)
    np.testing.assert_allclose(dmu0, (mu_t(h) - mu_t(-h)) / (2 * h), atol=1e-9)
    assert abs(mu0 @ dmu0) < 1e-15


def test_initial_error_rejects_bad_input():
    """Bad frame, non-unit program, wrong shapes raise ManipQuatError subclasses."""
    lam, w, lp, wp = ONE, np.zeros(3), ONE, np.zeros(3)
    with pytest.raises(InvalidValueError, match="frame"):
        rs.initial_error(lam, w, lp, wp, frame="world")
    with pytest.raises(InvalidQuaternionError, match="lam_prog"):
        rs.initial_error(lam, w, 2 * ONE, wp)
    with pytest.raises(ManipQuatError):
        rs.initial_error(lam, np.zeros(4), lp, wp)
    with pytest.raises(InvalidQuaternionError):
        rs.initial_error(np.zeros(4), w, lp, wp)


# ---------------------------------------------------------------------------
# Gain helpers
# ---------------------------------------------------------------------------


def test_gains_frequency_round_trip_and_roots():
    """gains_from_frequency and natural_frequency_damping are inverse and match the roots.

    The roots of s² + (k/2)s + l/2 have |s| = ω_n and −Re s/|s| = ζ (ζ < 1).
    """
    rng = np.random.default_rng(61)
    for wn, zeta in zip(rng.uniform(0.1, 20, 20), rng.uniform(0.05, 5, 20), strict=True):
        k, l = rs.gains_from_frequency(wn, zeta)
        wn2, z2 = rs.natural_frequency_damping(k, l)
        assert wn2 == pytest.approx(wn, rel=1e-14) and z2 == pytest.approx(zeta, rel=1e-14)
        if zeta < 1:
            s = np.roots([1.0, k / 2, l / 2])[0]
            assert abs(s) == pytest.approx(wn, rel=1e-12)
            assert -s.real / abs(s) == pytest.approx(zeta, rel=1e-12)
    assert rs.natural_frequency_damping(4.0, 8.0) == pytest.approx((2.0, 0.5))


def _ref_settling(k, l, tol):
    """Last t with |f(t)| = tol, f from scipy expm: dense sampling, then brentq."""
    a2 = np.array([[0.0, 1.0], [-l / 2, -k / 2]])

    def f(t):
        return sla.expm(a2 * t)[0, 0]

    t = np.linspace(0.0, 60.0 / np.sqrt(l / 2), 6001)
    vals = np.array([f(ti) for ti in t])
    i = np.nonzero(np.abs(vals) >= tol)[0].max()
    sgn = np.sign(vals[i])
    return brentq(lambda s: sgn * f(s) - tol, t[i], t[i + 1], xtol=1e-14, rtol=1e-14)


@pytest.mark.parametrize(
    ("zeta", "tol"), [(0.2, 0.02), (0.5, 0.02), (0.69, 0.05), (1.0, 0.02), (1.5, 0.01), (4.0, 0.02)]
)
def test_settling_time_definition(zeta, tol):
    """settling_time is the last instant at which |μ − 1| = tol |μ0 − 1| for μ0' = 0.

    It equals a brute-force expm + brentq reference, and |μ − 1| stays below afterwards.
    """
    k, l = rs.gains_from_frequency(1.8, zeta)
    ts = rs.settling_time(k, l, tol)
    assert ts == pytest.approx(_ref_settling(k, l, tol), rel=1e-10)
    x0 = np.array([0.0, 0.6, -0.3, 0.2])
    after = rs.error_response(ONE + x0, np.zeros(4), k, l, ts + np.linspace(1e-9, 30.0, 3001))
    assert np.linalg.norm(after.mu - ONE, axis=-1).max() <= tol * np.linalg.norm(x0) * (1 + 1e-9)
    at = rs.error_response(ONE + x0, np.zeros(4), k, l, ts)
    assert np.linalg.norm(at.mu - ONE) == pytest.approx(tol * np.linalg.norm(x0), rel=1e-9)


def test_settling_time_paper_gains_and_scaling():
    """Paper gains k = 4, l = 8 (ζ = 0.5, ω_n = 2): t_s(2 %) ≈ 4 s; t_s ∝ 1/ω_n exactly."""
    ts = rs.settling_time(4.0, 8.0)
    assert 3.5 < ts < 4.5
    k, l = rs.gains_from_frequency(2.0 * 3.0, 0.5)
    assert rs.settling_time(k, l) == pytest.approx(ts / 3.0, rel=1e-13)


@pytest.mark.parametrize("zeta", [0.15, 0.5, 0.7, 1.0 - 1e-9, 1.0, 1.3, 10.0])
def test_gains_from_settling_time_is_exact_inverse(zeta):
    """settling_time(gains_from_settling_time(ts, ζ, tol), tol) = ts to 1e-12."""
    for ts in (0.05, 1.0, 7.5):
        for tol in (0.02, 0.05, 0.001):
            k, l = rs.gains_from_settling_time(ts, zeta=zeta, tol=tol)
            assert rs.natural_frequency_damping(k, l)[1] == pytest.approx(zeta, rel=1e-14)
            assert rs.settling_time(k, l, tol) == pytest.approx(ts, rel=1e-12)


def test_gain_helpers_reject_bad_values():
    """Non-positive or non-finite ω_n, ζ, k, l, ts and tol outside (0, 1) raise."""
    with pytest.raises(InvalidGainError, match="omega_n"):
        rs.gains_from_frequency(0.0, 1.0)
    with pytest.raises(InvalidGainError, match="zeta"):
        rs.gains_from_frequency(1.0, -0.1)
    with pytest.raises(InvalidGainError, match="l"):
        rs.natural_frequency_damping(1.0, np.nan)
    with pytest.raises(InvalidTimeError, match="ts"):
        rs.gains_from_settling_time(-1.0)
    with pytest.raises(InvalidValueError, match="tol"):
        rs.settling_time(4.0, 8.0, tol=1.0)


# ---------------------------------------------------------------------------
# validate_gains and argument checks
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("k", "l", "exc", "match"),
    [
        (0.0, 8.0, InvalidGainError, r"k > 0.*k = 0\.0"),
        (-1.0, 8.0, InvalidGainError, r"k = -1\.0"),
        (4.0, 0.0, InvalidGainError, r"l = 0\.0"),
        (4.0, -2.0, InvalidGainError, r"l > 0"),
        (np.nan, 8.0, InvalidGainError, r"k.*finite.*nan"),
        (4.0, np.inf, InvalidGainError, r"l.*finite.*inf"),
        (np.ones(3), 8.0, ShapeError, r"k.*\(4,\)"),
        (4.0, np.ones((2, 4)), ShapeError, r"l"),
        (np.array([4.0, np.nan, 0, 0]), 8.0, InvalidGainError, r"finite"),
    ],
)
def test_validate_gains_rejects(k, l, exc, match):
    """Gains k <= 0, l <= 0, NaN, inf and wrong shapes raise, naming the value."""
    with pytest.raises(exc, match=match):
        rs.validate_gains(k, l)


def test_validate_gains_returns_floats_and_arrays():
    """Scalars come back as floats, quaternion gains as float (4,) arrays."""
    k, l = rs.validate_gains(np.float32(4.0), 8)
    assert type(k) is float and type(l) is float
    k, l = rs.validate_gains([4, 1, 0, 0], 8.0, side="right")
    assert isinstance(k, np.ndarray) and k.dtype == np.float64 and k.shape == (4,)
    assert type(l) is float
    with pytest.raises(InvalidValueError, match="side"):
        rs.validate_gains(4.0, 8.0, side="middle")


def test_validate_gains_unstable_quaternion_message():
    """Unstable quaternion gains raise with the condition and the offending eigenvalue."""
    with pytest.raises(InvalidGainError, match=r"Re s < 0.*Re s = 0\.9") as info:
        rs.validate_gains(np.array([4.0, 0, 0, 0]), np.array([8.0, 20.0, 0, 0]))
    assert "eigenvalue" in str(info.value)
    # a negative real part of k alone is unstable too
    with pytest.raises(InvalidGainError):
        rs.validate_gains(np.array([-1.0, 0.0, 0.0, 0.0]), 8.0, side="right")


def test_validate_gains_agrees_with_reference_spectrum():
    """Random quaternion gains are accepted iff the reference spectrum is stable.

    Stable: every eigenvalue of the reference 8×8 matrix (scipy) has Re s < 0, for both
    sides; both sides have the same spectrum.
    """
    rng = np.random.default_rng(71)
    accepted = rejected = 0
    for _ in range(150):
        k = np.concatenate(([rng.uniform(0.2, 5.0)], rng.normal(scale=2.0, size=3)))
        l = np.concatenate(([rng.uniform(0.2, 10.0)], rng.normal(scale=4.0, size=3)))
        ev = {s: sla.eigvals(ref_matrix(k, l, s)) for s in ("left", "right")}
        gap = np.abs(ev["left"][:, None] - ev["right"][None, :]).min(axis=1)
        assert gap.max() < 1e-7
        worst = ev["left"].real.max()
        if abs(worst) < 1e-6:
            continue
        for side in ("left", "right"):
            if worst < 0:
                rs.validate_gains(k, l, side=side)
                accepted += 1
            else:
                with pytest.raises(InvalidGainError):
                    rs.validate_gains(k, l, side=side)
                rejected += 1
    assert accepted > 20 and rejected > 20


def test_state_matrix_matches_reference():
    """state_matrix equals the matrix built from the reference ODE of (2.2)/(2.3)."""
    for side in ("left", "right"):
        np.testing.assert_allclose(
            rs.state_matrix(K_Q, L_Q, side), ref_matrix(K_Q, L_Q, side), atol=0
        )
        np.testing.assert_allclose(
            rs.state_matrix(3.0, L_Q, side), ref_matrix(3.0, L_Q, side), atol=0
        )


@pytest.mark.parametrize(
    ("kwargs", "exc"),
    [
        (dict(t=-0.1), InvalidTimeError),
        (dict(t=[0.0, np.nan]), InvalidTimeError),
        (dict(t=np.zeros((2, 2))), ShapeError),
        (dict(mu0=np.ones(3)), InvalidQuaternionError),
        (dict(dmu0=np.ones((2, 4))), ShapeError),
        (dict(side="up"), InvalidValueError),
        (dict(k=np.array([-1.0, 0, 0, 0])), InvalidGainError),
    ],
)
def test_error_response_rejects(kwargs, exc):
    """Negative/NaN/2-D times, bad μ0/μ0' shapes, bad side and unstable gains raise."""
    args = dict(mu0=ONE, dmu0=np.zeros(4), k=4.0, l=8.0, t=1.0, side="left")
    args.update(kwargs)
    with pytest.raises(exc):
        rs.error_response(
            args["mu0"], args["dmu0"], args["k"], args["l"], args["t"], side=args["side"]
        )


@pytest.mark.parametrize(
    ("func", "args"),
    [
        (rs.settling_time, (1e-30, 8.0)),
        (rs.settling_time, (4.0, 1e100)),
        (rs.settling_time, (1e160, 8.0)),
        (rs.gains_from_settling_time, (2.0, 1e-30)),
        (rs.gains_from_settling_time, (2.0, 1e10)),
    ],
)
def test_settling_time_rejects_extreme_damping_quickly(func, args):
    """Damping ratios outside [1e-9, 1e9] raise InvalidGainError naming the range (no hang)."""
    with pytest.raises(InvalidGainError, match=r"1e-09 <= zeta <= 1e\+09"):
        func(*args)


@pytest.mark.parametrize("zeta", [1e-9, 1e9])
def test_settling_time_at_damping_range_ends(zeta):
    """At both ends of the accepted ζ range the inverse is still exact."""
    k, l = rs.gains_from_settling_time(2.0, zeta)
    assert rs.settling_time(k, l) == pytest.approx(2.0, rel=1e-6)


def test_gain_helpers_reject_overflowing_gains():
    """Gains that overflow float64 raise InvalidGainError instead of returning inf."""
    with pytest.raises(InvalidGainError, match="omega_n"):
        rs.gains_from_frequency(1e200, 1.0)
    with pytest.raises(InvalidGainError):
        rs.gains_from_settling_time(1e-300, 1.0)
    _, zeta = rs.natural_frequency_damping(1.0, 1e308)
    assert zeta > 0.0


@pytest.mark.parametrize("k", [1e154, 1e160, 1e300])
def test_error_response_huge_damping_is_finite_and_correct(k):
    """Huge k (overflowing (ω_n − a)(ω_n + a)) follows the slow root e^{−(l/k) t}, no NaN."""
    l = 8.0
    t = np.array([0.0, 1.0, 0.1 * k, k])
    r = rs.error_response([0.0, 1.0, 0.0, 0.0], np.zeros(4), k, l, t)
    assert np.isfinite(r.mu).all() and np.isfinite(r.dmu).all()
    np.testing.assert_allclose(r.mu[:, 1], np.exp(-(l / k) * t), rtol=1e-9, atol=1e-300)


def test_error_response_huge_stiffness_is_finite():
    """Huge l (under-damped, overflowing ω_d²) still gives |μ − 1| <= |μ0 − 1|."""
    r = rs.error_response([0.0, 1.0, 0.0, 0.0], np.zeros(4), 4.0, 1e300, [0.0, 1e-3, 1.0])
    assert np.isfinite(r.mu).all()
    assert np.all(np.linalg.norm(r.mu - ONE, axis=-1) <= np.sqrt(2.0) + 1e-12)


def test_a_pose_error_is_pointed_to_its_own_closed_form():
    """error_response of an (8,) pose error names the pose closed form instead of a bare shape
    complaint, and that closed form takes the same M0."""
    import manipquat as mq
    from manipquat.exceptions import ShapeError
    from manipquat.paper.pose import pose_error_response

    m0 = np.array([0.9, 0.3, 0.3, 0.1, 0.0, 0.02, -0.01, 0.03])
    m0[:4] /= np.linalg.norm(m0[:4])
    m0[4:] -= (m0[4:] @ m0[:4]) * m0[:4]
    with pytest.raises(ShapeError, match="pose_error_response"):
        mq.error_response(m0, np.zeros(8), 4.0, 8.0, [0.0, 1.0])
    r = pose_error_response(m0, np.zeros(8), (4.0, 0.0), (8.0, 0.0), [0.0, 1.0])
    assert np.allclose(r.M[0], m0)
