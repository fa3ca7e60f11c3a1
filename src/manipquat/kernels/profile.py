"""The program motions the kernels evaluate themselves: the plane Euler turn (quintic profile).

:func:`quintic` is the one definition of the rest-to-rest profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵;
:meth:`manipquat.programs.PlaneEulerTurn.profile`, :func:`program_at` and the batch engine call
it. It is branch-free, so it runs on a scalar inside a compiled kernel and elementwise on a
numpy array alike.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel

__all__ = ["program_at", "quintic"]


@kernel(inline=True)
def quintic(tau):  # type: ignore[no-untyped-def]
    """(s, s', s'') of s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ for τ clamped to [0, 1] (scalar or array).

    Derivatives are with respect to τ: s' = 30τ²(1 − τ)², s'' = 60τ(1 − τ)(1 − 2τ). The clamp
    holds the profile at rest outside the turn: s(0) = s'(0) = s''(0) = 0, and s(1) = 1,
    s'(1) = s''(1) = 0 exactly in floating point. NaN stays NaN.
    """
    x = np.minimum(np.maximum(tau, 0.0), 1.0)
    x2 = x * x
    s = x2 * x * (10.0 - 15.0 * x + 6.0 * x2)
    ds = 30.0 * x2 * (1.0 - 2.0 * x + x2)
    dds = 60.0 * x * (1.0 - 3.0 * x + 2.0 * x2)
    return s, ds, dds


@kernel(inline=True)
def program_at(P, t):  # type: ignore[no-untyped-def]
    """The signed program (λ°, ω°_Z, ε°_Z, ω°_ξ, ε°_ξ: 16 floats) at t from P[8:25] (layout).

    P[8:25] = [λ_s (4), λ_s∘n (4), n_Z (3), n_ξ (3), t0, T, Θ], sign applied: θ = Θ s(τ),
    τ = (t − t0)/T, λ° = cos(θ/2) λ_s + sin(θ/2) λ_s∘n, ω° = θ' n, ε° = θ'' n.
    """
    o = 8
    t0, T, ang = P[o + 14], P[o + 15], P[o + 16]
    s, ds, dds = quintic((t - t0) / T)
    # float(): a no-op compiled; interpreted, it keeps the rest in Python floats (numpy's
    # scalars from the clamp are several times slower, and warn instead of raising)
    th = ang * float(s)
    dth = ang * float(ds) / T
    ddth = ang * float(dds) / (T * T)
    c = math.cos(0.5 * th)
    sn = math.sin(0.5 * th)
    return (
        c * P[o] + sn * P[o + 4],
        c * P[o + 1] + sn * P[o + 5],
        c * P[o + 2] + sn * P[o + 6],
        c * P[o + 3] + sn * P[o + 7],
        P[o + 8] * dth,
        P[o + 9] * dth,
        P[o + 10] * dth,
        P[o + 8] * ddth,
        P[o + 9] * ddth,
        P[o + 10] * ddth,
        P[o + 11] * dth,
        P[o + 12] * dth,
        P[o + 13] * dth,
        P[o + 11] * ddth,
        P[o + 12] * ddth,
        P[o + 13] * ddth,
    )
