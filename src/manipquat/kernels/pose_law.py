"""The pose law (dual (3.1)–(3.3) or dual (3.12)) and the RK4 hold of (T, W0): PoseController.

The law is written in its general form (docs/equations.md, pose law): with Λ = T∘Λ⁺ and the
error M = Λ∘Λ̄° (body) or M* = Λ̄°∘Λ (inertial),

    body:      Q = ½(δW·δW − W0²) − W0 δW − W_vX × δW − Λ⁻¹∘Y∘Λ°,      δW = W_vX − W°_Z
    inertial:  Q = ½(ΔW·ΔW − W0²) − W0 ΔW − ΔW × W°_ξ − Λ°∘Y*∘Λ⁻¹,    ΔW = W_vξ − W°_ξ

W0' = scal Q and the command is E_vX = E°_Z + vect Q (body) or E_vX = Λ̄⁺∘(E°_ξ + vect Q)∘Λ⁺.
The gain operator Y of X = M − 1 and X' covers the three kinds of gains: component gains
``Y = (k_r X' + l_r X) + s (k_p X'_s + k' X' + l_p X_s + l' X)`` (dual-number gains K = k + s k',
L = l + s l' have k_r = k_p = k, l_r = l_p = l; split gains have k' = l' = 0), or dual
quaternions, Y = K∘X' + L∘X (body) and Y* = X'∘K + X∘L (inertial). Each gives
2M'' + Y = 0 exactly.

Dual quaternions are tuples of 8 floats [real wxyz, dual wxyz], screws tuples of 6 [ω, v].
:func:`pose_update` is one PoseController.update (law at t, RK4 hold of the four states over
[t, t + h] with the tool predicted to move under the held command); :func:`pose_evaluate` is the
pure law for continuous-time simulation. Layouts: :mod:`.pose_layout`.
"""

from __future__ import annotations

import math

from ._jit import kernel
from .layout import BAD_INPUT, NONFINITE_STATE, OK, RECOVERY_DUE
from .pose_layout import (
    C_G,
    C_LEN,
    C_P,
    C_PR,
    C_S,
    CMD,
    ERR,
    G_STRIDE,
    HOLD,
    LAM,
    MIN_TEN,
    P_ACC_RUNAWAY,
    P_BODY,
    P_DQ,
    P_DT_MAX,
    P_EPS_RUNAWAY,
    P_KD,
    P_KP,
    P_KQ,
    P_KR,
    P_LD,
    P_LP,
    P_LQ,
    P_LR,
    P_NATIVE,
    P_OMEGA_MAX,
    P_POS_MAX,
    P_RECOVERY,
    P_TEN_LIMIT,
    P_TEN_MAX,
    P_TIME_GAP,
    P_V_MAX,
    P_W0_LIMIT,
    PENDING,
    PRED,
    RATE,
    RECOVERED,
    REJECTED,
    SATURATED,
    SIGN,
    T_LAST,
    T_STATE,
    TEN,
    W0,
)
from .profile import program_at, quintic

__all__ = [
    "native_program_at",
    "pose_evaluate",
    "pose_evaluate_native",
    "pose_law",
    "pose_update",
    "pose_update_native",
    "pose_update_packed",
    "rk4_hold",
]


@kernel(inline=True)
def qmul(p0, p1, p2, p3, q0, q1, q2, q3):  # type: ignore[no-untyped-def]
    """The Hamilton product p∘q (4-tuple)."""
    return (
        p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
        p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
        p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
        p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0,
    )


@kernel(inline=True)
def dqmul(A, B):  # type: ignore[no-untyped-def]
    """The dual-quaternion product A∘B = a∘b + s (a∘b_s + a_s∘b) (8-tuples)."""
    r0, r1, r2, r3 = qmul(A[0], A[1], A[2], A[3], B[0], B[1], B[2], B[3])
    x0, x1, x2, x3 = qmul(A[0], A[1], A[2], A[3], B[4], B[5], B[6], B[7])
    y0, y1, y2, y3 = qmul(A[4], A[5], A[6], A[7], B[0], B[1], B[2], B[3])
    return (r0, r1, r2, r3, x0 + y0, x1 + y1, x2 + y2, x3 + y3)


@kernel(inline=True)
def dqconj(A):  # type: ignore[no-untyped-def]
    """Ā: the quaternion conjugate of both parts."""
    return (A[0], -A[1], -A[2], -A[3], A[4], -A[5], -A[6], -A[7])


