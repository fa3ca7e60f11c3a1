"""Error quaternions and the error equations (1.3)-(1.22) of Chelnokov (1994).

All functions are pure numpy, broadcast over leading dimensions and take
quaternions as ``(..., 4)`` arrays, scalar first (w, x, y, z), Hamilton
product. See ``docs/equations.md`` for the
conventions; the notation maps to code names as follows.

=================  ==========================================  ===============================
paper              meaning                                      code
=================  ==========================================  ===============================
λ                  actual orientation of X in ξ (not unit)      ``lam``
λ°                 program orientation of Z in ξ (unit)         ``lam_prog``
μ = λ∘λ̄°           orientation error, components in ξ (1.3)     :func:`mu`
μ* = λ̄°∘λ          orientation error, components in X (1.4)     :func:`mu_body`
ω_X, ω_ξ           actual rate ω0 + ω_v, body / inertial axes   ``omega_body``, ``omega_inertial``
ω°_Z, ω°_ξ         program rate, program / inertial axes        ``omega_prog_body``,
                                                                ``omega_prog_inertial``
δω_X = ω_X − ω°_Z  body rate error (1.9)                        :func:`delta_omega_body`
Δω_ξ = ω_ξ − ω°_ξ  inertial rate error (1.10)                   :func:`delta_omega_inertial_cap`
δω_ξ = λ∘δω_X∘λ⁻¹  δω_X mapped on ξ (1.17)                      :func:`delta_omega_inertial`
Δω_X = λ⁻¹∘Δω_ξ∘λ  Δω_ξ mapped on X (1.18)                      :func:`delta_omega_body_cap`
=================  ==========================================  ===============================

Naming rule: the paper's small delta (δ, the error built from body
projections, (1.9)) is ``delta_*``; its capital Delta (Δ, the error built
from inertial projections, (1.10)) is ``delta_*_cap``. The suffix
``_body``/``_inertial`` names the axes the components refer to. The same
rule names the acceleration errors (``delta_eps_body`` = δε_X, ...).

Angular-velocity and angular-acceleration arguments accept either a
quaternion ``(..., 4)`` (scalar part first: ω0 or ε0 = ω0' for the actual
rates) or a 3-vector ``(..., 3)``, which is taken as the pure quaternion
``0 + v``. Program rates ω°, ε° are pure vectors. δω_X is a component-wise
difference of projections on two different frames, X and Z (Remark 1): that
is intended, do not rotate ω°_Z into X. λ° is assumed to be a unit
quaternion (it is not checked); λ may have any non-zero length.

The derivative functions are named after what they return: ``mu_dot`` is μ',
``mu_body_dot`` is (μ*)', ``mu_ddot`` is μ'', ``mu_body_ddot`` is (μ*)''. The
suffix says which rate error drives the form when more than one exists.
"""

from __future__ import annotations

from typing import Any

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import ShapeError
from ..quaternion import _conj, _inv, _mul, _pure

__all__ = [
    "body_to_inertial",
    "delta_eps_body",
    "delta_eps_body_cap",
    "delta_eps_inertial",
    "delta_eps_inertial_cap",
    "delta_omega_body",
    "delta_omega_body_cap",
    "delta_omega_body_cap_dot",
    "delta_omega_inertial",
    "delta_omega_inertial_cap",
    "delta_omega_inertial_dot",
    "inertial_to_body",
    "mu",
    "mu_body",
    "mu_body_ddot",
    "mu_body_ddot_right",
    "mu_body_dot",
    "mu_body_dot_from_body_rate",
    "mu_body_dot_right",
    "mu_ddot",
    "mu_ddot_left",
    "mu_dot",
    "mu_dot_from_inertial_rate",
    "mu_dot_left",
]


# ---------------------------------------------------------------------------
# Input helpers (internal)
# ---------------------------------------------------------------------------


def _rate(x: Any, name: str) -> FloatArray:
    """A rate quaternion (..., 4); a (..., 3) vector becomes the pure quaternion 0 + v."""
    a = v.finite_array(x, name)
    if a.ndim < 1 or a.shape[-1] not in (3, 4):
        raise ShapeError(
            name, "a rate quaternion (..., 4) (scalar first) or a 3-vector (..., 3)", a.shape
        )
    return _pure(a) if a.shape[-1] == 3 else a


def _q(x: Any, name: str, nonzero: bool = False) -> FloatArray:
    return v.quat(x, name, nonzero=nonzero)


