"""The paper's three-revolute wrist in closed form: (3.7)–(3.11) and Remark 6.

The wrist turns about X1'' = ξ1 by α, then about X2' by β, then about X3 by γ
(``urdf/wrist3r.urdf``). Joint angles are ``q = (α, β, γ)`` [rad] on the last
axis; every function broadcasts over leading dimensions, so a whole trajectory
of shape (N, 3) is evaluated in one call. ``c`` and ``s`` below are cos and sin.

Frames: ``_body`` quantities are projections on the end-link axes X (Pinocchio
``LOCAL``), ``_inertial`` ones on the base axes ξ (``LOCAL_WORLD_ALIGNED``).

* (3.7)  λ+ = (c(α/2) + i1 s(α/2)) ∘ (c(β/2) + i2 s(β/2)) ∘ (c(γ/2) + i3 s(γ/2)),
  i.e. R = Rx(α) Ry(β) Rz(γ).
* (3.8)  ω_X = J_X(q) q̇,  (3.9)  ω_ξ = J_ξ(q) q̇.
* ε = d/dt ω = J q̈ + d(q, q̇), with the drift d the velocity-product terms.
* (3.10), (3.11): q̈ from ε_X or ε_ξ; γ'' of (3.10) as CORRECTED in
  ``docs/equations.md`` (the OCR text prints ``cos γ`` where ``cos β`` belongs).
* Remark 6 (and its base-frame analogue): q̇ from ω_X or ω_ξ.

``det J_X = det J_ξ = cos β``: the inverse formulas divide by cos β and raise
:class:`~manipquat.exceptions.SingularConfigurationError` when
``|cos β| < SINGULAR_TOL`` instead of returning inf or NaN. The forward formulas
(3.7)–(3.9) have no singularity.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import (
    InvalidJointStateError,
    ShapeError,
    SingularConfigurationError,
    SingularityWarning,
)

__all__ = [
    "NEAR_SINGULAR_TOL",
    "SINGULAR_TOL",
    "ddq_from_eps_body",
    "ddq_from_eps_inertial",
    "dq_from_omega_body",
    "dq_from_omega_inertial",
    "drift_body",
    "drift_inertial",
    "jac_body",
    "jac_inertial",
    "omega_body",
    "omega_inertial",
    "orientation",
    "singularity",
]

SINGULAR_TOL = 1e-12
"""Smallest |cos β| accepted by the inverse formulas (3.10), (3.11), Remark 6."""

NEAR_SINGULAR_TOL = 0.05
"""|cos β| below which the inverse formulas warn (SingularityWarning): the band where a
``Manipulator`` damps its solve by default (``singularity_threshold`` = 0.05). The
formulas stay exact there, but q̈ grows like 1/cos β (1e8 rad/s² at |cos β| = 1e-9)."""


# ---------------------------------------------------------------------------
# Input checks
# ---------------------------------------------------------------------------


def _joint3(x: Any, name: str) -> FloatArray:
    """A finite float array of shape (..., 3) of joint values (α, β, γ)."""
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{name}: expected an array of numbers, got {type(x).__name__}")
    if isinstance(x, (np.ndarray, np.generic)) and x.dtype.kind not in "fiu":
        raise InvalidJointStateError(
            f"{name}: expected real joint values (a float or integer dtype), got dtype {x.dtype}"
        )
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidJointStateError(
            f"{name}: expected real numbers of shape (..., 3) (α, β, γ), got {type(x).__name__}"
            f" ({exc})"
        ) from None
    if a.ndim < 1 or a.shape[-1] != 3:
        raise InvalidJointStateError(
            f"{name}: expected shape (..., 3) (α, β, γ) [wrist has 3 joints], got {a.shape}"
        )
    if not np.isfinite(a).all():
        raise InvalidJointStateError(
            f"{name}: expected finite joint values, got {np.array2string(a, threshold=12)}"
        )
    return a


def _compatible(*named: tuple[str, FloatArray]) -> None:
    """Raise ShapeError unless the arrays' leading dimensions broadcast together."""
    try:
        np.broadcast_shapes(*(a.shape[:-1] for _, a in named))
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in named)
        raise ShapeError(
            "arguments", "leading dimensions that broadcast together", shapes
        ) from None