@kernel(inline=True)
def unit_pose(a0, a1, a2, a3, r0, r1, r2):  # type: ignore[no-untyped-def]
    """Λ⁺ = λ⁺ + s ½ r∘λ⁺ for a unit λ⁺ and the origin r on base axes."""
    s0, s1, s2, s3 = qmul(0.0, r0, r1, r2, a0, a1, a2, a3)
    return (a0, a1, a2, a3, 0.5 * s0, 0.5 * s1, 0.5 * s2, 0.5 * s3)


@kernel(inline=True)
def unit_part(A):  # type: ignore[no-untyped-def]
    """Λ⁺ of Λ = T∘Λ⁺: λ/|λ| and (λ_s − (λ⁺·λ_s) λ⁺)/|λ|."""
    n = math.sqrt(A[0] * A[0] + A[1] * A[1] + A[2] * A[2] + A[3] * A[3])
    u0, u1, u2, u3 = A[0] / n, A[1] / n, A[2] / n, A[3] / n
    d = u0 * A[4] + u1 * A[5] + u2 * A[6] + u3 * A[7]
    return (u0, u1, u2, u3, (A[4] - d * u0) / n, (A[5] - d * u1) / n, (A[6] - d * u2) / n,
            (A[7] - d * u3) / n)  # fmt: skip


@kernel(inline=True)
def screw_dq(w0, w1, w2, v0, v1, v2):  # type: ignore[no-untyped-def]
    """The pure dual quaternion (0, ω) + s (0, v)."""
    return (0.0, w0, w1, w2, 0.0, v0, v1, v2)


@kernel(inline=True)
def _gain(X, D, P):  # type: ignore[no-untyped-def]
    """The gain operator Y of X = M − 1 and D = M' (module docs), body side (left)."""
    if P[P_DQ] > 0.5:
        K = (P[P_KQ], P[P_KQ + 1], P[P_KQ + 2], P[P_KQ + 3], P[P_KQ + 4], P[P_KQ + 5],
             P[P_KQ + 6], P[P_KQ + 7])  # fmt: skip
        L = (P[P_LQ], P[P_LQ + 1], P[P_LQ + 2], P[P_LQ + 3], P[P_LQ + 4], P[P_LQ + 5],
             P[P_LQ + 6], P[P_LQ + 7])  # fmt: skip
        if P[P_BODY] > 0.5:
            a = dqmul(K, D)
            b = dqmul(L, X)
        else:
            a = dqmul(D, K)
            b = dqmul(X, L)
        return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5],
                a[6] + b[6], a[7] + b[7])  # fmt: skip
    kr, lr, kp, lp, kd, ld = P[P_KR], P[P_LR], P[P_KP], P[P_LP], P[P_KD], P[P_LD]
    return (
        kr * D[0] + lr * X[0],
        kr * D[1] + lr * X[1],
        kr * D[2] + lr * X[2],
        kr * D[3] + lr * X[3],
        kp * D[4] + kd * D[0] + lp * X[4] + ld * X[0],
        kp * D[5] + kd * D[1] + lp * X[5] + ld * X[1],
        kp * D[6] + kd * D[2] + lp * X[6] + ld * X[2],
        kp * D[7] + kd * D[3] + lp * X[7] + ld * X[3],
    )


