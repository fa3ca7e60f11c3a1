"""The pose part of the end-link kinematics and the 6 x n map of a commanded screw rate to q̈.

:func:`end_link` is the kernel behind :meth:`Manipulator.end_link`: the orientation kinematics
of :func:`~manipquat.kernels.kinematics.kinematics` (the packed ``buf``), then the translation
of the tool frame into a second packed array ``pose`` = [r (3), v_X (3), a_X,drift (3),
J_X,lin (3 x n, row-major)] (offsets :data:`POS`, :data:`VEL`, :data:`DRIFT`, :data:`JAC`):

* r: the frame origin on base axes, r = t_i + R_i p_f (Pinocchio ``oMf.translation``);
* v_X = Rᵀ dr/dt: the velocity of the frame ORIGIN on frame axes (Pinocchio ``LOCAL``
  linear velocity, BIQUATERNION.md §1.4);
* a_X,drift = Rᵀ r'' at q̈ = 0: the CLASSICAL acceleration of the origin on frame axes
  (Pinocchio ``getFrameClassicalAcceleration(LOCAL).linear`` with q̈ = 0);
* J_X,lin = Rᵀ J_ξ,lin: the linear rows of the LOCAL frame Jacobian, v_X = J_X,lin q̇.

From the WORLD quantities of ``computeJointJacobiansTimeVariation`` (the spatial velocity
(v_O, ω_ξ) of the body point at the base origin and its time derivative): the velocity of
the point r is v_O + ω_ξ × r, so J_ξ,lin = J_O,lin + J_ξ,ang × r column by column, and its
acceleration at q̈ = 0 is r'' = J̇_O,lin q̇ + (J̇_ξ,ang q̇) × r + ω_ξ × dr/dt.

:func:`pose_joint_accelerations` maps the command [ε_X; a_X] (a_X = d/dt v_X, the LOCAL
*spatial* acceleration the pose laws output) to q̈ with the CLASSICAL drift
(BIQUATERNION.md §4.1, §8.4): J q̈ = [ε_X − J̇_X q̇ ; a_X + ω_X × v_X − a_X,drift], J the
6 x n LOCAL Jacobian with rows (angular, linear), the order of the screw. The solve is
the 6-row form of :mod:`.solve`: J⁺ = Jᵀ (J Jᵀ + ρ² I)⁻¹ (Cholesky), ρ² from the same
:func:`~manipquat.kernels.solve.damping_rho2` of σ_min(J), and for n > 6 the null-space
term z of the orientation solve (:func:`~manipquat.kernels.solve.null_space_target`).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel
from .kinematics import JAC_START, kinematics
from .layout import BAD_INPUT, DAMPED, OK, SINGULAR_SOLVE
from .solve import (
    DAMPED_PUSHES_LIMIT,
    PUSHES_LIMIT,
    damping_rho2,
    null_space_target,
    pushes_limit,
    take_start_posture,
)

#: offsets in the packed ``pose`` array: r, v_X, the classical linear drift, J_X,lin
POS, VEL, DRIFT, JAC = 0, 3, 6, 9


def pose_len(n: int) -> int:
    """The length of the packed ``pose`` array of an n-joint arm."""
    return JAC + 3 * n


@kernel(inline=True)
def translation(Ri, ti, Jw, dJw, dq, W, buf, pose):  # type: ignore[no-untyped-def]
    """Write ``pose`` = [r, v_X, a_X,drift, J_X,lin] (module docstring) after :func:`kinematics`.

    ``ti`` = ``data.oMi[parent].translation``; ``W`` = [λ_ref (4), R_f (9), support (n),
    p_f (3)] (p_f: the frame's origin in its parent joint); ``buf`` the packed orientation
    kinematics just written (R is read from it).
    """
    n = dq.shape[0]
    m00, m01, m02 = buf[10], buf[11], buf[12]
    m10, m11, m12 = buf[13], buf[14], buf[15]
    m20, m21, m22 = buf[16], buf[17], buf[18]
    p0, p1, p2 = W[13 + n], W[14 + n], W[15 + n]
    # r = t_i + R_i p_f
    r0 = ti[0] + Ri[0, 0] * p0 + Ri[0, 1] * p1 + Ri[0, 2] * p2
    r1 = ti[1] + Ri[1, 0] * p0 + Ri[1, 1] * p1 + Ri[1, 2] * p2
    r2 = ti[2] + Ri[2, 0] * p0 + Ri[2, 1] * p1 + Ri[2, 2] * p2
    # ω_ξ = R ω_X and J̇_ξ,ang q̇ = R (J̇_X q̇), from what kinematics() just wrote
    b4, b5, b6, b7, b8, b9 = buf[4], buf[5], buf[6], buf[7], buf[8], buf[9]
    w0 = m00 * b4 + m01 * b5 + m02 * b6
    w1 = m10 * b4 + m11 * b5 + m12 * b6
    w2 = m20 * b4 + m21 * b5 + m22 * b6
    e0 = m00 * b7 + m01 * b8 + m02 * b9
    e1 = m10 * b7 + m11 * b8 + m12 * b9
    e2 = m20 * b7 + m21 * b8 + m22 * b9
    v0 = v1 = v2 = 0.0  # dr/dt
    a0 = a1 = a2 = 0.0  # J̇_O,lin q̇
    c0, c1, c2 = JAC, JAC + n, JAC + 2 * n
    for j in range(n):
        if W[13 + j] > 0.5:
            x0, x1, x2 = Jw[3, j], Jw[4, j], Jw[5, j]
            # the linear column at the point r: J_O,lin + J_ang × r
            l0 = Jw[0, j] + x1 * r2 - x2 * r1
            l1 = Jw[1, j] + x2 * r0 - x0 * r2
            l2 = Jw[2, j] + x0 * r1 - x1 * r0
            u = dq[j]
            v0 += l0 * u
            v1 += l1 * u
            v2 += l2 * u
            a0 += dJw[0, j] * u
            a1 += dJw[1, j] * u
            a2 += dJw[2, j] * u
            pose[c0 + j] = m00 * l0 + m10 * l1 + m20 * l2
            pose[c1 + j] = m01 * l0 + m11 * l1 + m21 * l2
            pose[c2 + j] = m02 * l0 + m12 * l1 + m22 * l2
        else:
            pose[c0 + j] = pose[c1 + j] = pose[c2 + j] = 0.0
    # r'' at q̈ = 0: J̇_O,lin q̇ + (J̇_ang q̇) × r + ω × dr/dt
    d0 = a0 + e1 * r2 - e2 * r1 + w1 * v2 - w2 * v1
    d1 = a1 + e2 * r0 - e0 * r2 + w2 * v0 - w0 * v2
    d2 = a2 + e0 * r1 - e1 * r0 + w0 * v1 - w1 * v0
    pose[0], pose[1], pose[2] = r0, r1, r2
    pose[3] = m00 * v0 + m10 * v1 + m20 * v2
    pose[4] = m01 * v0 + m11 * v1 + m21 * v2
    pose[5] = m02 * v0 + m12 * v1 + m22 * v2
    pose[6] = m00 * d0 + m10 * d1 + m20 * d2
    pose[7] = m01 * d0 + m11 * d1 + m21 * d2
    pose[8] = m02 * d0 + m12 * d1 + m22 * d2


@kernel
def end_link(Ri, ti, Jw, dJw, q, dq, W, buf, pose):  # type: ignore[no-untyped-def]
    """:func:`~.kinematics.kinematics` into ``buf``, then :func:`translation` into ``pose``.

    Returns OK, or the status of :func:`~manipquat.kernels.kinematics.kinematics` (a
    non-finite joint state; then nothing is written).
    """
    code = kinematics(Ri, Jw, dJw, q, dq, W, buf)
    if code != OK:
        return code
    translation(Ri, ti, Jw, dJw, dq, W, buf, pose)
    return OK


# ---------------------------------------------------------------------------
# the 6 x n solve
# ---------------------------------------------------------------------------


@kernel(inline=True)
def cholesky(A, L, m):  # type: ignore[no-untyped-def]
    """L Lᵀ = A (m x m, the lower triangle of A is read); False if A is not positive definite."""
    for i in range(m):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not (s > 0.0):
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    return True


@kernel(inline=True)
def cholesky_solve(L, y, m):  # type: ignore[no-untyped-def]
    """Y ← (L Lᵀ)⁻¹ y in place (forward, then back substitution)."""
    for i in range(m):
        s = y[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, m):
            s -= L[k, i] * y[k]
        y[i] = s / L[i, i]


@kernel(inline=True)
def trace_inverse(L, m, x):  # type: ignore[no-untyped-def]
    """The trace of (L Lᵀ)⁻¹, ‖L⁻¹‖_F² (L⁻¹ column by column): 1/λ_min <= it <= m/λ_min.

    ``x``: scratch of m floats.
    """
    total = 0.0
    for c in range(m):
        for i in range(m):
            s = 1.0 if i == c else 0.0
            for k in range(c, i):
                s -= L[i, k] * x[k]
            x[i] = s / L[i, i] if i >= c else 0.0
            if i >= c:
                total += x[i] * x[i]
    return total


@kernel
def eig_min(A, m):  # type: ignore[no-untyped-def]
    """The smallest eigenvalue of the symmetric m x m A (cyclic Jacobi; A is not modified)."""
    B = A[:m, :m].copy()
    scale = 0.0
    for i in range(m):
        scale += abs(B[i, i])
    for _sweep in range(50):
        off = 0.0
        for i in range(m):
            for j in range(i + 1, m):
                off += B[i, j] * B[i, j]
        if off <= (1e-30 * scale) * scale:
            break
        for p in range(m):
            for r in range(p + 1, m):
                apr = B[p, r]
                if apr == 0.0:
                    continue
                theta = (B[r, r] - B[p, p]) / (2.0 * apr)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(m):  # columns p, r
                    bkp, bkr = B[k, p], B[k, r]
                    B[k, p] = c * bkp - s * bkr
                    B[k, r] = s * bkp + c * bkr
                for k in range(m):  # rows p, r
                    bpk, brk = B[p, k], B[r, k]
                    B[p, k] = c * bpk - s * brk
                    B[r, k] = s * bpk + c * brk
    low = B[0, 0]
    for i in range(1, m):
        low = min(low, B[i, i])
    return low


@kernel(inline=True)
def jacobian6(buf, pose, n, J):  # type: ignore[no-untyped-def]
    """J (6 x n) = [J_X ; J_X,lin], the LOCAL frame Jacobian with the screw's row order."""
    for j in range(n):
        J[0, j] = buf[JAC_START + j]
        J[1, j] = buf[JAC_START + n + j]
        J[2, j] = buf[JAC_START + 2 * n + j]
        J[3, j] = pose[JAC + j]
        J[4, j] = pose[JAC + n + j]
        J[5, j] = pose[JAC + 2 * n + j]


@kernel(inline=True)
def gram6(J, n, A):  # type: ignore[no-untyped-def]
    """A (6 x 6) = J Jᵀ."""
    for i in range(6):
        for k in range(i + 1):
            s = 0.0
            for j in range(n):
                s += J[i, j] * J[k, j]
            A[i, k] = s
            A[k, i] = s


@kernel
def pose_singularity(buf, pose):  # type: ignore[no-untyped-def]
    """σ_min of the 6 x n LOCAL Jacobian of the packed kinematics (0 when n < 6)."""
    n = (pose.shape[0] - JAC) // 3
    J = np.empty((6, n))
    jacobian6(buf, pose, n, J)
    A = np.empty((6, 6))
    gram6(J, n, A)
    return math.sqrt(max(eig_min(A, 6), 0.0))


#: the scratch of :func:`pose_solve` beyond J (6 x n): b (6), J Jᵀ (36), L (36), x (6)
SCRATCH = 84


def scratch_len(n: int) -> int:
    """The scratch floats :func:`pose_solve` needs for an n-joint arm: J, b, J Jᵀ, L, x."""
    return 6 * n + SCRATCH


@kernel
def pose_joint_accelerations(buf, pose, cmd, q, dq, M, ddq):  # type: ignore[no-untyped-def]
    """:func:`pose_solve` with scratch space of its own."""
    return pose_solve(buf, pose, cmd, q, dq, M, ddq, np.empty(6 * q.shape[0] + SCRATCH))


@kernel
def pose_solve(buf, pose, cmd, q, dq, M, ddq, T):  # type: ignore[no-untyped-def]
    """Q̈ into ``ddq`` for the command ``cmd`` = [ε_X (3), a_X (3)] (module docstring).

    ``buf``/``pose``: the packed kinematics of :func:`end_link`; ``M`` the solve settings of
    :mod:`.solve` (σ0, ρ_max, and the null-space target :func:`~.solve.null_space_target`).
    Returns BAD_INPUT (a non-finite command; nothing written), OK (σ_min(J) >= σ0), DAMPED
    (σ_min < σ0: damped least squares unless ρ_max = 0), SINGULAR_SOLVE (J Jᵀ + ρ² I
    singular), or as :func:`~.solve.joint_accelerations` PUSHES_LIMIT / DAMPED_PUSHES_LIMIT
    for a joint that pushes a position limit for the first time (a pending posture capture
    takes the posture from ``q`` first). ``T``: scratch of at least :func:`scratch_len` floats.
    """
    c = 0.0
    for i in range(6):
        c += cmd[i]
    if not math.isfinite(c):
        return BAD_INPUT
    n = q.shape[0]
    if n > 6:
        take_start_posture(q, M)
    s0_, rho_max = M[0], M[1]
    e = 6 * n
    J = T[0:e].reshape((6, n))
    r = T[e : e + 6]
    A = T[e + 6 : e + 42].reshape((6, 6))
    L = T[e + 42 : e + 78].reshape((6, 6))
    x = T[e + 78 : e + 84]
    jacobian6(buf, pose, n, J)
    # b = [ε_X − J̇_X q̇ ; a_X + ω_X × v_X − a_X,drift] (the classical drift, §4.1)
    w0, w1, w2 = buf[4], buf[5], buf[6]
    u0, u1, u2 = pose[VEL], pose[VEL + 1], pose[VEL + 2]
    r[0] = cmd[0] - buf[7]
    r[1] = cmd[1] - buf[8]
    r[2] = cmd[2] - buf[9]
    r[3] = cmd[3] + w1 * u2 - w2 * u1 - pose[DRIFT]
    r[4] = cmd[4] + w2 * u0 - w0 * u2 - pose[DRIFT + 1]
    r[5] = cmd[5] + w0 * u1 - w1 * u0 - pose[DRIFT + 2]
    # the null-space term z of the orientation solve (n > 6: the null space is free),
    # kept in ddq; r ← b − J z
    for j in range(n):
        zj = null_space_target(j, q[j], dq[j], M, n) if n > 6 else 0.0
        ddq[j] = zj
        if zj != 0.0:
            for i in range(6):
                r[i] -= J[i, j] * zj
    gram6(J, n, A)
    ok = cholesky(A, L, 6)
    # σ_min >= σ0 is proved by tr (J Jᵀ)⁻¹ <= 1/σ0² (no eigenvalues needed)
    low = False
    rho2 = 0.0
    if not (ok and trace_inverse(L, 6, x) * s0_ * s0_ <= 1.0):
        sig = math.sqrt(max(eig_min(A, 6), 0.0))
        if sig < s0_:
            low = True
            rho2 = damping_rho2(sig, s0_, rho_max)
        if rho2 > 0.0:
            for i in range(6):
                A[i, i] += rho2
            ok = cholesky(A, L, 6)
    if not ok:
        return SINGULAR_SOLVE
    cholesky_solve(L, r, 6)
    for j in range(n):
        acc = ddq[j]
        for i in range(6):
            acc += J[i, j] * r[i]
        ddq[j] = acc
    if pushes_limit(q, dq, ddq, M):
        return DAMPED_PUSHES_LIMIT if low else PUSHES_LIMIT
    return DAMPED if low else OK
