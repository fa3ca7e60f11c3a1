"""The fused full-pose control step: one kernel call per step after Pinocchio's pass.

:func:`pose_control_step` runs, each written once elsewhere: the end-link kinematics with the
translation (:func:`~.pose_kinematics.end_link`), the pose controller's own update on its own
packed arrays (:func:`~.pose_law.pose_update` or, for a program the kernel evaluates itself,
:func:`~.pose_law.pose_update_native`), and the map of the command to q̈
(:func:`~.pose_kinematics.pose_solve`, as ``pose_joint_accelerations``, with the
manipulator's ``M``).

The work array ``work`` (:func:`work_len`) holds the command [ε_X, a_X] (6), q̈ (n), then the
kinematics ``buf`` and ``pose`` of :func:`~.pose_kinematics.end_link` of the last step, and the
scratch of the solve.
"""

from __future__ import annotations

from typing import Any

from ._jit import kernel
from .kinematics import JAC_START
from .layout import NONFINITE_JOINTS, OK
from .pose_kinematics import JAC, POS, SCRATCH, VEL, end_link, pose_solve
from .pose_law import pose_update_packed

__all__ = ["TO_CONTROLLER", "pose_control_step", "work_len", "work_parts"]

#: added to the controller's status when its update refused the step (S untouched): the caller
#: runs the documented calls, whose checked path explains, recovers or rejects
TO_CONTROLLER = 100


def work_len(n: int) -> int:
    """The length of the work array of an n-joint arm: command, q̈, ``buf``, ``pose``, scratch."""
    return 6 + n + JAC_START + 3 * n + JAC + 3 * n + 6 * n + SCRATCH


def work_parts(work: Any, n: int) -> tuple[Any, Any, Any, Any]:
    """(command, q̈, buf, pose): the views of ``work`` the kernel writes."""
    b0 = 6 + n
    p0 = b0 + JAC_START + 3 * n
    return work[0:6], work[6:b0], work[b0:p0], work[p0 : p0 + JAC + 3 * n]


@kernel
def pose_control_step(t, h, Ri, ti, Jw, dJw, W, q, dq, C, M, work):  # type: ignore[no-untyped-def]
    """One step of the documented pose loop: kinematics, the controller's update, q̈.

    ``Ri``, ``ti``, ``Jw``, ``dJw``, ``W``: as :func:`~.pose_kinematics.end_link` (Pinocchio's
    Data after ``computeJointJacobiansTimeVariation`` at (q, q̇)); ``C`` the controller's packed
    arrays (:mod:`.pose_layout`; a program not evaluated by the kernel is in G, filled by the
    caller at t, t + h/2, t + h); ``M`` the manipulator's solve settings; ``work`` (:data:`WORK`
    offsets) receives the command, q̈ and the kinematics. Returns NONFINITE_JOINTS (nothing
    advanced), :data:`TO_CONTROLLER` + the update's status when the update refused the step (S
    untouched), else the status of the solve (OK, DAMPED, PUSHES_LIMIT, DAMPED_PUSHES_LIMIT,
    SINGULAR_SOLVE, BAD_INPUT): the controller has advanced then.
    """
    n = q.shape[0]
    b0 = 6 + n
    p0 = b0 + JAC_START + 3 * n
    s0 = p0 + JAC + 3 * n
    buf, pose = work[b0:p0], work[p0:s0]
    if end_link(Ri, ti, Jw, dJw, q, dq, W, buf, pose) != OK:
        return NONFINITE_JOINTS
    cmd = work[0:6]
    code = pose_update_packed(t, h, buf[0:4], pose[POS : POS + 3], buf[4:7],
                              pose[VEL : VEL + 3], C, cmd)  # fmt: skip
    if code >= 0:
        return TO_CONTROLLER + code
    return pose_solve(buf, pose, cmd, q, dq, M, work[6:b0], work[s0:])
