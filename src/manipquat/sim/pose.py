"""Closed-loop simulation of full-pose (biquaternion) control, in continuous time.

:func:`simulate_pose` is what :func:`manipquat.simulate` runs for a pose controller (a
:class:`~manipquat.control.PoseController` or any object of the pose protocol below). It
integrates, with the classical 4th-order Runge–Kutta method, the plant state and the
controller's four states (T = t + s t_s, W0 = ω0 + s v0) together, evaluating the pure law
inside every stage: the continuous loop whose pose error obeys 2M'' + K M' + L(M − 1) = 0
exactly (BIQUATERNION.md §0), up to the integrator's error. The sampled loop
(``mode="sampled"``: the controller every ``control_dt``, its command held) is
:mod:`manipquat.sim.pose_sampled`; it shares this module's plants and record.

Plants (the kinematic problem: the commanded screw rate is realized exactly):

* a :class:`~manipquat.robot.Manipulator` with at least 6 joints: joints as double
  integrators, q̈ = ``pose_joint_accelerations(q, q̇, [ε_X, a_X])`` (the 6 x n LOCAL Jacobian
  with the classical drift), joint limits enforced and flagged as for orientation
  (:class:`~manipquat.sim.plants.ManipulatorPlant`); a torque plant of one (``plant="pinocchio"``
  or ``"mujoco"``) realizes that q̈ through its computed torque (a torque channel and
  ``torque_dt`` need the sampled loop);
* :class:`~manipquat.sim.plants.RigidBody`: a free rigid body whose state is the unit pose
  Λ⁺ (8, [real wxyz, dual wxyz]) and the body screw W_X = [ω_X, v_X] (6), with
  2Λ⁺' = Λ⁺∘W_X and W_X' = [ε_X, a_X]. ``q0`` is Λ⁺(t0) or a pair (λ (4), r (3)), ``dq0``
  is W_X(t0).

The pose controller protocol: ``frame``, ``program``, ``reset(t0, lam, pos, omega_body,
v_body)``, ``initial_states()`` (4,), ``evaluate(t, states, lam, pos, omega_body, v_body) ->
(cmd (6,), state_rates (4,))`` (pure), ``set_states(t, states, lam)``; optionally
``program_state(t)`` (the program with the controller's sign), ``describe()``, the closed form
``predicted_error(t)`` from the last reset or recovery, and ``needs_recovery(states)`` /
``recover(t, lam, pos, omega_body, v_body, reason)`` (the runaway recovery, as for
orientation; the closed form is re-anchored there). A law without the four states (the
alternatives of :mod:`manipquat.control.pose_alternatives`) has an empty state vector. The
sampled loop calls ``update(t, lam, pos, omega_body, v_body, dt) -> cmd`` instead of
``evaluate`` and, for a law with states, ``current_states()``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .. import _validate as v
from .. import dualquat as dq8
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidJointStateError, ManipQuatError
from .plants import ManipulatorPlant, RigidBody, rk4_step
from .result import SimResult, check_step_cap, step_count

__all__ = ["PoseSimResult", "check_pose_options", "is_pose_controller", "simulate_pose"]


def is_pose_controller(controller: Any) -> bool:
    """Whether ``controller`` controls a full pose (a PoseController or a pose alternative)."""
    if getattr(controller, "controls_pose", False):
        return True
    from ..control.pose import PoseController  # sim may import control

    return isinstance(controller, PoseController)


def check_pose_options(
    mode: Any, engine: Any, sensor: Any, sensors: Any, actuator: Any, disturbance: Any
) -> None:
    """Raise ConfigError for a :func:`manipquat.simulate` option a pose run does not have."""
    if mode not in (None, "continuous", "sampled"):
        raise ConfigError(f"mode: expected 'continuous' or 'sampled', got {mode!r}")
    if engine != "reference" or sensor != "state":
        raise ConfigError(
            "a pose controller runs with exact state measurements on the reference engine "
            "(its sampled loop takes the fused pose step itself): use engine='reference', "
            "sensor='state'"
        )
    if sensors is not None or actuator is not None or disturbance is not None:
        raise ConfigError("a pose run has no sensor, actuator or disturbance models")


@dataclass(frozen=True)
class PoseSimResult(SimResult):
    """A pose run: the fields of :class:`SimResult` and the pose's own (arrays along axis 0).

    The orientation fields keep their meaning: ``lam`` the tool orientation λ⁺,
    ``lam_prog`` the program λ° with the controller's sign, ``mu``/``mu_body`` the real
    parts μ = t λ⁺∘λ̄° and μ* = t λ̄°∘λ⁺ of M and M*, ``omega`` ω_X, ``eps`` ε_X, ``tensor``
    and ``omega0`` the real parts of T and W0.

    Attributes:
        pos: tool origin r on base axes [m] (N,3); pos_prog: program origin r° (N,3).
        v_body: v_X, the tool origin velocity on tool axes [m/s] (N,3).
        accel: a_X, the commanded d/dt v_X [m/s²] (N,3).
        pose_error: the error the law makes linear (N,8): M = T∘Λ⁺∘Λ̄° (body law) or
            M* = Λ̄°∘T∘Λ⁺ (inertial law); also :attr:`error`.
        predicted: the closed form of that error from the controller's (M0, M0') (N,8)
            (NaN for a law without one).
        position_error: Δr = r − r° on base axes [m] (N,3).
        tensor_dual: t_s, the dual part of T [m] (N,); v0: the dual part of W0 [m/s] (N,).
        pose_singularity: σ_min of the 6 x n LOCAL Jacobian (N,) (NaN for a rigid body).
    """

    pos: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    pos_prog: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    v_body: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    accel: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    pose_error: FloatArray = field(default_factory=lambda: np.zeros((0, 8)))
    predicted: FloatArray = field(default_factory=lambda: np.zeros((0, 8)))
    position_error: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    tensor_dual: FloatArray = field(default_factory=lambda: np.zeros(0))
    v0: FloatArray = field(default_factory=lambda: np.zeros(0))
    pose_singularity: FloatArray = field(default_factory=lambda: np.zeros(0))

    _TRAILING_EXTRA: ClassVar[dict[str, tuple[int | None, ...]]] = {
        "pos": (3,), "pos_prog": (3,), "v_body": (3,), "accel": (3,), "pose_error": (8,),
        "predicted": (8,), "position_error": (3,), "tensor_dual": (), "v0": (),
        "pose_singularity": (),
    }  # fmt: skip
    _NAN_EXTRA: ClassVar[frozenset[str]] = frozenset({"predicted", "pose_singularity"})
    _FREE_BODY_COLUMNS: ClassVar[tuple[int, int]] = (8, 6)

    @property
    def error(self) -> FloatArray:
        """The pose error the law makes linear: M (body law) or M* (inertial law), (N,8)."""
        return self.pose_error

    def predicted_error(self) -> FloatArray:
        """The closed form of :attr:`error` (recorded with the run), (N,8)."""
        return self.predicted

    def deviation(self) -> float:
        """The largest, over t and the 8 components of |error − closed form| (mixes rad and m)."""
        return float(np.max(np.abs(self.pose_error - self.predicted)))

    @property
    def position_error_norm(self) -> FloatArray:
        """|Δr| [m] (N,)."""
        return np.linalg.norm(self.position_error, axis=1)


# ---------------------------------------------------------------------------
# plants
# ---------------------------------------------------------------------------


class _Arm:
    """A manipulator under a screw-rate command: ManipulatorPlant's limits, the pose solve."""

    def __init__(self, manipulator: Any) -> None:
        if int(manipulator.nq) < 6:
            raise ConfigError(
                f"{manipulator.name}: a pose controller needs at least 6 controlled joints, "
                f"got {manipulator.nq}"
            )
        self.m = manipulator
        self.base = ManipulatorPlant(manipulator)
        self.nq = self.nv = self.base.nq
        self.name = self.base.name

    def initial_state(self, q0: Any, dq0: Any) -> tuple[FloatArray, FloatArray]:
        return self.base.initial_state(q0, dq0)

    def measure(self, q: FloatArray, dq: FloatArray) -> tuple[Any, ...]:
        s = self.m.end_link(q, dq)
        return s.lam, s.pos, s.omega_body, s.v_body, s

    def accelerations(self, q: FloatArray, dq: FloatArray, cmd: FloatArray) -> FloatArray:
        return np.asarray(self.m.pose_joint_accelerations(q, dq, cmd), dtype=np.float64)

    def apply_limits(
        self, q: FloatArray, dq: FloatArray, ddq: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        return self.base.apply_limits(q, dq, ddq)

    def qdot(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        return self.base.qdot(q, dq)

    def singularities(self, s: Any) -> tuple[float, float]:
        from ..robot.pose import pose_singularity  # sim may import robot

        return float(s.singularity), pose_singularity(self.m, s)


class _Body:
    """A free rigid body: q = Λ⁺ (8), q̇ = W_X (6), 2Λ⁺' = Λ⁺∘W_X, W_X' = [ε_X, a_X]."""

    nq, nv, name = 8, 6, "rigid-body"

    def __init__(self, body: RigidBody) -> None:
        self.max_accel = body.max_accel

    def initial_state(self, q0: Any, dq0: Any) -> tuple[FloatArray, FloatArray]:
        if isinstance(q0, (tuple, list)) and len(q0) == 2:
            lam0 = dq8.from_pose(q0[0], q0[1])
        else:
            a = v.finite_array(q0, "q0 (Λ⁺ at t0)", (8,))
            if a.shape != (8,):
                raise InvalidJointStateError(
                    f"q0: a rigid body under a pose controller starts at a pose: Λ⁺ (8,) or "
                    f"(lam (4,), pos (3,)), got shape {a.shape}"
                )
            lam0 = dq8.decompose(a)[1]
        w0 = np.zeros(6) if dq0 is None else v.finite_array(dq0, "dq0 (W_X at t0)", (6,))
        if w0.shape != (6,):
            raise InvalidJointStateError(f"dq0: expected the body screw (6,), got {w0.shape}")
        return np.array(lam0, dtype=np.float64), np.array(w0, dtype=np.float64)

    def measure(self, q: FloatArray, dq: FloatArray) -> tuple[Any, ...]:
        _, unit = dq8._decompose(q)
        lam = unit[:4]
        return lam, dq8._position(unit), dq[:3], dq[3:], None

    def accelerations(self, q: FloatArray, dq: FloatArray, cmd: FloatArray) -> FloatArray:
        return np.array(cmd, dtype=np.float64)

    def apply_limits(
        self, q: FloatArray, dq: FloatArray, ddq: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        flags = np.zeros(3)
        if self.max_accel is not None:
            n = float(np.linalg.norm(ddq[:3]))
            if n > self.max_accel:
                ddq = np.concatenate((ddq[:3] * (self.max_accel / n), ddq[3:]))
                flags[2] = 1.0
        return ddq, flags

    def qdot(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        return 0.5 * dq8._mul8(q, dq8._screw8(dq))

    def singularities(self, s: Any) -> tuple[float, float]:
        return math.nan, math.nan


def _pose_plant(plant: Any) -> Any:
    if hasattr(plant, "pose_arm"):  # a torque plant (sim/dynamics.py): q̈ through its torques
        return plant.pose_arm()
    if isinstance(plant, RigidBody):
        return _Body(plant)
    if hasattr(plant, "pose_joint_accelerations") and hasattr(plant, "end_link"):
        return _Arm(plant)
    m = getattr(plant, "m", None)
    if m is not None and hasattr(m, "pose_joint_accelerations"):
        return _Arm(m)
    raise TypeError(
        "plant: a pose controller runs on a manipquat.Manipulator with at least 6 joints or "
        f"a manipquat.RigidBody, got {type(plant).__name__}"
    )


# ---------------------------------------------------------------------------
# the loop
# ---------------------------------------------------------------------------


def _program(controller: Any, t: float) -> Any:
    """The program pose at t with the controller's sign (Λ° → −Λ° for sign −1)."""
    if hasattr(controller, "program_state"):
        return controller.program_state(t)
    return controller.program.at(t)


def _prediction(controller: Any, tt: FloatArray) -> FloatArray | None:
    """The controller's closed form of its error at the times ``tt`` (None: it has none)."""
    if not hasattr(controller, "predicted_error"):
        return None
    return np.asarray(controller.predicted_error(tt), dtype=np.float64).reshape(len(tt), 8)


def _error(frame: str, ten: FloatArray, lam: FloatArray, pos: FloatArray, lam_prog: FloatArray,
           pos_prog: FloatArray) -> FloatArray:  # fmt: skip
    """M = T∘Λ⁺∘Λ̄° (body) or M* = Λ̄°∘T∘Λ⁺ (inertial), (..., 8) (T (..., 2): the dual tensor)."""
    lam_full = dq8._scale8(ten, dq8._from_pose(lam, pos))
    prog = dq8._from_pose(lam_prog, pos_prog)
    if frame == "body":
        return dq8._mul8(lam_full, dq8._conj8(prog))
    return dq8._mul8(dq8._conj8(prog), lam_full)


def simulate_pose(
    plant: Any,
    controller: Any,
    q0: Any,
    dq0: Any = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    *,
    t0: float = 0.0,
    progress: Callable[[float], None] | None = None,
    max_steps: int | None = None,
) -> PoseSimResult:
    """Run the continuous closed loop of ``plant`` under the pose ``controller``.

    Args:
        plant: a :class:`~manipquat.robot.Manipulator` (n >= 6), a torque plant of one, or a
            :class:`RigidBody`.
        controller: a pose controller (module docs); it is reset at t0 from the first
            measurement.
        q0: initial joint positions, or for a rigid body Λ⁺(t0) (8,) or (λ, r).
        dq0: initial joint velocities, or the body screw W_X(t0) (6,); None: at rest.
        duration: simulated time [s], > 0.
        dt: integration and recording step [s], > 0.
        t0: start time [s].
        progress: optional callback receiving the fraction done in [0, 1].
        max_steps: the most steps the run may take (default: what fits the record cap of
            :func:`~manipquat.sim.result.check_step_cap`).

    Returns:
        :class:`PoseSimResult` with N = round(duration/dt) + 1 samples.
    """
    pl = _pose_plant(plant)
    T, h, t0f, n_steps = _steps(duration, dt, t0, pl, max_steps)
    if hasattr(plant, "prepare"):  # a torque plant checks its set-up (no torque channel here)
        plant.prepare("continuous", h, h)
    q, dq, first = _start(pl, controller, q0, dq0, t0f)
    frame = str(controller.frame)
    ns = len(controller.initial_states())
    nx = pl.nq + pl.nv
    lam_ref = [np.array(first[0], dtype=np.float64)]
    damp_src = getattr(pl, "m", None)
    out = _Record(n_steps + 1, pl, controller, t0f, h)
    damp_any = [False]
    can_recover = hasattr(controller, "needs_recovery") and hasattr(controller, "recover")

    def rhs(t: float, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, Any]:
        qq, dd, st = y[: pl.nq], y[pl.nq : nx], y[nx : nx + ns]
        meas = _sense(pl, qq, dd, lam_ref)
        cmd, srate = controller.evaluate(t, st, *meas[:4])
        cmd = np.asarray(cmd, dtype=np.float64)
        ddq_raw = pl.accelerations(qq, dd, cmd)
        if damp_src is not None and damp_src.last_damped:
            damp_any[0] = True
        ddq, fl = pl.apply_limits(qq, dd, ddq_raw)
        dy = np.empty(nx + ns)
        dy[: pl.nq] = pl.qdot(qq, dd)
        dy[pl.nq : nx] = ddq
        dy[nx:] = srate
        return dy, cmd, ddq, (meas, fl)

    y = np.empty(nx + ns)
    y[: pl.nq], y[pl.nq : nx], y[nx:] = q, dq, controller.initial_states()
    report_every = max(1, n_steps // 100)
    for i in range(n_steps + 1):
        t = t0f + i * h
        damp_any[0] = False
        k1, cmd, ddq, (meas, fl) = rhs(t, y)
        out.store(i, t, y[: pl.nq], y[pl.nq : nx], ddq, meas, cmd, _states4(y[nx:]), fl)
        if i == n_steps:
            out.damped[i] = damp_any[0]
            break
        y = rk4_step(rhs, t, y, h, k1)
        out.damped[i] = damp_any[0]
        if can_recover and np.isfinite(y[:nx]).all():
            reason = controller.needs_recovery(y[nx:])
            if reason is not None:  # re-initialize, and re-anchor the closed form there
                la, r, w, u, _ = _sense(pl, y[: pl.nq], y[pl.nq : nx], lam_ref)
                y[nx:] = controller.recover(out.t[i + 1], la, r, w, u, reason)
                out.recovery(i + 1)
        if not np.isfinite(y).all():
            raise ManipQuatError(f"simulation state became non-finite at t = {t + h:.6g} s")
        if progress is not None and i % report_every == 0:
            progress(i / n_steps)
    if progress is not None:
        progress(1.0)
    if ns == 4:  # leave the controller in the final state
        controller.set_states(out.t[-1], y[nx:], out.rec["lam"][-1])
    return out.result(frame, (h, T), {"mode": "continuous"})


# ---------------------------------------------------------------------------
# what both loops share (this one and sim/pose_sampled.py)
# ---------------------------------------------------------------------------


def _steps(
    duration: float, dt: float, t0: float, pl: Any, max_steps: int | None
) -> tuple[float, float, float, int]:
    """(duration, dt, t0, number of steps), checked, and the record cap."""
    T, h, n_steps = step_count(duration, dt)
    t0f = v.time(t0, "t0")
    check_step_cap(n_steps, pl.nq, pl.nv, max_steps, "simulate", PoseSimResult._TRAILING_EXTRA)
    return T, h, t0f, n_steps


def _start(
    pl: Any, controller: Any, q0: Any, dq0: Any, t0f: float
) -> tuple[FloatArray, FloatArray, tuple[Any, ...]]:
    """(q, q̇, the first measurement) at t0, the controller reset from it (a new episode)."""
    q, dq = pl.initial_state(q0, dq0)
    if isinstance(pl, _Arm):
        pl.m.reset_sign()
        if hasattr(pl.m, "capture_posture"):
            pl.m.capture_posture(q)  # a new episode: the posture "start" is q0
    meas = pl.measure(q, dq)
    controller.reset(t0f, *meas[:4])
    return q, dq, meas


def _sense(pl: Any, q: FloatArray, dq: FloatArray, lam_ref: list[FloatArray]) -> tuple[Any, ...]:
    """(λ⁺, r, ω_X, v_X, state) at (q, q̇), λ⁺ kept sign-continuous with ``lam_ref`` (§8.1)."""
    la, r, w, u, s = pl.measure(q, dq)
    if float(la @ lam_ref[0]) < 0.0:
        la = -la
    lam_ref[0] = la
    return la, r, w, u, s


def _states4(states: Any) -> FloatArray:
    """(t, t_s, ω0, v0) of a controller's states; (1, 0, 0, 0) for a law without them."""
    st = np.zeros(4)
    a = np.asarray(states, dtype=np.float64)
    st[: len(a)] = a
    if len(a) == 0:
        st[0] = 1.0
    return st


class _Record:
    """The arrays of a pose run, filled sample by sample, and the result made of them."""

    _WIDTHS = (("lam", 4), ("lam_prog", 4), ("pos", 3), ("pos_prog", 3), ("omega", 3),
               ("v_body", 3), ("cmd", 6), ("states", 4))  # fmt: skip

    def __init__(self, n: int, pl: Any, controller: Any, t0: float, h: float) -> None:
        self.pl, self.controller = pl, controller
        self.frame = str(controller.frame)
        self.rec = {name: np.empty((n, w)) for name, w in
                    (("q", pl.nq), ("dq", pl.nv), ("ddq", pl.nv), *self._WIDTHS)}  # fmt: skip
        self.sing = np.full(n, math.nan)
        self.psing = np.full(n, math.nan)
        self.flags = np.zeros((n, 3), dtype=bool)
        self.damped = np.zeros(n, dtype=bool)
        self.recovered = np.zeros(n, dtype=bool)
        self.t: FloatArray = np.asarray(t0 + h * np.arange(n), dtype=np.float64)
        self.pred = _prediction(controller, self.t)

    def store(self, i: int, t: float, q: FloatArray, dq: FloatArray, ddq: FloatArray,
              meas: tuple[Any, ...], cmd: FloatArray, st: FloatArray,
              fl: FloatArray) -> None:  # fmt: skip
        """Sample i at t: the plant state, what was measured and commanded, the program."""
        la, r, w, u, s = meas
        ps = _program(self.controller, t)
        rec = self.rec
        for name, val in (
            ("q", q), ("dq", dq), ("ddq", ddq), ("lam", la), ("lam_prog", ps.lam), ("pos", r),
            ("pos_prog", ps.pos), ("omega", w), ("v_body", u), ("cmd", cmd), ("states", st),
        ):  # fmt: skip
            rec[name][i] = val
        self.sing[i], self.psing[i] = self.pl.singularities(s)
        self.flags[i] = fl > 0.5

    def recovery(self, i: int) -> None:
        """The controller re-initialized at sample i: flag it, re-anchor the closed form."""
        self.recovered[i] = True
        if self.pred is not None:
            self.pred[i:] = _prediction(self.controller, self.t[i:])

    def result(self, frame: str, steps: tuple[float, float], meta: dict[str, Any]) -> PoseSimResult:
        """The recorded run as a :class:`PoseSimResult`; ``meta`` (the loop's) goes into meta."""
        return _result(self.controller, self.pl, frame, self.t, self.rec, (self.sing, self.psing),
                       self.flags, self.damped, self.recovered, self.pred, steps,
                       meta)  # fmt: skip


def _result(
    controller: Any,
    pl: Any,
    frame: str,
    tt: FloatArray,
    rec: dict[str, FloatArray],
    sings: tuple[FloatArray, FloatArray],
    flags: Any,
    damped: Any,
    recovered: Any,
    pred: FloatArray | None,
    steps: tuple[float, float],
    loop_meta: dict[str, Any],
) -> PoseSimResult:
    """The recorded run as a :class:`PoseSimResult`, with the closed form of its error."""
    st = rec["states"]
    lam_full = st[:, :1] * rec["lam"]
    lp = rec["lam_prog"]
    err = _error(frame, st[:, :2], rec["lam"], rec["pos"], lp, rec["pos_prog"])
    if pred is None:
        pred = np.full_like(err, math.nan)
    h, T = steps
    meta: dict[str, Any] = {
        "frame": frame,
        "dt": h,
        "duration": T,
        "mode": "continuous",
        "sensor": "state",
        "plant": pl.name,
        "task": "pose",
    }
    meta.update(loop_meta)
    if hasattr(controller, "describe"):
        meta.update(controller.describe())
    meta["n_recoveries"] = int(recovered.sum())
    meta["n_damped"] = int(damped.sum())
    limit = flags.any(axis=1)
    linear = ~(limit | damped | recovered)
    return PoseSimResult(
        t=tt,
        q=rec["q"],
        dq=rec["dq"],
        ddq=rec["ddq"],
        lam=rec["lam"],
        lam_prog=lp,
        mu=quat._mul(lam_full, quat._conj(lp)),
        mu_body=quat._mul(quat._conj(lp), lam_full),
        omega=rec["omega"],
        eps=rec["cmd"][:, :3],
        tensor=st[:, 0],
        omega0=st[:, 2],
        singularity=sings[0],
        limit_flags=flags,
        meta=meta,
        saturated=flags[:, 2].copy(),
        linear=linear,
        rejected=np.zeros(len(tt), dtype=bool),
        recovered=recovered,
        health=np.linalg.norm(err - pred, axis=1),
        damped=damped,
        pos=rec["pos"],
        pos_prog=rec["pos_prog"],
        v_body=rec["v_body"],
        accel=rec["cmd"][:, 3:],
        pose_error=err,
        predicted=pred,
        position_error=rec["pos"] - rec["pos_prog"],
        tensor_dual=st[:, 1],
        v0=st[:, 3],
        pose_singularity=sings[1],
    )