def _cos_beta_checked(cb: FloatArray, what: str) -> None:
    """Raise SingularConfigurationError where |cos β| < SINGULAR_TOL; warn below NEAR_SINGULAR_TOL.

    The warning is a :class:`~manipquat.exceptions.SingularityWarning`, as the
    ``Manipulator`` path issues when it damps near a singularity.
    """
    m = np.abs(cb)
    if m.size == 0:
        return
    worst = float(m.min())
    if worst < SINGULAR_TOL:
        raise SingularConfigurationError(
            f"{what} divides by cos β, and |cos β| = {worst:.3g} < {SINGULAR_TOL:g} "
            "(gimbal lock at β = ±π/2: axes 1 and 3 are aligned)",
            measure=worst,
            threshold=SINGULAR_TOL,
        )
    if worst < NEAR_SINGULAR_TOL:
        warnings.warn(
            f"{what} divides by cos β, and |cos β| = {worst:.3g} < {NEAR_SINGULAR_TOL:g}: "
            "near gimbal lock the joint rates and accelerations grow like 1/cos β",
            SingularityWarning,
            stacklevel=3,
        )


def _trig(q: FloatArray) -> tuple[FloatArray, ...]:
    a, b, g = q[..., 0], q[..., 1], q[..., 2]
    return np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)


# ---------------------------------------------------------------------------
# Forward kinematics (3.7)–(3.9)
# ---------------------------------------------------------------------------


def orientation(q: Any) -> FloatArray:
    """Unit orientation quaternion λ+ (wxyz) of the end link, (3.7).

    λ+ = (c(α/2) + i1 s(α/2)) ∘ (c(β/2) + i2 s(β/2)) ∘ (c(γ/2) + i3 s(γ/2)); its
    rotation matrix is Rx(α) Ry(β) Rz(γ), Pinocchio's ``oMf.rotation`` of
    ``end_link``. The formula is 4π-periodic in each angle: wrapping an angle by
    2π flips the sign of λ+.

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).

    Returns:
        λ+ as (w, x, y, z), shape (..., 4).
    """
    qa = _joint3(q, "q")
    h = 0.5 * qa
    ca, sa = np.cos(h[..., 0]), np.sin(h[..., 0])
    cb, sb = np.cos(h[..., 1]), np.sin(h[..., 1])
    cg, sg = np.cos(h[..., 2]), np.sin(h[..., 2])
    # p = (ca + i1 sa) ∘ (cb + i2 sb) = ca cb + i1 sa cb + i2 ca sb + i3 sa sb
    p0, p1, p2, p3 = ca * cb, sa * cb, ca * sb, sa * sb
    # p ∘ (cg + i3 sg)
    return np.stack(
        (p0 * cg - p3 * sg, p1 * cg + p2 * sg, p2 * cg - p1 * sg, p3 * cg + p0 * sg), axis=-1
    )


def jac_body(q: Any) -> FloatArray:
    """Angular Jacobian J_X (3x3) with ω_X = J_X q̇, the matrix of (3.8).

    Columns: α' → (cβ cγ, −cβ sγ, sβ), β' → (sγ, cγ, 0), γ' → (0, 0, 1).
    ``det J_X = cos β``.

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).

    Returns:
        J_X [dimensionless], shape (..., 3, 3).
    """
    qa = _joint3(q, "q")
    _, _, cb, sb, cg, sg = _trig(qa)
    j = np.zeros((*qa.shape[:-1], 3, 3))
    j[..., 0, 0] = cb * cg
    j[..., 1, 0] = -cb * sg
    j[..., 2, 0] = sb
    j[..., 0, 1] = sg
    j[..., 1, 1] = cg
    j[..., 2, 2] = 1.0
    return j


def jac_inertial(q: Any) -> FloatArray:
    """Angular Jacobian J_ξ (3x3) with ω_ξ = J_ξ q̇, the matrix of (3.9).

    Columns: α' → (1, 0, 0), β' → (0, cα, sα), γ' → (sβ, −sα cβ, cα cβ).
    ``J_ξ = R J_X`` and ``det J_ξ = cos β``.

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).

    Returns:
        J_ξ [dimensionless], shape (..., 3, 3).
    """
    qa = _joint3(q, "q")
    ca, sa, cb, sb, _, _ = _trig(qa)
    j = np.zeros((*qa.shape[:-1], 3, 3))
    j[..., 0, 0] = 1.0
    j[..., 1, 1] = ca
    j[..., 2, 1] = sa
    j[..., 0, 2] = sb
    j[..., 1, 2] = -sa * cb
    j[..., 2, 2] = ca * cb
    return j


def omega_body(q: Any, dq: Any) -> FloatArray:
    """End-link angular velocity in body projections ω_X, (3.8).

    ω_X1 = α' cβ cγ + β' sγ,  ω_X2 = −α' cβ sγ + β' cγ,  ω_X3 = α' sβ + γ'.

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).
        dq: joint rates (α', β', γ') [rad/s], broadcastable with ``q``.

    Returns:
        ω_X [rad/s], shape (..., 3).
    """
    qa = _joint3(q, "q")
    d = _joint3(dq, "dq")
    _compatible(("q", qa), ("dq", d))
    _, _, cb, sb, cg, sg = _trig(qa)
    da, db, dg = d[..., 0], d[..., 1], d[..., 2]
    return np.stack((da * cb * cg + db * sg, -da * cb * sg + db * cg, da * sb + dg), axis=-1)


