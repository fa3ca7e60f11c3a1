"""The map ε -> q̈: J q̈ = ε − J̇ q̇ (adjugate, damped least squares, redundant posture form).

With b = ε_X − J̇_X q̇ (an inertial ε_ξ is first rotated to the body, b = Rᵀ ε_ξ − J̇_X q̇,
since J_ξ = R J_X and J̇_ξ q̇ = R J̇_X q̇) and σ = σ_min(J):

* n = 3 and σ >= σ0: q̈ = J⁻¹ b by the adjugate (for the paper's wrist, (3.10) / (3.11));
* σ < σ0: damped least squares q̈ = Jᵀ (J Jᵀ + ρ² I)⁻¹ b with ρ² from :func:`damping_rho2`;
* n > 3: q̈ = z + J⁺ (b − J z), J⁺ = Jᵀ (J Jᵀ + ρ² I)⁻¹, with the null-space acceleration
  z = −K_p (q − q_posture) − K_d q̇ plus, for a joint inside the margin of a position limit,
  a limit term that pushes it back towards the edge of the margin, stiffer nearer the limit
  (:func:`null_space_target`).

The settings ``M`` (length :func:`settings_length` = 7 + 6n) = [σ0, ρ_max, K_p, K_d,
q_posture (n), capture, K_l, 2√K_l, q_lo (n), q_hi (n), edge_lo (n), edge_hi (n),
warned (n)]: ``capture`` = 1 takes q_posture from the q of the next solve (then 0);
``warned[j]`` = 1 once joint j was reported at or beyond a position limit with q̇ or q̈
pushing further (the solve returns :data:`PUSHES_LIMIT` or :data:`DAMPED_PUSHES_LIMIT` for
a joint reported the first time).

The functions are the one source of the solve: the manipulator runs them compiled or
interpreted, the fused loops call them from their own kernels. Status codes: :mod:`.layout`.
"""

from __future__ import annotations

import math

from ._jit import kernel
from .kinematics import JAC_START, det3, gram, sigma_min
from .layout import BAD_INPUT, DAMPED, OK, SINGULAR_JACOBIAN, SINGULAR_SOLVE

__all__ = [
    "DAMPED_PUSHES_LIMIT",
    "PUSHES_LIMIT",
    "damping_rho2",
    "joint_accelerations",
    "null_space_target",
    "pushes_limit",
    "settings_length",
    "solve",
    "take_start_posture",
]

#: success (as OK), and a joint is at or beyond a position limit with q̇ or q̈ pushing further
PUSHES_LIMIT = -3
#: success (as DAMPED), and a joint is at or beyond a position limit, pushed further
DAMPED_PUSHES_LIMIT = -4

# offsets in M after the posture (n): capture, K_l, 2√K_l; then the per-joint blocks
_CAPTURE, _KL, _DL, _BLOCKS = 0, 1, 2, 3
# the limit term's spring stiffens as 1/(1 − d/w) towards the limit, at most 1/_FLOOR
_FLOOR = 0.05


def settings_length(n: int) -> int:
    """The length of the settings array ``M`` of n joints (module docs)."""
    return 4 + n + _BLOCKS + 5 * n


@kernel(inline=True)
def damping_rho2(sig, s0_, rho_max):  # type: ignore[no-untyped-def]
    """ρ² = ρ_max² (1 − (σ/σ0)²)² for σ < σ0, else 0: zero with zero slope at σ = σ0 (C¹)."""
    if not (sig < s0_):
        return 0.0
    r = sig / s0_
    tt = 1.0 - r * r
    return rho_max * rho_max * tt * tt


@kernel(inline=True)
def null_space_target(j, qj, dqj, M, n):  # type: ignore[no-untyped-def]
    """z_j: −K_p (q_j − q_posture,j) − K_d q̇_j, plus the limit term inside a margin.

    Inside the margin of the upper limit (q_j > e = edge_hi,j): −K_l d / max(1 − d/w, 0.05)
    − 2√K_l max(q̇_j, 0), d = q_j − e, w = q_hi,j − e (a spring that stiffens towards the
    limit, 20 K_l at and beyond it); of the lower limit likewise with the signs mirrored.
    """
    z = -M[2] * (qj - M[4 + j]) - M[3] * dqj
    hi_edge = M[7 + 4 * n + j]  # 4 + n + _BLOCKS + 3n: edge_hi
    if qj > hi_edge:
        d = qj - hi_edge
        stiff = M[5 + n] / max(1.0 - d / (M[7 + 2 * n + j] - hi_edge), _FLOOR)  # hi
        return z - stiff * d - M[6 + n] * max(dqj, 0.0)
    lo_edge = M[7 + 3 * n + j]  # edge_lo
    if qj < lo_edge:
        d = qj - lo_edge
        stiff = M[5 + n] / max(1.0 - d / (M[7 + n + j] - lo_edge), _FLOOR)  # lo
        return z - stiff * d - M[6 + n] * min(dqj, 0.0)
    return z


