"""Compiled per-step kernel of :func:`manipquat.fastsim.simulate_fast` (optional, needs numba).

Everything of one sampled step except the Pinocchio calls: λ from the rotation
matrix (sign-continuous), the controller update (law (3.2)/(3.3) or (3.12) and
the RK4 prediction of |λ|, ω0, exactly as :class:`FastController`), the map
ε → q̈ (adjugate, damped least squares or the redundant posture form, as
``Manipulator._solve``), the joint limits, the exact double-integrator update,
and the recording of the sample. Tests keep it equal to the Python path.

Packed arrays (one argument each, to keep the call cheap):

* ``S`` state: [λ_ref (4), |λ|, ω0]
* ``P`` parameters: [k, l, body, σ0, ρ_max, K_p, K_d, n, program (17), amax (n),
  vmax (n), lo (n), hi (n), posture (n)]; program = [λ_s (4), λ_s∘n (4), n_Z (3),
  n_ξ (3), t0, T, Θ] with the sign applied
* ``R`` record row (N, W): q, q̇, q̈, λ, λ°, ω, ε, |λ|, ω0, flags (3), J (3n)
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

_JIT: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}
_TWO_PI_3 = 2.0 * math.pi / 3.0


@numba.njit(inline="always", **_JIT)
def _prog(P, t):  # type: ignore[no-untyped-def]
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


@numba.njit(**_JIT)
def _sigma_min(a00, a01, a02, a11, a12, a22, det_a):  # type: ignore[no-untyped-def]
    qm = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - qm, a11 - qm, a22 - qm
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1
    if p2 <= 1e-300:
        return math.sqrt(max(qm, 0.0))
    p = math.sqrt(p2 / 6.0)
    det_b = (
        b00 * (b11 * b22 - a12 * a12)
        - a01 * (a01 * b22 - a12 * a02)
        + a02 * (a01 * a12 - b11 * a02)
    )
    r = min(max(det_b / (2.0 * p * p * p), -1.0), 1.0)
    phi = math.acos(r) / 3.0
    l1 = qm + 2.0 * p * math.cos(phi)
    l3 = qm + 2.0 * p * math.cos(phi + _TWO_PI_3)
    l2 = 3.0 * qm - l1 - l3
    if l2 > 0.0 and l1 > 0.0:
        l3 = min(max(det_a / (l1 * l2), 0.0), l2)
    return math.sqrt(max(l3, 0.0))


@numba.njit(inline="always", **_JIT)
def _measure(rot, wb, S, body):  # type: ignore[no-untyped-def]
    """λ⁺ from R (Shepperd, sign-continuous with S[0:4], stored there) and ω in the law's frame."""
    # --- λ from the rotation matrix (Shepperd), sign-continuous with S[0:4]
    m00, m01, m02 = rot[0, 0], rot[0, 1], rot[0, 2]
    m10, m11, m12 = rot[1, 0], rot[1, 1], rot[1, 2]
    m20, m21, m22 = rot[2, 0], rot[2, 1], rot[2, 2]
    tr = m00 + m11 + m22
    if tr >= m00 and tr >= m11 and tr >= m22:
        s = 2.0 * math.sqrt(max(1.0 + tr, 0.0))
        a0, a1, a2, a3 = 0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s
    elif m00 >= m11 and m00 >= m22:
        s = 2.0 * math.sqrt(max(1.0 + m00 - m11 - m22, 0.0))
        a0, a1, a2, a3 = (m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s
    elif m11 >= m22:
        s = 2.0 * math.sqrt(max(1.0 - m00 + m11 - m22, 0.0))
        a0, a1, a2, a3 = (m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(max(1.0 - m00 - m11 + m22, 0.0))
        a0, a1, a2, a3 = (m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s
    kk = 1.0 / math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    a0, a1, a2, a3 = a0 * kk, a1 * kk, a2 * kk, a3 * kk
    if a0 * S[0] + a1 * S[1] + a2 * S[2] + a3 * S[3] < 0.0:
        a0, a1, a2, a3 = -a0, -a1, -a2, -a3
    S[0], S[1], S[2], S[3] = a0, a1, a2, a3
    if body:
        w0c, w1c, w2c = wb[0], wb[1], wb[2]
    else:
        w0c = m00 * wb[0] + m01 * wb[1] + m02 * wb[2]
        w1c = m10 * wb[0] + m11 * wb[1] + m12 * wb[2]
        w2c = m20 * wb[0] + m21 * wb[1] + m22 * wb[2]
    return a0, a1, a2, a3, w0c, w1c, w2c


@numba.njit(inline="always", **_JIT)
def _control(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P):  # type: ignore[no-untyped-def]
    """FastController.update: returns (code, ε); advances S[4:6] = (|λ|, ω0)."""
    k, l, body = P[0], P[1], P[2] > 0.5
    ten, w0 = S[4], S[5]
    L0, L1, L2, L3 = ps[0], ps[1], ps[2], ps[3]
    lt = l / ten
    if body:
        d0, d1, d2 = w0c - ps[4], w1c - ps[5], w2c - ps[6]
        s0 = a0 * L0 + a1 * L1 + a2 * L2 + a3 * L3
        s1 = a0 * L1 - a1 * L0 - a2 * L3 + a3 * L2
        s2 = a0 * L2 + a1 * L3 - a2 * L0 - a3 * L1
        s3 = a0 * L3 - a1 * L2 + a2 * L1 - a3 * L0
        c0 = w1c * d2 - w2c * d1
        c1 = w2c * d0 - w0c * d2
        c2 = w0c * d1 - w1c * d0
        e0b, e1b, e2b = ps[7], ps[8], ps[9]
        oi = 4
    else:
        x0, x1, x2 = ps[10], ps[11], ps[12]
        d0, d1, d2 = w0c - x0, w1c - x1, w2c - x2
        s0 = L0 * a0 + L1 * a1 + L2 * a2 + L3 * a3
        s1 = -L0 * a1 + L1 * a0 - L2 * a3 + L3 * a2
        s2 = -L0 * a2 + L1 * a3 + L2 * a0 - L3 * a1
        s3 = -L0 * a3 - L1 * a2 + L2 * a1 + L3 * a0
        c0 = d1 * x2 - d2 * x1
        c1 = d2 * x0 - d0 * x2
        c2 = d0 * x1 - d1 * x0
        e0b, e1b, e2b = ps[13], ps[14], ps[15]
        oi = 10
    dw2 = d0 * d0 + d1 * d1 + d2 * d2
    r1 = 0.5 * (dw2 - w0 * w0 - k * w0) + lt * s0 - l
    g = w0 + 0.5 * k
    e0 = e0b - c0 - g * d0 + lt * s1
    e1 = e1b - c1 - g * d1 + lt * s2
    e2 = e2b - c2 - g * d2 + lt * s3
    if not math.isfinite(e0 + e1 + e2 + r1):
        return 1, 0.0, 0.0, 0.0
    cc = 0.5 * h
    pm = _prog(P, t + cc)
    pe = _prog(P, t + h)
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
        kw = 0.5 * (um - wn * wn - k * wn) + (l / tn) * sc - l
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
    kw4 = 0.5 * (u0 * u0 + u1 * u1 + u2 * u2 - wn * wn - k * wn) + (l / tn) * sc - l
    kt4 = 0.5 * wn * tn
    h6 = h / 6.0
    ten_n = ten + h6 * (kt1 + 2.0 * kt2 + 2.0 * kt3 + kt4)
    w0_n = w0 + h6 * (r1 + 2.0 * kw2 + 2.0 * kw3 + kw4)
    if not (math.isfinite(ten_n + w0_n) and ten_n > 0.0):
        return 2, 0.0, 0.0, 0.0
    S[4], S[5] = ten_n, w0_n
    return -1, e0, e1, e2


@numba.njit(inline="always", **_JIT)
def _solve(e0, e1, e2, rot, jb, ab, q, dq, P, ddq):  # type: ignore[no-untyped-def]
    """Manipulator._solve: q̈ into ddq for ε (law frame); returns -1 or an error code."""
    n = q.shape[0]
    body = P[2] > 0.5
    m00, m01, m02 = rot[0, 0], rot[0, 1], rot[0, 2]
    m10, m11, m12 = rot[1, 0], rot[1, 1], rot[1, 2]
    m20, m21, m22 = rot[2, 0], rot[2, 1], rot[2, 2]
    det_j = 0.0
    j00 = j01 = j02 = j10 = j11 = j12 = j20 = j21 = j22 = 0.0
    f00 = f01 = f02 = 0.0
    if not body:
        e0, e1, e2 = (
            m00 * e0 + m10 * e1 + m20 * e2,
            m01 * e0 + m11 * e1 + m21 * e2,
            m02 * e0 + m12 * e1 + m22 * e2,
        )
    b0, b1, b2 = e0 - ab[0], e1 - ab[1], e2 - ab[2]
    s0_, rho_max = P[3], P[4]
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for j in range(n):
        a00 += jb[0, j] * jb[0, j]
        a01 += jb[0, j] * jb[1, j]
        a02 += jb[0, j] * jb[2, j]
        a11 += jb[1, j] * jb[1, j]
        a12 += jb[1, j] * jb[2, j]
        a22 += jb[2, j] * jb[2, j]
    if n == 3:
        j00, j01, j02 = jb[0, 0], jb[0, 1], jb[0, 2]
        j10, j11, j12 = jb[1, 0], jb[1, 1], jb[1, 2]
        j20, j21, j22 = jb[2, 0], jb[2, 1], jb[2, 2]
        f00 = j11 * j22 - j12 * j21
        f01 = j12 * j20 - j10 * j22
        f02 = j10 * j21 - j11 * j20
        det_j = j00 * f00 + j01 * f01 + j02 * f02
        det_a = det_j * det_j
    else:
        det_a = (
            a00 * (a11 * a22 - a12 * a12)
            - a01 * (a01 * a22 - a12 * a02)
            + a02 * (a01 * a12 - a11 * a02)
        )
    tra = a00 + a11 + a22
    rho2 = 0.0
    if not (4.0 * det_a >= s0_ * s0_ * tra * tra):
        sig = _sigma_min(a00, a01, a02, a11, a12, a22, det_a)
        if sig < s0_:
            tt = 1.0 - (sig / s0_) ** 2
            rho2 = rho_max * rho_max * tt * tt
    o = 8 + 17
    if n == 3 and rho2 == 0.0:
        if det_j == 0.0:
            return 3
        kd_ = 1.0 / det_j
        ddq[0] = (f00 * b0 + (j02 * j21 - j01 * j22) * b1 + (j01 * j12 - j02 * j11) * b2) * kd_
        ddq[1] = (f01 * b0 + (j00 * j22 - j02 * j20) * b1 + (j02 * j10 - j00 * j12) * b2) * kd_
        ddq[2] = (f02 * b0 + (j01 * j20 - j00 * j21) * b1 + (j00 * j11 - j01 * j10) * b2) * kd_
    else:
        z = np.zeros(n)
        jz0 = jz1 = jz2 = 0.0
        if n > 3:
            kp, kd = P[5], P[6]
            for j in range(n):
                zi = -kp * (q[j] - P[o + 4 * n + j]) - kd * dq[j]
                z[j] = zi
                jz0 += jb[0, j] * zi
                jz1 += jb[1, j] * zi
                jz2 += jb[2, j] * zi
        m00_, m11_, m22_ = a00 + rho2, a11 + rho2, a22 + rho2
        r0_, r1_, r2_ = b0 - jz0, b1 - jz1, b2 - jz2
        g00 = m11_ * m22_ - a12 * a12
        g01 = a02 * a12 - a01 * m22_
        g02 = a01 * a12 - a02 * m11_
        g11 = m00_ * m22_ - a02 * a02
        g12 = a01 * a02 - m00_ * a12
        g22 = m00_ * m11_ - a01 * a01
        det = m00_ * g00 + a01 * g01 + a02 * g02
        if det == 0.0:
            return 3
        kq = 1.0 / det
        y0 = (g00 * r0_ + g01 * r1_ + g02 * r2_) * kq
        y1 = (g01 * r0_ + g11 * r1_ + g12 * r2_) * kq
        y2 = (g02 * r0_ + g12 * r1_ + g22 * r2_) * kq
        for j in range(n):
            ddq[j] = z[j] + jb[0, j] * y0 + jb[1, j] * y1 + jb[2, j] * y2
    return -1


@numba.njit(**_JIT)
def step(i, t, h, last, rot, j6, wb, ab, q, dq, S, P, R):  # type: ignore[no-untyped-def]
    """One sampled step at sample i (state q, dq → next state, in place). Returns -1 or an error.

    ``j6`` is Pinocchio's 6 x n LOCAL frame Jacobian (angular rows 3:6 are used).
    """
    jb = j6[3:, :]
    n = q.shape[0]
    body = P[2] > 0.5
    a0, a1, a2, a3, w0c, w1c, w2c = _measure(rot, wb, S, body)
    ten, w0 = S[4], S[5]
    # --- record the sample (state at the tick, before the update)
    c = 0
    for j in range(n):
        R[i, c + j] = q[j]
        R[i, c + n + j] = dq[j]
    c = 3 * n
    R[i, c], R[i, c + 1], R[i, c + 2], R[i, c + 3] = a0, a1, a2, a3
    ps = _prog(P, t)
    R[i, c + 4], R[i, c + 5], R[i, c + 6], R[i, c + 7] = ps[0], ps[1], ps[2], ps[3]
    R[i, c + 8], R[i, c + 9], R[i, c + 10] = w0c, w1c, w2c
    R[i, c + 14] = ten
    R[i, c + 15] = w0
    cj = c + 19
    for r in range(3):
        for j in range(n):
            R[i, cj + r * n + j] = jb[r, j]
    if last:
        for j in range(n):
            R[i, 2 * n + j] = R[i - 1, 2 * n + j]
        for j in range(3):
            R[i, c + 11 + j] = R[i - 1, c + 11 + j]
            R[i, c + 16 + j] = R[i - 1, c + 16 + j]
        return -1
    # --- the controller (FastController.update)
    code, e0, e1, e2 = _control(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P)
    if code >= 0:
        return code
    R[i, c + 11], R[i, c + 12], R[i, c + 13] = e0, e1, e2
    ddq = np.empty(n)
    code = _solve(e0, e1, e2, rot, jb, ab, q, dq, P, ddq)
    if code >= 0:
        return code
    o = 8 + 17
    # --- limits (ManipulatorPlant.apply_limits), then the exact update
    ratio = 0.0
    for j in range(n):
        am = P[o + j]
        if am > 0.0:
            rr = abs(ddq[j]) / am
            if rr > ratio:
                ratio = rr
    fa = ratio > 1.0
    if fa:
        for j in range(n):
            ddq[j] = ddq[j] / ratio
    fv = False
    fp = False
    for j in range(n):
        vm, lo, hi = P[o + n + j], P[o + 2 * n + j], P[o + 3 * n + j]
        if (dq[j] >= vm and ddq[j] > 0.0) or (dq[j] <= -vm and ddq[j] < 0.0):
            ddq[j] = 0.0
            fv = True
        if (q[j] >= hi and ddq[j] > 0.0) or (q[j] <= lo and ddq[j] < 0.0):
            ddq[j] = 0.0
            fp = True
    R[i, c + 16] = 1.0 if fp else 0.0
    R[i, c + 17] = 1.0 if fv else 0.0
    R[i, c + 18] = 1.0 if fa else 0.0
    h2 = 0.5 * h * h
    tot = 0.0
    for j in range(n):
        R[i, 2 * n + j] = ddq[j]
        qn = q[j] + h * dq[j] + h2 * ddq[j]
        if fp and (q[j] >= P[o + 3 * n + j] or q[j] <= P[o + 2 * n + j]):
            qn = min(max(qn, P[o + 2 * n + j]), P[o + 3 * n + j])
        dq[j] = dq[j] + h * ddq[j]
        q[j] = qn
        tot += qn + dq[j]
    if not math.isfinite(tot):
        return 4
    return -1


@numba.njit(**_JIT)
def control_step(t, h, rot, j6, wb, ab, q, dq, S, P, out):  # type: ignore[no-untyped-def]
    """The user-loop step: λ, ω from the kinematics, controller update, ε → q̈ (no limits).

    ``j6`` is the 6 x n LOCAL Jacobian; ``out`` receives (ε (3), q̈ (n)); returns -1 or
    an error code.
    """
    jb = j6[3:, :]
    a0, a1, a2, a3, w0c, w1c, w2c = _measure(rot, wb, S, P[2] > 0.5)
    ps = _prog(P, t)
    code, e0, e1, e2 = _control(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P)
    if code >= 0:
        return code
    out[0], out[1], out[2] = e0, e1, e2
    return _solve(e0, e1, e2, rot, jb, ab, q, dq, P, out[3:])
