"""Law (3.2)/(3.3) or (3.12) and the RK4 hold of (|λ|, ω0): OrientationController.update."""

from __future__ import annotations

import math

from ._jit import kernel
from .profile import program_at

#: length of the controller state vector S of :func:`controller_update`
S_LEN = 35


@kernel(inline=True)
def omega0_rate(dw2, s0, ten, w0, k, l):  # type: ignore[no-untyped-def]
    """ω0' = ½(|δω|² − ω0² − k ω0) + (l/|λ|) scal(s) − l: the scalar part of (3.2) and (3.12).

    ``dw2`` = |δω_vX|² (body) or |Δω_vξ|² (inertial), ``s0`` = scal(λ̄⁺∘λ°) (body) or
    scal(λ°∘λ̄⁺) (inertial), for a unit λ⁺.
    """
    return 0.5 * (dw2 - w0 * w0 - k * w0) + (l / ten) * s0 - l


@kernel(inline=True)
def law(a0, a1, a2, a3, w0c, w1c, w2c, ps, ten, w0, k, l, body):  # type: ignore[no-untyped-def]
    """(ε_v (3), ω0') of the law (3.2)/(3.3) (``body``) or (3.12), scalar gains k, l.

    λ⁺ = (a0, a1, a2, a3) unit and sign-continuous, ω = (w0c, w1c, w2c) in the law's frame,
    ``ps`` the signed program (16 floats: λ°, ω°_Z, ε°_Z, ω°_ξ, ε°_ξ), |λ| = ``ten``, ω0 = ``w0``:

        body:     ε_vX = ε°_Z − ω_vX × δω_vX − (ω0 + k/2) δω_vX + (l/|λ|) vect(λ̄⁺∘λ°)     (3.3)
        inertial: ε_vξ = ε°_ξ − Δω_vξ × ω°_ξ − (ω0 + k/2) Δω_vξ + (l/|λ|) vect(λ°∘λ̄⁺)   (3.12)

    and ω0' from :func:`omega0_rate`.
    """
    L0, L1, L2, L3 = ps[0], ps[1], ps[2], ps[3]
    if body:
        d0, d1, d2 = w0c - ps[4], w1c - ps[5], w2c - ps[6]
        s0 = a0 * L0 + a1 * L1 + a2 * L2 + a3 * L3
        s1 = a0 * L1 - a1 * L0 - a2 * L3 + a3 * L2
        s2 = a0 * L2 + a1 * L3 - a2 * L0 - a3 * L1
        s3 = a0 * L3 - a1 * L2 + a2 * L1 - a3 * L0
        c0 = w1c * d2 - w2c * d1  # ω_vX × δω_vX
        c1 = w2c * d0 - w0c * d2
        c2 = w0c * d1 - w1c * d0
        e0b, e1b, e2b = ps[7], ps[8], ps[9]
    else:
        x0, x1, x2 = ps[10], ps[11], ps[12]
        d0, d1, d2 = w0c - x0, w1c - x1, w2c - x2
        s0 = L0 * a0 + L1 * a1 + L2 * a2 + L3 * a3
        s1 = -L0 * a1 + L1 * a0 - L2 * a3 + L3 * a2
        s2 = -L0 * a2 + L1 * a3 + L2 * a0 - L3 * a1
        s3 = -L0 * a3 - L1 * a2 + L2 * a1 + L3 * a0
        c0 = d1 * x2 - d2 * x1  # Δω_vξ × ω°_ξ
        c1 = d2 * x0 - d0 * x2
        c2 = d0 * x1 - d1 * x0
        e0b, e1b, e2b = ps[13], ps[14], ps[15]
    r = omega0_rate(d0 * d0 + d1 * d1 + d2 * d2, s0, ten, w0, k, l)
    lt = l / ten
    g = w0 + 0.5 * k
    return (
        e0b - c0 - g * d0 + lt * s1,
        e1b - c1 - g * d1 + lt * s2,
        e2b - c2 - g * d2 + lt * s3,
        r,
    )


