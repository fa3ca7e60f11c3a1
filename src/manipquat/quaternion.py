"""Hamilton quaternion algebra on float arrays of shape (..., 4), scalar first.

A quaternion ``q = q0 + q1 i1 + q2 i2 + q3 i3`` is stored as ``[q0, q1, q2, q3]``
(w, x, y, z). The product is Hamilton's (``i1 ∘ i2 = i3``), written ∘ in the
paper and :func:`mul` here. All functions broadcast over leading dimensions.

Composition: ``mul(p, q)`` rotates first by ``q`` and then by ``p`` when both act
on vectors as ``r ↦ q ∘ r ∘ q⁻¹`` (active rotation). The orientation λ of a body
frame X in the inertial frame ξ maps body projections to inertial projections,
``r_ξ = λ ∘ r_X ∘ λ⁻¹``, so ``to_matrix(lam)`` is Pinocchio's ``oMf.rotation``.

Quaternions need not be unit: the paper's λ is deliberately not normalized.
``norm(q)`` is the length |q| (the paper's *tensor*); the paper's *norm* ‖q‖ is
``norm(q) ** 2``. Rotation-related functions (:func:`to_matrix`,
:func:`rotate`, :func:`angle`) use the attitude of ``q / |q|``.

Pinocchio and Eigen store quaternions as (x, y, z, w). This module never does:
the one conversion lives in :mod:`manipquat.robot`, which crosses through
rotation matrices.

The public functions validate their arguments (finite values, trailing
dimension 4 or 3, non-zero where an inverse is needed) and raise
:class:`~manipquat.exceptions.InvalidQuaternionError` or
:class:`~manipquat.exceptions.ShapeError`. The underscore versions used on
hot paths inside the package skip the checks.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _validate as v
from ._validate import FloatArray
from .exceptions import InvalidQuaternionError, InvalidValueError, ShapeError

__all__ = [
    "align",
    "angle",
    "conj",
    "dot",
    "exp",
    "from_axis_angle",
    "from_matrix",
    "from_rotvec",
    "identity",
    "inv",
    "log",
    "make_continuous",
    "mul",
    "norm",
    "normalize",
    "pure",
    "rotate",
    "scal",
    "to_axis_angle",
    "to_matrix",
    "to_rotvec",
    "vect",
]


# ---------------------------------------------------------------------------
# Unchecked kernels (internal)
# ---------------------------------------------------------------------------


def _mul(p: FloatArray, q: FloatArray) -> FloatArray:
    p0, p1, p2, p3 = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        (
            p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
            p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
            p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
            p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0,
        ),
        axis=-1,
    )


def _mul1(p: FloatArray, q: FloatArray) -> FloatArray:
    """P ∘ q for single quaternions (4,), in plain floats (fast for one pair)."""
    p0, p1, p2, p3 = p.tolist()
    q0, q1, q2, q3 = q.tolist()
    return np.array(
        (
            p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
            p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
            p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
            p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0,
        )
    )


def _matrix1(q: FloatArray) -> FloatArray:
    """Rotation matrix of a single non-zero quaternion (4,), in plain floats."""
    w, x, y, z = q.tolist()
    s = 2.0 / (w * w + x * x + y * y + z * z)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    return np.array(
        (
            (1.0 - yy - zz, xy - wz, xz + wy),
            (xy + wz, 1.0 - xx - zz, yz - wx),
            (xz - wy, yz + wx, 1.0 - xx - yy),
        )
    )


def _cross1(a: FloatArray, b: FloatArray) -> FloatArray:
    """A × b for single 3-vectors, in plain floats (np.cross costs ~10 µs)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def _conj(q: FloatArray) -> FloatArray:
    out = np.array(q, dtype=np.float64, copy=True)
    out[..., 1:] *= -1.0
    return out


def _norm2(q: FloatArray) -> FloatArray:
    return np.einsum("...i,...i->...", q, q)


def _inv(q: FloatArray) -> FloatArray:
    return _conj(q) / _norm2(q)[..., None]


def _pure(w: FloatArray) -> FloatArray:
    out = np.zeros(w.shape[:-1] + (4,))
    out[..., 1:] = w
    return out