@kernel
def pose_law(Lp, W, G, o, tt, ts, w0, v0, P):  # type: ignore[no-untyped-def]
    """The law at one instant: (E_vX (6), W0' (2), the error M or M* (8)) as one 24-tuple.

    ``Lp`` the unit, sign-continuous measured pose Λ⁺ (8-tuple), ``W`` the measured LOCAL screw
    (ω_vX, v_vX) (6-tuple), G[o:o + 19] the signed program (:mod:`.pose_layout`), T = (tt, ts),
    W0 = (w0, v0), P the gains (module docs for the law). E_vX = (ε_vX, a_vX) are on tool axes
    in both variants: a_vX = d/dt v_vX (Pinocchio LOCAL spatial acceleration).
    """
    body = P[P_BODY] > 0.5
    Lo = unit_pose(G[o], G[o + 1], G[o + 2], G[o + 3], G[o + 4], G[o + 5], G[o + 6])
    Lob = dqconj(Lo)
    Lpb = dqconj(Lp)
    if body:
        d0, d1, d2 = W[0] - G[o + 7], W[1] - G[o + 8], W[2] - G[o + 9]
        e0, e1, e2 = W[3] - G[o + 10], W[4] - G[o + 11], W[5] - G[o + 12]
        # W_vX × δW
        c0 = W[1] * d2 - W[2] * d1
        c1 = W[2] * d0 - W[0] * d2
        c2 = W[0] * d1 - W[1] * d0
        c3 = W[1] * e2 - W[2] * e1 + W[4] * d2 - W[5] * d1
        c4 = W[2] * e0 - W[0] * e2 + W[5] * d0 - W[3] * d2
        c5 = W[0] * e1 - W[1] * e0 + W[3] * d1 - W[4] * d0
        D = (w0, d0, d1, d2, v0, e0, e1, e2)
        A = dqmul(Lp, Lob)
        B = dqmul(dqmul(Lp, D), Lob)
    else:
        Wx = dqmul(dqmul(Lp, screw_dq(W[0], W[1], W[2], W[3], W[4], W[5])), Lpb)
        Wo = dqmul(dqmul(Lo, screw_dq(G[o + 7], G[o + 8], G[o + 9], G[o + 10], G[o + 11],
                                      G[o + 12])), Lob)  # fmt: skip
        d0, d1, d2 = Wx[1] - Wo[1], Wx[2] - Wo[2], Wx[3] - Wo[3]
        e0, e1, e2 = Wx[5] - Wo[5], Wx[6] - Wo[6], Wx[7] - Wo[7]
        x0, x1, x2, y0, y1, y2 = Wo[1], Wo[2], Wo[3], Wo[5], Wo[6], Wo[7]
        # ΔW × W°_ξ
        c0 = d1 * x2 - d2 * x1
        c1 = d2 * x0 - d0 * x2
        c2 = d0 * x1 - d1 * x0
        c3 = d1 * y2 - d2 * y1 + e1 * x2 - e2 * x1
        c4 = d2 * y0 - d0 * y2 + e2 * x0 - e0 * x2
        c5 = d0 * y1 - d1 * y0 + e0 * x1 - e1 * x0
        D = (w0, d0, d1, d2, v0, e0, e1, e2)
        A = dqmul(Lob, Lp)
        B = dqmul(dqmul(Lob, D), Lp)
    # M = T A, M' = ½ T B
    M = (tt * A[0], tt * A[1], tt * A[2], tt * A[3], tt * A[4] + ts * A[0],
         tt * A[5] + ts * A[1], tt * A[6] + ts * A[2], tt * A[7] + ts * A[3])  # fmt: skip
    X = (M[0] - 1.0, M[1], M[2], M[3], M[4], M[5], M[6], M[7])
    h0, h1 = 0.5 * tt, 0.5 * ts
    Md = (h0 * B[0], h0 * B[1], h0 * B[2], h0 * B[3], h0 * B[4] + h1 * B[0],
          h0 * B[5] + h1 * B[1], h0 * B[6] + h1 * B[2], h0 * B[7] + h1 * B[3])  # fmt: skip
    Y = _gain(X, Md, P)
    Z = dqmul(dqmul(Lpb, Y), Lo) if body else dqmul(dqmul(Lo, Y), Lpb)
    ti = 1.0 / tt
    tsi = -ts * ti * ti  # T⁻¹ = 1/t − s t_s/t²
    z = (ti * Z[0], ti * Z[1], ti * Z[2], ti * Z[3], ti * Z[4] + tsi * Z[0],
         ti * Z[5] + tsi * Z[1], ti * Z[6] + tsi * Z[2], ti * Z[7] + tsi * Z[3])  # fmt: skip
    dd_r = d0 * d0 + d1 * d1 + d2 * d2
    dd_d = 2.0 * (d0 * e0 + d1 * e1 + d2 * e2)
    rw = 0.5 * (dd_r - w0 * w0) - z[0]
    rv = 0.5 * dd_d - w0 * v0 - z[4]
    q0 = -w0 * d0 - c0 - z[1]
    q1 = -w0 * d1 - c1 - z[2]
    q2 = -w0 * d2 - c2 - z[3]
    q3 = -(w0 * e0 + v0 * d0) - c3 - z[5]
    q4 = -(w0 * e1 + v0 * d1) - c4 - z[6]
    q5 = -(w0 * e2 + v0 * d2) - c5 - z[7]
    if body:
        E = (G[o + 13] + q0, G[o + 14] + q1, G[o + 15] + q2, G[o + 16] + q3, G[o + 17] + q4,
             G[o + 18] + q5)  # fmt: skip
    else:
        Eo = dqmul(dqmul(Lo, screw_dq(G[o + 13], G[o + 14], G[o + 15], G[o + 16], G[o + 17],
                                      G[o + 18])), Lob)  # fmt: skip
        Ex = screw_dq(Eo[1] + q0, Eo[2] + q1, Eo[3] + q2, Eo[5] + q3, Eo[6] + q4, Eo[7] + q5)
        Eb = dqmul(dqmul(Lpb, Ex), Lp)
        E = (Eb[1], Eb[2], Eb[3], Eb[5], Eb[6], Eb[7])
    return (E[0], E[1], E[2], E[3], E[4], E[5], rw, rv,
            M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7])  # fmt: skip


