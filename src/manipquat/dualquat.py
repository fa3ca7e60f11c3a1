"""Dual numbers, dual quaternions (biquaternions) and screws on float arrays.

The dual unit s has s² = 0. Storage, all broadcasting over leading axes:

* a dual number ``a + s b`` is ``(..., 2)`` = [a, b];
* a dual quaternion ``Λ = λ + s λ_s`` is ``(..., 8)`` = [λ (w, x, y, z), λ_s (w, x, y, z)];
* a screw ``W = ω + s v`` (a dual 3-vector) is ``(..., 6)`` = [angular, linear]. Pinocchio's
  ``Motion`` and Jacobian rows are (linear, angular): the one conversion lives in
  :mod:`manipquat.robot`.

Products follow the quaternion algebra of :mod:`manipquat.quaternion` with dual coefficients:
``(a + s b) ∘ (c + s d) = a∘c + s (a∘d + b∘c)``. The conjugate :func:`conj` is the quaternion
conjugate of both parts (the one that gives the dual norm ``Λ∘Λ̄``). A pose (orientation λ of
the frame in the base, wxyz, and its origin r on base axes) is the unit dual quaternion

    Λ = λ + s ½ r∘λ,        r = 2 vect(λ_s ∘ λ⁻¹)

and composing placements is the product: Λ(oMa · aMb) = Λ(oMa) ∘ Λ(aMb). A non-unit Λ with
λ ≠ 0 factors uniquely as Λ = T ∘ Λ⁺ with the dual tensor T = |Λ| and a unit Λ⁺
(:func:`decompose`).

The underscore functions skip the checks (used on hot paths inside the package); the public
ones validate shapes and finiteness and raise :mod:`manipquat.exceptions` types.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _validate as v
from ._validate import FloatArray
from .exceptions import InvalidQuaternionError, ShapeError
from .quaternion import _conj, _cross1, _mul, _mul1, _norm2, _pure

__all__ = [
    "conj",
    "decompose",
    "dual_inv",
    "dual_mul",
    "dual_sqrt",
    "from_pose",
    "identity",
    "inv",
    "mul",
    "norm",
    "position",
    "position_body",
    "sandwich",
    "scal",
    "scale",
    "screw",
    "screw_cross",
    "screw_dot",
    "tensor",
    "to_pose",
    "vect",
]


# ---------------------------------------------------------------------------
# Dual numbers (..., 2)
# ---------------------------------------------------------------------------


def _dual_mul(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.stack((a[..., 0] * b[..., 0], a[..., 0] * b[..., 1] + a[..., 1] * b[..., 0]), -1)


def _dual_inv(a: FloatArray) -> FloatArray:
    r = 1.0 / a[..., 0]
    return np.stack((r, -a[..., 1] * r * r), -1)


def _dual_sqrt(a: FloatArray) -> FloatArray:
    r = np.sqrt(a[..., 0])
    return np.stack((r, 0.5 * a[..., 1] / r), -1)


def _dual(x: Any, name: str) -> FloatArray:
    return v.finite_array(x, name, (2,))


def _nonzero_real(a: FloatArray, name: str) -> None:
    if np.any(a[..., 0] == 0.0):
        raise InvalidQuaternionError(f"{name}: a dual number with zero real part has no inverse")


def dual_mul(a: Any, b: Any) -> FloatArray:
    """(a + s a')(b + s b') = ab + s (ab' + a'b), dual numbers (..., 2)."""
    return _dual_mul(_dual(a, "a"), _dual(b, "b"))


def dual_inv(a: Any) -> FloatArray:
    """1/(a + s b) = 1/a − s b/a²; a zero real part raises InvalidQuaternionError."""
    x = _dual(a, "a")
    _nonzero_real(x, "a")
    return _dual_inv(x)


def dual_sqrt(a: Any) -> FloatArray:
    """√(a + s b) = √a + s b/(2√a) for a > 0."""
    x = _dual(a, "a")
    if np.any(x[..., 0] <= 0.0):
        raise InvalidQuaternionError("a: the dual square root needs a positive real part")
    return _dual_sqrt(x)


# ---------------------------------------------------------------------------
# Dual quaternions (..., 8)
# ---------------------------------------------------------------------------


def _mul8(p: FloatArray, q: FloatArray) -> FloatArray:
    pr, pd, qr, qd = p[..., :4], p[..., 4:], q[..., :4], q[..., 4:]
    if p.ndim == 1 and q.ndim == 1:  # one pair: plain floats (several times faster)
        return np.concatenate((_mul1(pr, qr), _mul1(pr, qd) + _mul1(pd, qr)))
    return np.concatenate((_mul(pr, qr), _mul(pr, qd) + _mul(pd, qr)), -1)


def _conj8(p: FloatArray) -> FloatArray:
    return np.concatenate((_conj(p[..., :4]), _conj(p[..., 4:])), -1)


def _norm8(p: FloatArray) -> FloatArray:
    """Dual norm Λ∘Λ̄ = |λ|² + s 2 λ·λ_s (a dual number)."""
    pr, pd = p[..., :4], p[..., 4:]
    return np.stack((_norm2(pr), 2.0 * np.einsum("...i,...i->...", pr, pd)), -1)


def _scale8(d: FloatArray, p: FloatArray) -> FloatArray:
    """The dual number d times the dual quaternion p."""
    a, b = d[..., 0:1], d[..., 1:2]
    return np.concatenate((a * p[..., :4], a * p[..., 4:] + b * p[..., :4]), -1)


def _inv8(p: FloatArray) -> FloatArray:
    return _scale8(_dual_inv(_norm8(p)), _conj8(p))


def _screw8(w: FloatArray) -> FloatArray:
    """The pure dual quaternion (0, ω) + s (0, v) of a screw (..., 6)."""
    return np.concatenate((_pure(w[..., :3]), _pure(w[..., 3:])), -1)


def _vect8(p: FloatArray) -> FloatArray:
    return np.concatenate((p[..., 1:4], p[..., 5:8]), -1)


def _sandwich8(p: FloatArray, w: FloatArray) -> FloatArray:
    """vect(P ∘ W ∘ P̄) for a unit P (..., 8) and a screw W (..., 6)."""
    return _vect8(_mul8(_mul8(p, _screw8(w)), _conj8(p)))


def _from_pose(lam: FloatArray, pos: FloatArray) -> FloatArray:
    return np.concatenate((lam, 0.5 * _mul(_pure(pos), lam)), -1)


def _position(p: FloatArray) -> FloatArray:
    """R = 2 vect(λ_s ∘ λ⁻¹) (base axes), any dual tensor."""
    pr = p[..., :4]
    return 2.0 * _mul(p[..., 4:], _conj(pr))[..., 1:] / _norm2(pr)[..., None]


def _position_body(p: FloatArray) -> FloatArray:
    """r_X = 2 vect(λ⁻¹ ∘ λ_s) (the frame's own axes), any dual tensor."""
    pr = p[..., :4]
    return 2.0 * _mul(_conj(pr), p[..., 4:])[..., 1:] / _norm2(pr)[..., None]


def _decompose(p: FloatArray) -> tuple[FloatArray, FloatArray]:
    pr, pd = p[..., :4], p[..., 4:]
    n = np.sqrt(_norm2(pr))
    u = pr / n[..., None]
    ts = np.einsum("...i,...i->...", u, pd)
    us = (pd - ts[..., None] * u) / n[..., None]
    return np.stack((n, ts), -1), np.concatenate((u, us), -1)


def _dq(x: Any, name: str) -> FloatArray:
    a = v._to_float_array(x, name)
    if a.ndim < 1 or a.shape[-1] != 8:
        raise ShapeError(name, "shape (..., 8) = [real (w, x, y, z), dual (w, x, y, z)]", a.shape)
    if not np.isfinite(a).all():
        raise InvalidQuaternionError(f"{name}: dual quaternion has non-finite components")
    return a


def _invertible(p: FloatArray, name: str) -> None:
    if np.any(_norm2(p[..., :4]) < 1e-300):
        raise InvalidQuaternionError(
            f"{name}: a dual quaternion with zero real part has no inverse or pose"
        )


def identity(shape: tuple[int, ...] = ()) -> FloatArray:
    """The unit dual quaternion 1 (the identity pose), broadcast to ``shape + (8,)``."""
    out = np.zeros(tuple(shape) + (8,))
    out[..., 0] = 1.0
    return out


def mul(p: Any, q: Any) -> FloatArray:
    """Dual-quaternion product P ∘ Q = p∘q + s (p∘q_s + p_s∘q), broadcasting."""
    return _mul8(_dq(p, "p"), _dq(q, "q"))


def conj(p: Any) -> FloatArray:
    """P̄ = p̄ + s p̄_s (the quaternion conjugate of both parts): bar(P∘Q) = Q̄∘P̄."""
    return _conj8(_dq(p, "p"))


def norm(p: Any) -> FloatArray:
    """The dual norm N = P∘P̄ = |p|² + s 2 p·p_s, a dual number (..., 2) (multiplicative)."""
    return _norm8(_dq(p, "p"))


def tensor(p: Any) -> FloatArray:
    """The dual tensor |P| = √N = |p| + s (p·p_s)/|p| (..., 2); p = 0 raises."""
    a = _dq(p, "p")
    _invertible(a, "p")
    return _dual_sqrt(_norm8(a))


def inv(p: Any) -> FloatArray:
    """P⁻¹ = P̄/N, two-sided; it exists iff the real part is not zero."""
    a = _dq(p, "p")
    _invertible(a, "p")
    return _inv8(a)


def scale(d: Any, p: Any) -> FloatArray:
    """The product of a dual number d (..., 2) and a dual quaternion p (..., 8)."""
    return _scale8(_dual(d, "d"), _dq(p, "p"))


def decompose(p: Any) -> tuple[FloatArray, FloatArray]:
    """(T, P⁺) with P = T∘P⁺, T = |P| the dual tensor (..., 2) and P⁺ unit (..., 8).

    λ⁺ = λ/|λ|, λ⁺_s = (λ_s − (λ⁺·λ_s) λ⁺)/|λ|, T = |λ| + s λ⁺·λ_s.
    """
    a = _dq(p, "p")
    _invertible(a, "p")
    return _decompose(a)


def scal(p: Any) -> FloatArray:
    """The dual scalar part (p_0, p_s0), (..., 2)."""
    a = _dq(p, "p")
    return np.stack((a[..., 0], a[..., 4]), -1)


def vect(p: Any) -> FloatArray:
    """The dual vector part as a screw (..., 6) = [vect p, vect p_s]."""
    return _vect8(_dq(p, "p"))


def screw(w: Any) -> FloatArray:
    """The pure dual quaternion of a screw W = ω + s v (..., 6) = [angular, linear]."""
    return _screw8(v.finite_array(w, "w", (6,)))


def screw_dot(a: Any, b: Any) -> FloatArray:
    """A·B = a·b + s (a·b' + a'·b), a dual number (..., 2), for screws (..., 6)."""
    x = v.finite_array(a, "a", (6,))
    y = v.finite_array(b, "b", (6,))
    d = np.einsum
    return np.stack((d("...i,...i->...", x[..., :3], y[..., :3]),
                     d("...i,...i->...", x[..., :3], y[..., 3:])
                     + d("...i,...i->...", x[..., 3:], y[..., :3])), -1)  # fmt: skip


def screw_cross(a: Any, b: Any) -> FloatArray:
    """A × B = a×b + s (a×b' + a'×b) for screws (..., 6)."""
    x = v.finite_array(a, "a", (6,))
    y = v.finite_array(b, "b", (6,))
    if x.shape == y.shape == (6,):
        ar, ad, br, bd = x[:3], x[3:], y[:3], y[3:]
        return np.concatenate((_cross1(ar, br), _cross1(ar, bd) + _cross1(ad, br)))
    c = np.cross
    return np.concatenate((c(x[..., :3], y[..., :3]),
                           c(x[..., :3], y[..., 3:]) + c(x[..., 3:], y[..., :3])), -1)  # fmt: skip


def sandwich(p: Any, w: Any) -> FloatArray:
    """vect(P∘W∘P̄): the screw W (..., 6) of frame X re-projected by the unit pose P of X.

    With P = Λ⁺ and W = W_X (body screw), this is the inertial screw W_ξ = ω_ξ + s (v_ξ + r×ω_ξ)
    (Pinocchio ``WORLD``); with P̄ it goes back.
    """
    return _sandwich8(_dq(p, "p"), v.finite_array(w, "w", (6,)))


def from_pose(lam: Any, pos: Any) -> FloatArray:
    """The unit pose Λ = λ + s ½ r∘λ of orientation λ (wxyz, normalized here) and origin r.

    Args:
        lam: orientation of the frame in the base (..., 4), wxyz, any non-zero length.
        pos: origin of the frame on base axes (..., 3) [m].
    """
    q = v.quat(lam, "lam")
    r = v.vec3(pos, "pos")
    q = q / np.sqrt(_norm2(q))[..., None]
    lead = np.broadcast_shapes(q.shape[:-1], r.shape[:-1])
    return _from_pose(np.broadcast_to(q, lead + (4,)), np.broadcast_to(r, lead + (3,)))


def to_pose(p: Any) -> tuple[FloatArray, FloatArray]:
    """(λ⁺, r) of a dual quaternion with non-zero real part: its unit part's pose.

    The orientation is λ/|λ| (the sign of P is kept) and r = 2 vect(λ_s∘λ⁻¹) [m], which the
    dual tensor does not change.
    """
    a = _dq(p, "p")
    _invertible(a, "p")
    pr = a[..., :4]
    return pr / np.sqrt(_norm2(pr))[..., None], _position(a)


def position(p: Any) -> FloatArray:
    """R = 2 vect(λ_s ∘ λ⁻¹): the translation of P on base (left) axes [m], any dual tensor."""
    a = _dq(p, "p")
    _invertible(a, "p")
    return _position(a)


def position_body(p: Any) -> FloatArray:
    """r_X = 2 vect(λ⁻¹ ∘ λ_s): the translation of P on the moved (right) axes [m]."""
    a = _dq(p, "p")
    _invertible(a, "p")
    return _position_body(a)