def _sandwich(p: FloatArray, q: FloatArray, p_inv: FloatArray) -> FloatArray:
    return _mul(_mul(p, q), p_inv)


# ---------------------------------------------------------------------------
# Frame maps and error quaternions
# ---------------------------------------------------------------------------


def body_to_inertial(lam: Any, q_body: Any) -> FloatArray:
    """Map a rate quaternion from body axes X to inertial axes ξ: λ∘q_X∘λ⁻¹.

    Gives ω_ξ = λ∘ω_X∘λ⁻¹ and ε_ξ = λ∘ε_X∘λ⁻¹ (the scalar part is unchanged).
    With ``lam = lam_prog`` it maps program-frame projections to inertial ones,
    ω°_ξ = λ°∘ω°_Z∘λ̄° and ε°_ξ = λ°∘ε°_Z∘λ̄°.

    Args:
        lam: orientation λ of the frame, (..., 4), non-zero.
        q_body: quaternion or 3-vector (..., 4|3) with projections on that frame.

    Returns:
        The quaternion with projections on ξ, (..., 4).
    """
    a = _q(lam, "lam", nonzero=True)
    return _sandwich(a, _rate(q_body, "q_body"), _inv(a))


def inertial_to_body(lam: Any, q_inertial: Any) -> FloatArray:
    """Map a rate quaternion from inertial axes ξ to body axes X: λ⁻¹∘q_ξ∘λ.

    Gives for example ω°_X = λ⁻¹∘ω°_ξ∘λ of (1.22) and (2.9): the program rate
    projected on the ACTUAL body axes.

    Args:
        lam: orientation λ of the frame, (..., 4), non-zero.
        q_inertial: quaternion or 3-vector (..., 4|3) with projections on ξ.

    Returns:
        The quaternion with projections on the frame of λ, (..., 4).
    """
    a = _q(lam, "lam", nonzero=True)
    return _sandwich(_inv(a), _rate(q_inertial, "q_inertial"), a)


def mu(lam: Any, lam_prog: Any) -> FloatArray:
    """Orientation error μ = λ∘λ̄° (1.3), components in the inertial frame ξ.

    |μ| = |λ| for a unit λ°.

    Args:
        lam: actual orientation λ, (..., 4), any length.
        lam_prog: program orientation λ°, (..., 4), unit.

    Returns:
        μ, (..., 4).
    """
    return _mul(_q(lam, "lam"), _conj(_q(lam_prog, "lam_prog")))


def mu_body(lam: Any, lam_prog: Any) -> FloatArray:
    """Orientation error μ* = λ̄°∘λ (1.4), components in the body frame X.

    Args:
        lam: actual orientation λ, (..., 4), any length.
        lam_prog: program orientation λ°, (..., 4), unit.

    Returns:
        μ*, (..., 4).
    """
    return _mul(_conj(_q(lam_prog, "lam_prog")), _q(lam, "lam"))


def delta_omega_body(omega_body: Any, omega_prog_body: Any) -> FloatArray:
    """Body rate error δω_X = ω_X − ω°_Z (1.9), (1.11).

    δω_X = ω0 + (ω_vX − ω°_Z): the scalar part is the controller state ω0, the
    vector part a component-wise difference of projections on X and on the
    program frame Z, which is NOT the projection of a vector difference
    (Remark 1).

    Args:
        omega_body: ω_X = ω0 + ω_vX [rad/s], (..., 4), or ω_vX (..., 3) for ω0 = 0.
        omega_prog_body: ω°_Z, program rate projected on Z [rad/s], (..., 3).

    Returns:
        δω_X [rad/s], (..., 4).
    """
    return _rate(omega_body, "omega_body") - _rate(omega_prog_body, "omega_prog_body")


def delta_eps_body(eps_body: Any, eps_prog_body: Any) -> FloatArray:
    """Body acceleration error δε_X = ε_X − ε°_Z (1.9); ε_X = ω0' + ε_vX.

    Args:
        eps_body: ε_X [rad/s²], (..., 4), or ε_vX (..., 3) for ε0 = 0.
        eps_prog_body: ε°_Z = d/dt ω°_Z [rad/s²], (..., 3).

    Returns:
        δε_X [rad/s²], (..., 4).
    """
    return _rate(eps_body, "eps_body") - _rate(eps_prog_body, "eps_prog_body")