def omega_inertial(q: Any, dq: Any) -> FloatArray:
    """End-link angular velocity in base projections ω_ξ, (3.9).

    ω_ξ1 = α' + γ' sβ,  ω_ξ2 = β' cα − γ' sα cβ,  ω_ξ3 = β' sα + γ' cα cβ.

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).
        dq: joint rates (α', β', γ') [rad/s], broadcastable with ``q``.

    Returns:
        ω_ξ [rad/s], shape (..., 3).
    """
    qa = _joint3(q, "q")
    d = _joint3(dq, "dq")
    _compatible(("q", qa), ("dq", d))
    ca, sa, cb, sb, _, _ = _trig(qa)
    da, db, dg = d[..., 0], d[..., 1], d[..., 2]
    return np.stack((da + dg * sb, db * ca - dg * sa * cb, db * sa + dg * ca * cb), axis=-1)


def drift_body(q: Any, dq: Any) -> FloatArray:
    """Velocity-product part d_X = J̇_X q̇ of ε_X = d/dt (3.8), at q̈ = 0.

    d_X = (−α'β' sβ cγ − α'γ' cβ sγ + β'γ' cγ,
           α'β' sβ sγ − α'γ' cβ cγ − β'γ' sγ,
           α'β' cβ).

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).
        dq: joint rates [rad/s], broadcastable with ``q``.

    Returns:
        d_X [rad/s²], shape (..., 3); ε_X = J_X q̈ + d_X.
    """
    qa = _joint3(q, "q")
    d = _joint3(dq, "dq")
    _compatible(("q", qa), ("dq", d))
    _, _, cb, sb, cg, sg = _trig(qa)
    da, db, dg = d[..., 0], d[..., 1], d[..., 2]
    ab, ag, bg = da * db, da * dg, db * dg
    return np.stack(
        (
            -ab * sb * cg - ag * cb * sg + bg * cg,
            ab * sb * sg - ag * cb * cg - bg * sg,
            ab * cb,
        ),
        axis=-1,
    )


def drift_inertial(q: Any, dq: Any) -> FloatArray:
    """Velocity-product part d_ξ = J̇_ξ q̇ of ε_ξ = d/dt (3.9), at q̈ = 0.

    d_ξ = (γ'β' cβ,
           −α'β' sα − α'γ' cα cβ + β'γ' sα sβ,
           α'β' cα − α'γ' sα cβ − β'γ' cα sβ).

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).
        dq: joint rates [rad/s], broadcastable with ``q``.

    Returns:
        d_ξ [rad/s²], shape (..., 3); ε_ξ = J_ξ q̈ + d_ξ.
    """
    qa = _joint3(q, "q")
    d = _joint3(dq, "dq")
    _compatible(("q", qa), ("dq", d))
    ca, sa, cb, sb, _, _ = _trig(qa)
    da, db, dg = d[..., 0], d[..., 1], d[..., 2]
    ab, ag, bg = da * db, da * dg, db * dg
    return np.stack(
        (
            bg * cb,
            -ab * sa - ag * ca * cb + bg * sa * sb,
            ab * ca - ag * sa * cb - bg * ca * sb,
        ),
        axis=-1,
    )


def singularity(q: Any) -> FloatArray:
    """Singularity measure |cos β| = |det J_X| = |det J_ξ| (0 at gimbal lock).

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).

    Returns:
        |cos β|, shape (...).
    """
    qa = _joint3(q, "q")
    return np.abs(np.cos(qa[..., 1]))


# ---------------------------------------------------------------------------
# Inverse formulas: (3.10), (3.11), Remark 6
# ---------------------------------------------------------------------------


def ddq_from_eps_body(q: Any, dq: Any, eps: Any) -> FloatArray:
    """Joint accelerations from the body-frame angular acceleration ε_X, (3.10).

    α'' = (ε_X1 cγ − ε_X2 sγ − β'γ' + α'β' sβ) / cβ
    β'' = ε_X1 sγ + ε_X2 cγ + α'γ' cβ
    γ'' = ε_X3 − α'' sβ − α'β' cβ        (CORRECTED; the OCR prints α'β' cos γ)

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).
        dq: joint rates [rad/s], broadcastable with ``q``.
        eps: ε_X = d/dt ω_X [rad/s²], shape (..., 3).

    Returns:
        q̈ = (α'', β'', γ'') [rad/s²], shape (..., 3).

    Raises:
        SingularConfigurationError: |cos β| < SINGULAR_TOL.

    Warns:
        SingularityWarning: |cos β| < NEAR_SINGULAR_TOL (0.05).
    """
    qa = _joint3(q, "q")
    d = _joint3(dq, "dq")
    e = v.vec3(eps, "eps")
    _compatible(("q", qa), ("dq", d), ("eps", e))
    _, _, cb, sb, cg, sg = _trig(qa)
    _cos_beta_checked(cb, "(3.10)")
    da, db, dg = d[..., 0], d[..., 1], d[..., 2]
    e1, e2, e3 = e[..., 0], e[..., 1], e[..., 2]
    dda = (e1 * cg - e2 * sg - db * dg + da * db * sb) / cb
    ddb = e1 * sg + e2 * cg + da * dg * cb
    ddg = e3 - dda * sb - da * db * cb  # (3.10) γ'', corrected (docs/equations.md, OCR corrections)
    return np.stack(np.broadcast_arrays(dda, ddb, ddg), axis=-1)


