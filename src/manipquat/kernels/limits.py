"""The joint limits of a manipulator plant, and the exact hold of the joints over one step.

One kernel enforces the limits on a q̈ (:func:`limits`); the fused loop
(:mod:`~manipquat.kernels.loop`) and ``ManipulatorPlant.apply_limits`` both run it. The packed
limits ``L`` = [a_max (n), v_max (n), q_lo (n), q_hi (n)] (units of the joint: rad or m).
"""

from __future__ import annotations

import math

from ._jit import kernel

__all__ = ["ACCELERATION", "POSITION", "VELOCITY", "hold", "limits"]

#: flag bit: a position limit stopped a joint
POSITION = 1
#: flag bit: a velocity limit stopped a joint
VELOCITY = 2
#: flag bit: the acceleration vector was scaled down
ACCELERATION = 4


@kernel(inline=True)
def limits(q, dq, ddq, L):  # type: ignore[no-untyped-def]
    """Enforce the joint limits on ``ddq`` in place; returns the flag bits that bound.

    In this order: the whole q̈ is scaled (direction kept) so that every |q̈_j| <= a_max,j
    (:data:`ACCELERATION`); a joint at its velocity limit does not accelerate further
    outwards (:data:`VELOCITY`); a joint at a position limit does not accelerate outwards
    (:data:`POSITION`).

    Args:
        q: joint positions (n,) [rad or m].
        dq: joint velocities (n,) [rad/s or m/s].
        ddq: joint accelerations (n,) [rad/s² or m/s²], overwritten.
        L: the packed limits (4n,) (module docs); a_max may be inf.
    """
    n = q.shape[0]
    ratio = 0.0
    for j in range(n):
        am = L[j]
        if am > 0.0:
            r = abs(ddq[j]) / am
            if r > ratio:
                ratio = r
    flags = 0
    if ratio > 1.0:
        flags = ACCELERATION
        for j in range(n):
            ddq[j] = ddq[j] / ratio
    for j in range(n):
        a = ddq[j]
        vm = L[n + j]
        if (dq[j] >= vm and a > 0.0) or (dq[j] <= -vm and a < 0.0):
            ddq[j] = 0.0
            flags |= VELOCITY
        elif (q[j] >= L[3 * n + j] and a > 0.0) or (q[j] <= L[2 * n + j] and a < 0.0):
            ddq[j] = 0.0
            flags |= POSITION
    return flags


@kernel(inline=True)
def hold(h, q, dq, ddq, L, flags):  # type: ignore[no-untyped-def]
    """The joints over [t, t + h] under a held q̈, in place: the exact double integrator.

    q ← q + h q̇ + h²/2 q̈, q̇ ← q̇ + h q̈ (what RK4 gives for a constant q̈, up to rounding).
    When a position limit bound (``flags`` has :data:`POSITION`), a joint that started at a
    limit is clamped to [q_lo, q_hi]. Returns False when the new state is not finite.
    """
    n = q.shape[0]
    h2 = 0.5 * h * h
    stop = (flags & POSITION) != 0
    tot = 0.0
    for j in range(n):
        lo, hi = L[2 * n + j], L[3 * n + j]
        qn = q[j] + h * dq[j] + h2 * ddq[j]
        if stop and (q[j] >= hi or q[j] <= lo):
            qn = min(max(qn, lo), hi)
        dq[j] = dq[j] + h * ddq[j]
        q[j] = qn
        tot += qn + dq[j]
    return math.isfinite(tot)