def _to_matrix(q: FloatArray) -> FloatArray:
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    s = 2.0 / _norm2(q)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1.0 - yy - zz
    r[..., 0, 1] = xy - wz
    r[..., 0, 2] = xz + wy
    r[..., 1, 0] = xy + wz
    r[..., 1, 1] = 1.0 - xx - zz
    r[..., 1, 2] = yz - wx
    r[..., 2, 0] = xz - wy
    r[..., 2, 1] = yz + wx
    r[..., 2, 2] = 1.0 - xx - yy
    return r


def _rotate(q: FloatArray, r: FloatArray) -> FloatArray:
    return np.einsum("...ij,...j->...i", _to_matrix(q), r)


def _check_broadcast(pn: str, p: FloatArray, qn: str, q: FloatArray) -> None:
    """Raise ShapeError naming both shapes if the leading dimensions do not broadcast."""
    try:
        np.broadcast_shapes(p.shape[:-1], q.shape[:-1])
    except ValueError:
        raise ShapeError(
            f"{pn}, {qn}",
            "leading dimensions that broadcast together",
            f"{pn}.shape = {p.shape} and {qn}.shape = {q.shape}",
        ) from None


def _check_finite_result(out: FloatArray, func: str, **inputs: FloatArray) -> FloatArray:
    """Return ``out``; raise InvalidValueError if finite inputs gave inf/NaN (overflow)."""
    if not np.isfinite(out).all():
        mags = ", ".join(
            f"max |{k}| = {float(np.abs(a).max(initial=0.0)):.3g}" for k, a in inputs.items()
        )
        raise InvalidValueError(
            f"{func}: result overflows float64 ({mags}); the inputs are too large"
        )
    return out


# ---------------------------------------------------------------------------
# Public algebra
# ---------------------------------------------------------------------------


def identity(shape: tuple[int, ...] = ()) -> FloatArray:
    """The unit quaternion 1 = (1, 0, 0, 0), broadcast to ``shape + (4,)``."""
    out = np.zeros(tuple(shape) + (4,))
    out[..., 0] = 1.0
    return out


def mul(p: Any, q: Any) -> FloatArray:
    """Hamilton product p ∘ q (``i1 ∘ i2 = i3``), broadcasting.

    Raises:
        InvalidQuaternionError: non-finite or not (..., 4).
        ShapeError: leading dimensions that do not broadcast.
        InvalidValueError: the product overflows float64.
    """
    a = v.quat(p, "p", nonzero=False)
    b = v.quat(q, "q", nonzero=False)
    _check_broadcast("p", a, "q", b)
    with np.errstate(over="ignore", invalid="ignore"):
        out = _mul(a, b)
    return _check_finite_result(out, "mul", p=a, q=b)


def conj(q: Any) -> FloatArray:
    """Conjugate q̄ = q0 − q1 i1 − q2 i2 − q3 i3."""
    return _conj(v.quat(q, "q", nonzero=False))


def norm(q: Any) -> FloatArray:
    """Length |q| = sqrt(q0² + q1² + q2² + q3²), the paper's *tensor* of q.

    Scaled by the largest component before squaring (as ``math.hypot``), so any finite q
    gives its finite length: |(1e200, 1e200, 1e200, 1e200)| = 2e200, not inf.
    """
    a = v.quat(q, "q", nonzero=False)
    m = np.max(np.abs(a), axis=-1)
    s = np.where(m > 0.0, m, 1.0)
    out: FloatArray = m * np.sqrt(_norm2(a / s[..., None]))
    return out


def dot(p: Any, q: Any) -> FloatArray:
    """Four-dimensional dot product p · q = scal(p̄ ∘ q)."""
    a = v.quat(p, "p", nonzero=False)
    b = v.quat(q, "q", nonzero=False)
    _check_broadcast("p", a, "q", b)
    with np.errstate(over="ignore", invalid="ignore"):
        out = np.einsum("...i,...i->...", a, b)
    return _check_finite_result(out, "dot", p=a, q=b)


def inv(q: Any) -> FloatArray:
    """Inverse q⁻¹ = q̄ / |q|²; a zero quaternion raises InvalidQuaternionError."""
    return _inv(v.quat(q, "q"))