@kernel(inline=True)
def law_and_hold(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P):  # type: ignore[no-untyped-def]
    """Law at t, then one RK4 step of (|λ|, ω0) over the hold: returns (code, ε, ω0' at t).

    Advances S[4:6] = (|λ|, ω0). The predicted loop during the hold: the program at the stage
    times, the body under the held ε (2λ⁺' = λ⁺∘ω_X, or ω_ξ∘λ⁺; ω' = ε); λ⁺ is not kept
    (measured mode), so only ω0' is re-evaluated at the stages.
    """
    k, l, body = P[0], P[1], P[2] > 0.5
    ten, w0 = S[4], S[5]
    e0, e1, e2, r1 = law(a0, a1, a2, a3, w0c, w1c, w2c, ps, ten, w0, k, l, body)
    oi = 4 if body else 10
    if not math.isfinite(e0 + e1 + e2 + r1):
        return 1, 0.0, 0.0, 0.0, 0.0
    cc = 0.5 * h
    pm = program_at(P, t + cc)
    pe = program_at(P, t + h)
    if body:
        q0 = 0.5 * (-a1 * w0c - a2 * w1c - a3 * w2c)
        q1 = 0.5 * (a0 * w0c + a2 * w2c - a3 * w1c)
        q2 = 0.5 * (a0 * w1c - a1 * w2c + a3 * w0c)
        q3 = 0.5 * (a0 * w2c + a1 * w1c - a2 * w0c)
    else:
        q0 = 0.5 * (-w0c * a1 - w1c * a2 - w2c * a3)
        q1 = 0.5 * (w0c * a0 + w1c * a3 - w2c * a2)
        q2 = 0.5 * (-w0c * a3 + w1c * a0 + w2c * a1)
        q3 = 0.5 * (w0c * a2 - w1c * a1 + w2c * a0)
    kt1 = 0.5 * w0 * ten
    v0, v1, v2 = w0c + cc * e0, w1c + cc * e1, w2c + cc * e2
    u0, u1, u2 = v0 - pm[oi], v1 - pm[oi + 1], v2 - pm[oi + 2]
    um = u0 * u0 + u1 * u1 + u2 * u2
    M0, M1, M2, M3 = pm[0], pm[1], pm[2], pm[3]
    kw2 = 0.0
    kt2 = 0.0
    kw3 = 0.0
    kt3 = 0.0
    for stage in range(2):
        if stage == 0:
            x0, x1, x2, x3 = a0 + cc * q0, a1 + cc * q1, a2 + cc * q2, a3 + cc * q3
            tn, wn = ten + cc * kt1, w0 + cc * r1
        else:
            x0, x1, x2, x3 = a0 + cc * q0, a1 + cc * q1, a2 + cc * q2, a3 + cc * q3
            tn, wn = ten + cc * kt2, w0 + cc * kw2
        sc = (x0 * M0 + x1 * M1 + x2 * M2 + x3 * M3) / math.sqrt(
            x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
        )
        kw = omega0_rate(um, sc, tn, wn, k, l)
        kt = 0.5 * wn * tn
        if body:
            q0, q1, q2, q3 = (
                0.5 * (-x1 * v0 - x2 * v1 - x3 * v2),
                0.5 * (x0 * v0 + x2 * v2 - x3 * v1),
                0.5 * (x0 * v1 - x1 * v2 + x3 * v0),
                0.5 * (x0 * v2 + x1 * v1 - x2 * v0),
            )
        else:
            q0, q1, q2, q3 = (
                0.5 * (-v0 * x1 - v1 * x2 - v2 * x3),
                0.5 * (v0 * x0 + v1 * x3 - v2 * x2),
                0.5 * (-v0 * x3 + v1 * x0 + v2 * x1),
                0.5 * (v0 * x2 - v1 * x1 + v2 * x0),
            )
        if stage == 0:
            kw2, kt2 = kw, kt
        else:
            kw3, kt3 = kw, kt
    x0, x1, x2, x3 = a0 + h * q0, a1 + h * q1, a2 + h * q2, a3 + h * q3
    tn, wn = ten + h * kt3, w0 + h * kw3
    u0 = w0c + h * e0 - pe[oi]
    u1 = w1c + h * e1 - pe[oi + 1]
    u2 = w2c + h * e2 - pe[oi + 2]
    sc = (x0 * pe[0] + x1 * pe[1] + x2 * pe[2] + x3 * pe[3]) / math.sqrt(
        x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
    )
    kw4 = omega0_rate(u0 * u0 + u1 * u1 + u2 * u2, sc, tn, wn, k, l)
    kt4 = 0.5 * wn * tn
    h6 = h / 6.0
    ten_n = ten + h6 * (kt1 + 2.0 * kt2 + 2.0 * kt3 + kt4)
    w0_n = w0 + h6 * (r1 + 2.0 * kw2 + 2.0 * kw3 + kw4)
    if not (math.isfinite(ten_n + w0_n) and ten_n > 0.0):
        return 2, 0.0, 0.0, 0.0, 0.0
    S[4], S[5] = ten_n, w0_n
    return -1, e0, e1, e2, r1


