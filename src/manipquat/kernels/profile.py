"""The program motions the kernels evaluate themselves: the plane Euler turn (quintic profile)."""

from __future__ import annotations

import math

from ._jit import kernel


@kernel(inline=True)
def program_at(P, t):  # type: ignore[no-untyped-def]
    """The signed program (λ°, ω°_Z, ε°_Z, ω°_ξ, ε°_ξ: 16 floats) at t from P[8:25] (layout)."""
    o = 8
    t0, T, ang = P[o + 14], P[o + 15], P[o + 16]
    tau = (t - t0) / T
    if tau <= 0.0:
        th = 0.0
        dth = 0.0
        ddth = 0.0
    elif tau >= 1.0:
        th = ang
        dth = 0.0
        ddth = 0.0
    else:
        t2 = tau * tau
        th = ang * (t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2))
        dth = ang * (30.0 * t2 * (1.0 - 2.0 * tau + t2)) * (1.0 / T)
        ddth = ang * (60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2)) * (1.0 / (T * T))
    c = math.cos(0.5 * th)
    s = math.sin(0.5 * th)
    return (
        c * P[o] + s * P[o + 4],
        c * P[o + 1] + s * P[o + 5],
        c * P[o + 2] + s * P[o + 6],
        c * P[o + 3] + s * P[o + 7],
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