def normalize(q: Any) -> FloatArray:
    """Unit quaternion q / |q|; a zero quaternion raises InvalidQuaternionError."""
    a = v.quat(q, "q")
    return a / np.sqrt(_norm2(a))[..., None]


def scal(q: Any) -> FloatArray:
    """Scalar part q0."""
    return np.array(v.quat(q, "q", nonzero=False)[..., 0])


def vect(q: Any) -> FloatArray:
    """Vector part (q1, q2, q3), shape (..., 3)."""
    return np.array(v.quat(q, "q", nonzero=False)[..., 1:])


def pure(w: Any) -> FloatArray:
    """The quaternion 0 + w1 i1 + w2 i2 + w3 i3 of a 3-vector w."""
    return _pure(v.vec3(w, "w"))


def rotate(q: Any, r: Any) -> FloatArray:
    """Vector part of q ∘ r ∘ q⁻¹: the projections of r rotated by the attitude of q.

    Args:
        q: quaternion(s) (..., 4), any non-zero length.
        r: vector(s) (..., 3).
    """
    a = v.quat(q, "q")
    b = v.vec3(r, "r")
    _check_broadcast("q", a, "r", b)
    with np.errstate(over="ignore", invalid="ignore"):
        out = _rotate(a, b)
    return _check_finite_result(out, "rotate", r=b)


# ---------------------------------------------------------------------------
# Conversions
# ---------------------------------------------------------------------------


def to_matrix(q: Any) -> FloatArray:
    """Rotation matrix R with R r = vect(q ∘ r ∘ q⁻¹) (active, body -> inertial).

    For the orientation λ of a frame this is the frame's rotation in the
    inertial frame, i.e. Pinocchio's ``oMf.rotation``. Non-unit quaternions give
    the rotation of q/|q|.
    """
    return _to_matrix(v.quat(q, "q"))


def from_matrix(r: Any, atol: float = 1e-6) -> FloatArray:
    """Unit quaternion (w >= 0) of a rotation matrix; the inverse of :func:`to_matrix`.

    Shepperd's method (branch on the largest of w², x², y², z²), vectorized.

    Args:
        r: rotation matrices, shape (..., 3, 3).
        atol: tolerance on ``R Rᵀ = I`` and ``det R = 1``, finite and >= 0.

    Raises:
        ShapeError: wrong shape.
        InvalidValueError: non-finite entries, not a rotation matrix, or a bad atol.
    """
    tol = v.finite_float(atol, "atol")
    if not tol >= 0.0:
        raise InvalidValueError(f"atol: expected a finite tolerance >= 0, got {tol}")
    m = v.finite_array(r, "R", (3, 3))
    eye_err = np.abs(np.einsum("...ij,...kj->...ik", m, m) - np.eye(3)).max(initial=0.0)
    if not eye_err <= tol or np.any(np.linalg.det(m) < 0.0):
        raise InvalidValueError(
            f"R: not a rotation matrix (max |R Rᵀ − I| = {eye_err:.3g}, needs det R = +1)"
        )
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack((tr, m00, m11, m22), axis=-1)
    best = np.argmax(cand, axis=-1)
    out = np.empty(m.shape[:-2] + (4,))
    # Each branch computes the largest component first (well conditioned).
    b0 = best == 0
    b1 = best == 1
    b2 = best == 2
    b3 = best == 3
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.sqrt(np.maximum(1.0 + tr, 0.0)) * 2.0  # 4w
        w0 = np.stack(
            (
                0.25 * s,
                (m[..., 2, 1] - m[..., 1, 2]) / s,
                (m[..., 0, 2] - m[..., 2, 0]) / s,
                (m[..., 1, 0] - m[..., 0, 1]) / s,
            ),
            axis=-1,
        )
        s = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 0.0)) * 2.0  # 4x
        w1 = np.stack(
            (
                (m[..., 2, 1] - m[..., 1, 2]) / s,
                0.25 * s,
                (m[..., 0, 1] + m[..., 1, 0]) / s,
                (m[..., 0, 2] + m[..., 2, 0]) / s,
            ),
            axis=-1,
        )
        s = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 0.0)) * 2.0  # 4y
        w2 = np.stack(
            (
                (m[..., 0, 2] - m[..., 2, 0]) / s,
                (m[..., 0, 1] + m[..., 1, 0]) / s,
                0.25 * s,
                (m[..., 1, 2] + m[..., 2, 1]) / s,
            ),
            axis=-1,
        )
        s = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 0.0)) * 2.0  # 4z
        w3 = np.stack(
            (
                (m[..., 1, 0] - m[..., 0, 1]) / s,
                (m[..., 0, 2] + m[..., 2, 0]) / s,
                (m[..., 1, 2] + m[..., 2, 1]) / s,
                0.25 * s,
            ),
            axis=-1,
        )
    out = np.where(b0[..., None], w0, out)
    out = np.where(b1[..., None], w1, out)
    out = np.where(b2[..., None], w2, out)
    out = np.where(b3[..., None], w3, out)
    out = out / np.sqrt(_norm2(out))[..., None]
    return np.where(out[..., :1] < 0.0, -out, out)