def delta_omega_inertial_cap(omega_inertial: Any, omega_prog_inertial: Any) -> FloatArray:
    """Inertial rate error Δω_ξ = ω_ξ − ω°_ξ (1.10), (1.12): a true vector difference.

    Args:
        omega_inertial: ω_ξ = ω0 + ω_vξ [rad/s], (..., 4), or ω_vξ (..., 3).
        omega_prog_inertial: ω°_ξ = λ°∘ω°_Z∘λ̄° [rad/s], (..., 3).

    Returns:
        Δω_ξ [rad/s], (..., 4).
    """
    return _rate(omega_inertial, "omega_inertial") - _rate(
        omega_prog_inertial, "omega_prog_inertial"
    )


def delta_eps_inertial_cap(eps_inertial: Any, eps_prog_inertial: Any) -> FloatArray:
    """Inertial acceleration error Δε_ξ = ε_ξ − ε°_ξ (1.10).

    Args:
        eps_inertial: ε_ξ = ω0' + ε_vξ [rad/s²], (..., 4), or ε_vξ (..., 3).
        eps_prog_inertial: ε°_ξ = λ°∘ε°_Z∘λ̄° [rad/s²], (..., 3).

    Returns:
        Δε_ξ [rad/s²], (..., 4).
    """
    return _rate(eps_inertial, "eps_inertial") - _rate(eps_prog_inertial, "eps_prog_inertial")


def delta_omega_inertial(omega_inertial: Any, lam: Any, omega_prog_body: Any) -> FloatArray:
    """δω_ξ = λ∘δω_X∘λ⁻¹ = ω_ξ − λ∘ω°_Z∘λ⁻¹, the body rate error mapped on ξ (1.17).

    Args:
        omega_inertial: ω_ξ = ω0 + ω_vξ [rad/s], (..., 4), or ω_vξ (..., 3).
        lam: actual orientation λ, (..., 4), non-zero.
        omega_prog_body: ω°_Z [rad/s], (..., 3).

    Returns:
        δω_ξ [rad/s], (..., 4).
    """
    a = _q(lam, "lam", nonzero=True)
    w_prog = _sandwich(a, _rate(omega_prog_body, "omega_prog_body"), _inv(a))
    return _rate(omega_inertial, "omega_inertial") - w_prog


def delta_eps_inertial(eps_inertial: Any, lam: Any, eps_prog_body: Any) -> FloatArray:
    """δε_ξ = λ∘δε_X∘λ⁻¹ = ε_ξ − λ∘ε°_Z∘λ⁻¹ (1.17).

    Args:
        eps_inertial: ε_ξ = λ∘ε_X∘λ⁻¹ [rad/s²], (..., 4), or ε_vξ (..., 3).
        lam: actual orientation λ, (..., 4), non-zero.
        eps_prog_body: ε°_Z [rad/s²], (..., 3).

    Returns:
        δε_ξ [rad/s²], (..., 4).
    """
    a = _q(lam, "lam", nonzero=True)
    e_prog = _sandwich(a, _rate(eps_prog_body, "eps_prog_body"), _inv(a))
    return _rate(eps_inertial, "eps_inertial") - e_prog


def delta_omega_body_cap(omega_body: Any, lam: Any, omega_prog_inertial: Any) -> FloatArray:
    """Δω_X = λ⁻¹∘Δω_ξ∘λ = ω_X − λ⁻¹∘ω°_ξ∘λ, the inertial rate error mapped on X (1.18).

    Equals ω_X − (μ*)⁻¹∘ω°_Z∘μ* as printed in (1.18) for a unit λ°.

    Args:
        omega_body: ω_X = ω0 + ω_vX [rad/s], (..., 4), or ω_vX (..., 3).
        lam: actual orientation λ, (..., 4), non-zero.
        omega_prog_inertial: ω°_ξ [rad/s], (..., 3).

    Returns:
        Δω_X [rad/s], (..., 4).
    """
    a = _q(lam, "lam", nonzero=True)
    w_prog = _sandwich(_inv(a), _rate(omega_prog_inertial, "omega_prog_inertial"), a)
    return _rate(omega_body, "omega_body") - w_prog