@kernel(inline=True)
def _half_rate(L, W0c, W1c, W2c, W3c, W4c, W5c):  # type: ignore[no-untyped-def]
    """½ Λ∘W: the rate of a pose moving with the body screw W."""
    R = dqmul(L, screw_dq(W0c, W1c, W2c, W3c, W4c, W5c))
    return (0.5 * R[0], 0.5 * R[1], 0.5 * R[2], 0.5 * R[3], 0.5 * R[4], 0.5 * R[5],
            0.5 * R[6], 0.5 * R[7])  # fmt: skip


@kernel(inline=True)
def _axpy(L, c, K):  # type: ignore[no-untyped-def]
    return (L[0] + c * K[0], L[1] + c * K[1], L[2] + c * K[2], L[3] + c * K[3],
            L[4] + c * K[4], L[5] + c * K[5], L[6] + c * K[6], L[7] + c * K[7])  # fmt: skip


@kernel(inline=True)
def _rates(tt, ts, w0, v0, rw, rv):  # type: ignore[no-untyped-def]
    """d/dt (t, t_s, ω0, v0): T' = ½ W0 T and the law's W0'."""
    return 0.5 * w0 * tt, 0.5 * (w0 * ts + v0 * tt), rw, rv


@kernel
def rk4_hold(h, Lp, W, E, k1, st, G, P):  # type: ignore[no-untyped-def]
    """(T, W0) at t + h and the predicted Λ⁺(t + h): one RK4 step of the predicted loop.

    The tool moves under the held command E (W' = E, 2Λ⁺' = Λ⁺∘W) from (Λ⁺, W) at t; the
    program is G's stages at t + h/2 (offset 19) and t + h (offset 38); ``k1`` the rates at t,
    ``st`` = (t, t_s, ω0, v0). The law sees the unit part of each stage pose.
    """
    cc = 0.5 * h
    W2 = (W[0] + cc * E[0], W[1] + cc * E[1], W[2] + cc * E[2], W[3] + cc * E[3],
          W[4] + cc * E[4], W[5] + cc * E[5])  # fmt: skip
    W4 = (W[0] + h * E[0], W[1] + h * E[1], W[2] + h * E[2], W[3] + h * E[3],
          W[4] + h * E[4], W[5] + h * E[5])  # fmt: skip
    g1 = _half_rate(Lp, W[0], W[1], W[2], W[3], W[4], W[5])
    L2 = _axpy(Lp, cc, g1)
    y2 = (st[0] + cc * k1[0], st[1] + cc * k1[1], st[2] + cc * k1[2], st[3] + cc * k1[3])
    r = pose_law(unit_part(L2), W2, G, G_STRIDE, y2[0], y2[1], y2[2], y2[3], P)
    k2 = _rates(y2[0], y2[1], y2[2], y2[3], r[6], r[7])
    g2 = _half_rate(L2, W2[0], W2[1], W2[2], W2[3], W2[4], W2[5])
    L3 = _axpy(Lp, cc, g2)
    y3 = (st[0] + cc * k2[0], st[1] + cc * k2[1], st[2] + cc * k2[2], st[3] + cc * k2[3])
    r = pose_law(unit_part(L3), W2, G, G_STRIDE, y3[0], y3[1], y3[2], y3[3], P)
    k3 = _rates(y3[0], y3[1], y3[2], y3[3], r[6], r[7])
    g3 = _half_rate(L3, W2[0], W2[1], W2[2], W2[3], W2[4], W2[5])
    L4 = _axpy(Lp, h, g3)
    y4 = (st[0] + h * k3[0], st[1] + h * k3[1], st[2] + h * k3[2], st[3] + h * k3[3])
    r = pose_law(unit_part(L4), W4, G, 2 * G_STRIDE, y4[0], y4[1], y4[2], y4[3], P)
    k4 = _rates(y4[0], y4[1], y4[2], y4[3], r[6], r[7])
    g4 = _half_rate(L4, W4[0], W4[1], W4[2], W4[3], W4[4], W4[5])
    h6 = h / 6.0
    Ln = unit_part((
        Lp[0] + h6 * (g1[0] + 2.0 * g2[0] + 2.0 * g3[0] + g4[0]),
        Lp[1] + h6 * (g1[1] + 2.0 * g2[1] + 2.0 * g3[1] + g4[1]),
        Lp[2] + h6 * (g1[2] + 2.0 * g2[2] + 2.0 * g3[2] + g4[2]),
        Lp[3] + h6 * (g1[3] + 2.0 * g2[3] + 2.0 * g3[3] + g4[3]),
        Lp[4] + h6 * (g1[4] + 2.0 * g2[4] + 2.0 * g3[4] + g4[4]),
        Lp[5] + h6 * (g1[5] + 2.0 * g2[5] + 2.0 * g3[5] + g4[5]),
        Lp[6] + h6 * (g1[6] + 2.0 * g2[6] + 2.0 * g3[6] + g4[6]),
        Lp[7] + h6 * (g1[7] + 2.0 * g2[7] + 2.0 * g3[7] + g4[7]),
    ))  # fmt: skip
    return (
        st[0] + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        st[1] + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        st[2] + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        st[3] + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        Ln,
    )


