"""The map ε -> q̈: J q̈ = ε − J̇ q̇ (adjugate, damped least squares, redundant posture form).

With b = ε_X − J̇_X q̇ (an inertial ε_ξ is first rotated to the body, b = Rᵀ ε_ξ − J̇_X q̇,
since J_ξ = R J_X and J̇_ξ q̇ = R J̇_X q̇) and σ = σ_min(J):

* n = 3 and σ >= σ0: q̈ = J⁻¹ b by the adjugate (for the paper's wrist, (3.10) / (3.11));
* σ < σ0: damped least squares q̈ = Jᵀ (J Jᵀ + ρ² I)⁻¹ b with ρ² from :func:`damping_rho2`;
* n > 3: q̈ = z + J⁺ (b − J z), J⁺ = Jᵀ (J Jᵀ + ρ² I)⁻¹, z = −K_p (q − q_posture) − K_d q̇.

The functions are the one source of the solve: the manipulator runs them compiled or
interpreted, the fused loops call them from their own kernels. Status codes: :mod:`.layout`.
"""

from __future__ import annotations

import math

from ._jit import kernel
from .kinematics import JAC_START, det3, gram, sigma_min
from .layout import BAD_INPUT, DAMPED, OK, SINGULAR_JACOBIAN, SINGULAR_SOLVE


@kernel(inline=True)
def damping_rho2(sig, s0_, rho_max):  # type: ignore[no-untyped-def]
    """ρ² = ρ_max² (1 − (σ/σ0)²)² for σ < σ0, else 0: zero with zero slope at σ = σ0 (C¹)."""
    if not (sig < s0_):
        return 0.0
    r = sig / s0_
    tt = 1.0 - r * r
    return rho_max * rho_max * tt * tt


