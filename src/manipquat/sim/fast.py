"""The fused closed loop: the real-time control step (:class:`FastLoop`) and a fast simulator.

:func:`simulate_fast` gives the numbers of :func:`manipquat.simulate` with
``mode="sampled"``, ``control_dt=dt``, ``sensor="state"`` (tests compare them to 1e-12 away
from joint limits), many times faster. Per step one kernel call (after Pinocchio's pass for a
manipulator) runs

1. the measurement: the end-link kinematics (:mod:`manipquat.kernels.kinematics`) or the rigid
   body's λ⁺, ω;
2. the controller's own update kernel (:func:`manipquat.kernels.law.controller_update`) on the
   controller's own packed state: the controller is current after every step, nothing is
   copied back;
3. the map ε → q̈ (:mod:`manipquat.kernels.solve`, with the manipulator's settings);
4. the plant over [t, t + dt] with the command held: for joints the limits
   (:mod:`manipquat.kernels.limits`, as ``ManipulatorPlant.apply_limits``) and the exact
   double integrator q += q̇ h + q̈ h²/2, q̇ += q̈ h (what the reference's RK4 gives for a
   constant q̈, up to rounding); for a rigid body the RK4 of 2λ⁺' = λ⁺∘ω_X of the reference
   (:mod:`manipquat.kernels.rigid`).

``backend="numba"`` runs the compiled kernels, ``"python"`` the same kernels interpreted;
``"auto"`` picks numba when it is available. The choice is made once per loop.

Where the kernel leaves a step to the controller (a recovery due, an input it refuses) and for
programs the kernel does not evaluate itself (other than PlaneEulerTurn and
ConstantOrientation), the step runs the documented three calls instead:
``end_link`` (or the rigid body's measurement), ``controller.update`` and the solve, with the
same limits and hold. Joint limits are applied once per step at its start (the reference
re-applies them at every RK4 stage), so runs that touch a limit differ from the reference by
O(dt) at the limit events. Supported: scalar gains, measured mode, tensor state (the defaults
of OrientationController); other set-ups raise ConfigError (use :func:`manipquat.simulate`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from ..control.controller import OrientationController
from ..control.pose import PoseController
from ..exceptions import ConfigError
from ..frames import Command
from ..kernels import loop as kl
from ..kernels._jit import backend_name, entry_point, guarded, select
from ..kernels.controller_layout import P_ACTIVE
from ..kernels.layout import NONFINITE_JOINTS, NONFINITE_STATE, OK, RECOVERY_DUE
from ..kernels.solve import PUSHES_LIMIT
from ..kernels.status import status_error
from ..robot import posture as _posture
from ._fast_run import _TO_CONTROLLER, ArmRun, RigidRun, Run
from .fast_pose import LastKinematics, PoseFastLoop, rebuilt
from .plants import ManipulatorPlant, RigidBody
from .result import SimResult, check_step_cap, step_count

__all__ = ["FastLoop", "PoseFastLoop", "simulate_fast"]

_F64 = np.dtype(np.float64)
_C1 = (8,)  # the strides of a contiguous float64 vector


def _check_controller(controller: Any, where: str) -> None:
    """ConfigError for a controller set-up the fused loop does not run."""
    c = controller
    if not isinstance(c, OrientationController):
        raise ConfigError(f"{where}: expected an OrientationController, got {type(c).__name__}")
    if not (isinstance(c.k, float) and isinstance(c.l, float)):
        raise ConfigError(f"{where}: scalar gains only (quaternion k, l: use simulate)")
    if c.mode != "measured" or c.state_form != "tensor":
        raise ConfigError(
            f"{where}: mode='measured', state='tensor' only "
            f"(got mode={c.mode!r}, state={c.state_form!r}): use simulate"
        )


def _kernel_runs(controller: OrientationController) -> bool:
    """Whether the fused kernel may run the controller's own update kernel.

    It evaluates the program itself (PlaneEulerTurn, ConstantOrientation: the engine is
    ``native``) and update() takes the kernel for these settings too (``P[P_ACTIVE]``: no
    ``eps_limit``, ``on_bad_measurement="raise"``, ``fast=True``).
    """
    e = controller._engine
    return bool(e.native) and bool(e.P[P_ACTIVE] > 0.5)


class FastLoop:
    """The fused real-time control step of a manipulator: (t, q, q̇) -> q̈.

    One :meth:`step` = Pinocchio's pass of :meth:`Manipulator.end_link`, then one kernel call:
    the end-link kinematics, the controller's own update (law + RK4 of |λ|, ω0, on the
    controller's own state: it is current after the step) and the map ε → q̈ of
    :meth:`Manipulator.joint_accelerations`. The numbers are those of that documented loop
    (tests: 1e-12); no joint limits are applied. ``backend="numba"`` runs the kernel
    compiled, ``"python"`` interpreted (same code). A program the kernel does not evaluate
    itself (not a PlaneEulerTurn or ConstantOrientation) runs the three documented calls.

    Given a :class:`~manipquat.control.pose.PoseController`, ``FastLoop(m, ctrl)`` builds the
    fused pose step instead (:class:`~manipquat.sim.fast_pose.PoseFastLoop`: the numbers of
    ``end_link``, ``update``, ``pose_joint_accelerations``).

    Args:
        manipulator: the :class:`~manipquat.robot.Manipulator`.
        controller: an OrientationController (scalar gains, measured mode) or a
            PoseController, already reset (e.g. ``controller.reset(t0, s.lam,
            s.omega_body)``).
        backend: ``"auto"``, ``"numba"`` (needs numba and a program the kernel evaluates) or
            ``"python"``.

    Raises:
        ConfigError: an unsupported controller set-up or backend.

    Example:
        >>> loop = FastLoop(m, ctrl)
        >>> ddq = loop.step(t, q, dq, dt)
    """

    def __new__(cls, manipulator: Any, controller: Any, backend: str = "auto") -> Any:
        """A FastLoop, or the fused pose step for a PoseController (:class:`PoseFastLoop`)."""
        if isinstance(controller, PoseController):
            return PoseFastLoop(manipulator, controller, backend)  # not a FastLoop: no __init__
        return super().__new__(cls)

    def __init__(self, manipulator: Any, controller: OrientationController, backend: str = "auto"):
        _check_controller(controller, "FastLoop")
        controller.state  # noqa: B018 - raises unless the controller was reset
        name = backend_name(backend)
        native = _kernel_runs(controller)
        if backend == "numba" and not native:
            raise ConfigError(
                "FastLoop(backend='numba') needs a PlaneEulerTurn or ConstantOrientation program "
                "(and a controller whose update runs its kernel)"
            )
        self.m = manipulator
        self.controller = controller
        #: ``"numba"`` (compiled kernel) or ``"python"`` (interpreted kernel, or the three calls)
        self.backend = name if native else "python"
        self._asked = backend  # what a copy asks for again
        n = manipulator.nq
        self._frame = controller.frame
        self._body = controller.frame == "body"
        self._shape = (n,)
        self._buf = np.empty(manipulator._buf_len)
        self._kin = LastKinematics(manipulator, self._buf)
        self._work = np.zeros(6 + n)  # ω in the law's frame, ε, q̈ (kernels.loop)
        self._ddq = self._work[6:]
        self._done = controller._kernel_done
        self._kernel = guarded(select(kl.control_step, name), NONFINITE_STATE)
        self._ep: Any = None  # the entry point, built at the first step (the views' types)
        self._engine = controller._engine
        if not native:
            self.step = self._step_calls  # type: ignore[method-assign]

    def step(self, t: float, q: Any, dq: Any, dt: float) -> Any:
        """Q̈ [rad/s²] at (t, q, q̇) for the hold [t, t + dt]; the controller advances to t + dt."""
        m, sh = self.m, self._shape
        if not (type(q) is np.ndarray and q.dtype is _F64 and q.shape == sh and q.strides == _C1):
            q = np.ascontiguousarray(m._joint_vector(q, "q"))
        if not (
            type(dq) is np.ndarray and dq.dtype is _F64 and dq.shape == sh and dq.strides == _C1
        ):
            dq = np.ascontiguousarray(m._joint_vector(dq, "dq"))
        e = self.controller._engine
        if e is not self._engine:  # the controller rebuilt it (a new program): check again
            return self._rebind(e)(t, q, dq, dt)
        _, ri, jw, djw, _ = m._pinocchio_pass(q, dq)
        ep = self._ep
        if ep is None:  # the first step: compile for these argument types
            ep = self._ep = entry_point(self._kernel, 0.0, 0.0, self._body, ri, jw, djw, m._W,
                                        self._buf, q, dq, e.S, e.P, m._M, self._work)  # fmt: skip
        code = ep(t, dt, self._body, ri, jw, djw, m._W, self._buf, q, dq, e.S, e.P, m._M,
                  self._work)  # fmt: skip
        m._last_state, m._last_pose = self._kin, False  # what last_singularity reads
        if code != OK and code != RECOVERY_DUE:
            if code != PUSHES_LIMIT:
                return self._failed(int(code), t, q, dq, dt)
            code = OK  # the controller's OK; a joint pushes its limit: warn once per joint
            _posture.warn_limits(m, q, dq, self._ddq)
        self._done(code)
        return self._ddq.copy()

    def __reduce__(self) -> tuple[Any, ...]:
        """Copies and pickles: a new loop on (copies of) the manipulator and the controller."""
        return rebuilt, (FastLoop, self.m, self.controller, self._asked, self._work.copy())

    def _rebind(self, engine: Any) -> Any:
        """The step for the controller's new engine: the kernel's, or the three calls."""
        self._engine = engine
        if _kernel_runs(self.controller):
            return self.step
        self.step = self._step_calls  # type: ignore[method-assign]
        return self._step_calls

    def _failed(self, code: int, t: float, qa: Any, dqa: Any, dt: float) -> Any:
        if code in _TO_CONTROLLER or code == NONFINITE_JOINTS:
            return self._step_calls(t, qa, dqa, dt)  # S untouched: update() explains
        self.controller._kernel_done(OK)  # the controller advanced; the solve failed
        raise status_error(code, f"FastLoop.step at t = {t}", threshold=self.m._M[0])

    def _step_calls(self, t: float, q: Any, dq: Any, dt: float) -> Any:
        """The documented loop: end_link, controller.update, joint_accelerations."""
        m = self.m
        s = m.end_link(q, dq)
        eps = self.controller.update(t, s.lam, s.omega_body if self._body else s.omega_inertial,
                                     dt)  # fmt: skip
        ddq = m.joint_accelerations(q, dq, eps, frame=self._frame)
        self._work[3:6] = eps
        self._work[6:] = ddq
        return np.array(ddq)

    @property
    def eps(self) -> Command:
        """The last commanded ε [rad/s²], tagged with the controller's frame."""
        return Command._new(self._work[3:6].copy(), self._frame)

    def sync(self) -> None:
        """Nothing to do: the kernel advances the controller's own state.

        Kept for code written against earlier versions, which copied the states back.
        """


