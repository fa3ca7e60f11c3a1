"""The sampled loop of a pose controller: the controller every ``control_dt``, its command held.

:func:`simulate_pose_sampled` is what ``manipquat.simulate(plant, pose_controller, q0,
mode="sampled", control_dt=...)`` runs: what a real pose loop does. At each sample (every
``control_dt``, an integer multiple of the recording step ``dt``) the documented pose loop ::

    s = m.end_link(q, dq)
    cmd = ctrl.update(t, s.lam, s.pos, s.omega_body, s.v_body, control_dt)   # [ε_X, a_X]
    ddq = m.pose_joint_accelerations(q, dq, cmd)

runs once (as ``FastLoop(m, ctrl).step(t, q, dq, control_dt)``, the same numbers bit for bit,
for a :class:`~manipquat.control.PoseController` on a :class:`~manipquat.robot.Manipulator`),
and the plant moves under the held command until the next sample:

* the kinematic arm: every ``dt`` the joint limits act on the held q̈ (the kernel
  :func:`~manipquat.kernels.limits.limits`, as :class:`~manipquat.sim.plants.ManipulatorPlant`
  and the orientation loops apply them, flagged) and the joints advance exactly, q += q̇ h +
  q̈ h²/2, q̇ += q̈ h (:func:`~manipquat.kernels.limits.hold`, the orientation fused loop's);
* a torque plant (``plant="pinocchio"`` or ``"mujoco"``): the computed torque of the held q̈
  at the sample is held (with ``torque_dt``, recomputed from the current state every
  ``torque_dt``; the torque channel acts), as in the orientation sampled loop; the arm moves by
  RK4 of its forward dynamics (Pinocchio) or by ``mj_step`` (MuJoCo);
* a free rigid body (Λ⁺, W_X): the screw rate held, 2Λ⁺' = Λ⁺∘W_X by RK4.

The controller's states (T, W0) are recorded at the samples and held between them, the pose
error M (or M*) from them. The error leaves the closed form of the continuous loop by O(control_dt)
(the hold), so ``PoseSimResult.deviation()`` measures the cost of sampling.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import ConfigError, ManipQuatError
from .plants import rk4_step
from .pose import PoseSimResult, _Arm, _pose_plant, _Record, _sense, _start, _states4, _steps

__all__ = ["simulate_pose_sampled"]


def simulate_pose_sampled(
    plant: Any,
    controller: Any,
    q0: Any,
    dq0: Any = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    *,
    control_dt: float | None = None,
    t0: float = 0.0,
    progress: Callable[[float], None] | None = None,
    max_steps: int | None = None,
) -> PoseSimResult:
    """Run the sampled closed loop of ``plant`` under the pose ``controller`` (module docs).

    Args:
        plant: a :class:`~manipquat.robot.Manipulator` (n >= 6), a torque plant of one
            (:class:`~manipquat.sim.dynamics.DynamicsPlant`, :class:`~manipquat.sim.mujoco.
            MujocoPlant`) or a :class:`~manipquat.sim.plants.RigidBody`.
        controller: a pose controller (:mod:`manipquat.sim.pose`); reset at t0 from the first
            measurement, then updated every ``control_dt``.
        q0: initial joint positions, or for a rigid body Λ⁺(t0) (8,) or (λ, r).
        dq0: initial joint velocities, or the body screw W_X(t0) (6,); None: at rest.
        duration: simulated time [s], > 0.
        dt: integration and recording step [s], > 0.
        control_dt: the controller's period [s], an integer multiple of ``dt`` (default ``dt``).
        t0: start time [s].
        progress: optional callback receiving the fraction done in [0, 1].
        max_steps: the most steps the run may take (default: the record cap of
            :func:`~manipquat.sim.result.check_step_cap`).

    Returns:
        :class:`~manipquat.sim.pose.PoseSimResult` with N = round(duration/dt) + 1 samples,
        ``meta["mode"] = "sampled"`` and ``meta["control_dt"]``.

    Raises:
        ConfigError: ``control_dt`` not a multiple of ``dt``, a duration shorter than ``dt``,
            a torque set-up the plant refuses (``torque_dt`` not dividing ``control_dt``).
        InvalidTimeError: a non-positive or non-finite ``dt``, ``control_dt`` or duration.
    """
    torque = plant if hasattr(plant, "pose_arm") and hasattr(plant, "hold_command") else None
    pl = _Arm(plant.m) if torque is not None else _pose_plant(plant)
    if torque is not None:
        pl.name = torque.name
    T, h, t0f, n_steps = _steps(duration, dt, t0, pl, max_steps)
    cdt = h if control_dt is None else v.positive_time(control_dt, "control_dt")
    ratio = round(cdt / h)
    if ratio < 1 or abs(ratio * h - cdt) > 1e-9 * cdt:
        raise ConfigError(f"control_dt = {cdt} s must be an integer multiple of dt = {h} s")
    cdt = ratio * h
    if torque is not None:
        torque.prepare("sampled", h, cdt)  # checks torque_dt, resets the torque path
    q, dq, meas = _start(pl, controller, q0, dq0, t0f)
    lam_ref = [np.array(meas[0], dtype=np.float64)]
    control = _control_step(pl, controller)
    hold = _Hold(pl, torque)
    out = _Record(n_steps + 1, pl, controller, t0f, h)
    ns = len(controller.initial_states())
    m = getattr(pl, "m", None)
    cmd = np.zeros(6)
    ddq_hold = np.zeros(pl.nv)
    st = _states4(controller.initial_states())
    damped = False
    report_every = max(1, n_steps // 100)
    for i in range(n_steps + 1):
        t = t0f + i * h
        meas = _sense(pl, q, dq, lam_ref)
        if i % ratio == 0 and i < n_steps:  # a sample: the controller runs, its command held
            st = _states4(controller.current_states()) if ns else st  # the states at t
            before = getattr(controller, "n_recoveries", 0)
            cmd, ddq_hold = control(t, q, dq, cdt, meas)
            damped = bool(getattr(m, "last_damped", False))
            if getattr(controller, "n_recoveries", 0) != before:  # re-initialized at t
                st = _states4(controller.initial_states())
                out.recovery(i)
            hold.command(q, dq, ddq_hold)
        elif i == n_steps and ns:
            st = _states4(controller.current_states())
        ddq, fl = hold.realized(q, dq, t)
        out.store(i, t, q, dq, ddq, meas, cmd, st, fl)
        out.damped[i] = damped
        if i == n_steps:
            break
        q, dq = hold.advance(q, dq, ddq, fl, t, h)
        if progress is not None and i % report_every == 0:
            progress(i / n_steps)
    if progress is not None:
        progress(1.0)
    loop_meta: dict[str, Any] = {"mode": "sampled", "control_dt": cdt}
    if torque is not None and hasattr(torque, "describe"):
        loop_meta["dynamics"] = torque.describe()
    return out.result(str(controller.frame), (h, T), loop_meta)


def _control_step(pl: Any, controller: Any) -> Callable[..., tuple[FloatArray, FloatArray]]:
    """The pose loop at one sample: (t, q, q̇, control_dt, measurement) -> (command, q̈).

    ``FastLoop(m, ctrl).step`` for a PoseController on a Manipulator (the three documented
    calls fused, the same numbers); else ``controller.update`` on the measurement and the
    plant's map (``pose_joint_accelerations``, or the command itself for a rigid body).
    """
    from ..control.pose import PoseController  # sim may import control and robot
    from ..robot.manipulator import Manipulator

    if (
        isinstance(pl, _Arm)
        and isinstance(pl.m, Manipulator)
        and isinstance(controller, PoseController)
    ):
        from .fast_pose import PoseFastLoop

        loop = PoseFastLoop(pl.m, controller, backend=controller.backend)

        def fused(t: float, q: FloatArray, dq: FloatArray, cdt: float,
                  meas: tuple[Any, ...]) -> tuple[FloatArray, FloatArray]:  # fmt: skip
            ddq = loop.step(t, q, dq, cdt)
            return loop.cmd, np.asarray(ddq, dtype=np.float64)

        return fused

    def calls(t: float, q: FloatArray, dq: FloatArray, cdt: float,
              meas: tuple[Any, ...]) -> tuple[FloatArray, FloatArray]:  # fmt: skip
        cmd = np.asarray(controller.update(t, *meas[:4], cdt), dtype=np.float64)
        return cmd, np.asarray(pl.accelerations(q, dq, cmd), dtype=np.float64)

    return calls


class _Hold:
    """The plant between two samples under the held command (module docs)."""

    def __init__(self, pl: Any, torque: Any) -> None:
        self.pl, self.torque = pl, torque
        self.held = np.zeros(pl.nv)  # the held q̈ (kinematic, rigid body) or torque
        self._tau = np.zeros(pl.nv)  # the torque over the current step (torque plant)
        self._exact = None
        if torque is None and isinstance(pl, _Arm):
            from ..kernels import limits as kl  # here: importing manipquat does not load numba
            from ..kernels._jit import select

            self._exact = select(kl.hold, getattr(pl.m, "backend", "auto"))
            self._L = pl.base._L
            self._position = kl.POSITION

    def command(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> None:
        """Hold the q̈ of a sample (a torque plant: its computed torque at (q, q̇))."""
        self.held = ddq if self.torque is None else self.torque.command(q, dq, ddq)

    def realized(self, q: FloatArray, dq: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
        """(q̈ over the step at t, flags (pos, vel, acc)): the held command under the limits."""
        if self.torque is None:
            return self.pl.apply_limits(q, dq, self.held)
        self._tau = self.torque.hold_command(np.concatenate((q, dq)), self.held, t)
        ddq, fl = self.torque.apply_limits(q, dq, self._tau)
        return np.asarray(ddq, dtype=np.float64), fl

    def advance(self, q: FloatArray, dq: FloatArray, ddq: FloatArray, fl: FloatArray, t: float,
                h: float) -> tuple[FloatArray, FloatArray]:  # fmt: skip
        """(q, q̇) at t + h from (q, q̇) at t under the q̈ (and torque) of :meth:`realized`."""
        pl, n = self.pl, self.pl.nq
        if self._exact is not None:  # the exact double integrator, limits as flagged
            qn, dqn = q.copy(), dq.copy()
            ok = self._exact(h, qn, dqn, ddq, self._L, self._position if fl[0] > 0.5 else 0)
            if not ok:
                raise ManipQuatError(f"simulation state became non-finite at t = {t + h:.6g} s")
            return qn, dqn
        x = np.concatenate((q, dq))
        tp = self.torque
        if tp is not None and hasattr(tp, "advance"):  # MuJoCo steps itself
            x = tp.advance(x, self._tau, t, h)
        else:
            tau = self._tau

            def f(tt: float, xx: FloatArray) -> tuple[FloatArray]:
                qq, dd = xx[:n], xx[n:]
                a = ddq if tp is None else tp.apply_limits(qq, dd, tau)[0]
                return (np.concatenate((pl.qdot(qq, dd), a)),)

            k1 = np.concatenate((pl.qdot(q, dq), ddq))
            x = rk4_step(f, t, x, h, k1)
        if not np.isfinite(x).all():
            raise ManipQuatError(f"simulation state became non-finite at t = {t + h:.6g} s")
        return x[:n].copy(), x[n:].copy()