@kernel(inline=True)
def _measured(lam, pos, om, vel, ref0, ref1, ref2, ref3):  # type: ignore[no-untyped-def]
    """(Λ⁺, W) from a measurement: λ⁺ normalized and aligned with ``ref`` (sign-continuous)."""
    a0, a1, a2, a3 = lam[0], lam[1], lam[2], lam[3]
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    a0, a1, a2, a3 = a0 / n, a1 / n, a2 / n, a3 / n
    if a0 * ref0 + a1 * ref1 + a2 * ref2 + a3 * ref3 < 0.0:
        a0, a1, a2, a3 = -a0, -a1, -a2, -a3
    Lp = unit_pose(a0, a1, a2, a3, pos[0], pos[1], pos[2])
    return Lp, (om[0], om[1], om[2], vel[0], vel[1], vel[2])


@kernel
def pose_evaluate(lam, pos, om, vel, st, G, P, out):  # type: ignore[no-untyped-def]
    """The pure law for a simulator: out[0:6] = E_vX, out[6:10] = d/dt (t, t_s, ω0, v0).

    λ⁺ is normalized and taken with its given sign (the caller keeps it sign-continuous);
    G[0:19] is the signed program at t and st = (t, t_s, ω0, v0). Returns OK, or
    NONFINITE_STATE when the result is not finite.
    """
    Lp, W = _measured(lam, pos, om, vel, lam[0], lam[1], lam[2], lam[3])
    tt, ts, w0, v0 = st[0], st[1], st[2], st[3]
    r = pose_law(Lp, W, G, 0, tt, ts, w0, v0, P)
    k = _rates(tt, ts, w0, v0, r[6], r[7])
    for i in range(6):
        out[i] = r[i]
    out[6], out[7], out[8], out[9] = k[0], k[1], k[2], k[3]
    s = 0.0
    for i in range(10):
        s += out[i]
    return OK if math.isfinite(s) else NONFINITE_STATE