@kernel(inline=True)
def solve(e0, e1, e2, rot, jb, ab, q, dq, body, M, ddq):  # type: ignore[no-untyped-def]
    """Q̈ into ``ddq`` for ε = (e0, e1, e2) (``body``: ε_X, else ε_ξ).

    ``rot`` = R, ``jb`` = J_X (3 x n), ``ab`` = J̇_X q̇; ``M`` the settings (module docs; q,
    q̇ and the posture are read only for n > 3). Returns OK (σ_min >= σ0), DAMPED (σ_min < σ0:
    damped unless ρ_max = 0), SINGULAR_JACOBIAN (det J = 0 with damping off) or
    SINGULAR_SOLVE (J Jᵀ + ρ² I singular).
    """
    n = jb.shape[1]
    s0_, rho_max = M[0], M[1]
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
    # z (null_space_target) for n > 3, else 0; kept in ddq (no allocation)
    jz0 = jz1 = jz2 = 0.0
    if n > 3:
        for j in range(n):
            zi = null_space_target(j, q[j], dq[j], M, n)
            jz0 += jb[0, j] * zi
            jz1 += jb[1, j] * zi
            jz2 += jb[2, j] * zi
            ddq[j] = zi
    else:
        for j in range(n):
            ddq[j] = 0.0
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


@kernel(inline=True)
def pushes_limit(q, dq, ddq, M):  # type: ignore[no-untyped-def]
    """Mark the joints at or beyond a position limit that q̇ or q̈ pushes further.

    A joint is marked in M's ``warned`` block; True when a joint was marked now (it had not
    been before).
    """
    n = q.shape[0]
    b = 4 + n + _BLOCKS
    fresh = False
    for j in range(n):
        qj = q[j]
        if qj >= M[b + n + j]:
            push = dq[j] > 0.0 or ddq[j] > 0.0
        elif qj <= M[b + j]:
            push = dq[j] < 0.0 or ddq[j] < 0.0
        else:
            continue
        if push and M[b + 4 * n + j] == 0.0:
            M[b + 4 * n + j] = 1.0
            fresh = True
    return fresh


@kernel(inline=True)
def take_start_posture(q, M):  # type: ignore[no-untyped-def]
    """A pending capture (M's ``capture`` = 1) takes the posture from ``q`` ("start")."""
    n = q.shape[0]
    if M[4 + n + _CAPTURE] != 0.0:
        for j in range(n):
            M[4 + j] = q[j]
        M[4 + n + _CAPTURE] = 0.0


@kernel
def joint_accelerations(buf, eps, body, q, dq, M, ddq):  # type: ignore[no-untyped-def]
    """Q̈ into ``ddq`` for ε (``body``: ε_X, else ε_ξ) at the kinematics ``buf`` of :func:`end_link`.

    ``M``: the settings (module docs); a pending capture takes the posture from ``q`` first.
    Returns BAD_INPUT (ε not finite; nothing written), the codes of :func:`solve`, or for a
    joint that pushes a position limit for the first time PUSHES_LIMIT (for OK) or
    DAMPED_PUSHES_LIMIT (for DAMPED).
    """
    e0, e1, e2 = eps[0], eps[1], eps[2]
    if not math.isfinite(e0 + e1 + e2):
        return BAD_INPUT
    n = q.shape[0]
    take_start_posture(q, M)
    rot = buf[10:19].reshape((3, 3))
    jb = buf[JAC_START : JAC_START + 3 * n].reshape((3, n))
    code = solve(e0, e1, e2, rot, jb, buf[7:10], q, dq, body, M, ddq)
    if code < 0 and pushes_limit(q, dq, ddq, M):
        return PUSHES_LIMIT if code == OK else DAMPED_PUSHES_LIMIT
    return code