def delta_eps_body_cap(eps_body: Any, lam: Any, eps_prog_inertial: Any) -> FloatArray:
    """Δε_X = λ⁻¹∘Δε_ξ∘λ = ε_X − λ⁻¹∘ε°_ξ∘λ (1.18).

    Args:
        eps_body: ε_X [rad/s²], (..., 4), or ε_vX (..., 3).
        lam: actual orientation λ, (..., 4), non-zero.
        eps_prog_inertial: ε°_ξ [rad/s²], (..., 3).

    Returns:
        Δε_X [rad/s²], (..., 4).
    """
    a = _q(lam, "lam", nonzero=True)
    e_prog = _sandwich(_inv(a), _rate(eps_prog_inertial, "eps_prog_inertial"), a)
    return _rate(eps_body, "eps_body") - e_prog


# ---------------------------------------------------------------------------
# Normal forms (1.13)-(1.18): first derivatives of the error quaternions
# ---------------------------------------------------------------------------


def mu_dot(lam: Any, lam_prog: Any, delta_omega_body: Any) -> FloatArray:
    """μ' from the normal form (1.13): 2μ' = λ∘δω_X∘λ̄°.

    The companion equation of (1.13) is δω_X' = δε_X.

    Args:
        lam: actual orientation λ, (..., 4).
        lam_prog: program orientation λ°, (..., 4).
        delta_omega_body: δω_X = ω_X − ω°_Z [rad/s], (..., 4) (see :func:`delta_omega_body`).

    Returns:
        μ' [1/s], (..., 4).
    """
    a = _q(lam, "lam")
    b = _conj(_q(lam_prog, "lam_prog"))
    return 0.5 * _mul(_mul(a, _rate(delta_omega_body, "delta_omega_body")), b)


def mu_body_dot_from_body_rate(
    mu_body: Any, delta_omega_body: Any, omega_prog_body: Any
) -> FloatArray:
    """(μ*)' from the normal form (1.14): 2μ*' = μ*∘δω_X + μ*∘ω°_Z − ω°_Z∘μ*.

    All quaternions have components in one basis (X, equivalently Z).

    Args:
        mu_body: μ* = λ̄°∘λ, (..., 4).
        delta_omega_body: δω_X [rad/s], (..., 4).
        omega_prog_body: ω°_Z [rad/s], (..., 3).

    Returns:
        (μ*)' [1/s], (..., 4).
    """
    m = _q(mu_body, "mu_body")
    dw = _rate(delta_omega_body, "delta_omega_body")
    wp = _rate(omega_prog_body, "omega_prog_body")
    return 0.5 * (_mul(m, dw) + _mul(m, wp) - _mul(wp, m))


def mu_body_dot(lam: Any, lam_prog: Any, delta_omega_inertial_cap: Any) -> FloatArray:
    """(μ*)' from the normal form (1.15): 2μ*' = λ̄°∘Δω_ξ∘λ.

    The companion equation of (1.15) is Δω_ξ' = Δε_ξ.

    Args:
        lam: actual orientation λ, (..., 4).
        lam_prog: program orientation λ°, (..., 4), unit.
        delta_omega_inertial_cap: Δω_ξ = ω_ξ − ω°_ξ [rad/s], (..., 4).

    Returns:
        (μ*)' [1/s], (..., 4).
    """
    a = _q(lam, "lam")
    b = _conj(_q(lam_prog, "lam_prog"))
    return 0.5 * _mul(_mul(b, _rate(delta_omega_inertial_cap, "delta_omega_inertial_cap")), a)


def mu_dot_from_inertial_rate(
    mu: Any, delta_omega_inertial_cap: Any, omega_prog_inertial: Any
) -> FloatArray:
    """μ' from the normal form (1.16): 2μ' = Δω_ξ∘μ + ω°_ξ∘μ − μ∘ω°_ξ.

    All quaternions have components in one basis (ξ).

    Args:
        mu: μ = λ∘λ̄°, (..., 4).
        delta_omega_inertial_cap: Δω_ξ [rad/s], (..., 4).
        omega_prog_inertial: ω°_ξ [rad/s], (..., 3).

    Returns:
        μ' [1/s], (..., 4).
    """
    m = _q(mu, "mu")
    dw = _rate(delta_omega_inertial_cap, "delta_omega_inertial_cap")
    wp = _rate(omega_prog_inertial, "omega_prog_inertial")
    return 0.5 * (_mul(dw, m) + _mul(wp, m) - _mul(m, wp))