@kernel
def pose_update(t, h, lam, pos, om, vel, S, P, out, G):  # type: ignore[no-untyped-def]
    """One PoseController.update: the command into out (6), S advanced over the hold h.

    Reads λ⁺ (4, any length and sign), r (3), ω_vX and v_vX (3 each, Pinocchio LOCAL) at t and
    the signed program G at t, t + h/2, t + h. Returns OK; RECOVERY_DUE when ω0 < −limit or
    t is outside [P_TEN_LIMIT, P_TEN_MAX] after the step (S[PENDING] is set); BAD_INPUT for a
    call the kernel refuses: not reset, a recovery pending, a time or hold out of range (a
    clock step t − t_last above P_TIME_GAP after an update among them), |ω|, |v| or |r| beyond
    P_OMEGA_MAX, P_V_MAX, P_POS_MAX, or a law output above P_EPS_RUNAWAY (|ε|) or
    P_ACC_RUNAWAY (|a|), a runaway that ``out`` then holds; NONFINITE_STATE for a non-finite
    command or state. S is untouched in the last two cases.
    """
    om_max, v_max, r_max = P[P_OMEGA_MAX], P[P_V_MAX], P[P_POS_MAX]
    n2 = lam[0] * lam[0] + lam[1] * lam[1] + lam[2] * lam[2] + lam[3] * lam[3]
    tl = S[T_LAST]
    if not (
        S[SIGN] != 0.0
        and S[PENDING] == 0.0
        and math.isfinite(t + h)
        and 1e-290 < n2 < 1e290
        and 0.0 < h <= P[P_DT_MAX]
        and om[0] * om[0] + om[1] * om[1] + om[2] * om[2] <= om_max * om_max
        and vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2] <= v_max * v_max
        and pos[0] * pos[0] + pos[1] * pos[1] + pos[2] * pos[2] <= r_max * r_max
        and t >= tl - 1e-9 * max(1.0, abs(tl))
        and (t - tl <= P[P_TIME_GAP] or S[HOLD] == 0.0)
    ):
        return BAD_INPUT
    Lp, W = _measured(lam, pos, om, vel, S[LAM], S[LAM + 1], S[LAM + 2], S[LAM + 3])
    tt, ts, w0, v0 = S[TEN], S[TEN + 1], S[W0], S[W0 + 1]
    r = pose_law(Lp, W, G, 0, tt, ts, w0, v0, P)
    fin = 0.0
    for i in range(16):
        fin += r[i]
    if not math.isfinite(fin):
        return NONFINITE_STATE
    E = (r[0], r[1], r[2], r[3], r[4], r[5])
    for i in range(6):
        out[i] = E[i]
    e_max, a_max = P[P_EPS_RUNAWAY], P[P_ACC_RUNAWAY]
    if not (E[0] * E[0] + E[1] * E[1] + E[2] * E[2] <= e_max * e_max
            and E[3] * E[3] + E[4] * E[4] + E[5] * E[5] <= a_max * a_max):  # fmt: skip
        return BAD_INPUT  # a runaway, not a command: the checked path recovers or raises
    k1 = _rates(tt, ts, w0, v0, r[6], r[7])
    y = rk4_hold(h, Lp, W, E, k1, (tt, ts, w0, v0), G, P)
    Ln = y[4]
    if not (math.isfinite(y[0] + y[1] + y[2] + y[3]) and y[0] > 0.0):
        return NONFINITE_STATE
    for i in range(4):
        S[LAM + i] = Lp[i]
        S[RATE + i] = k1[i]
    S[TEN], S[TEN + 1], S[W0], S[W0 + 1] = y[0], y[1], y[2], y[3]
    for i in range(8):
        S[ERR + i] = r[8 + i]
    for i in range(6):
        S[CMD + i] = E[i]
    # the prediction at t + h: λ⁺, r = 2 vect(λ_s∘λ̄), W + h E
    S[PRED], S[PRED + 1], S[PRED + 2], S[PRED + 3] = Ln[0], Ln[1], Ln[2], Ln[3]
    p = qmul(Ln[4], Ln[5], Ln[6], Ln[7], Ln[0], -Ln[1], -Ln[2], -Ln[3])
    S[PRED + 4], S[PRED + 5], S[PRED + 6] = 2.0 * p[1], 2.0 * p[2], 2.0 * p[3]
    for i in range(6):
        S[PRED + 7 + i] = W[i] + h * E[i]
    S[T_LAST] = t
    S[T_STATE] = t + h
    S[HOLD] = h
    S[MIN_TEN] = min(S[MIN_TEN], tt)
    S[SATURATED] = 0.0
    S[REJECTED] = 0.0
    S[RECOVERED] = 0.0
    if P[P_RECOVERY] > 0.5 and (
        y[2] < -P[P_W0_LIMIT] or y[0] < P[P_TEN_LIMIT] or y[0] > P[P_TEN_MAX]
    ):
        S[PENDING] = 1.0
        return RECOVERY_DUE
    return OK


