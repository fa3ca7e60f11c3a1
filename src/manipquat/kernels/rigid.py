"""The fused closed-loop step of a free rigid body (the sampled loop of simulate_fast).

Per control step: λ⁺ = λ/|λ| of the plant's state, sign-continuous; ω in the law's frame
(ω_X, or ω_ξ = R(λ⁺) ω_X); the controller's own update (:func:`~.law.controller_update` on its
packed ``S``, ``P``); the held ε as the body's angular acceleration a (ε_X, or Rᵀ ε_ξ for an
inertial law); one classical RK4 step of 2λ' = λ∘ω_X, ω_X' = a over [t, t + h].

The plant state ``x`` = [λ (4, not normalized), ω_X (3)]. Record row ``R[i]`` (width 29):
q = λ (4), q̇ = ω_X (3), q̈ = a (3), then from c = 10 the columns of :mod:`.loop` without J:
λ⁺ (4), λ° (4), ω (3), ε (3), |λ|, ω0, the limit flags (3, always 0). ``work`` (15):
ω in the law's frame (3), ε (3), R(λ⁺) (9, row-major).
"""

from __future__ import annotations

import math

from ._jit import kernel
from .controller_layout import TEN, W0
from .law import controller_update
from .layout import NONFINITE_JOINTS, OK
from .profile import program_at

__all__ = ["RECORD_WIDTH", "WORK_LEN", "qdot", "rigid_finish", "rigid_sample", "rigid_step"]

#: the width of a record row
RECORD_WIDTH = 29
#: the length of the work array
WORK_LEN = 15
_C = 10  # start of the columns shared with the manipulator record


@kernel(inline=True)
def qdot(q0, q1, q2, q3, w0, w1, w2):  # type: ignore[no-untyped-def]
    """λ' = ½ λ∘(0, ω_X) (3.1), λ = (q0, q1, q2, q3), ω_X = (w0, w1, w2) (floats or arrays)."""
    return (
        -0.5 * (q1 * w0 + q2 * w1 + q3 * w2),
        0.5 * (q0 * w0 + q2 * w2 - q3 * w1),
        0.5 * (q0 * w1 + q3 * w0 - q1 * w2),
        0.5 * (q0 * w2 + q1 * w1 - q2 * w0),
    )


@kernel
def rigid_sample(i, body, x, ref, R, work):  # type: ignore[no-untyped-def]
    """The measurement at sample i: q, q̇, λ⁺, ω and zero flags into ``R[i]``.

    λ⁺ goes into ``ref`` (sign-continuous with it), ω and R(λ⁺) into ``work``.
    """
    q0, q1, q2, q3 = x[0], x[1], x[2], x[3]
    nr = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    a0, a1, a2, a3 = q0 / nr, q1 / nr, q2 / nr, q3 / nr
    if a0 * ref[0] + a1 * ref[1] + a2 * ref[2] + a3 * ref[3] < 0.0:
        a0, a1, a2, a3 = -a0, -a1, -a2, -a3
    ref[0], ref[1], ref[2], ref[3] = a0, a1, a2, a3
    # R(λ⁺): r_ξ = λ⁺∘r_X∘λ̄⁺
    s = 2.0 / (a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    xx, yy, zz = s * a1 * a1, s * a2 * a2, s * a3 * a3
    xy, xz, yz = s * a1 * a2, s * a1 * a3, s * a2 * a3
    wx, wy, wz = s * a0 * a1, s * a0 * a2, s * a0 * a3
    work[6], work[7], work[8] = 1.0 - yy - zz, xy - wz, xz + wy
    work[9], work[10], work[11] = xy + wz, 1.0 - xx - zz, yz - wx
    work[12], work[13], work[14] = xz - wy, yz + wx, 1.0 - xx - yy
    v0, v1, v2 = x[4], x[5], x[6]
    if body:
        work[0], work[1], work[2] = v0, v1, v2
    else:
        for r in range(3):
            work[r] = work[6 + 3 * r] * v0 + work[7 + 3 * r] * v1 + work[8 + 3 * r] * v2
    for j in range(7):
        R[i, j] = x[j]
    R[i, _C], R[i, _C + 1], R[i, _C + 2], R[i, _C + 3] = a0, a1, a2, a3
    for j in range(3):
        R[i, _C + 8 + j] = work[j]
        R[i, _C + 16 + j] = 0.0
    return OK


@kernel
def rigid_finish(i, h, body, x, R, work):  # type: ignore[no-untyped-def]
    """After the controller wrote ε into work[3:6]: a, one RK4 step of x over h; ε, a into R[i].

    Returns OK, or NONFINITE_JOINTS when the new state is not finite.
    """
    e0, e1, e2 = work[3], work[4], work[5]
    if body:
        b0, b1, b2 = e0, e1, e2
    else:  # a = Rᵀ ε_ξ
        b0 = work[6] * e0 + work[9] * e1 + work[12] * e2
        b1 = work[7] * e0 + work[10] * e1 + work[13] * e2
        b2 = work[8] * e0 + work[11] * e1 + work[14] * e2
    R[i, 7], R[i, 8], R[i, 9] = b0, b1, b2
    R[i, _C + 11], R[i, _C + 12], R[i, _C + 13] = e0, e1, e2
    q0, q1, q2, q3, v0, v1, v2 = x[0], x[1], x[2], x[3], x[4], x[5], x[6]
    c = 0.5 * h
    k1 = qdot(q0, q1, q2, q3, v0, v1, v2)
    u0, u1, u2 = v0 + c * b0, v1 + c * b1, v2 + c * b2  # ω at the middle stages
    k2 = qdot(q0 + c * k1[0], q1 + c * k1[1], q2 + c * k1[2], q3 + c * k1[3], u0, u1, u2)
    k3 = qdot(q0 + c * k2[0], q1 + c * k2[1], q2 + c * k2[2], q3 + c * k2[3], u0, u1, u2)
    k4 = qdot(q0 + h * k3[0], q1 + h * k3[1], q2 + h * k3[2], q3 + h * k3[3],
              v0 + h * b0, v1 + h * b1, v2 + h * b2)  # fmt: skip
    h6 = h / 6.0
    tot = 0.0
    for j in range(4):
        x[j] = x[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        tot += x[j]
    x[4] = v0 + h6 * (b0 + 2.0 * b0 + 2.0 * b0 + b0)
    x[5] = v1 + h6 * (b1 + 2.0 * b1 + 2.0 * b1 + b1)
    x[6] = v2 + h6 * (b2 + 2.0 * b2 + 2.0 * b2 + b2)
    if not math.isfinite(tot + x[4] + x[5] + x[6]):
        return NONFINITE_JOINTS
    return OK


@kernel
def rigid_step(i, t, h, body, x, ref, S, P, R, work):  # type: ignore[no-untyped-def]
    """Sample i of the rigid body's fused loop at t (module docs); x advances to t + h.

    ``ref`` (4): the last λ⁺ (the sign reference). Codes as :func:`.loop.step`.
    """
    rigid_sample(i, body, x, ref, R, work)
    R[i, _C + 14], R[i, _C + 15] = S[TEN], S[W0]
    code = controller_update(t, h, ref, work[0:3], S, P, work[3:6])
    if code >= 0:
        return code
    ps = program_at(P, t)
    for j in range(4):
        R[i, _C + 4 + j] = ps[j]
    c2 = rigid_finish(i, h, body, x, R, work)
    return code if c2 == OK else c2