def from_axis_angle(axis: Any, angle: Any) -> FloatArray:
    """Unit quaternion cos(φ/2) + n sin(φ/2) of a rotation by φ [rad] about ``axis``.

    The axis is normalized (any non-zero finite length); a zero axis raises
    InvalidValueError, axis and angle shapes that do not broadcast ShapeError.
    """
    a = v.vec3(axis, "axis")
    phi = v.finite_array(angle, "angle")
    # Scale by max |a_i| first so that |a| neither overflows nor underflows.
    amax = np.abs(a).max(axis=-1, initial=0.0)
    if np.any(amax == 0.0):
        raise InvalidValueError("axis: a rotation axis must be a non-zero vector")
    a = a / amax[..., None]
    u = a / np.sqrt(np.einsum("...i,...i->...", a, a))[..., None]
    half = 0.5 * phi
    try:
        lead = np.broadcast_shapes(u.shape[:-1], np.shape(half))
    except ValueError:
        raise ShapeError(
            "axis, angle",
            "shapes that broadcast together (axis (..., 3), angle (...))",
            f"axis.shape = {u.shape} and angle.shape = {np.shape(half)}",
        ) from None
    out = np.empty(lead + (4,))
    out[..., 0] = np.cos(half)
    out[..., 1:] = u * np.sin(half)[..., None]
    return out