def mu_dot_left(mu: Any, delta_omega_inertial: Any) -> FloatArray:
    """μ' from (1.17): 2μ' = δω_ξ∘μ, with δω_ξ = λ∘δω_X∘λ⁻¹.

    Args:
        mu: μ, (..., 4).
        delta_omega_inertial: δω_ξ [rad/s], (..., 4) (see :func:`delta_omega_inertial`).

    Returns:
        μ' [1/s], (..., 4).
    """
    return 0.5 * _mul(_rate(delta_omega_inertial, "delta_omega_inertial"), _q(mu, "mu"))


def delta_omega_inertial_dot(
    omega_inertial: Any, delta_omega_inertial: Any, delta_eps_inertial: Any
) -> FloatArray:
    """δω_ξ' from (1.17), corrected sign: δω_ξ' = ½(ω_ξ∘δω_ξ − δω_ξ∘ω_ξ) + δε_ξ.

    Args:
        omega_inertial: ω_ξ [rad/s], (..., 4).
        delta_omega_inertial: δω_ξ [rad/s], (..., 4).
        delta_eps_inertial: δε_ξ = λ∘δε_X∘λ⁻¹ [rad/s²], (..., 4).

    Returns:
        δω_ξ' [rad/s²], (..., 4).
    """
    w = _rate(omega_inertial, "omega_inertial")
    dw = _rate(delta_omega_inertial, "delta_omega_inertial")
    de = _rate(delta_eps_inertial, "delta_eps_inertial")
    return 0.5 * (_mul(w, dw) - _mul(dw, w)) + de


def mu_body_dot_right(mu_body: Any, delta_omega_body_cap: Any) -> FloatArray:
    """(μ*)' from (1.18): 2μ*' = μ*∘Δω_X, with Δω_X = λ⁻¹∘Δω_ξ∘λ.

    Args:
        mu_body: μ*, (..., 4).
        delta_omega_body_cap: Δω_X [rad/s], (..., 4) (see :func:`delta_omega_body_cap`).

    Returns:
        (μ*)' [1/s], (..., 4).
    """
    return 0.5 * _mul(_q(mu_body, "mu_body"), _rate(delta_omega_body_cap, "delta_omega_body_cap"))


def delta_omega_body_cap_dot(
    omega_body: Any, delta_omega_body_cap: Any, delta_eps_body_cap: Any
) -> FloatArray:
    """Δω_X' from (1.18): Δω_X' = ½(Δω_X∘ω_X − ω_X∘Δω_X) + Δε_X.

    Args:
        omega_body: ω_X [rad/s], (..., 4).
        delta_omega_body_cap: Δω_X [rad/s], (..., 4).
        delta_eps_body_cap: Δε_X = λ⁻¹∘Δε_ξ∘λ [rad/s²], (..., 4).

    Returns:
        Δω_X' [rad/s²], (..., 4).
    """
    w = _rate(omega_body, "omega_body")
    dw = _rate(delta_omega_body_cap, "delta_omega_body_cap")
    de = _rate(delta_eps_body_cap, "delta_eps_body_cap")
    return 0.5 * (_mul(dw, w) - _mul(w, dw)) + de


# ---------------------------------------------------------------------------
# Oscillatory forms (1.19)-(1.22): second derivatives
# ---------------------------------------------------------------------------


def mu_ddot(
    lam: Any,
    lam_prog: Any,
    omega_body: Any,
    delta_omega_body: Any,
    omega_prog_body: Any,
    delta_eps_body: Any,
) -> FloatArray:
    """μ'' from the oscillatory form (1.19).

    2μ'' = λ∘[½(ω_X∘δω_X − δω_X∘ω°_Z) + δε_X]∘λ̄°.

    Args:
        lam: actual orientation λ, (..., 4).
        lam_prog: program orientation λ°, (..., 4).
        omega_body: ω_X = ω0 + ω_vX [rad/s], (..., 4).
        delta_omega_body: δω_X [rad/s], (..., 4).
        omega_prog_body: ω°_Z [rad/s], (..., 3).
        delta_eps_body: δε_X = ε_X − ε°_Z [rad/s²], (..., 4).

    Returns:
        μ'' [1/s²], (..., 4).
    """
    a = _q(lam, "lam")
    b = _conj(_q(lam_prog, "lam_prog"))
    w = _rate(omega_body, "omega_body")
    dw = _rate(delta_omega_body, "delta_omega_body")
    wp = _rate(omega_prog_body, "omega_prog_body")
    de = _rate(delta_eps_body, "delta_eps_body")
    inner = 0.5 * (_mul(w, dw) - _mul(dw, wp)) + de
    return 0.5 * _mul(_mul(a, inner), b)


