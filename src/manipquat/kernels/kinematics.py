"""End-link kinematics from Pinocchio's Data: λ (sign-continuous), ω_X, J_X, J̇_X q̇, σ_min(J).

Each function here is the one source of its formula: :class:`~manipquat.robot.Manipulator`
runs them compiled (``backend="numba"``) or interpreted (``backend="python"``), and the fused
loops call them from inside their own kernels.
"""

from __future__ import annotations

import math

from ._jit import kernel
from .layout import NONFINITE_JOINTS, OK

_TWO_PI_3 = 2.0 * math.pi / 3.0

#: the start of J_X (3 x n, row-major) in the packed kinematics ``buf`` (see :mod:`.layout`)
JAC_START = 19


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
def det3(jb):  # type: ignore[no-untyped-def]
    """The determinant of a 3 x 3 J, and the cofactors of its first row (f00, f01, f02)."""
    f00 = jb[1, 1] * jb[2, 2] - jb[1, 2] * jb[2, 1]
    f01 = jb[1, 2] * jb[2, 0] - jb[1, 0] * jb[2, 2]
    f02 = jb[1, 0] * jb[2, 1] - jb[1, 1] * jb[2, 0]
    return jb[0, 0] * f00 + jb[0, 1] * f01 + jb[0, 2] * f02, f00, f01, f02


@kernel(inline=True)
def gram(jb):  # type: ignore[no-untyped-def]
    """(A00, A01, A02, A11, A12, A22, det A) of A = J Jᵀ for the 3 x n angular Jacobian J.

    For a square J, det A = (det J)², which keeps its relative accuracy near a singularity
    (the expansion of det A loses it).
    """
    n = jb.shape[1]
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for j in range(n):
        x0, x1, x2 = jb[0, j], jb[1, j], jb[2, j]
        a00 += x0 * x0
        a01 += x0 * x1
        a02 += x0 * x2
        a11 += x1 * x1
        a12 += x1 * x2
        a22 += x2 * x2
    if n == 3:
        det_j = det3(jb)[0]
        det_a = det_j * det_j
    else:
        det_a = (
            a00 * (a11 * a22 - a12 * a12)
            - a01 * (a01 * a22 - a12 * a02)
            + a02 * (a01 * a12 - a11 * a02)
        )
    return a00, a01, a02, a11, a12, a22, det_a


@kernel
def singularity(buf):  # type: ignore[no-untyped-def]
    """σ_min(J_X) of the packed kinematics ``buf`` of :func:`kinematics` (n from its length)."""
    n = (buf.shape[0] - JAC_START) // 3
    jb = buf[JAC_START : JAC_START + 3 * n].reshape((3, n))
    a00, a01, a02, a11, a12, a22, det_a = gram(jb)
    return sigma_min(a00, a01, a02, a11, a12, a22, det_a)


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
    (λ · λ_ref >= 0) and stored there. Returns OK, or NONFINITE_JOINTS when q or q̇
    has a non-finite entry (then nothing is written).
    """
    n = q.shape[0]
    for j in range(n):
        if not (math.isfinite(q[j]) and math.isfinite(dq[j])):
            return NONFINITE_JOINTS
    # each array element is read once (the interpreted kernel pays per element access)
    i00, i01, i02 = Ri[0, 0], Ri[0, 1], Ri[0, 2]
    i10, i11, i12 = Ri[1, 0], Ri[1, 1], Ri[1, 2]
    i20, i21, i22 = Ri[2, 0], Ri[2, 1], Ri[2, 2]
    f00, f01, f02, f10, f11, f12, f20, f21, f22 = (
        W[4], W[5], W[6], W[7], W[8], W[9], W[10], W[11], W[12]
    )  # fmt: skip
    # R = Ri R_f
    m00 = i00 * f00 + i01 * f10 + i02 * f20
    m01 = i00 * f01 + i01 * f11 + i02 * f21
    m02 = i00 * f02 + i01 * f12 + i02 * f22
    m10 = i10 * f00 + i11 * f10 + i12 * f20
    m11 = i10 * f01 + i11 * f11 + i12 * f21
    m12 = i10 * f02 + i11 * f12 + i12 * f22
    m20 = i20 * f00 + i21 * f10 + i22 * f20
    m21 = i20 * f01 + i21 * f11 + i22 * f21
    m22 = i20 * f02 + i21 * f12 + i22 * f22
    out[10], out[11], out[12] = m00, m01, m02
    out[13], out[14], out[15] = m10, m11, m12
    out[16], out[17], out[18] = m20, m21, m22
    a0, a1, a2, a3 = lam_from_rot(out[10:19].reshape((3, 3)), W)
    out[0], out[1], out[2], out[3] = a0, a1, a2, a3
    w0 = w1 = w2 = 0.0
    d0 = d1 = d2 = 0.0
    c0, c1, c2 = JAC_START, JAC_START + n, JAC_START + 2 * n  # the rows of J_X in out
    for j in range(n):
        if W[13 + j] > 0.5:  # J_X column j = Rᵀ (J_ξ column j)
            x0, x1, x2 = Jw[3, j], Jw[4, j], Jw[5, j]
            v = dq[j]
            w0 += x0 * v
            w1 += x1 * v
            w2 += x2 * v
            d0 += dJw[3, j] * v
            d1 += dJw[4, j] * v
            d2 += dJw[5, j] * v
            out[c0 + j] = m00 * x0 + m10 * x1 + m20 * x2
            out[c1 + j] = m01 * x0 + m11 * x1 + m21 * x2
            out[c2 + j] = m02 * x0 + m12 * x1 + m22 * x2
        else:  # a joint that does not move the frame
            out[c0 + j] = out[c1 + j] = out[c2 + j] = 0.0
    # ω_X = Rᵀ ω_ξ, J̇_X q̇ = Rᵀ (J̇_ξ q̇)
    out[4] = m00 * w0 + m10 * w1 + m20 * w2
    out[5] = m01 * w0 + m11 * w1 + m21 * w2
    out[6] = m02 * w0 + m12 * w1 + m22 * w2
    out[7] = m00 * d0 + m10 * d1 + m20 * d2
    out[8] = m01 * d0 + m11 * d1 + m21 * d2
    out[9] = m02 * d0 + m12 * d1 + m22 * d2
    return OK


@kernel
def end_link(Ri, Jw, dJw, q, dq, W, out):  # type: ignore[no-untyped-def]
    """:func:`kinematics` (Manipulator.end_link's compiled part)."""
    return kinematics(Ri, Jw, dJw, q, dq, W, out)