def simulate_fast(
    plant: Any,
    controller: OrientationController,
    q0: Any,
    dq0: Any = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    *,
    t0: float = 0.0,
    progress: Callable[[float], None] | None = None,
    backend: str = "auto",
    max_steps: int | None = None,
) -> SimResult:
    """Sampled closed loop at the controller rate 1/dt, one kernel call per step (module docs).

    Same arguments and result as :func:`manipquat.simulate` with
    ``mode="sampled"``, ``control_dt=dt``, ``sensor="state"``.

    Args:
        plant: a :class:`~manipquat.robot.Manipulator` (or a ManipulatorPlant) or a
            :class:`~manipquat.sim.RigidBody` (without ``max_accel``).
        controller: an OrientationController with scalar gains (reset here at t0).
        q0: initial joint positions (rigid body: λ⁺) [rad or m].
        dq0: initial joint velocities (rigid body: ω_X); None: at rest.
        duration: simulated time [s].
        dt: controller and integration step [s].
        t0: start time [s].
        progress: optional callback receiving the fraction done in [0, 1].
        backend: ``"numba"`` (the kernels compiled; needs numba and a PlaneEulerTurn or
            ConstantOrientation program), ``"python"`` (the same kernels interpreted) or
            ``"auto"`` (numba when available). Same numbers (tests: 1e-12).
        max_steps: the most steps a run may take (default: a record of 512 MiB,
            :func:`~manipquat.sim.result.check_step_cap`); refused before allocating.

    Returns:
        SimResult (``meta["engine"] = "fast"``, ``meta["backend"]``).

    Raises:
        ConfigError: unsupported plant or controller set-up, or backend.
    """
    T, h, n_steps = step_count(duration, dt)
    t0f = v.time(t0, "t0")
    name = backend_name(backend)
    _check_controller(controller, "simulate_fast")
    native = _kernel_runs(controller)
    if backend == "numba" and not native:
        raise ConfigError(
            "simulate_fast(backend='numba') needs a PlaneEulerTurn or ConstantOrientation program "
            "(and a controller whose update runs its kernel)"
        )
    m = getattr(plant, "m", plant)
    body = controller.frame == "body"
    if isinstance(plant, RigidBody):
        if plant.max_accel is not None:
            raise ConfigError("simulate_fast: RigidBody(max_accel=...) is not supported")
        check_step_cap(n_steps, 4, 3, max_steps, "simulate_fast")
        lam0, om0 = plant.initial_state(q0, dq0)
        controller.reset(t0f, lam0, om0 if body else quat._matrix1(lam0) @ om0)
        run: Run = RigidRun(controller, h, n_steps, name, lam0, om0)
    elif hasattr(m, "end_link") and hasattr(m, "_pinocchio_pass"):
        mp = ManipulatorPlant(m)
        check_step_cap(n_steps, mp.nq, mp.nv, max_steps, "simulate_fast")
        qa, dqa = mp.initial_state(q0, dq0)
        m.reset_sign()
        s = m.end_link(qa, dqa)
        controller.reset(t0f, s.lam, s.omega_body if body else s.omega_inertial)
        run = ArmRun(controller, h, n_steps, name, mp, qa, dqa)
    else:
        raise ConfigError(
            f"simulate_fast: expected a Manipulator or a RigidBody, got {type(plant).__name__}"
        )
    run.go(t0f, native, progress)
    rec = run.records()
    meta: dict[str, Any] = {
        "frame": controller.frame,
        "dt": h,
        "duration": T,
        "mode": "sampled",
        "control_dt": h,
        "sensor": "state",
        "plant": getattr(plant, "name", type(plant).__name__),
        "engine": "fast",
        "backend": name if native else "python",
    }
    meta.update(controller.describe())
    lam_full = rec["tensor"][:, None] * rec["lam"]
    lp = rec["lam_prog"]
    return SimResult(
        mu=quat._mul(lam_full, quat._conj(lp)),
        mu_body=quat._mul(quat._conj(lp), lam_full),
        meta=meta,
        **rec,
    )