def mu_body_ddot(
    lam: Any,
    lam_prog: Any,
    omega_inertial: Any,
    delta_omega_inertial_cap: Any,
    omega_prog_inertial: Any,
    delta_eps_inertial_cap: Any,
) -> FloatArray:
    """(μ*)'' from the oscillatory form (1.20).

    2μ*'' = λ̄°∘[½(Δω_ξ∘ω_ξ − ω°_ξ∘Δω_ξ) + Δε_ξ]∘λ.

    Args:
        lam: actual orientation λ, (..., 4).
        lam_prog: program orientation λ°, (..., 4), unit.
        omega_inertial: ω_ξ = ω0 + ω_vξ [rad/s], (..., 4).
        delta_omega_inertial_cap: Δω_ξ [rad/s], (..., 4).
        omega_prog_inertial: ω°_ξ [rad/s], (..., 3).
        delta_eps_inertial_cap: Δε_ξ = ε_ξ − ε°_ξ [rad/s²], (..., 4).

    Returns:
        (μ*)'' [1/s²], (..., 4).
    """
    a = _q(lam, "lam")
    b = _conj(_q(lam_prog, "lam_prog"))
    w = _rate(omega_inertial, "omega_inertial")
    dw = _rate(delta_omega_inertial_cap, "delta_omega_inertial_cap")
    wp = _rate(omega_prog_inertial, "omega_prog_inertial")
    de = _rate(delta_eps_inertial_cap, "delta_eps_inertial_cap")
    inner = 0.5 * (_mul(dw, w) - _mul(wp, dw)) + de
    return 0.5 * _mul(_mul(b, inner), a)


def mu_ddot_left(
    mu: Any, omega_inertial: Any, delta_omega_inertial: Any, delta_eps_inertial: Any
) -> FloatArray:
    """μ'' from (1.21), all in inertial axes.

    2μ'' = [½(ω_ξ∘δω_ξ − δω_ξ∘(ω_ξ − δω_ξ)) + δε_ξ]∘μ.

    Args:
        mu: μ, (..., 4).
        omega_inertial: ω_ξ [rad/s], (..., 4).
        delta_omega_inertial: δω_ξ = λ∘δω_X∘λ⁻¹ [rad/s], (..., 4).
        delta_eps_inertial: δε_ξ = λ∘δε_X∘λ⁻¹ [rad/s²], (..., 4).

    Returns:
        μ'' [1/s²], (..., 4).
    """
    m = _q(mu, "mu")
    w = _rate(omega_inertial, "omega_inertial")
    dw = _rate(delta_omega_inertial, "delta_omega_inertial")
    de = _rate(delta_eps_inertial, "delta_eps_inertial")
    inner = 0.5 * (_mul(w, dw) - _mul(dw, w - dw)) + de
    return 0.5 * _mul(inner, m)


def mu_body_ddot_right(
    mu_body: Any, omega_body: Any, delta_omega_body_cap: Any, delta_eps_body_cap: Any
) -> FloatArray:
    """(μ*)'' from (1.22), all in body axes.

    2μ*'' = μ*∘[½(Δω_X∘ω_X − ω°_X∘Δω_X) + Δε_X], where ω°_X = λ⁻¹∘ω°_ξ∘λ equals
    ω_X − Δω_X and is formed that way here.

    Args:
        mu_body: μ*, (..., 4).
        omega_body: ω_X [rad/s], (..., 4).
        delta_omega_body_cap: Δω_X = λ⁻¹∘Δω_ξ∘λ [rad/s], (..., 4).
        delta_eps_body_cap: Δε_X = λ⁻¹∘Δε_ξ∘λ [rad/s²], (..., 4).

    Returns:
        (μ*)'' [1/s²], (..., 4).
    """
    m = _q(mu_body, "mu_body")
    w = _rate(omega_body, "omega_body")
    dw = _rate(delta_omega_body_cap, "delta_omega_body_cap")
    de = _rate(delta_eps_body_cap, "delta_eps_body_cap")
    inner = 0.5 * (_mul(dw, w) - _mul(w - dw, dw)) + de
    return 0.5 * _mul(m, inner)
