"""Compiled kernels of the per-step work around Pinocchio (optional, needs numba).

Used when numba is installed (``backend="auto"``) by
:meth:`Manipulator.end_link` / :meth:`Manipulator.joint_accelerations`
(:func:`end_link`, :func:`joint_accelerations`), by
:meth:`OrientationController.update` (:func:`controller_update`), and by the fused
loops of :mod:`manipquat.fastsim` (:func:`control_step`, :func:`step`). Pinocchio
runs one pass per step (``computeJointJacobiansTimeVariation``); the kernels read
its Data through views: λ from the rotation matrix (sign-continuous), ω_X, J_X,
J̇_X q̇; the controller update (law (3.2)/(3.3) or (3.12) and the RK4 prediction
of |λ|, ω0, exactly as :class:`FastController`); the map ε → q̈ (adjugate,
damped least squares or the redundant posture form, as ``Manipulator._solve``);
for :func:`step` also the joint limits, the exact double-integrator update and the
recording of the sample. Tests keep every kernel equal to the Python paths and to
the numpy references.

Packed arrays (one argument each, to keep the call cheap):

* ``W`` (the manipulator's): [λ_ref (4), R_f (9), support mask (n)], see :func:`_kin`
* ``buf`` kinematics: [λ (4), ω_X (3), J̇_X q̇ (3), R (9), J_X (3n)]
* ``S`` loop state: [the controller's last λ⁺ (4), |λ|, ω0]; controller state: see
  :func:`controller_update`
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


def entry_point(dispatcher: Any, *samples: Any) -> Any:
    """The compiled function of ``dispatcher`` for the argument types of ``samples``.

    Calling it skips the dispatcher's type resolution (measured: about 1 µs less per
    documented loop step, three calls). It does NOT check its arguments: callers pass
    exactly these types (float64, C-contiguous 1-d where the samples are; they test
    user arrays per call and use the dispatcher otherwise). Compiled or loaded from
    numba's cache here.
    """
    sig = tuple(numba.typeof(a) for a in samples)
    key = (dispatcher, sig)
    ep = _ENTRY_POINTS.get(key)
    if ep is None:
        ep = _ENTRY_POINTS[key] = dispatcher.compile(sig)
    return ep


_ENTRY_POINTS: dict[Any, Any] = {}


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
def _lam_from_rot(rot, S):  # type: ignore[no-untyped-def]
    """Unit λ of R (Shepperd), sign-continuous with S[0:4] (λ · S[0:4] >= 0), stored there."""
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
    return a0, a1, a2, a3


@numba.njit(inline="always", **_JIT)
def _measured(buf, body, S):  # type: ignore[no-untyped-def]
    """λ⁺ and ω in the law's frame from the packed kinematics ``buf`` of :func:`_kin`.

    λ⁺ is made sign-continuous with the controller's last λ⁺ S[0:4] and stored there.
    """
    a0, a1, a2, a3 = buf[0], buf[1], buf[2], buf[3]
    if a0 * S[0] + a1 * S[1] + a2 * S[2] + a3 * S[3] < 0.0:
        a0, a1, a2, a3 = -a0, -a1, -a2, -a3
    S[0], S[1], S[2], S[3] = a0, a1, a2, a3
    if body:
        w0c, w1c, w2c = buf[4], buf[5], buf[6]
    else:  # ω_ξ = R ω_X
        w0c = buf[10] * buf[4] + buf[11] * buf[5] + buf[12] * buf[6]
        w1c = buf[13] * buf[4] + buf[14] * buf[5] + buf[15] * buf[6]
        w2c = buf[16] * buf[4] + buf[17] * buf[5] + buf[18] * buf[6]
    return a0, a1, a2, a3, w0c, w1c, w2c


@numba.njit(inline="always", **_JIT)
def _control(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P):  # type: ignore[no-untyped-def]
    """FastController.update: returns (code, ε, ω0 rate at t); advances S[4:6] = (|λ|, ω0)."""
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
        return 1, 0.0, 0.0, 0.0, 0.0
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
        return 2, 0.0, 0.0, 0.0, 0.0
    S[4], S[5] = ten_n, w0_n
    return -1, e0, e1, e2, r1


@numba.njit(inline="always", **_JIT)
def _solve(  # type: ignore[no-untyped-def]
    e0, e1, e2, rot, jb, ab, q, dq, body, s0_, rho_max, kp, kd, posture, ddq
):
    """Manipulator._solve: q̈ into ddq for ε (body or inertial projections).

    ``jb`` = J_X (3 x n), ``ab`` = J̇_X q̇, σ0 = ``s0_``, ρ_max, K_p, K_d and the
    posture as in :class:`~manipquat.manipulator.Manipulator`. Returns -1
    (σ_min >= σ0), -2 (σ_min < σ0: damped unless ρ_max = 0), 3 (det J = 0 with
    damping off) or 5 (J Jᵀ + ρ² I singular).
    """
    n = q.shape[0]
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
    low = False  # σ_min < σ0 (the cheap test 4 det A >= σ0² tr(A)² proves σ_min >= σ0)
    if not (4.0 * det_a >= s0_ * s0_ * tra * tra):
        sig = _sigma_min(a00, a01, a02, a11, a12, a22, det_a)
        if sig < s0_:
            low = True
            tt = 1.0 - (sig / s0_) ** 2
            rho2 = rho_max * rho_max * tt * tt
    if n == 3 and rho2 == 0.0:
        if det_j == 0.0:
            return 3
        kd_ = 1.0 / det_j
        ddq[0] = (f00 * b0 + (j02 * j21 - j01 * j22) * b1 + (j01 * j12 - j02 * j11) * b2) * kd_
        ddq[1] = (f01 * b0 + (j00 * j22 - j02 * j20) * b1 + (j02 * j10 - j00 * j12) * b2) * kd_
        ddq[2] = (f02 * b0 + (j01 * j20 - j00 * j21) * b1 + (j00 * j11 - j01 * j10) * b2) * kd_
        return -2 if low else -1
    else:
        # z = −K_p (q − q_posture) − K_d q̇ for n > 3 (recomputed below: no allocation)
        jz0 = jz1 = jz2 = 0.0
        if n > 3:
            for j in range(n):
                zi = -kp * (q[j] - posture[j]) - kd * dq[j]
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
            return 5
        kq = 1.0 / det
        y0 = (g00 * r0_ + g01 * r1_ + g02 * r2_) * kq
        y1 = (g01 * r0_ + g11 * r1_ + g12 * r2_) * kq
        y2 = (g02 * r0_ + g12 * r1_ + g22 * r2_) * kq
        for j in range(n):
            zi = -kp * (q[j] - posture[j]) - kd * dq[j] if n > 3 else 0.0
            ddq[j] = zi + jb[0, j] * y0 + jb[1, j] * y1 + jb[2, j] * y2
    return -2 if low else -1


@numba.njit(**_JIT)
def step(i, t, h, last, Ri, Jw, dJw, W, buf, q, dq, S, P, R):  # type: ignore[no-untyped-def]
    """One sampled step at sample i (state q, dq → next state, in place). Returns -1 or an error.

    ``Ri``, ``Jw``, ``dJw``, ``W``, ``buf``: as :func:`end_link`, after Pinocchio's
    ``computeJointJacobiansTimeVariation`` at (q, q̇).
    """
    n = q.shape[0]
    body = P[2] > 0.5
    if _kin(Ri, Jw, dJw, q, dq, W, buf) >= 0:
        return 4
    rot = buf[10:19].reshape((3, 3))
    jb = buf[19 : 19 + 3 * n].reshape((3, n))
    ab = buf[7:10]
    a0, a1, a2, a3, w0c, w1c, w2c = _measured(buf, body, S)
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
    code, e0, e1, e2, _ = _control(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P)
    if code >= 0:
        return code
    R[i, c + 11], R[i, c + 12], R[i, c + 13] = e0, e1, e2
    ddq = np.empty(n)
    o = 8 + 17
    code = _solve(e0, e1, e2, rot, jb, ab, q, dq, body, P[3], P[4], P[5], P[6], P[o + 4 * n :], ddq)
    if code >= 0:
        return code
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
def control_step(t, h, Ri, Jw, dJw, W, buf, q, dq, S, P, out):  # type: ignore[no-untyped-def]
    """The user-loop step: λ, ω from the kinematics, controller update, ε → q̈ (no limits).

    Kinematics arguments as :func:`step`; ``out`` receives (ε (3), q̈ (n)); returns -1
    or an error code.
    """
    n = q.shape[0]
    if _kin(Ri, Jw, dJw, q, dq, W, buf) >= 0:
        return 4
    rot = buf[10:19].reshape((3, 3))
    jb = buf[19 : 19 + 3 * n].reshape((3, n))
    ab = buf[7:10]
    a0, a1, a2, a3, w0c, w1c, w2c = _measured(buf, P[2] > 0.5, S)
    ps = _prog(P, t)
    code, e0, e1, e2, _ = _control(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P)
    if code >= 0:
        return code
    out[0], out[1], out[2] = e0, e1, e2
    po = 8 + 17 + 4 * n
    code = _solve(
        e0, e1, e2, rot, jb, ab, q, dq, P[2] > 0.5, P[3], P[4], P[5], P[6], P[po:], out[3:]
    )
    return -1 if code < 0 else code


# ---------------------------------------------------------------------------
# Kernels of the documented user loop (Manipulator.end_link / joint_accelerations)
# ---------------------------------------------------------------------------


@numba.njit(inline="always", **_JIT)
def _kin(Ri, Jw, dJw, q, dq, W, out):  # type: ignore[no-untyped-def]
    """End-link kinematics from Pinocchio's Data after ``computeJointJacobiansTimeVariation``.

    ``Ri`` = ``data.oMi[parent].rotation``, ``Jw``/``dJw`` = ``data.J``/``data.dJ``
    (WORLD, 6 x n). ``W`` = [λ_ref (4), R_f of the frame in its parent joint (9,
    row-major), support mask (n)]. Writes ``out`` = [λ (4), ω_X (3), J̇_X q̇ (3),
    R (9, row-major), J_X (3 x n, row-major)], with R = Ri R_f, J_ξ = rows 3:6 of
    Jw on the supporting columns, J_X = Rᵀ J_ξ, ω_X = J_X q̇, J̇_X q̇ = Rᵀ (J̇_ξ q̇)
    (the angular rows of the WORLD J̇: ε_ξ = J_ξ q̈ + J̇_ξ q̇, and
    d/dt(Rᵀ) ω_ξ = −ω_X × ω_X = 0). λ is sign-continuous with λ_ref
    (λ · λ_ref >= 0) and stored there. Returns -1, or 0 when q or q̇ has a
    non-finite entry (then nothing is written).
    """
    n = q.shape[0]
    for j in range(n):
        if not (math.isfinite(q[j]) and math.isfinite(dq[j])):
            return 0
    for r in range(3):
        for c in range(3):
            out[10 + 3 * r + c] = Ri[r, 0] * W[4 + c] + Ri[r, 1] * W[7 + c] + Ri[r, 2] * W[10 + c]
    rot = out[10:19].reshape((3, 3))
    a0, a1, a2, a3 = _lam_from_rot(rot, W)
    out[0], out[1], out[2], out[3] = a0, a1, a2, a3
    w0 = w1 = w2 = 0.0
    d0 = d1 = d2 = 0.0
    for j in range(n):
        if W[13 + j] > 0.5:
            x0, x1, x2 = Jw[3, j], Jw[4, j], Jw[5, j]
            v = dq[j]
            w0 += x0 * v
            w1 += x1 * v
            w2 += x2 * v
            d0 += dJw[3, j] * v
            d1 += dJw[4, j] * v
            d2 += dJw[5, j] * v
        else:
            x0 = x1 = x2 = 0.0
        for r in range(3):
            out[19 + r * n + j] = rot[0, r] * x0 + rot[1, r] * x1 + rot[2, r] * x2
    for r in range(3):
        out[4 + r] = rot[0, r] * w0 + rot[1, r] * w1 + rot[2, r] * w2
        out[7 + r] = rot[0, r] * d0 + rot[1, r] * d1 + rot[2, r] * d2
    return -1


@numba.njit(**_JIT)
def end_link(Ri, Jw, dJw, q, dq, W, out):  # type: ignore[no-untyped-def]
    """:func:`_kin` (Manipulator.end_link's compiled part)."""
    return _kin(Ri, Jw, dJw, q, dq, W, out)


@numba.njit(**_JIT)
def joint_accelerations(buf, eps, body, q, dq, M, ddq):  # type: ignore[no-untyped-def]
    """q̈ into ``ddq`` for ε (``body``: ε_X, else ε_ξ) at the kinematics ``buf`` of :func:`end_link`.

    M = (σ0, ρ_max, K_p, K_d, q_posture (n)). Returns -1 (σ_min >= σ0), -2 (σ_min < σ0: damped),
    1 (ε not finite; nothing written), or the error codes of :func:`_solve`.
    """
    e0, e1, e2 = eps[0], eps[1], eps[2]
    if not math.isfinite(e0 + e1 + e2):
        return 1
    n = q.shape[0]
    rot = buf[10:19].reshape((3, 3))
    jb = buf[19 : 19 + 3 * n].reshape((3, n))
    return _solve(e0, e1, e2, rot, jb, buf[7:10], q, dq, body, M[0], M[1], M[2], M[3], M[4:], ddq)


@numba.njit(**_JIT)
def joint_accelerations3(buf, eps, body, M, ddq):  # type: ignore[no-untyped-def]
    """:func:`joint_accelerations` for n = 3 (no posture term: q, q̇ are not needed)."""
    e0, e1, e2 = eps[0], eps[1], eps[2]
    if not math.isfinite(e0 + e1 + e2):
        return 1
    rot = buf[10:19].reshape((3, 3))
    jb = buf[19:28].reshape((3, 3))
    # (ddq stands in for q and q̇, which _solve reads only for n > 3)
    return _solve(
        e0, e1, e2, rot, jb, buf[7:10], ddq, ddq, body, M[0], M[1], M[2], M[3], M[4:], ddq
    )


# ---------------------------------------------------------------------------
# Kernel of OrientationController.update (measured mode, scalar gains)
# ---------------------------------------------------------------------------

#: length of the controller state vector S of :func:`controller_update`
S_LEN = 35


@numba.njit(**_JIT)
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
    ps = _prog(P, t)
    ten, w0 = S[4], S[5]
    code, e0, e1, e2, r1 = _control(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P)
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
