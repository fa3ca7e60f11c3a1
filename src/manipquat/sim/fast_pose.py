"""The fused full-pose control step: (t, q, q̇) -> q̈ in one kernel call after Pinocchio's pass.

:class:`PoseFastLoop` is what ``FastLoop(manipulator, pose_controller)`` builds. Its
:meth:`~PoseFastLoop.step` gives the numbers of the documented pose loop ::

    s = m.end_link(q, dq)
    cmd = ctrl.update(t, s.lam, s.pos, s.omega_body, s.v_body, dt)
    ddq = m.pose_joint_accelerations(q, dq, cmd)

(tests: bit for bit) with one Python call, one Pinocchio call and one kernel call
(:func:`manipquat.kernels.pose_loop.pose_control_step`) instead of three calls and three
kernels. Singularity, joint-limit warnings and errors are those of the three calls. A step the
controller's update refuses (a time going backwards, a recovery due, a non-finite joint state)
and a controller with ``eps_limit``/``acc_limit`` or ``on_bad_measurement="hold"`` run the
three calls, which check, recover, limit or reject as documented.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.engine import DT_MAX
from ..control.pose import PoseController
from ..exceptions import ConfigError
from ..kernels import pose_loop as kp
from ..kernels._jit import HAVE_NUMBA, backend_name, entry_point, guarded, select
from ..kernels.layout import NONFINITE_JOINTS, NONFINITE_STATE, OK
from ..robot.pose import solve_status

__all__ = ["PoseFastLoop"]

_ND = np.ndarray
_F64 = np.dtype(np.float64)
_C1 = (8,)  # the strides of a contiguous float64 vector
_FLOATS = (float, np.float64)  # times the kernel takes as they are (an int: the three calls)


class LastKinematics:
    """The packed kinematics of a fused loop's last step, what ``last_singularity`` reads.

    ``_buf`` (and ``_pose`` for a pose loop) as an EndLinkState has them: views of the loop's
    own arrays, so they are the last step's without a copy per step.
    """

    def __init__(self, m: Any, buf: Any, pose: Any = None) -> None:
        self._m, self._buf, self._pose = m, buf, pose

    @property
    def singularity(self) -> float:
        """σ_min of the 3 x n angular Jacobian of the last step."""
        return float(self._m._k_singularity(self._buf))


def rebuilt(cls: Any, manipulator: Any, controller: Any, backend: str, work: Any) -> Any:
    """A fused loop made again (copy, pickle) with its last command and q̈ (``work``).

    ``backend`` is the one asked for at construction; ``"numba"`` becomes ``"python"`` where
    numba is missing (as the manipulator and the controllers do when unpickled).
    """
    if backend == "numba" and not HAVE_NUMBA:
        backend = "python"
    loop = cls(manipulator, controller, backend)
    loop._work[:] = work
    return loop


class PoseFastLoop:
    """The fused real-time pose step of a manipulator: (t, q, q̇) -> q̈ (module docs).

    Built by ``FastLoop(manipulator, controller)`` for a :class:`PoseController`.

    Args:
        manipulator: the :class:`~manipquat.robot.Manipulator` (6 or more joints).
        controller: the PoseController (a controller not yet reset is reset by the first
            step, as by its first ``update``).
        backend: ``"auto"``, ``"numba"`` or ``"python"`` (the same kernel interpreted).

    Raises:
        ConfigError: not a PoseController, or an unknown backend.
        RobotModelError: fewer than 6 controlled joints.

    Example:
        >>> loop = FastLoop(ur5, pose_ctrl)
        >>> ddq = loop.step(t, q, dq, dt)
    """

    def __init__(self, manipulator: Any, controller: PoseController, backend: str = "auto"):
        if not isinstance(controller, PoseController):
            raise ConfigError(
                f"PoseFastLoop: expected a PoseController, got {type(controller).__name__}"
            )
        name = backend_name(backend)
        n = manipulator.nq
        if n < 6:
            from ..robot.pose import _full_pose

            _full_pose(manipulator)
        self.m = manipulator
        self.controller = controller
        #: ``"numba"`` (compiled kernel) or ``"python"`` (interpreted kernel)
        self.backend = name
        self._asked = backend  # what a copy asks for again
        self._shape = (n,)
        self._work = np.zeros(kp.work_len(n))  # command, q̈, kinematics (kernels.pose_loop)
        self._cmd, self._ddq, self._buf, self._pose = kp.work_parts(self._work, n)
        self._kin = LastKinematics(manipulator, self._buf, self._pose)
        self._kernel = guarded(select(kp.pose_control_step, name),
                               kp.TO_CONTROLLER + NONFINITE_STATE)  # fmt: skip
        self._ep: Any = None  # the entry point, built at the first step (the views' types)
        self._views: Any = None  # the manipulator's Data views the arguments were bound to
        self._args: tuple[Any, ...] = ()

    def step(self, t: float, q: Any, dq: Any, dt: float) -> Any:
        """Q̈ at (t, q, q̇) for the hold [t, t + dt]; the controller advances to t + dt.

        Args:
            t: sample time [s] (must not go backwards).
            q: controlled joint positions, shape (n,) [rad or m].
            dq: controlled joint velocities, shape (n,) [rad/s or m/s].
            dt: time until the next step [s], in (0, 1].

        Returns:
            q̈, shape (n,) (a new array), as ``pose_joint_accelerations`` returns it.

        Raises:
            What the three documented calls raise for the same inputs.
        """
        sh = self._shape
        if not (
            type(q) is _ND
            and type(dq) is _ND
            and q.dtype is _F64
            and dq.dtype is _F64
            and q.shape == sh
            and dq.shape == sh
            and q.strides == _C1
            and dq.strides == _C1
        ):
            q, dq = self._vectors(q, dq)
        c = self.controller
        if (
            c._run is None
            or type(t) not in _FLOATS
            or type(dt) not in _FLOATS
            or not 0.0 < dt <= DT_MAX
        ):
            return self._step_calls(t, q, dq, dt)  # limits, the tolerant mode, odd times
        if c._native is None:
            c._fill_program(t, dt)  # G at t, t + h/2, t + h (a program evaluated in Python)
        m = self.m
        views = m._pinocchio_pass(q, dq)
        if views is not self._views:  # the first step, or a new Data: bind the kernel to it
            self._bind(views, q, dq)
        ep, ri, ti, jw, djw, W, C, M, work = self._args
        code = ep(t, dt, ri, ti, jw, djw, W, q, dq, C, M, work)
        m._last_state, m._last_pose = self._kin, True  # last_singularity reads it if asked
        if code == OK:
            m._damped = False
            m._warn_armed = True
            return self._ddq.copy()
        if code >= kp.TO_CONTROLLER or code == NONFINITE_JOINTS:
            return self._step_calls(t, q, dq, dt)  # S untouched: the checked path explains
        out = self._ddq.copy()
        return solve_status(m, self._buf, self._pose, q, dq, self._cmd.copy(), out, int(code),
                            stacklevel=3)  # fmt: skip

    def _vectors(self, q: Any, dq: Any) -> tuple[Any, Any]:
        """q, q̇ as contiguous float64 vectors of length n (or the manipulator's error)."""
        m = self.m
        return (np.ascontiguousarray(m._joint_vector(q, "q")),
                np.ascontiguousarray(m._joint_vector(dq, "dq")))  # fmt: skip

    def _bind(self, views: Any, q: Any, dq: Any) -> None:
        """The entry point and the fixed arguments of the kernel for the Data of ``views``."""
        m, c = self.m, self.controller
        _, ri, jw, djw, ti = views
        if self._ep is None:  # compile for these argument types (once)
            self._ep = entry_point(self._kernel, 0.0, 0.0, ri, ti, jw, djw, m._W, q, dq, c._C,
                                   m._M, self._work)  # fmt: skip
        self._views = views
        self._args = (self._ep, ri, ti, jw, djw, m._W, c._C, m._M, self._work)

    def __reduce__(self) -> tuple[Any, ...]:
        """Copies and pickles: a new loop on (copies of) the manipulator and the controller."""
        return rebuilt, (type(self), self.m, self.controller, self._asked, self._work.copy())

    def _step_calls(self, t: float, q: Any, dq: Any, dt: float) -> Any:
        """The documented loop: end_link, controller.update, pose_joint_accelerations."""
        m = self.m
        s = m.end_link(q, dq)
        cmd = self.controller.update(t, s.lam, s.pos, s.omega_body, s.v_body, dt)
        ddq = m.pose_joint_accelerations(q, dq, cmd)
        self._cmd[:] = cmd
        self._ddq[:] = ddq
        return ddq

    @property
    def cmd(self) -> Any:
        """The last command [ε_X [rad/s²], a_X [m/s²]] on tool axes (a copy)."""
        return self._cmd.copy()

    def sync(self) -> None:
        """Nothing to do: the kernel advances the controller's own state."""