@kernel(inline=True)
def solve(  # type: ignore[no-untyped-def]
    e0, e1, e2, rot, jb, ab, q, dq, body, s0_, rho_max, kp, kd, posture, ddq
):
    """Q̈ into ``ddq`` for ε = (e0, e1, e2) (``body``: ε_X, else ε_ξ).

    ``rot`` = R, ``jb`` = J_X (3 x n), ``ab`` = J̇_X q̇; σ0 = ``s0_``, ρ_max, K_p, K_d and the
    posture (n) as in :class:`~manipquat.robot.Manipulator` (q, q̇ and the posture are read
    only for n > 3). Returns OK (σ_min >= σ0), DAMPED (σ_min < σ0: damped unless ρ_max = 0),
    SINGULAR_JACOBIAN (det J = 0 with damping off) or SINGULAR_SOLVE (J Jᵀ + ρ² I singular).
    """
    n = jb.shape[1]
    if not body:  # b_X = Rᵀ ε_ξ − J̇_X q̇
        e0, e1, e2 = (
            rot[0, 0] * e0 + rot[1, 0] * e1 + rot[2, 0] * e2,
            rot[0, 1] * e0 + rot[1, 1] * e1 + rot[2, 1] * e2,
            rot[0, 2] * e0 + rot[1, 2] * e1 + rot[2, 2] * e2,
        )
    b0, b1, b2 = e0 - ab[0], e1 - ab[1], e2 - ab[2]
    a00, a01, a02, a11, a12, a22, det_a = gram(jb)
    tra = a00 + a11 + a22
    rho2 = 0.0
    # σ_min < σ0? λ_min(A) >= det A / (λ1 λ2) >= 4 det A / tr(A)², so 4 det A >= σ0² tr(A)²
    # proves σ_min >= σ0 without the eigenvalues
    low = False
    if not (4.0 * det_a >= s0_ * s0_ * tra * tra):
        sig = sigma_min(a00, a01, a02, a11, a12, a22, det_a)
        if sig < s0_:
            low = True
            rho2 = damping_rho2(sig, s0_, rho_max)
    if n == 3 and rho2 == 0.0:  # q̈ = J⁻¹ b = adj(J) b / det J
        det_j, f00, f01, f02 = det3(jb)
        if det_j == 0.0:
            return SINGULAR_JACOBIAN
        j00, j01, j02 = jb[0, 0], jb[0, 1], jb[0, 2]
        j10, j11, j12 = jb[1, 0], jb[1, 1], jb[1, 2]
        j20, j21, j22 = jb[2, 0], jb[2, 1], jb[2, 2]
        k = 1.0 / det_j
        ddq[0] = (f00 * b0 + (j02 * j21 - j01 * j22) * b1 + (j01 * j12 - j02 * j11) * b2) * k
        ddq[1] = (f01 * b0 + (j00 * j22 - j02 * j20) * b1 + (j02 * j10 - j00 * j12) * b2) * k
        ddq[2] = (f02 * b0 + (j01 * j20 - j00 * j21) * b1 + (j00 * j11 - j01 * j10) * b2) * k
        return DAMPED if low else OK
    # z = −K_p (q − q_posture) − K_d q̇ for n > 3, else 0; kept in ddq (no allocation)
    jz0 = jz1 = jz2 = 0.0
    for j in range(n):
        if n > 3:
            zi = -kp * (q[j] - posture[j]) - kd * dq[j]
            jz0 += jb[0, j] * zi
            jz1 += jb[1, j] * zi
            jz2 += jb[2, j] * zi
        else:
            zi = 0.0
        ddq[j] = zi
    # y = (J Jᵀ + ρ² I)⁻¹ (b − J z) by the adjugate of the symmetric 3 x 3 matrix
    m00, m11, m22 = a00 + rho2, a11 + rho2, a22 + rho2
    r0, r1, r2 = b0 - jz0, b1 - jz1, b2 - jz2
    g00 = m11 * m22 - a12 * a12
    g01 = a02 * a12 - a01 * m22
    g02 = a01 * a12 - a02 * m11
    g11 = m00 * m22 - a02 * a02
    g12 = a01 * a02 - m00 * a12
    g22 = m00 * m11 - a01 * a01
    det = m00 * g00 + a01 * g01 + a02 * g02
    if det == 0.0:
        return SINGULAR_SOLVE
    kq = 1.0 / det
    y0 = (g00 * r0 + g01 * r1 + g02 * r2) * kq
    y1 = (g01 * r0 + g11 * r1 + g12 * r2) * kq
    y2 = (g02 * r0 + g12 * r1 + g22 * r2) * kq
    for j in range(n):
        ddq[j] = ddq[j] + jb[0, j] * y0 + jb[1, j] * y1 + jb[2, j] * y2
    return DAMPED if low else OK


@kernel
def joint_accelerations(buf, eps, body, q, dq, M, ddq):  # type: ignore[no-untyped-def]
    """Q̈ into ``ddq`` for ε (``body``: ε_X, else ε_ξ) at the kinematics ``buf`` of :func:`end_link`.

    M = (σ0, ρ_max, K_p, K_d, q_posture (n)). Returns BAD_INPUT (ε not finite; nothing
    written) or the codes of :func:`solve`.
    """
    e0, e1, e2 = eps[0], eps[1], eps[2]
    if not math.isfinite(e0 + e1 + e2):
        return BAD_INPUT
    n = q.shape[0]
    rot = buf[10:19].reshape((3, 3))
    jb = buf[JAC_START : JAC_START + 3 * n].reshape((3, n))
    return solve(e0, e1, e2, rot, jb, buf[7:10], q, dq, body, M[0], M[1], M[2], M[3], M[4:], ddq)


@kernel
def joint_accelerations3(buf, eps, body, M, ddq):  # type: ignore[no-untyped-def]
    """:func:`joint_accelerations` for n = 3 (no posture term: q, q̇ are not needed)."""
    e0, e1, e2 = eps[0], eps[1], eps[2]
    if not math.isfinite(e0 + e1 + e2):
        return BAD_INPUT
    rot = buf[10:19].reshape((3, 3))
    jb = buf[JAC_START : JAC_START + 9].reshape((3, 3))
    # (ddq stands in for q and q̇, which solve reads only for n > 3)
    return solve(e0, e1, e2, rot, jb, buf[7:10], ddq, ddq, body, M[0], M[1], M[2], M[3], M[4:], ddq)
