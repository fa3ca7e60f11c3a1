"""Closed-loop simulation: one :func:`simulate` for every plant.

Plants (the paper's *kinematic* problem: the commanded ε is realized exactly):

* :class:`RigidBody`: a free rigid body; its state is the unit orientation λ⁺
  (wxyz) and the body angular velocity ω_X, with 2λ⁺' = λ⁺∘ω_X and ω_X' = ε_X
  (an inertial-frame command is rotated into the body frame: ω_X' = Rᵀ ε_ξ).
  ``q0`` is λ⁺(t0), ``dq0`` is ω_X(t0).
* :class:`ManipulatorPlant` (built automatically from a
  :class:`~manipquat.robot.Manipulator`): joints as double integrators
  driven by q̈ = ``joint_accelerations(q, q̇, ε)``; position, velocity and
  acceleration limits are enforced and flagged.
* ``plant="pinocchio"`` or ``"mujoco"``: the arm driven by the computed torque of that q̈
  (:mod:`manipquat.sim.dynamics`, :mod:`manipquat.sim.mujoco`).

Modes:

* ``"continuous"``: the controller's scalar states (|λ|, ω0) — and in gyro mode
  the strapdown λ⁺ of (3.1) — are part of the simulated state, and the pure law
  is evaluated inside every stage of a classical 4th-order Runge–Kutta step. This
  is the continuous loop the paper analyses; the error follows the closed form
  of (2.2)/(2.3) to the integrator's accuracy.
* ``"sampled"``: what a real loop does. Every ``control_dt`` the stateful
  :class:`~manipquat.control.OrientationController` is updated with the
  measurement and its command (ε for a rigid body, q̈ for a manipulator) is held
  (zero-order hold) while the plant is integrated with step ``dt``.

Sensors: ``"state"`` (λ⁺ and ω measured from the plant: from the joint state
through Pinocchio for a manipulator — the paper's Variant 1 with the body law,
Variant 2 with the inertial law) or ``"gyro"`` (only the body rate is measured,
λ⁺ is integrated by (3.1): the (3.1)–(3.3) algorithm; for a square manipulator
the joint rates used in the ε → q̈ map come from the gyro through J⁻¹, the
generalization of Remark 6).

Imperfections (:mod:`manipquat.sim.sensors`, all off by default and then
bit-identical to the ideal loop): ``sensors=SensorModel(...)`` (gyro noise, bias
and bias drift, encoder quantization, orientation noise, delay, jitter, faults,
and a :class:`~manipquat.control.MeasurementGate` that rejects bad samples),
``actuator=ActuatorModel(...)`` (first-order lag, stuck joints) and
``disturbance=Disturbance(...)`` (ε* of (2.1)). The result flags every step
(``saturated``, ``linear``, ``rejected``, ``recovered``) and reports ``health``,
the deviation of the error from the closed form re-anchored after each
off-design stretch. A controller with ``needs_recovery``/``recover`` (the
:class:`~manipquat.control.OrientationController`) is re-initialized when its
ω0 runs away in continuous mode too. See ``docs/robustness.md``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..control.controller import OrientationController, initial_error
from ..exceptions import ConfigError, JointLimitWarning, ManipQuatError
from ..paper.response import error_response
from ._plant_choice import default_mode, resolve_plant
from .pipeline import _check_models, _Pipeline
from .plants import ManipulatorPlant, Measurement, Plant, RigidBody, _as_plant, rk4_step
from .result import SimResult, check_step_cap, step_count
from .sensors import (
    ActuatorModel,
    Disturbance,
    SensorModel,
)

__all__ = [
    "ActuatorModel",
    "Disturbance",
    "ManipulatorPlant",
    "Plant",
    "RigidBody",
    "SensorModel",
    "SimResult",
    "simulate",
]


def _gain_meta(g: Any) -> Any:
    return float(g) if isinstance(g, float) else np.asarray(g, dtype=float).tolist()


def simulate(
    system: Any = None,
    controller: Any = None,
    q0: Any = None,
    dq0: Any = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    *,
    plant: Any = None,
    t0: float = 0.0,
    mode: Literal["continuous", "sampled"] | None = None,
    control_dt: float | None = None,
    sensor: Literal["state", "gyro"] = "state",
    progress: Callable[[float], None] | None = None,
    sensors: SensorModel | None = None,
    actuator: ActuatorModel | None = None,
    disturbance: Disturbance | None = None,
    engine: Literal["reference", "fast"] = "reference",
    max_steps: int | None = None,
) -> SimResult:
    """Run a closed loop of ``plant`` under ``controller`` and record it every ``dt``.

    Args:
        system: :class:`RigidBody`, a :class:`~manipquat.robot.Manipulator`, or a Plant.
        plant: how the arm ``system`` moves: None or ``"kinematic"`` (the commanded q̈ is
            realized exactly), ``"pinocchio"`` (joint torques, the computed torque through
            Pinocchio's dynamics: :class:`~manipquat.sim.dynamics.DynamicsPlant`) or
            ``"mujoco"`` (joint torques into MuJoCo: :class:`~manipquat.sim.mujoco.MujocoPlant`);
            or a plant object (then ``system`` is omitted).
        controller: the orientation controller (it is reset at t0 from the
            initial measurement; its frame selects the law).
        q0: initial plant position (rigid body: λ⁺ (4,); manipulator: joint positions).
        dq0: initial rates (rigid body: ω_X [rad/s] (3,); manipulator: joint velocities);
            ``None`` means at rest.
        duration: simulated time [s], > 0.
        dt: integration and recording step [s], > 0.
        t0: start time [s].
        mode: ``"continuous"`` or ``"sampled"`` (module docs); None: sampled for a plant that
            integrates itself (MuJoCo), continuous otherwise.
        control_dt: controller period [s] in sampled mode (an integer multiple of
            ``dt``; default ``dt``).
        sensor: ``"state"`` or ``"gyro"`` (module docs).
        progress: optional callback receiving the fraction done in [0, 1].
        engine: ``"reference"`` (this module's integrator) or ``"fast"``
            (:func:`manipquat.sim.fast.simulate_fast`: the same sampled loop with
            control_dt = dt, one kernel call per step, compiled with numba when available;
            only for ``mode="sampled"``, ``sensor="state"``, scalar gains and no
            sensor/actuator/disturbance models; tested equal to the reference).
        sensors: imperfect sensors (:class:`~manipquat.sim.sensors.SensorModel`). In
            continuous mode only a constant ``gyro_bias`` is allowed; the rest needs
            ``mode="sampled"``.
        actuator: actuator lag and stuck joints (:class:`~manipquat.sim.sensors.ActuatorModel`).
        disturbance: angular-acceleration disturbance ε*
            (:class:`~manipquat.sim.sensors.Disturbance`), in the law's frame.
        max_steps: the most steps a run may take; default: the number whose record fits in
            512 MiB (:func:`~manipquat.sim.result.check_step_cap`, about 1.8 million steps for
            a rigid body). A longer run is refused before anything is allocated.

    Returns:
        SimResult with N = round(duration/dt) + 1 samples.
    """
    if engine not in ("reference", "fast"):
        raise ConfigError(f"engine: expected 'reference' or 'fast', got {engine!r}")
    if controller is None or q0 is None:
        raise TypeError("simulate() needs a plant, a controller and q0")
    plant = resolve_plant(system, plant, engine)
    from .pose import is_pose_controller  # full pose: its own loops (sim/pose*.py)

    if is_pose_controller(controller):
        from .pose import check_pose_options, simulate_pose
        from .pose_sampled import simulate_pose_sampled

        if mode is None:  # as for orientation: sampled for a plant that steps itself (MuJoCo)
            mode = default_mode(plant)
        check_pose_options(mode, engine, sensor, sensors, actuator, disturbance)
        kw: dict[str, Any] = {"control_dt": control_dt} if mode == "sampled" else {}
        run = (simulate_pose_sampled if mode == "sampled" else simulate_pose)(
            plant, controller, q0, dq0, duration, dt, t0=t0, progress=progress,
            max_steps=max_steps, **kw,
        )  # fmt: skip
        _warn_limits(run.t, run.limit_flags, str(run.meta.get("plant", "plant")),
                     getattr(plant, "limit_names", _LIMIT_NAMES))  # fmt: skip
        return run
    if mode is None:
        mode = default_mode(plant)
    if engine == "fast":
        if (
            mode != "sampled"
            or sensor != "state"
            or (control_dt is not None and abs(float(control_dt) - float(dt)) > 1e-12 * float(dt))
        ):
            raise ConfigError(
                "engine='fast' runs the sampled loop at the controller rate: use mode='sampled', "
                "sensor='state' and control_dt = dt (or None)"
            )
        if sensors is not None or actuator is not None or disturbance is not None:
            raise ConfigError(
                "engine='fast' has no sensor, actuator or disturbance models: "
                "use the reference engine"
            )
        from .fast import simulate_fast

        if hasattr(plant, "capture_posture"):  # a new episode: the posture "start" is q0
            plant.capture_posture(_as_plant(plant).initial_state(q0, dq0)[0])
        res = simulate_fast(plant, controller, q0, dq0, duration, dt, t0=t0, progress=progress,
                            max_steps=max_steps)  # fmt: skip
        _warn_limits(res.t, res.limit_flags, str(res.meta.get("plant", "plant")))
        return res
    for attr in ("frame", "reset", "update", "evaluate", "initial_states", "program_state"):
        if not hasattr(controller, attr):
            raise TypeError(
                "controller: expected a manipquat.OrientationController (or an object with "
                f"frame, reset, update, evaluate, initial_states, program_state); "
                f"{type(controller).__name__} has no {attr!r}"
            )
    pl = _as_plant(plant)
    T, h, n_steps = step_count(duration, dt)
    t0f = v.time(t0, "t0")
    if mode not in ("continuous", "sampled"):
        raise ConfigError(f"mode: expected 'continuous' or 'sampled', got {mode!r}")
    if sensor not in ("state", "gyro"):
        raise ConfigError(f"sensor: expected 'state' or 'gyro', got {sensor!r}")
    if sensor == "gyro" and controller.frame != "body":
        raise ConfigError(
            "sensor='gyro' integrates (3.1) from body rates: use a body-frame controller"
        )
    if (
        sensor == "gyro"
        and isinstance(controller, OrientationController)
        and controller.mode != "strapdown"
    ):
        raise ConfigError(
            f"sensor='gyro' measures only the body rate, but the controller has "
            f"mode={controller.mode!r}, which needs a measured orientation at every update: "
            "create it with OrientationController(..., mode='strapdown') or use sensor='state'"
        )
    check_step_cap(n_steps, pl.nq, pl.nv, max_steps, "simulate")
    ratio = 1
    if mode == "sampled":
        cdt = h if control_dt is None else v.positive_time(control_dt, "control_dt")
        ratio = round(cdt / h)
        if ratio < 1 or abs(ratio * h - cdt) > 1e-9 * cdt:
            raise ConfigError(f"control_dt = {cdt} s must be an integer multiple of dt = {h} s")
    sm, act, dist = _check_models(sensors, actuator, disturbance, mode, pl, ratio * h, h)
    if hasattr(pl, "prepare"):  # a torque plant checks the set-up and resets its torque path
        pl.prepare(mode, h, ratio * h)
    hold_fn = getattr(pl, "hold_command", None)  # its torque loop, per integration step
    advance = getattr(pl, "advance", None)  # a plant that integrates itself (MuJoCo)
    if hasattr(getattr(pl, "m", None), "reset_sign"):
        pl.m.reset_sign()
    q, dq = pl.initial_state(q0, dq0)
    if hasattr(getattr(pl, "m", None), "capture_posture"):
        pl.m.capture_posture(q)  # a new episode: the posture "start" is q0
    meas = pl.measure(q, dq)
    frame = controller.frame
    om_law = meas.omega_body if frame == "body" else meas.omega_inertial
    bias_on = sm is not None and bool(np.any(sm.gyro_bias))
    if bias_on:
        assert sm is not None
        om_law = om_law + (
            sm.gyro_bias if frame == "body" else quat._matrix1(meas.lam) @ sm.gyro_bias
        )
    controller.reset(t0f, meas.lam, om_law)
    chel = isinstance(controller, OrientationController)
    ns = len(controller.initial_states())
    ctrl_meta = controller.describe() if hasattr(controller, "describe") else {}
    eps_lim = getattr(controller, "eps_limit", None)
    can_recover = hasattr(controller, "needs_recovery") and hasattr(controller, "recover")
    stuck = np.zeros(pl.nv, dtype=bool)
    if act is not None and act.stuck_joints:
        stuck[list(act.stuck_joints)] = True
    stuck_on = bool(stuck.any())

    N = n_steps + 1
    rec: dict[str, Any] = {
        "t": t0f + h * np.arange(N),
        "q": np.empty((N, pl.nq)),
        "dq": np.empty((N, pl.nv)),
        "ddq": np.empty((N, pl.nv)),
        "lam": np.empty((N, 4)),
        "lam_prog": np.empty((N, 4)),
        "omega": np.empty((N, 3)),
        "eps": np.empty((N, 3)),
        "tensor": np.empty(N),
        "omega0": np.empty(N),
        "singularity": np.empty(N),
        "limit_flags": np.zeros((N, 3), dtype=bool),
    }
    saturated = np.zeros(N, dtype=bool)
    rejected = np.zeros(N, dtype=bool)
    recovered = np.zeros(N, dtype=bool)
    faulty = np.zeros(N, dtype=bool)  # actuator faults (stuck joints) active
    damped = np.zeros(N, dtype=bool)  # damped least squares in the ε → q̈ map
    damp_src = getattr(pl, "m", pl)  # a Manipulator records last_damped
    damp_any = [False]  # some solve since the flag was cleared was damped
    om_true = np.empty((N, 3))
    lam_ref = [meas.lam.copy()]

    def sense(
        qq: FloatArray, dd: FloatArray, lam_sd: FloatArray | None
    ) -> tuple[Measurement, FloatArray, FloatArray, FloatArray | None]:
        mm = pl.measure(qq, dd)
        lam_m = mm.lam
        if float(lam_m @ lam_ref[0]) < 0.0:
            lam_m = -lam_m
        lam_ref[0] = lam_m
        mm.lam = lam_m
        om = mm.omega_body if frame == "body" else mm.omega_inertial
        dq_est = None
        if sensor == "gyro":
            assert lam_sd is not None
            lam_m = lam_sd / math.sqrt(float(lam_sd @ lam_sd))
            jb = mm.jac_body
            if jb is not None and jb.shape == (3, 3) and abs(np.linalg.det(jb)) > 1e-9:
                dq_est = np.linalg.solve(jb, mm.omega_body)  # Remark 6, generalized
        return mm, lam_m, om, dq_est

    gyro = sensor == "gyro"
    nx = pl.nq + pl.nv
    ny = nx + ns + (4 if gyro else 0)

    def unpack(y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray | None]:
        return (
            y[: pl.nq],
            y[pl.nq : nx],
            y[nx : nx + ns],
            y[nx + ns : nx + ns + 4] if gyro else None,
        )

    def ten_w0(states: FloatArray) -> tuple[float, float]:
        if chel:
            return float(states[0]), float(states[1])
        if hasattr(controller, "tensor_omega0"):
            a, b = controller.tensor_omega0(states)
            return float(a), float(b)
        return 1.0, math.nan  # a law that keeps λ unit: |λ| = 1, no ω0

    def stuck_now(t: float) -> bool:
        return (
            stuck_on and act is not None and act.stuck_from - 1e-12 <= t < act.stuck_until - 1e-12
        )

    def rhs(
        t: float, y: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, Measurement, FloatArray]:
        qq, dd, states, lsd = unpack(y)
        mm, lam_m, om, dq_est = sense(qq, dd, lsd)
        gyro_b = mm.omega_body
        if bias_on:
            assert sm is not None
            gyro_b = gyro_b + sm.gyro_bias
            om = gyro_b if frame == "body" else om + quat._matrix1(mm.lam) @ sm.gyro_bias
            if dq_est is not None and mm.jac_body is not None:
                dq_est = np.linalg.solve(mm.jac_body, gyro_b)
        eps, srate = controller.evaluate(t, lam_m, om, states)
        eps_p = eps if dist is None else eps + dist.deterministic(t)
        ddq_raw, _ = pl.accelerations(qq, dd, eps_p, frame, mm, dq_est)
        if getattr(damp_src, "last_damped", False):
            damp_any[0] = True
        ddq, flags = pl.apply_limits(qq, dd, ddq_raw)
        dy = np.empty(ny)
        dy[: pl.nq] = pl.qdot(qq, dd)
        dy[pl.nq : nx] = ddq
        if stuck_on and stuck_now(t):
            ddq = np.where(stuck, 0.0, ddq)
            dy[pl.nq : nx] = ddq
        dy[nx : nx + ns] = srate
        if gyro:
            assert lsd is not None
            dy[nx + ns :] = 0.5 * quat._mul1(lsd, quat._pure(gyro_b))
        return dy, np.asarray(eps, dtype=float), ddq, flags, mm, om

    def record(
        i: int,
        t: float,
        x: FloatArray,
        eps: FloatArray,
        ddq: FloatArray,
        flags: FloatArray,
        mm: Measurement,
        om: FloatArray,
        states: FloatArray,
    ) -> None:
        rec["q"][i] = x[: pl.nq]
        rec["dq"][i] = x[pl.nq : nx]
        rec["ddq"][i] = ddq
        rec["lam"][i] = mm.lam  # the true orientation (a strapdown estimate is internal)
        rec["lam_prog"][i] = controller.program_state(t).lam
        rec["omega"][i] = om
        rec["eps"][i] = eps
        rec["tensor"][i], rec["omega0"][i] = ten_w0(states)
        rec["singularity"][i] = mm.singularity
        rec["limit_flags"][i] = flags > 0.5
        om_true[i] = mm.omega_body if frame == "body" else mm.omega_inertial
        if eps_lim is not None and float(eps @ eps) >= (eps_lim * (1.0 - 1e-12)) ** 2:
            saturated[i] = True
        if flags[2] > 0.5:
            saturated[i] = True

    def check(yy: FloatArray, t: float) -> None:
        if not np.isfinite(yy).all():
            raise ManipQuatError(f"simulation state became non-finite at t = {t:.6g} s")

    report_every = max(1, n_steps // 100)
    own_loop = getattr(pl, "fused_loop", None)  # a plant's own sampled loop (MuJoCo's)
    if own_loop is not None:
        own_loop = own_loop(controller, mode, ratio, sensor, (sm, act, dist))
    if own_loop is not None:  # the same numbers as the loop below (sim/_mujoco_loop.py)
        own_loop(rec, om_true, recovered, damped, t0f, h, n_steps, lam_ref[0], progress)
        saturated |= rec["limit_flags"][:, 2]
        if eps_lim is not None:
            saturated |= (
                np.einsum("ij,ij->i", rec["eps"], rec["eps"]) >= (eps_lim * (1.0 - 1e-12)) ** 2
            )
    elif mode == "continuous":
        y = np.empty(ny)
        y[: pl.nq] = q
        y[pl.nq : nx] = dq
        y[nx : nx + ns] = controller.initial_states()
        if gyro:
            y[nx + ns :] = meas.lam
        for i in range(n_steps + 1):
            t = t0f + i * h
            damp_any[0] = False
            k1, eps, ddq, flags, mm, om = rhs(t, y)
            record(i, t, y, eps, ddq, flags, mm, om, unpack(y)[2])
            faulty[i] = stuck_now(t)
            if i == n_steps:
                damped[i] = damp_any[0]
                break
            y = rk4_step(rhs, t, y, h, k1)
            damped[i] = damp_any[0]
            if stuck_on and stuck_now(t + h):
                y[pl.nq : nx][stuck] = 0.0
            if can_recover:
                reason = controller.needs_recovery(y[nx : nx + ns])
                if reason is not None and np.isfinite(y[:nx]).all():
                    qq, dd, _, lsd = unpack(y)
                    _, lam_m, om_m, _ = sense(qq, dd, lsd)
                    y[nx : nx + ns] = controller.recover(t + h, lam_m, om_m, reason)
                    recovered[i + 1] = True
            check(y, t + h)
            if progress is not None and i % report_every == 0:
                progress(i / n_steps)
        if hasattr(controller, "set_states"):  # leave the controller in the final state
            controller.set_states(t0f + n_steps * h, unpack(y)[2], rec["lam"][-1])
    else:
        lag = act is not None and act.lag > 0.0
        nxa = nx + (pl.nv if lag else 0)
        x = np.concatenate((q, dq, np.zeros(pl.nv))) if lag else np.concatenate((q, dq))
        cdt = ratio * h
        ddq_hold = np.zeros(pl.nv)
        eps = np.zeros(3)
        states_rec = controller.current_states()
        tau = act.lag if (act is not None and lag) else 1.0

        def prhs(xx: FloatArray, a: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
            qq, dd = xx[: pl.nq], xx[pl.nq : nx]
            if lag:
                aa, fl = pl.apply_limits(qq, dd, xx[nx:])
            else:
                aa, fl = pl.apply_limits(qq, dd, a)
            dx = np.empty(nxa)
            dx[: pl.nq] = pl.qdot(qq, dd)
            dx[pl.nq : nx] = aa
            if stuck_on and stuck_now(t):
                dx[pl.nq : nx][stuck] = 0.0
            if lag:
                dx[nx:] = (a - xx[nx:]) / tau  # first-order actuator lag
            return dx, fl

        pipe = None if sm is None else _Pipeline(sm, pl, frame, gyro, h, cdt)
        lam_sd = meas.lam.copy() if gyro else None
        hold_damped = False
        next_tick = 0
        for i in range(n_steps + 1):
            t = t0f + i * h
            qq, dd = x[: pl.nq], x[pl.nq : nx]
            if pipe is not None:
                pipe.push(x[:nx])
            mm, lam_m, om, dq_est = sense(qq, dd, lam_sd)
            if i == next_tick and i < n_steps:
                next_tick = i + (ratio if pipe is None else pipe.period(ratio))
                states_rec = controller.current_states()  # the states at the tick, held
                q_map, dq_map, mm_map = qq, dd, mm
                if pipe is not None:
                    smp = pipe.sample(t, lam_sd if gyro else None, eps, ddq_hold)
                    lam_m, om, q_map, dq_map, mm_map, dq_est = smp
                    rejected[i] = pipe.last_rejected
                eps = np.asarray(
                    controller.update(t, None if gyro else lam_m, om, cdt), dtype=float
                )
                if getattr(controller, "last_recovered", False):
                    recovered[i] = True
                    states_rec = controller.current_states()  # as re-initialized
                if gyro:
                    lam_sd = controller.state.lam
                eps_p = eps
                if dist is not None:
                    eps_p = eps + dist.deterministic(t)
                    if dist.noise > 0.0 and pipe is not None:
                        eps_p = eps_p + dist.noise * pipe.dist_rng.standard_normal(3)
                ddq_hold, _ = pl.accelerations(q_map, dq_map, eps_p, frame, mm_map, dq_est)
                hold_damped = bool(getattr(damp_src, "last_damped", False))
            faulty[i] = stuck_now(t)
            damped[i] = hold_damped
            if hold_fn is not None:
                ddq_hold = hold_fn(x, ddq_hold, t)
            if i == n_steps:
                k_end, flags = prhs(x, ddq_hold, t)
                record(
                    i,
                    t,
                    x,
                    eps,
                    # the realized q̈ (a torque plant holds τ, not q̈)
                    x[nx:] if lag else (k_end[pl.nq : nx] if hold_fn is not None else ddq_hold),
                    flags,
                    mm,
                    om,
                    controller.current_states(),
                )
                break
            k1, flags = prhs(x, ddq_hold, t)
            record(i, t, x, eps, k1[pl.nq : nx], flags, mm, om, states_rec)
            if advance is not None:
                x = advance(x, ddq_hold, t, h)
            else:
                x = rk4_step(lambda tt, xx, u=ddq_hold: prhs(xx, u, tt), t, x, h, k1)
            if stuck_on and stuck_now(t + h):
                x[pl.nq : nx][stuck] = 0.0
            check(x, t + h)
            if progress is not None and i % report_every == 0:
                progress(i / n_steps)
    if progress is not None:
        progress(1.0)

    lam_full = rec["tensor"][:, None] * rec["lam"]
    lp = rec["lam_prog"]
    mu = quat._mul(lam_full, quat._conj(lp))
    mu_body = quat._mul(quat._conj(lp), lam_full)
    meta: dict[str, Any] = {
        "frame": frame,
        "dt": h,
        "duration": T,
        "mode": mode,
        "control_dt": ratio * h,
        "sensor": sensor,
        "plant": getattr(pl, "name", type(pl).__name__),
    }
    meta.update(ctrl_meta)
    if hasattr(controller, "describe"):
        end = controller.describe()
        for key in ("sign", "mu0", "dmu0"):  # the initial error stays the one at t0
            end.pop(key, None)
        meta.update(end)
    linear = ~(saturated | rejected | recovered | faulty | damped | rec["limit_flags"].any(axis=1))
    err = mu if frame == "body" else mu_body
    anchors, health = _health(err, rec, om_true, linear, recovered, controller, frame, meta, chel)
    meta["anchors"] = anchors
    meta["n_saturated"] = int(saturated.sum())
    meta["n_rejected"] = int(rejected.sum())
    meta["n_recoveries"] = int(recovered.sum())
    meta["n_damped"] = int(damped.sum())
    _warn_limits(rec["t"], rec["limit_flags"], getattr(pl, "name", type(pl).__name__),
                 getattr(pl, "limit_names", _LIMIT_NAMES))  # fmt: skip
    if sm is not None:
        meta["sensors"] = sm.describe()
    if act is not None:
        meta["actuator"] = act.describe()
    if hasattr(pl, "describe"):
        meta["dynamics"] = pl.describe()
    if dist is not None:
        meta["disturbance"] = dist.describe()
    return SimResult(
        mu=mu,
        mu_body=mu_body,
        meta=meta,
        saturated=saturated,
        linear=linear,
        rejected=rejected,
        recovered=recovered,
        health=health,
        damped=damped,
        **rec,
    )


#: what the three columns of SimResult.limit_flags flag (a plant may name its own:
#: ``limit_names``, e.g. a torque plant's third column is its effort or acceleration limit)
_LIMIT_NAMES = ("position", "velocity", "acceleration")


def _warn_limits(
    t: FloatArray, flags: NDArray[np.bool_], plant: str, names: tuple[str, ...] = _LIMIT_NAMES
) -> None:
    """Issue one :class:`JointLimitWarning` per run if any joint limit bound."""
    flags = np.asarray(flags, dtype=bool)
    if flags.size == 0 or not flags.any():
        return
    first = [int(np.flatnonzero(flags[:, j])[0]) if flags[:, j].any() else -1 for j in range(3)]
    parts = [
        f"{name} limit first at t = {float(t[i]):.6g} s ({int(flags[:, j].sum())} steps)"
        for j, (name, i) in enumerate(zip(names, first, strict=True))
        if i >= 0
    ]
    warnings.warn(
        f"{plant}: joint limits bound during the run ({'; '.join(parts)}); the error "
        "dynamics were not the designed ones there (SimResult.limit_flags, .linear)",
        JointLimitWarning,
        stacklevel=3,
    )


def _health(
    err: FloatArray,
    rec: dict[str, Any],
    om_true: FloatArray,
    linear: NDArray[np.bool_],
    recovered: NDArray[np.bool_],
    controller: Any,
    frame: str,
    meta: dict[str, Any],
    chel: bool,
) -> tuple[list[list[Any]], FloatArray]:
    """Deviation of the error from the closed form, re-anchored after every off-design stretch.

    Anchors: t0 (the controller's initial error), every recovery, and the first
    step with the designed dynamics after a saturated, rejected or faulty one;
    at an anchor, (μ, μ') come from the true state with (1.13)/(1.15).
    """
    n = len(err)
    health = np.full(n, np.nan)
    if not chel or "mu0" not in meta:
        return [], health
    starts = [0]
    off = ~linear
    for i in range(1, n):
        if recovered[i] or (off[i - 1] and not off[i]):
            starts.append(i)
    if len(starts) > 5000:  # too fragmented to be useful: keep the first segment only
        starts = starts[:1]
    k = np.asarray(meta["k"], dtype=float)
    l = np.asarray(meta["l"], dtype=float)
    kk: Any = float(k) if k.ndim == 0 else k
    ll: Any = float(l) if l.ndim == 0 else l
    side = "left" if frame == "body" else "right"
    tt = rec["t"]
    anchors: list[list[Any]] = []
    for j, a in enumerate(starts):
        b = starts[j + 1] if j + 1 < len(starts) else n
        if a == 0:
            m0, dm0 = np.asarray(meta["mu0"]), np.asarray(meta["dmu0"])
        else:
            ps = controller.program.at(float(tt[a])) if hasattr(controller, "program") else None
            if ps is None:
                break
            lp = rec["lam_prog"][a]
            if float(lp @ ps.lam) < 0.0:
                ps = ps.negated()
            m0, dm0 = initial_error(
                "body" if frame == "body" else "inertial",
                rec["lam"][a],
                om_true[a],
                ps,
                float(rec["tensor"][a]),
                float(rec["omega0"][a]),
            )
        if not (np.isfinite(m0).all() and np.isfinite(dm0).all()):
            continue
        pred = error_response(m0, dm0, kk, ll, tt[a:b] - tt[a], side=side).mu
        health[a:b] = np.linalg.norm(err[a:b] - pred, axis=1)
        anchors.append([int(a), float(tt[a]), m0.tolist(), dm0.tolist()])
    return anchors, health
