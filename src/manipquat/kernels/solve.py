"""The map ε -> q̈: J q̈ = ε − J̇ q̇ (adjugate, damped least squares, redundant posture form)."""

from __future__ import annotations

import math

from ._jit import kernel
from .kinematics import sigma_min


@kernel(inline=True)
def solve(  # type: ignore[no-untyped-def]
    e0, e1, e2, rot, jb, ab, q, dq, body, s0_, rho_max, kp, kd, posture, ddq
):
    """Manipulator.solve: q̈ into ddq for ε (body or inertial projections).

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
        sig = sigma_min(a00, a01, a02, a11, a12, a22, det_a)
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


@kernel
def joint_accelerations(buf, eps, body, q, dq, M, ddq):  # type: ignore[no-untyped-def]
    """q̈ into ``ddq`` for ε (``body``: ε_X, else ε_ξ) at the kinematics ``buf`` of :func:`end_link`.

    M = (σ0, ρ_max, K_p, K_d, q_posture (n)). Returns -1 (σ_min >= σ0), -2 (σ_min < σ0: damped),
    1 (ε not finite; nothing written), or the error codes of :func:`solve`.
    """
    e0, e1, e2 = eps[0], eps[1], eps[2]
    if not math.isfinite(e0 + e1 + e2):
        return 1
    n = q.shape[0]
    rot = buf[10:19].reshape((3, 3))
    jb = buf[19 : 19 + 3 * n].reshape((3, n))
    return solve(e0, e1, e2, rot, jb, buf[7:10], q, dq, body, M[0], M[1], M[2], M[3], M[4:], ddq)


@kernel
def joint_accelerations3(buf, eps, body, M, ddq):  # type: ignore[no-untyped-def]
    """:func:`joint_accelerations` for n = 3 (no posture term: q, q̇ are not needed)."""
    e0, e1, e2 = eps[0], eps[1], eps[2]
    if not math.isfinite(e0 + e1 + e2):
        return 1
    rot = buf[10:19].reshape((3, 3))
    jb = buf[19:28].reshape((3, 3))
    # (ddq stands in for q and q̇, which solve reads only for n > 3)
    return solve(
        e0, e1, e2, rot, jb, buf[7:10], ddq, ddq, body, M[0], M[1], M[2], M[3], M[4:], ddq
    )
