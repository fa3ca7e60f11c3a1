"""End-link kinematics from Pinocchio's Data: λ (sign-continuous), ω_X, J_X, J̇_X q̇, σ_min(J)."""

from __future__ import annotations

import math

from ._jit import kernel

_TWO_PI_3 = 2.0 * math.pi / 3.0


@kernel
def sigma_min(a00, a01, a02, a11, a12, a22, det_a):  # type: ignore[no-untyped-def]
    """√(smallest eigenvalue) of the symmetric PSD A = J Jᵀ: σ_min(J) (closed form).

    Trigonometric eigenvalues λ1 >= λ2 >= λ3; the smallest is refined as det A / (λ1 λ2), which
    keeps its relative accuracy near a singularity when ``det_a`` is accurate (square J:
    det A = (det J)²).
    """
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


@kernel(inline=True)
def lam_from_rot(rot, S):  # type: ignore[no-untyped-def]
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


@kernel(inline=True)
def kinematics(Ri, Jw, dJw, q, dq, W, out):  # type: ignore[no-untyped-def]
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
    a0, a1, a2, a3 = lam_from_rot(rot, W)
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


@kernel
def end_link(Ri, Jw, dJw, q, dq, W, out):  # type: ignore[no-untyped-def]
    """:func:`kinematics` (Manipulator.end_link's compiled part)."""
    return kinematics(Ri, Jw, dJw, q, dq, W, out)