def ddq_from_eps_inertial(q: Any, dq: Any, eps: Any) -> FloatArray:
    """Joint accelerations from the base-frame angular acceleration ε_ξ, (3.11).

    γ'' = (ε_ξ3 cα − ε_ξ2 sα − α'β' + β'γ' sβ) / cβ
    β'' = ε_ξ2 cα + ε_ξ3 sα + α'γ' cβ
    α'' = ε_ξ1 − γ'' sβ − γ'β' cβ

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).
        dq: joint rates [rad/s], broadcastable with ``q``.
        eps: ε_ξ = d/dt ω_ξ [rad/s²], shape (..., 3).

    Returns:
        q̈ = (α'', β'', γ'') [rad/s²], shape (..., 3).

    Raises:
        SingularConfigurationError: |cos β| < SINGULAR_TOL.
    """
    qa = _joint3(q, "q")
    d = _joint3(dq, "dq")
    e = v.vec3(eps, "eps")
    _compatible(("q", qa), ("dq", d), ("eps", e))
    ca, sa, cb, sb, _, _ = _trig(qa)
    _cos_beta_checked(cb, "(3.11)")
    da, db, dg = d[..., 0], d[..., 1], d[..., 2]
    e1, e2, e3 = e[..., 0], e[..., 1], e[..., 2]
    ddg = (e3 * ca - e2 * sa - da * db + db * dg * sb) / cb
    ddb = e2 * ca + e3 * sa + da * dg * cb
    dda = e1 - ddg * sb - dg * db * cb
    return np.stack(np.broadcast_arrays(dda, ddb, ddg), axis=-1)


def dq_from_omega_body(q: Any, omega: Any) -> FloatArray:
    """Joint rates from the body-frame angular velocity ω_X, Remark 6.

    α' = (ω_X1 cγ − ω_X2 sγ) / cβ,  β' = ω_X1 sγ + ω_X2 cγ,  γ' = ω_X3 − α' sβ.

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).
        omega: ω_X [rad/s], shape (..., 3).

    Returns:
        q̇ [rad/s], shape (..., 3).

    Raises:
        SingularConfigurationError: |cos β| < SINGULAR_TOL.
    """
    qa = _joint3(q, "q")
    w = v.vec3(omega, "omega")
    _compatible(("q", qa), ("omega", w))
    _, _, cb, sb, cg, sg = _trig(qa)
    _cos_beta_checked(cb, "Remark 6")
    w1, w2, w3 = w[..., 0], w[..., 1], w[..., 2]
    da = (w1 * cg - w2 * sg) / cb
    db = w1 * sg + w2 * cg
    dg = w3 - da * sb
    return np.stack(np.broadcast_arrays(da, db, dg), axis=-1)


def dq_from_omega_inertial(q: Any, omega: Any) -> FloatArray:
    """Joint rates from the base-frame angular velocity ω_ξ (inverse of (3.9)).

    γ' = (ω_ξ3 cα − ω_ξ2 sα) / cβ,  β' = ω_ξ2 cα + ω_ξ3 sα,  α' = ω_ξ1 − γ' sβ.
    Not printed in the paper; the base-frame analogue of Remark 6.

    Args:
        q: joint angles (α, β, γ) [rad], shape (..., 3).
        omega: ω_ξ [rad/s], shape (..., 3).

    Returns:
        q̇ [rad/s], shape (..., 3).

    Raises:
        SingularConfigurationError: |cos β| < SINGULAR_TOL.
    """
    qa = _joint3(q, "q")
    w = v.vec3(omega, "omega")
    _compatible(("q", qa), ("omega", w))
    ca, sa, cb, sb, _, _ = _trig(qa)
    _cos_beta_checked(cb, "the inverse of (3.9)")
    w1, w2, w3 = w[..., 0], w[..., 1], w[..., 2]
    dg = (w3 * ca - w2 * sa) / cb
    db = w2 * ca + w3 * sa
    da = w1 - dg * sb
    return np.stack(np.broadcast_arrays(da, db, dg), axis=-1)
