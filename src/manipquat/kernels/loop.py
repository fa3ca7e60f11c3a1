"""The fused closed-loop steps of a manipulator, one kernel call per control step.

After Pinocchio's pass (outside, in Python) one step runs, in this order and each written once
elsewhere: the end-link kinematics (:func:`~.kinematics.kinematics`), the controller's own
update on the controller's own packed state (:func:`~.law.controller_update` on ``S``, ``P``),
the map ε → q̈ (:func:`~.solve.joint_accelerations` with the manipulator's ``M``), then, in
:func:`step` only, the joint limits (:func:`~.limits.limits`, packed limits ``L``) and the
exact hold of the joints (:func:`~.limits.hold`).

Record row ``R[i]`` of :func:`step` (width ``6n + 19``): q (n), q̇ (n), q̈ (n), then from
c = 3n: λ⁺ (4), λ° (4), ω (3), ε (3), |λ|, ω0, the limit flags (position, velocity,
acceleration as 0/1), J_X (3n, row-major). The work array ``work`` (6 + n) holds ω in the law's
frame (3), ε (3) and q̈ (n) of the last step.
"""

from __future__ import annotations

from ._jit import kernel
from .controller_layout import TEN, W0
from .kinematics import JAC_START, kinematics
from .law import controller_update
from .layout import NONFINITE_JOINTS, OK
from .limits import ACCELERATION, POSITION, VELOCITY, hold, limits
from .profile import program_at
from .solve import PUSHES_LIMIT, joint_accelerations

__all__ = ["control_step", "finish", "sample", "step"]


@kernel(inline=True)
def _law_rate(buf, body, work):  # type: ignore[no-untyped-def]
    """ω in the law's frame into work[0:3]: ω_X = buf[4:7] (body) or ω_ξ = R ω_X."""
    if body:
        work[0], work[1], work[2] = buf[4], buf[5], buf[6]
    else:
        for r in range(3):
            work[r] = buf[10 + 3 * r] * buf[4] + buf[11 + 3 * r] * buf[5] + buf[12 + 3 * r] * buf[6]


@kernel
def sample(i, body, Ri, Jw, dJw, W, buf, q, dq, R, work):  # type: ignore[no-untyped-def]
    """The measurement at sample i: q, q̇, λ⁺, ω, J_X into ``R[i]``.

    The kinematics go into ``buf``, ω in the law's frame into work[0:3]. Returns OK, or
    NONFINITE_JOINTS when q or q̇ is not finite. ``Ri``, ``Jw``, ``dJw``, ``W``, ``buf``: as
    :func:`~.kinematics.kinematics` (Pinocchio's Data after
    ``computeJointJacobiansTimeVariation`` at (q, q̇)).
    """
    n = q.shape[0]
    if kinematics(Ri, Jw, dJw, q, dq, W, buf) != OK:
        return NONFINITE_JOINTS
    _law_rate(buf, body, work)
    c = 3 * n
    for j in range(n):
        R[i, j] = q[j]
        R[i, n + j] = dq[j]
    for j in range(4):
        R[i, c + j] = buf[j]
    for j in range(3):
        R[i, c + 8 + j] = work[j]
    for j in range(3 * n):
        R[i, c + 19 + j] = buf[JAC_START + j]
    return OK


@kernel
def finish(i, h, body, buf, q, dq, M, L, R, work):  # type: ignore[no-untyped-def]
    """After the controller wrote ε into work[3:6]: q̈, limits, hold; ε, q̈, flags into R[i].

    Advances (q, q̇) to t + h in place. Returns OK, an error code of
    :func:`~.solve.joint_accelerations`, or NONFINITE_JOINTS for a non-finite new state.
    """
    n = q.shape[0]
    c = 3 * n
    ddq = work[6 : 6 + n]
    code = joint_accelerations(buf, work[3:6], body, q, dq, M, ddq)
    if code >= 0:
        return code
    flags = limits(q, dq, ddq, L)
    for j in range(3):
        R[i, c + 11 + j] = work[3 + j]
    for j in range(n):
        R[i, 2 * n + j] = ddq[j]
    R[i, c + 16] = 1.0 if flags & POSITION else 0.0
    R[i, c + 17] = 1.0 if flags & VELOCITY else 0.0
    R[i, c + 18] = 1.0 if flags & ACCELERATION else 0.0
    if not hold(h, q, dq, ddq, L, flags):
        return NONFINITE_JOINTS
    return OK


@kernel
def step(  # type: ignore[no-untyped-def]
    i, t, h, body, Ri, Jw, dJw, W, buf, q, dq, S, P, M, L, R, work
):
    """Sample i of the fused loop at t: measure, update the controller, q̈, limits, hold.

    ``S``, ``P``: the controller's own packed state and parameters (it advances; nothing to
    sync afterwards); ``M``: the manipulator's solve settings; ``L``: the packed limits.
    Returns the controller's OK or RECOVERY_DUE; BAD_INPUT or NONFINITE_STATE from the
    controller (S untouched and nothing advanced: the caller's Python path explains or
    recovers); an error code of the solve or NONFINITE_JOINTS.
    """
    code = sample(i, body, Ri, Jw, dJw, W, buf, q, dq, R, work)
    if code != OK:
        return code
    c = 3 * q.shape[0]
    R[i, c + 14], R[i, c + 15] = S[TEN], S[W0]
    code = controller_update(t, h, buf[0:4], work[0:3], S, P, work[3:6])
    if code >= 0:
        return code
    ps = program_at(P, t)
    for j in range(4):
        R[i, c + 4 + j] = ps[j]
    c2 = finish(i, h, body, buf, q, dq, M, L, R, work)
    return code if c2 == OK else c2


@kernel
def control_step(t, h, body, Ri, Jw, dJw, W, buf, q, dq, S, P, M, work):  # type: ignore[no-untyped-def]
    """The user-loop step: kinematics, the controller's update, ε → q̈ (no limits, no hold).

    Arguments as :func:`step`; ε into work[3:6], q̈ into work[6:]. Returns the controller's OK
    or RECOVERY_DUE, ``solve.PUSHES_LIMIT`` for an OK step in which a joint at or beyond a
    position limit is pushed further (the caller warns, as ``joint_accelerations`` does), or an
    error code as :func:`step` (S untouched for the controller's).
    """
    n = q.shape[0]
    if kinematics(Ri, Jw, dJw, q, dq, W, buf) != OK:
        return NONFINITE_JOINTS
    _law_rate(buf, body, work)
    code = controller_update(t, h, buf[0:4], work[0:3], S, P, work[3:6])
    if code >= 0:
        return code
    c2 = joint_accelerations(buf, work[3:6], body, q, dq, M, work[6 : 6 + n])
    if c2 >= 0:
        return c2
    if code == OK and c2 <= PUSHES_LIMIT:  # a joint at its limit is pushed on: say so
        return PUSHES_LIMIT
    return code
