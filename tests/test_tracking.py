"""Tests of manipquat.paper.tracking: error quaternions, rate errors and error equations.

Error quaternions (1.3), (1.4), rate errors (1.9), (1.10) and the error equations
(1.13)-(1.22), checked by finite differences along simulated motions.

The reference motions are integrated with scipy's DOP853 (rtol 1e-12) from given smooth
angular velocities, with a NON-unit λ (ω0 ≠ 0), and the Hamilton product used to build
the references is written out here independently of manipquat.quaternion.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from manipquat.exceptions import InvalidQuaternionError, InvalidValueError, ManipQuatError
from manipquat.paper import tracking as tr

# ---------------------------------------------------------------------------
# Independent reference algebra
# ---------------------------------------------------------------------------


def qmul(p, q):
    """Hamilton product from p∘q = p0q0 − p·q + p0 q + q0 p + p × q."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    p0, pv = p[..., :1], p[..., 1:]
    q0, qv = q[..., :1], q[..., 1:]
    s = p0 * q0 - np.sum(pv * qv, axis=-1, keepdims=True)
    vec = p0 * qv + q0 * pv + np.cross(pv, qv)
    return np.concatenate((s, vec), axis=-1)


def qconj(q):
    return np.asarray(q, float) * np.array([1.0, -1.0, -1.0, -1.0])


def qinv(q):
    return qconj(q) / np.sum(np.asarray(q) ** 2, axis=-1, keepdims=True)


def pure(w):
    w = np.asarray(w, float)
    return np.concatenate((np.zeros((*w.shape[:-1], 1)), w), axis=-1)


# ---------------------------------------------------------------------------
# Smooth given rates and their exact derivatives
# ---------------------------------------------------------------------------


def omega0(t):
    return 0.3 * np.sin(0.9 * t) + 0.15


def eps0(t):
    return 0.27 * np.cos(0.9 * t)


def omega_v_body(t):
    t = np.asarray(t, float)
    return np.stack(
        (0.5 + 0.4 * np.cos(1.1 * t), -0.3 * np.sin(0.7 * t + 0.3), 0.8 * np.cos(0.5 * t) - 0.2),
        axis=-1,
    )


def eps_v_body(t):
    t = np.asarray(t, float)
    return np.stack(
        (-0.44 * np.sin(1.1 * t), -0.21 * np.cos(0.7 * t + 0.3), -0.4 * np.sin(0.5 * t)), axis=-1
    )


def omega_prog_z(t):
    t = np.asarray(t, float)
    return np.stack((0.2 * np.cos(1.3 * t), 0.6 + 0.1 * t, -0.4 * np.sin(0.8 * t)), axis=-1)


def eps_prog_z(t):
    t = np.asarray(t, float)
    return np.stack((-0.26 * np.sin(1.3 * t), 0.1 + 0.0 * t, -0.32 * np.cos(0.8 * t)), axis=-1)


def omega_body_q(t):
    """ω_X = ω0 + ω_vX as a quaternion."""
    return np.concatenate((np.asarray(omega0(t))[..., None], omega_v_body(t)), axis=-1)


def eps_body_q(t):
    """ε_X = ω0' + ε_vX."""
    return np.concatenate((np.asarray(eps0(t))[..., None], eps_v_body(t)), axis=-1)


T_END = 5.0
H1 = 1e-3  # step of the 4th-order first-derivative stencil
H2 = 1e-2  # step of the 4th-order second-derivative stencil
TS = np.linspace(0.6, 4.4, 9)