def to_axis_angle(q: Any) -> tuple[FloatArray, FloatArray]:
    """Axis (unit, (..., 3)) and angle φ in [0, 2π] of q/|q| = cos(φ/2) + n sin(φ/2).

    The axis of a rotation by 0 is returned as (1, 0, 0).
    """
    a = normalize(q)
    s = np.sqrt(np.einsum("...i,...i->...", a[..., 1:], a[..., 1:]))
    phi = 2.0 * np.arctan2(s, a[..., 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        ax = np.where(s[..., None] > 0.0, a[..., 1:] / s[..., None], np.array([1.0, 0.0, 0.0]))
    return ax, phi


def exp(q: Any) -> FloatArray:
    """Quaternion exponential e^q = e^{q0} (cos|v| + v/|v| sin|v|), v = vect(q).

    Raises:
        InvalidQuaternionError: non-finite or not (..., 4).
        InvalidValueError: the result overflows float64 (q0 > ~709 or |v| > ~1e154).
    """
    a = v.quat(q, "q", nonzero=False)
    return _check_finite_result(_exp(a), "exp", q=a)


def _exp(a: FloatArray) -> FloatArray:
    """e^q of a checked (..., 4) array; overflow gives inf/NaN without warnings."""
    with np.errstate(over="ignore", invalid="ignore"):
        return _exp_kernel(a)


def _exp_kernel(a: FloatArray) -> FloatArray:
    vv = a[..., 1:]
    th = np.sqrt(np.einsum("...i,...i->...", vv, vv))
    # sin(θ)/θ without dividing by zero
    sinc = np.sinc(th / np.pi)
    out = np.empty(a.shape)
    e = np.exp(a[..., 0])
    out[..., 0] = e * np.cos(th)
    out[..., 1:] = (e * sinc)[..., None] * vv
    return out


def log(q: Any) -> FloatArray:
    """Principal quaternion logarithm ln|q| + n φ/2 (φ/2 in [0, π]); inverse of :func:`exp`."""
    a = v.quat(q, "q")
    vv = a[..., 1:]
    s = np.sqrt(np.einsum("...i,...i->...", vv, vv))
    r = np.sqrt(_norm2(a))
    th = np.arctan2(s, a[..., 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(s > 0.0, th / s, 1.0 / r)
    out = np.empty(a.shape)
    out[..., 0] = np.log(r)
    out[..., 1:] = f[..., None] * vv
    return out


def from_rotvec(rv: Any) -> FloatArray:
    """Unit quaternion exp(φ n / 2) of a rotation vector φ n [rad].

    Raises:
        ShapeError, InvalidValueError: not (..., 3), non-finite, or so large
            (|φ| > ~1e154) that the result overflows float64.
    """
    r = v.vec3(rv, "rotvec")
    return _check_finite_result(_exp(_pure(0.5 * r)), "from_rotvec", rotvec=r)


def to_rotvec(q: Any) -> FloatArray:
    """Rotation vector φ n with |φ| <= π of the attitude of q (sign of q ignored)."""
    a = normalize(q)
    a = np.where(a[..., :1] < 0.0, -a, a)
    return 2.0 * log(a)[..., 1:]


def angle(q: Any) -> FloatArray:
    """Rotation angle in [0, π] of the attitude of q: 2 atan2(|vect q|, |scal q|).

    q and −q give the same angle (they are the same attitude).
    """
    a = v.quat(q, "q")
    s = np.sqrt(np.einsum("...i,...i->...", a[..., 1:], a[..., 1:]))
    return 2.0 * np.arctan2(s, np.abs(a[..., 0]))


def align(q: Any, ref: Any) -> FloatArray:
    """±q, the sign that makes (±q) · ref >= 0 (same attitude, continuous sign)."""
    a = v.quat(q, "q", nonzero=False)
    b = v.quat(ref, "ref", nonzero=False)
    d = np.einsum("...i,...i->...", a, b)
    return np.where(d[..., None] < 0.0, -a, a)


def make_continuous(qs: Any, axis: int = 0) -> FloatArray:
    """Flip signs along ``axis`` so consecutive quaternions have q_k · q_{k−1} >= 0.

    The first element keeps its sign. Use it on sampled trajectories (e.g.
    from ``pin.Quaternion(R)``, which picks its own sign).

    Args:
        qs: quaternions (..., N, ..., 4); the last axis holds the components.
        axis: the sequence axis, an int with -ndim <= axis < ndim - 1 and
            axis != -1 (not the component axis).
    """
    q = v.quat(qs, "qs", nonzero=False)
    if q.ndim < 2:
        raise ShapeError("qs", "a sequence of quaternions (N, ..., 4)", q.shape)
    if isinstance(axis, (bool, np.bool_)) or not isinstance(axis, (int, np.integer)):
        raise TypeError(f"axis: expected an int, got {type(axis).__name__}")
    if not (-q.ndim <= axis < -1 or 0 <= axis < q.ndim - 1):
        raise InvalidValueError(
            f"axis: expected a sequence axis of qs (shape {q.shape}) other than the "
            f"quaternion axis, i.e. {-q.ndim} <= axis <= -2 or 0 <= axis <= {q.ndim - 2}, "
            f"got axis = {axis}"
        )
    a = np.moveaxis(q, axis, 0).copy()
    d = np.einsum("...i,...i->...", a[1:], a[:-1])
    flips = np.cumsum(d < 0.0, axis=0) % 2
    a[1:] = np.where(flips[..., None] == 1, -a[1:], a[1:])
    return np.moveaxis(a, 0, axis)


def _check_unit(q: FloatArray, name: str, tol: float = 1e-6) -> None:
    """Raise if q is not a unit quaternion within ``tol``."""
    n = np.sqrt(_norm2(q))
    if np.any(np.abs(n - 1.0) > tol):
        raise InvalidQuaternionError(
            f"{name}: expected a unit quaternion, got |{name}| = {np.asarray(n).ravel()[:4]}"
        )