@kernel(inline=True)
def native_program_at(PR, t, G, o):  # type: ignore[no-untyped-def]
    """G[o:o + 19] = the signed program at t of a line move the kernel evaluates itself.

    PR[8:25] are the turn's 17 floats (:mod:`.layout`, sign applied; :func:`.profile.program_at`),
    PR[25:28] the start origin r_s and PR[28:31] the displacement d: r° = r_s + d s(τ) on the
    turn's quintic profile, v°_Z = R°ᵀ r°', a°_Z = R°ᵀ r°'' − ω°_Z × v°_Z.
    """
    ps = program_at(PR, t)
    T = PR[23]
    s, ds, dds = quintic((t - PR[22]) / T)
    s, d1, d2 = float(s), float(ds) / T, float(dds) / (T * T)
    a0, a1, a2, a3 = ps[0], ps[1], ps[2], ps[3]
    # rows of Rᵀ = columns of R(λ°)
    r00 = 1.0 - 2.0 * (a2 * a2 + a3 * a3)
    r01 = 2.0 * (a1 * a2 - a0 * a3)
    r02 = 2.0 * (a1 * a3 + a0 * a2)
    r10 = 2.0 * (a1 * a2 + a0 * a3)
    r11 = 1.0 - 2.0 * (a1 * a1 + a3 * a3)
    r12 = 2.0 * (a2 * a3 - a0 * a1)
    r20 = 2.0 * (a1 * a3 - a0 * a2)
    r21 = 2.0 * (a2 * a3 + a0 * a1)
    r22 = 1.0 - 2.0 * (a1 * a1 + a2 * a2)
    x, y, z = PR[28], PR[29], PR[30]
    u0 = r00 * x + r10 * y + r20 * z  # Rᵀ d
    u1 = r01 * x + r11 * y + r21 * z
    u2 = r02 * x + r12 * y + r22 * z
    w0, w1, w2 = ps[4], ps[5], ps[6]
    v0, v1, v2 = u0 * d1, u1 * d1, u2 * d1
    G[o], G[o + 1], G[o + 2], G[o + 3] = a0, a1, a2, a3
    G[o + 4], G[o + 5], G[o + 6] = PR[25] + x * s, PR[26] + y * s, PR[27] + z * s
    G[o + 7], G[o + 8], G[o + 9] = w0, w1, w2
    G[o + 10], G[o + 11], G[o + 12] = v0, v1, v2
    G[o + 13], G[o + 14], G[o + 15] = ps[7], ps[8], ps[9]
    G[o + 16] = u0 * d2 - (w1 * v2 - w2 * v1)
    G[o + 17] = u1 * d2 - (w2 * v0 - w0 * v2)
    G[o + 18] = u2 * d2 - (w0 * v1 - w1 * v0)


@kernel
def pose_update_native(t, h, lam, pos, om, vel, S, P, out, G, PR):  # type: ignore[no-untyped-def]
    """:func:`pose_update` for a program the kernel evaluates itself.

    PR describes the program (:func:`native_program_at`); G is scratch space of
    :data:`~.pose_layout.G_LEN` floats.
    """
    if not math.isfinite(t + h):
        return BAD_INPUT
    native_program_at(PR, t, G, 0)
    native_program_at(PR, t + 0.5 * h, G, G_STRIDE)
    native_program_at(PR, t + h, G, 2 * G_STRIDE)
    return pose_update(t, h, lam, pos, om, vel, S, P, out, G)


@kernel
def pose_update_packed(t, h, lam, pos, om, vel, C, out):  # type: ignore[no-untyped-def]
    """:func:`pose_update_native` or :func:`pose_update` (``P[P_NATIVE]``) on the packed ``C``.

    ``C`` = [S, P, G, PR] (:mod:`.pose_layout`): the controller in one argument.
    """
    S, P, G, PR = C[C_S:C_P], C[C_P:C_G], C[C_G:C_PR], C[C_PR:C_LEN]
    if P[P_NATIVE] > 0.5:
        return pose_update_native(t, h, lam, pos, om, vel, S, P, out, G, PR)
    return pose_update(t, h, lam, pos, om, vel, S, P, out, G)


@kernel
def pose_evaluate_native(t, lam, pos, om, vel, st, G, P, out, PR):  # type: ignore[no-untyped-def]
    """:func:`pose_evaluate` at t for a program the kernel evaluates itself (PR)."""
    native_program_at(PR, t, G, 0)
    return pose_evaluate(lam, pos, om, vel, st, G, P, out)