def build_motion():
    """Dense outputs of 2λ' = λ∘ω_X(t) (λ(0) of length 1.3) and 2λ°' = λ°∘ω°_Z(t)."""
    rng = np.random.default_rng(20240611)
    lam0 = rng.normal(size=4)
    lam0 *= 1.3 / np.linalg.norm(lam0)
    lp0 = rng.normal(size=4)
    lp0 /= np.linalg.norm(lp0)

    def rhs_lam(t, y):
        return 0.5 * qmul(y, omega_body_q(t))

    def rhs_prog(t, y):
        return 0.5 * qmul(y, pure(omega_prog_z(t)))

    kw = dict(method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
    sol_l = solve_ivp(rhs_lam, (0.0, T_END), lam0, **kw)
    sol_p = solve_ivp(rhs_prog, (0.0, T_END), lp0, **kw)
    assert sol_l.success and sol_p.success

    def lam(t):
        return np.moveaxis(sol_l.sol(np.asarray(t, float)), 0, -1)

    def lam_prog(t):
        return np.moveaxis(sol_p.sol(np.asarray(t, float)), 0, -1)

    return lam, lam_prog


@pytest.fixture(scope="module")
def motion():
    """The reference motion of :func:`build_motion`, integrated once per module."""
    return build_motion()


def state(motion, t):
    """All actual and program quantities at times t, built with the reference algebra."""
    lam_f, lp_f = motion
    lam = lam_f(t)
    lp = lp_f(t)
    w_x = omega_body_q(t)
    e_x = eps_body_q(t)
    w_xi = qmul(qmul(lam, w_x), qinv(lam))
    e_xi = qmul(qmul(lam, e_x), qinv(lam))
    wp_z = omega_prog_z(t)
    ep_z = eps_prog_z(t)
    wp_xi = qmul(qmul(lp, pure(wp_z)), qconj(lp))[..., 1:]
    ep_xi = qmul(qmul(lp, pure(ep_z)), qconj(lp))[..., 1:]
    return dict(
        lam=lam, lp=lp, w_x=w_x, e_x=e_x, w_xi=w_xi, e_xi=e_xi,
        wp_z=wp_z, ep_z=ep_z, wp_xi=wp_xi, ep_xi=ep_xi,
    )  # fmt: skip


def d1(fun, t, h=H1):
    """4th-order central first derivative of fun at t."""
    return (-fun(t + 2 * h) + 8 * fun(t + h) - 8 * fun(t - h) + fun(t - 2 * h)) / (12 * h)


def d2(fun, t, h=H2):
    """4th-order central second derivative of fun at t."""
    return (-fun(t + 2 * h) + 16 * fun(t + h) - 30 * fun(t) + 16 * fun(t - h) - fun(t - 2 * h)) / (
        12 * h * h
    )


def assert_rel(got, ref, rtol):
    scale = np.abs(ref).max()
    err = np.abs(got - ref).max()
    assert err <= rtol * scale, f"max deviation {err:.3g} > {rtol:g} * {scale:.3g}"


def mu_of(motion):
    return lambda t: qmul(motion[0](t), qconj(motion[1](t)))


def mu_body_of(motion):
    return lambda t: qmul(qconj(motion[1](t)), motion[0](t))


# ---------------------------------------------------------------------------
# Definitions
# ---------------------------------------------------------------------------


def test_motion_has_non_unit_lambda(motion):
    """The reference motion has a non-unit λ: |λ| varies, and |λ|' = ω0 |λ| / 2 (§0)."""
    lam = motion[0]
    n = lambda t: np.linalg.norm(lam(t), axis=-1)  # noqa: E731
    assert np.ptp(n(TS)) > 0.1
    assert_rel(d1(n, TS), 0.5 * omega0(TS) * n(TS), 1e-9)


def test_error_quaternions_definitions(motion):
    """(1.3) μ = λ∘λ̄°, (1.4) μ* = λ̄°∘λ, |μ| = |μ*| = |λ|, and μ = λ°∘μ*∘λ̄°."""
    s = state(motion, TS)
    m = tr.mu(s["lam"], s["lp"])
    mb = tr.mu_body(s["lam"], s["lp"])
    np.testing.assert_allclose(m, qmul(s["lam"], qconj(s["lp"])), atol=1e-15)
    np.testing.assert_allclose(mb, qmul(qconj(s["lp"]), s["lam"]), atol=1e-15)
    nl = np.linalg.norm(s["lam"], axis=-1)
    np.testing.assert_allclose(np.linalg.norm(m, axis=-1), nl, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(mb, axis=-1), nl, rtol=1e-12)
    np.testing.assert_allclose(m, qmul(qmul(s["lp"], mb), qconj(s["lp"])), atol=1e-12)


def test_rate_errors_definitions(motion):
    """Rate and acceleration errors match their definitions.

    (1.9) δω_X = ω_X − ω°_Z componentwise (scalar part ω0), (1.10) Δω_ξ = ω_ξ − ω°_ξ,
    δω_ξ = λ∘δω_X∘λ⁻¹ (1.17), Δω_X = λ⁻¹∘Δω_ξ∘λ = ω_X − μ*⁻¹∘ω°_Z∘μ* (1.18).
    """
    s = state(motion, TS)
    lam = s["lam"]
    dw_x = tr.delta_omega_body(s["w_x"], s["wp_z"])
    np.testing.assert_allclose(dw_x[:, 0], omega0(TS), atol=1e-15)
    np.testing.assert_allclose(dw_x[:, 1:], omega_v_body(TS) - s["wp_z"], atol=1e-15)
    dW_xi = tr.delta_omega_inertial_cap(s["w_xi"], s["wp_xi"])
    np.testing.assert_allclose(dW_xi, s["w_xi"] - pure(s["wp_xi"]), atol=1e-15)
    dw_xi = tr.delta_omega_inertial(s["w_xi"], lam, s["wp_z"])
    np.testing.assert_allclose(dw_xi, qmul(qmul(lam, dw_x), qinv(lam)), atol=1e-13)
    dW_x = tr.delta_omega_body_cap(s["w_x"], lam, s["wp_xi"])
    np.testing.assert_allclose(dW_x, qmul(qmul(qinv(lam), dW_xi), lam), atol=1e-13)
    mb = qmul(qconj(s["lp"]), lam)
    printed = s["w_x"] - qmul(qmul(qinv(mb), pure(s["wp_z"])), mb)
    np.testing.assert_allclose(dW_x, printed, atol=1e-12)
    # Remark 1: δω_vX is not the body projection of Δω_v.
    assert np.abs(dw_x - dW_x).max() > 0.1
    # the acceleration counterparts
    np.testing.assert_allclose(
        tr.delta_eps_body(s["e_x"], s["ep_z"]), s["e_x"] - pure(s["ep_z"]), atol=1e-15
    )
    np.testing.assert_allclose(
        tr.delta_eps_inertial_cap(s["e_xi"], s["ep_xi"]), s["e_xi"] - pure(s["ep_xi"]), atol=1e-15
    )
    de_x = s["e_x"] - pure(s["ep_z"])
    np.testing.assert_allclose(
        tr.delta_eps_inertial(s["e_xi"], lam, s["ep_z"]),
        qmul(qmul(lam, de_x), qinv(lam)),
        atol=1e-13,
    )
    dE_xi = s["e_xi"] - pure(s["ep_xi"])
    np.testing.assert_allclose(
        tr.delta_eps_body_cap(s["e_x"], lam, s["ep_xi"]),
        qmul(qmul(qinv(lam), dE_xi), lam),
        atol=1e-13,
    )


def test_frame_maps(motion):
    """body_to_inertial is λ∘q∘λ⁻¹ and inertial_to_body its inverse, for non-unit λ."""
    s = state(motion, TS)
    w_xi = tr.body_to_inertial(s["lam"], s["w_x"])
    np.testing.assert_allclose(w_xi, s["w_xi"], atol=1e-14)
    np.testing.assert_allclose(tr.inertial_to_body(s["lam"], w_xi), s["w_x"], atol=1e-14)
    np.testing.assert_allclose(
        tr.body_to_inertial(s["lp"], s["wp_z"])[..., 1:], s["wp_xi"], atol=1e-14
    )


# ---------------------------------------------------------------------------
# Normal forms (1.13)-(1.18) against finite differences
# ---------------------------------------------------------------------------


def test_1_13_mu_dot(motion):
    """(1.13): 2μ' = λ∘δω_X∘λ̄° equals the FD μ' along the motion, and δω_X' = δε_X."""
    s = state(motion, TS)
    dw = tr.delta_omega_body(s["w_x"], s["wp_z"])
    assert_rel(tr.mu_dot(s["lam"], s["lp"], dw), d1(mu_of(motion), TS), 1e-9)
    fd = d1(lambda t: tr.delta_omega_body(omega_body_q(t), omega_prog_z(t)), TS)
    assert_rel(tr.delta_eps_body(s["e_x"], s["ep_z"]), fd, 1e-9)


def test_1_13_fails_with_rotated_program_rate(motion):
    """The FD check has power: rotating ω°_Z into the body axes (§6.1) breaks (1.13)."""
    s = state(motion, TS)
    wp_x = qmul(qmul(qinv(s["lam"]), pure(s["wp_xi"])), s["lam"])
    wrong = tr.mu_dot(s["lam"], s["lp"], s["w_x"] - wp_x)
    fd = d1(mu_of(motion), TS)
    assert np.abs(wrong - fd).max() > 1e-2 * np.abs(fd).max()


def test_1_14_mu_body_dot_from_body_rate(motion):
    """(1.14): 2μ*' = μ*∘δω_X + μ*∘ω°_Z − ω°_Z∘μ* equals the FD of μ*."""
    s = state(motion, TS)
    mb = tr.mu_body(s["lam"], s["lp"])
    dw = tr.delta_omega_body(s["w_x"], s["wp_z"])
    got = tr.mu_body_dot_from_body_rate(mb, dw, s["wp_z"])
    assert_rel(got, d1(mu_body_of(motion), TS), 1e-9)


def test_1_15_mu_body_dot(motion):
    """(1.15): 2μ*' = λ̄°∘Δω_ξ∘λ equals the FD of μ*, and Δω_ξ' = Δε_ξ."""
    s = state(motion, TS)
    dW = tr.delta_omega_inertial_cap(s["w_xi"], s["wp_xi"])
    assert_rel(tr.mu_body_dot(s["lam"], s["lp"], dW), d1(mu_body_of(motion), TS), 1e-9)

    def dW_of(t):
        q = state(motion, t)
        return tr.delta_omega_inertial_cap(q["w_xi"], q["wp_xi"])

    assert_rel(tr.delta_eps_inertial_cap(s["e_xi"], s["ep_xi"]), d1(dW_of, TS), 1e-9)


def test_1_16_mu_dot_from_inertial_rate(motion):
    """(1.16): 2μ' = Δω_ξ∘μ + ω°_ξ∘μ − μ∘ω°_ξ equals the FD of μ."""
    s = state(motion, TS)
    m = tr.mu(s["lam"], s["lp"])
    dW = tr.delta_omega_inertial_cap(s["w_xi"], s["wp_xi"])
    got = tr.mu_dot_from_inertial_rate(m, dW, s["wp_xi"])
    assert_rel(got, d1(mu_of(motion), TS), 1e-9)


def test_1_17(motion):
    """(1.17), corrected, holds along the motion; the OCR product form does not.

    δω_ξ' = ½(ω_ξ∘δω_ξ − δω_ξ∘ω_ξ) + δε_ξ and 2μ' = δω_ξ∘μ, both against FDs; the OCR
    form ½(ω_ξ∘δω_ξ∘δω_ξ∘ω_ξ) + δε_ξ is far off.
    """
    s = state(motion, TS)
    m = tr.mu(s["lam"], s["lp"])
    dw = tr.delta_omega_inertial(s["w_xi"], s["lam"], s["wp_z"])
    assert_rel(tr.mu_dot_left(m, dw), d1(mu_of(motion), TS), 1e-9)

    def dw_of(t):
        q = state(motion, t)
        return tr.delta_omega_inertial(q["w_xi"], q["lam"], q["wp_z"])

    de = tr.delta_eps_inertial(s["e_xi"], s["lam"], s["ep_z"])
    fd = d1(dw_of, TS)
    assert_rel(tr.delta_omega_inertial_dot(s["w_xi"], dw, de), fd, 1e-9)
    ocr = 0.5 * qmul(qmul(qmul(s["w_xi"], dw), dw), s["w_xi"]) + de
    assert np.abs(ocr - fd).max() > 1e-2 * np.abs(fd).max()


def test_1_18(motion):
    """(1.18): Δω_X' = ½(Δω_X∘ω_X − ω_X∘Δω_X) + Δε_X and 2μ*' = μ*∘Δω_X, against FDs."""
    s = state(motion, TS)
    mb = tr.mu_body(s["lam"], s["lp"])
    dW = tr.delta_omega_body_cap(s["w_x"], s["lam"], s["wp_xi"])
    assert_rel(tr.mu_body_dot_right(mb, dW), d1(mu_body_of(motion), TS), 1e-9)

    def dW_of(t):
        q = state(motion, t)
        return tr.delta_omega_body_cap(q["w_x"], q["lam"], q["wp_xi"])

    dE = tr.delta_eps_body_cap(s["e_x"], s["lam"], s["ep_xi"])
    assert_rel(tr.delta_omega_body_cap_dot(s["w_x"], dW, dE), d1(dW_of, TS), 1e-9)


# ---------------------------------------------------------------------------
# Oscillatory forms (1.19)-(1.22) against second finite differences
# ---------------------------------------------------------------------------


def test_1_19_mu_ddot(motion):
    """(1.19): 2μ'' = λ∘[½(ω_X∘δω_X − δω_X∘ω°_Z) + δε_X]∘λ̄° equals the FD μ''."""
    s = state(motion, TS)
    dw = tr.delta_omega_body(s["w_x"], s["wp_z"])
    de = tr.delta_eps_body(s["e_x"], s["ep_z"])
    got = tr.mu_ddot(s["lam"], s["lp"], s["w_x"], dw, s["wp_z"], de)
    assert_rel(got, d2(mu_of(motion), TS), 3e-8)


def test_1_20_mu_body_ddot(motion):
    """(1.20): 2μ*'' = λ̄°∘[½(Δω_ξ∘ω_ξ − ω°_ξ∘Δω_ξ) + Δε_ξ]∘λ equals the FD (μ*)''."""
    s = state(motion, TS)
    dW = tr.delta_omega_inertial_cap(s["w_xi"], s["wp_xi"])
    dE = tr.delta_eps_inertial_cap(s["e_xi"], s["ep_xi"])
    got = tr.mu_body_ddot(s["lam"], s["lp"], s["w_xi"], dW, s["wp_xi"], dE)
    assert_rel(got, d2(mu_body_of(motion), TS), 3e-8)


def test_1_21_mu_ddot_left(motion):
    """(1.21): 2μ'' = [½(ω_ξ∘δω_ξ − δω_ξ∘(ω_ξ − δω_ξ)) + δε_ξ]∘μ equals the FD μ''."""
    s = state(motion, TS)
    m = tr.mu(s["lam"], s["lp"])
    dw = tr.delta_omega_inertial(s["w_xi"], s["lam"], s["wp_z"])
    de = tr.delta_eps_inertial(s["e_xi"], s["lam"], s["ep_z"])
    assert_rel(tr.mu_ddot_left(m, s["w_xi"], dw, de), d2(mu_of(motion), TS), 3e-8)


def test_1_22_mu_body_ddot_right(motion):
    """(1.22): 2μ*'' = μ*∘[½(Δω_X∘ω_X − ω°_X∘Δω_X) + Δε_X] equals the FD (μ*)''.

    Here ω°_X = λ⁻¹∘ω°_ξ∘λ, the program rate in the actual body axes.
    """
    s = state(motion, TS)
    mb = tr.mu_body(s["lam"], s["lp"])
    dW = tr.delta_omega_body_cap(s["w_x"], s["lam"], s["wp_xi"])
    dE = tr.delta_eps_body_cap(s["e_x"], s["lam"], s["ep_xi"])
    got = tr.mu_body_ddot_right(mb, s["w_x"], dW, dE)
    assert_rel(got, d2(mu_body_of(motion), TS), 3e-8)
    # ω°_X of (1.22) is the program rate in the actual body axes
    wp_x = tr.inertial_to_body(s["lam"], s["wp_xi"])
    np.testing.assert_allclose(s["w_x"] - dW, wp_x, atol=1e-13)


# ---------------------------------------------------------------------------
# Broadcasting and input checks
# ---------------------------------------------------------------------------


def test_broadcasting_matches_loop():
    """Stacks broadcast row by row, and a 3-vector rate means the pure quaternion 0 + v."""
    rng = np.random.default_rng(7)
    lam = rng.normal(size=(6, 4))
    lp = rng.normal(size=4)
    lp /= np.linalg.norm(lp)
    dw = rng.normal(size=(6, 4))
    stacked = tr.mu_dot(lam, lp, dw)
    for i in range(6):
        np.testing.assert_allclose(stacked[i], tr.mu_dot(lam[i], lp, dw[i]), atol=1e-15)
    w = rng.normal(size=(6, 3))
    np.testing.assert_array_equal(
        tr.delta_omega_body(w, w[0]), tr.delta_omega_body(pure(w), pure(w[0]))
    )
    assert tr.mu_ddot(lam, lp, dw, dw, w[0], dw).shape == (6, 4)
    assert tr.mu(lam[:, None, :], lam[None, :, :]).shape == (6, 6, 4)


@pytest.mark.parametrize(
    ("call", "exc"),
    [
        (lambda: tr.mu(np.ones(3), np.ones(4)), InvalidQuaternionError),
        (lambda: tr.mu_body(np.ones(4), [1.0, np.nan, 0.0, 0.0]), InvalidQuaternionError),
        (lambda: tr.delta_omega_body(np.ones(5), np.ones(3)), ManipQuatError),
        (lambda: tr.delta_omega_body(np.ones(4), [0.0, np.inf, 0.0]), InvalidValueError),
        (lambda: tr.body_to_inertial(np.zeros(4), np.ones(3)), InvalidQuaternionError),
        (lambda: tr.delta_omega_inertial(np.ones(4), np.zeros(4), np.ones(3)), ManipQuatError),
        (lambda: tr.mu_dot(np.ones(4), np.ones(4), np.ones(2)), ManipQuatError),
    ],
)
def test_bad_input_raises(call, exc):
    """Bad shapes, non-finite values, zero λ (where λ⁻¹ is needed) raise ManipQuatError."""
    with pytest.raises(exc):
        call()


def test_error_message_names_argument():
    """The message names the argument and the accepted shapes."""
    with pytest.raises(ManipQuatError, match=r"omega_prog_body.*\(\.\.\., 3\)"):
        tr.delta_omega_body(np.ones(4), np.ones(2))