@kernel
def controller_update(t, h, lam, om, S, P, out):  # type: ignore[no-untyped-def]
    """One OrientationController.update (as FastController.update) on arrays.

    S = [λ⁺ of the last update (4, the sign reference), |λ|, ω0, t of the last
    update, min |λ| so far, |λ| and ω0 at t, ω0' at t, t + h, the signed program
    at t (16), ε (3), ω at t (3), h]. P = [k, l, body, ω0 limit, |λ| limit, recovery, OMEGA_MAX,
    DT_MAX, program (17)] (program as in the module docs). Writes ε to ``out``.
    Returns -1; -2 when ω0 < −limit or |λ| < limit after the step (recovery is
    due); 1 for an input the reference path must reject and 2 for a non-finite
    command or state (S untouched in both cases).
    """
    a0, a1, a2, a3 = lam[0], lam[1], lam[2], lam[3]
    w0c, w1c, w2c = om[0], om[1], om[2]
    n2 = a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3
    tl = S[6]
    if not (
        math.isfinite(t + h + w0c + w1c + w2c)
        and n2 > 1e-290
        and n2 < 1e290
        and h > 0.0
        and h <= P[7]
        and w0c * w0c + w1c * w1c + w2c * w2c <= P[6] * P[6]
        and t >= tl - 1e-9 * max(1.0, abs(tl))
    ):
        return 1
    nrm = math.sqrt(n2)
    a0, a1, a2, a3 = a0 / nrm, a1 / nrm, a2 / nrm, a3 / nrm
    if a0 * S[0] + a1 * S[1] + a2 * S[2] + a3 * S[3] < 0.0:
        a0, a1, a2, a3 = -a0, -a1, -a2, -a3
    ps = program_at(P, t)
    ten, w0 = S[4], S[5]
    code, e0, e1, e2, r1 = law_and_hold(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P)
    if code >= 0:
        return 2
    S[0], S[1], S[2], S[3] = a0, a1, a2, a3
    S[6] = t
    S[7] = min(S[7], ten)
    S[8], S[9], S[10], S[11] = ten, w0, r1, t + h
    for i in range(16):
        S[12 + i] = ps[i]
    S[28], S[29], S[30] = e0, e1, e2
    S[31], S[32], S[33], S[34] = w0c, w1c, w2c, h
    out[0], out[1], out[2] = e0, e1, e2
    if P[5] > 0.5 and (S[5] < -P[3] or S[4] < P[4]):
        return -2
    return -1
