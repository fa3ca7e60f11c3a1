"""The fused closed-loop steps: kinematics, controller update, ε -> q̈, limits, the exact hold."""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel
from .kinematics import kinematics
from .law import law_and_hold
from .profile import program_at
from .solve import solve


@kernel(inline=True)
def measured(buf, body, S):  # type: ignore[no-untyped-def]
    """λ⁺ and ω in the law's frame from the packed kinematics ``buf`` of :func:`kinematics`.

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


@kernel
def step(i, t, h, last, Ri, Jw, dJw, W, buf, q, dq, S, P, R):  # type: ignore[no-untyped-def]
    """One sampled step at sample i (state q, dq → next state, in place). Returns -1 or an error.

    ``Ri``, ``Jw``, ``dJw``, ``W``, ``buf``: as :func:`end_link`, after Pinocchio's
    ``computeJointJacobiansTimeVariation`` at (q, q̇).
    """
    n = q.shape[0]
    body = P[2] > 0.5
    if kinematics(Ri, Jw, dJw, q, dq, W, buf) >= 0:
        return 4
    rot = buf[10:19].reshape((3, 3))
    jb = buf[19 : 19 + 3 * n].reshape((3, n))
    ab = buf[7:10]
    a0, a1, a2, a3, w0c, w1c, w2c = measured(buf, body, S)
    ten, w0 = S[4], S[5]
    # --- record the sample (state at the tick, before the update)
    c = 0
    for j in range(n):
        R[i, c + j] = q[j]
        R[i, c + n + j] = dq[j]
    c = 3 * n
    R[i, c], R[i, c + 1], R[i, c + 2], R[i, c + 3] = a0, a1, a2, a3
    ps = program_at(P, t)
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
    code, e0, e1, e2, _ = law_and_hold(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P)
    if code >= 0:
        return code
    R[i, c + 11], R[i, c + 12], R[i, c + 13] = e0, e1, e2
    ddq = np.empty(n)
    o = 8 + 17
    code = solve(e0, e1, e2, rot, jb, ab, q, dq, body, P[3], P[4], P[5], P[6], P[o + 4 * n :], ddq)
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


@kernel
def control_step(t, h, Ri, Jw, dJw, W, buf, q, dq, S, P, out):  # type: ignore[no-untyped-def]
    """The user-loop step: λ, ω from the kinematics, controller update, ε → q̈ (no limits).

    Kinematics arguments as :func:`step`; ``out`` receives (ε (3), q̈ (n)); returns -1
    or an error code.
    """
    n = q.shape[0]
    if kinematics(Ri, Jw, dJw, q, dq, W, buf) >= 0:
        return 4
    rot = buf[10:19].reshape((3, 3))
    jb = buf[19 : 19 + 3 * n].reshape((3, n))
    ab = buf[7:10]
    a0, a1, a2, a3, w0c, w1c, w2c = measured(buf, P[2] > 0.5, S)
    ps = program_at(P, t)
    code, e0, e1, e2, _ = law_and_hold(t, h, a0, a1, a2, a3, w0c, w1c, w2c, ps, S, P)
    if code >= 0:
        return code
    out[0], out[1], out[2] = e0, e1, e2
    po = 8 + 17 + 4 * n
    code = solve(
        e0, e1, e2, rot, jb, ab, q, dq, P[2] > 0.5, P[3], P[4], P[5], P[6], P[po:], out[3:]
    )
    return -1 if code < 0 else code
