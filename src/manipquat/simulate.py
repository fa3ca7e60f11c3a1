"""Closed-loop simulation: one :func:`simulate` for every plant.

Plants (the paper's *kinematic* problem: the commanded ε is realized exactly):

* :class:`RigidBody`: a free rigid body; its state is the unit orientation λ⁺
  (wxyz) and the body angular velocity ω_X, with 2λ⁺' = λ⁺∘ω_X and ω_X' = ε_X
  (an inertial-frame command is rotated into the body frame: ω_X' = Rᵀ ε_ξ).
  ``q0`` is λ⁺(t0), ``dq0`` is ω_X(t0).
* :class:`ManipulatorPlant` (built automatically from a
  :class:`~manipquat.manipulator.Manipulator`): joints as double integrators
  driven by q̈ = ``joint_accelerations(q, q̇, ε)``; position, velocity and
  acceleration limits are enforced and flagged.

Modes:

* ``"continuous"``: the controller's scalar states (|λ|, ω0) — and in gyro mode
  the strapdown λ⁺ of (3.1) — are part of the simulated state, and the pure law
  is evaluated inside every stage of a classical 4th-order Runge–Kutta step. This
  is the continuous loop the paper analyses; the error follows the closed form
  of (2.2)/(2.3) to the integrator's accuracy.
* ``"sampled"``: what a real loop does. Every ``control_dt`` the stateful
  :class:`~manipquat.controller.OrientationController` is updated with the
  measurement and its command (ε for a rigid body, q̈ for a manipulator) is held
  (zero-order hold) while the plant is integrated with step ``dt``.

Sensors: ``"state"`` (λ⁺ and ω measured from the plant: from the joint state
through Pinocchio for a manipulator — the paper's Variant 1 with the body law,
Variant 2 with the inertial law) or ``"gyro"`` (only the body rate is measured,
λ⁺ is integrated by (3.1): the (3.1)–(3.3) algorithm; for a square manipulator
the joint rates used in the ε → q̈ map come from the gyro through J⁻¹, the
generalization of Remark 6).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from . import _validate as v
from . import quaternion as quat
from ._validate import FloatArray
from .controller import OrientationController
from .exceptions import ConfigError, InvalidJointStateError, ManipQuatError
from .response import error_response

__all__ = ["ManipulatorPlant", "Plant", "RigidBody", "SimResult", "simulate"]


# ---------------------------------------------------------------------------
# Plants
# ---------------------------------------------------------------------------


@dataclass
class Measurement:
    """What a plant's sensors give at one instant (internal)."""

    lam: FloatArray
    omega_body: FloatArray
    omega_inertial: FloatArray
    singularity: float = math.nan
    jac_body: FloatArray | None = None


class Plant(Protocol):
    """The interface :func:`simulate` needs from a plant."""

    nq: int
    nv: int

    def initial_state(self, q0: Any, dq0: Any) -> tuple[FloatArray, FloatArray]:
        """Validated (q, q̇) at t0."""
        ...

    def measure(self, q: FloatArray, dq: FloatArray) -> Measurement:
        """True orientation and rates of the controlled body."""
        ...

    def accelerations(
        self,
        q: FloatArray,
        dq: FloatArray,
        eps: FloatArray,
        frame: str,
        meas: Measurement,
        dq_est: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """(q̈ before limits, flags) for the commanded ε."""
        ...

    def apply_limits(
        self, q: FloatArray, dq: FloatArray, ddq: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(q̈ after limits, flags (pos, vel, acc) as floats 0/1)."""
        ...

    def qdot(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        """dq/dt of the position coordinates."""
        ...


class RigidBody:
    """A free rigid body under a commanded angular acceleration (no limits by default).

    Args:
        max_accel: optional bound on |ε| [rad/s²]; the command is scaled down (its
            direction kept) when it would exceed it, and the step is flagged.
    """

    nq = 4
    nv = 3
    name = "rigid-body"

    def __init__(self, max_accel: float | None = None) -> None:
        self.max_accel = None if max_accel is None else v.positive_float(max_accel, "max_accel")

    def initial_state(self, q0: Any, dq0: Any) -> tuple[FloatArray, FloatArray]:
        """λ⁺(t0) (normalized) and ω_X(t0)."""
        lam = quat.normalize(v.quat_exact(q0, "q0 (λ⁺ at t0)"))
        om = np.zeros(3) if dq0 is None else v.vec3_exact(dq0, "dq0 (ω_X at t0)")
        return lam, om

    def measure(self, q: FloatArray, dq: FloatArray) -> Measurement:
        """λ⁺ = q/|q|, ω_X = dq, ω_ξ = R ω_X."""
        lam = q / math.sqrt(float(q @ q))
        return Measurement(lam, dq, quat._matrix1(lam) @ dq)

    def accelerations(
        self,
        q: FloatArray,
        dq: FloatArray,
        eps: FloatArray,
        frame: str,
        meas: Measurement,
        dq_est: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """ω_X' = ε_X, or Rᵀ ε_ξ for an inertial command."""
        if frame == "body":
            return np.array(eps, dtype=float), np.zeros(3)
        return quat._matrix1(meas.lam).T @ eps, np.zeros(3)

    def apply_limits(
        self, q: FloatArray, dq: FloatArray, ddq: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Scale |ε| down to ``max_accel`` if set."""
        flags = np.zeros(3)
        if self.max_accel is not None:
            n = float(np.linalg.norm(ddq))
            if n > self.max_accel:
                ddq = ddq * (self.max_accel / n)
                flags[2] = 1.0
        return ddq, flags

    def qdot(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        """λ⁺' = ½ λ⁺∘ω_X (3.1)."""
        return 0.5 * quat._mul1(q, quat._pure(dq))


class ManipulatorPlant:
    """Joints as double integrators q̈ = joint_accelerations(q, q̇, ε), with limits.

    Limits: the acceleration vector is scaled (direction kept) so that every
    |q̈_i| <= accel_limit_i; a joint at a velocity limit cannot accelerate
    further outwards; a joint at a position limit is stopped (q̇_i, q̈_i outward = 0).
    """

    def __init__(self, manipulator: Any) -> None:
        self.m = manipulator
        self.nq = int(manipulator.nq)
        self.nv = self.nq
        self.name = getattr(manipulator, "name", "manipulator")

    def initial_state(self, q0: Any, dq0: Any) -> tuple[FloatArray, FloatArray]:
        """Validated joint positions and velocities."""
        q = self._vec(q0, "q0")
        dq = np.zeros(self.nq) if dq0 is None else self._vec(dq0, "dq0")
        return q, dq

    def _vec(self, x: Any, name: str) -> FloatArray:
        try:
            a = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidJointStateError(f"{name}: expected {self.nq} numbers, got {x!r}") from None
        if a.shape != (self.nq,):
            raise InvalidJointStateError(f"{name}: expected shape ({self.nq},), got {a.shape}")
        if not np.isfinite(a).all():
            raise InvalidJointStateError(f"{name}: non-finite joint values {a.tolist()}")
        return a

    def measure(self, q: FloatArray, dq: FloatArray) -> Measurement:
        """End-link orientation and rates through Pinocchio (``Manipulator.end_link``)."""
        s = self.m.end_link(q, dq)
        return Measurement(
            np.asarray(s.lam),
            np.asarray(s.omega_body),
            np.asarray(s.omega_inertial),
            float(s.singularity),
            np.asarray(s.jac_body),
        )

    def accelerations(
        self,
        q: FloatArray,
        dq: FloatArray,
        eps: FloatArray,
        frame: str,
        meas: Measurement,
        dq_est: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """q̈ solving J q̈ = ε − J̇q̇ (``Manipulator.joint_accelerations``)."""
        dqm = dq if dq_est is None else dq_est
        return np.asarray(
            self.m.joint_accelerations(q, dqm, eps, frame=frame), dtype=float
        ), np.zeros(3)

    def apply_limits(
        self, q: FloatArray, dq: FloatArray, ddq: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Enforce acceleration, velocity and position limits; flags (pos, vel, acc)."""
        flags = np.zeros(3)
        amax = np.asarray(self.m.accel_limit, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.max(np.where(amax > 0, np.abs(ddq) / amax, 0.0))
        if ratio > 1.0:
            ddq = ddq / ratio
            flags[2] = 1.0
        vmax = np.asarray(self.m.velocity_limit, dtype=float)
        at_v = ((dq >= vmax) & (ddq > 0)) | ((dq <= -vmax) & (ddq < 0))
        if at_v.any():
            ddq = np.where(at_v, 0.0, ddq)
            flags[1] = 1.0
        lo = np.asarray(self.m.lower, dtype=float)
        hi = np.asarray(self.m.upper, dtype=float)
        at_p = ((q >= hi) & (ddq > 0)) | ((q <= lo) & (ddq < 0))
        if at_p.any():
            ddq = np.where(at_p, 0.0, ddq)
            flags[0] = 1.0
        return ddq, flags

    def qdot(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        """dq/dt = q̇ (position limits stop outward motion)."""
        lo = np.asarray(self.m.lower, dtype=float)
        hi = np.asarray(self.m.upper, dtype=float)
        return np.where(((q >= hi) & (dq > 0)) | ((q <= lo) & (dq < 0)), 0.0, dq)


def _as_plant(p: Any) -> Any:
    if hasattr(p, "apply_limits") and hasattr(p, "qdot"):
        return p
    if hasattr(p, "end_link") and hasattr(p, "joint_accelerations"):
        return ManipulatorPlant(p)
    raise TypeError(
        f"plant: expected a manipquat.RigidBody, a manipquat.Manipulator or a Plant, got "
        f"{type(p).__name__}"
    )


# ---------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SimResult:
    """Time series of one closed-loop run (arrays indexed by sample along axis 0).

    Attributes:
        t: sample times [s], (N,).
        q, dq, ddq: plant coordinates, rates and accelerations (for a rigid body:
            λ⁺ (N,4), ω_X (N,3), ω_X' (N,3); for a manipulator: joints (N,n)).
            ``ddq`` is the value in effect over [t_k, t_k+1].
        lam: true unit orientation λ⁺ of the controlled body (N,4), sign-continuous: what
            a perfect sensor measures (in gyro mode the law uses its strapdown estimate).
        lam_prog: program orientation s·λ° with the controller's sign (N,4).
        mu: μ = λ∘λ̄° with λ = |λ|λ⁺ (N,4) — linear for the body law (2.2).
        mu_body: μ* = λ̄°∘λ (N,4) — linear for the inertial law (2.3).
        omega: measured angular velocity in the law's frame [rad/s] (N,3).
        eps: commanded angular acceleration in the law's frame [rad/s²] (N,3).
        tensor: |λ| (N,); omega0: ω0 [1/s] (N,).
        singularity: the plant's singularity measure (N,) (NaN for a rigid body).
        limit_flags: (N,3) booleans: position, velocity, acceleration limit bound.
        meta: run description (frame, gains, dt, mode, sensor, plant, initial error μ0, μ0').
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    lam: FloatArray
    lam_prog: FloatArray
    mu: FloatArray
    mu_body: FloatArray
    omega: FloatArray
    eps: FloatArray
    tensor: FloatArray
    omega0: FloatArray
    singularity: FloatArray
    limit_flags: NDArray[np.bool_]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def error(self) -> FloatArray:
        """The error quaternion the law makes linear: μ (body law) or μ* (inertial law)."""
        return self.mu if self.meta.get("frame", "body") == "body" else self.mu_body

    @property
    def error_angle(self) -> FloatArray:
        """Attitude error angle [rad] in [0, π] (from μ, sign-independent)."""
        return quat.angle(self.mu)

    def predicted_error(self) -> FloatArray:
        """Closed-form μ(t) (body) or μ*(t) (inertial) from the initial error in ``meta``."""
        m = self.meta
        k = np.asarray(m["k"], dtype=float)
        l = np.asarray(m["l"], dtype=float)
        kk: Any = float(k) if k.ndim == 0 else k
        ll: Any = float(l) if l.ndim == 0 else l
        side = "left" if m["frame"] == "body" else "right"
        return error_response(
            np.asarray(m["mu0"]), np.asarray(m["dmu0"]), kk, ll, self.t - self.t[0], side=side
        ).mu

    def deviation(self) -> float:
        """max_t |error(t) − closed form| (the paper's exactness claim as one number)."""
        return float(np.max(np.abs(self.error - self.predicted_error())))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the run to a ``.npz`` file (``meta`` as JSON); returns the path."""
        p = Path(path)
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "meta"}
        try:
            with open(p, "wb") as fh:
                np.savez_compressed(fh, meta=np.array(json.dumps(self.meta)), **arrays)
        except OSError as exc:
            raise ConfigError(f"cannot write {str(p)!r}: {exc.strerror or exc}") from None
        return p

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SimResult:
        """Read a run written by :meth:`save`."""
        p = Path(path)
        try:
            with np.load(p, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read simulation result {str(p)!r}: {exc}") from None
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in data]
        if missing:
            raise ConfigError(f"{str(p)!r} is not a manipquat SimResult (missing {missing})")
        meta = json.loads(str(data.pop("meta")))
        return cls(meta=meta, **{n: data[n] for n in names if n != "meta"})

    def equals(self, other: SimResult) -> bool:
        """Whether every array and the metadata are identical."""
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if f.name == "meta":
                if json.dumps(a, sort_keys=True) != json.dumps(b, sort_keys=True):
                    return False
            elif not np.array_equal(a, b, equal_nan=True):
                return False
        return True


# ---------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------


def _gain_meta(g: Any) -> Any:
    return float(g) if isinstance(g, float) else np.asarray(g, dtype=float).tolist()


def simulate(
    plant: Any,
    controller: OrientationController,
    q0: Any,
    dq0: Any = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    *,
    t0: float = 0.0,
    mode: Literal["continuous", "sampled"] = "continuous",
    control_dt: float | None = None,
    sensor: Literal["state", "gyro"] = "state",
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Run a closed loop of ``plant`` under ``controller`` and record it every ``dt``.

    Args:
        plant: :class:`RigidBody`, a :class:`~manipquat.manipulator.Manipulator`, or a Plant.
        controller: the orientation controller (it is reset at t0 from the
            initial measurement; its frame selects the law).
        q0: initial plant position (rigid body: λ⁺ (4,); manipulator: joint positions).
        dq0: initial rates (rigid body: ω_X [rad/s] (3,); manipulator: joint velocities);
            ``None`` means at rest.
        duration: simulated time [s], > 0.
        dt: integration and recording step [s], > 0.
        t0: start time [s].
        mode: ``"continuous"`` or ``"sampled"`` (module docs).
        control_dt: controller period [s] in sampled mode (an integer multiple of
            ``dt``; default ``dt``).
        sensor: ``"state"`` or ``"gyro"`` (module docs).
        progress: optional callback receiving the fraction done in [0, 1].

    Returns:
        SimResult with N = round(duration/dt) + 1 samples.
    """
    for attr in ("frame", "reset", "update", "evaluate", "initial_states", "program_state"):
        if not hasattr(controller, attr):
            raise TypeError(
                "controller: expected a manipquat.OrientationController (or an object with "
                f"frame, reset, update, evaluate, initial_states, program_state); "
                f"{type(controller).__name__} has no {attr!r}"
            )
    pl = _as_plant(plant)
    T = v.positive_time(duration, "duration")
    h = v.positive_time(dt, "dt")
    t0f = v.time(t0, "t0")
    if mode not in ("continuous", "sampled"):
        raise ConfigError(f"mode: expected 'continuous' or 'sampled', got {mode!r}")
    if sensor not in ("state", "gyro"):
        raise ConfigError(f"sensor: expected 'state' or 'gyro', got {sensor!r}")
    if sensor == "gyro" and controller.frame != "body":
        raise ConfigError(
            "sensor='gyro' integrates (3.1) from body rates: use a body-frame controller"
        )
    n_steps = round(T / h)
    if n_steps < 1:
        raise ConfigError(f"duration {T} s is shorter than one step dt = {h} s")
    if n_steps > 50_000_000:
        raise ConfigError(f"{n_steps} steps is too many; increase dt or shorten the duration")
    ratio = 1
    if mode == "sampled":
        cdt = h if control_dt is None else v.positive_time(control_dt, "control_dt")
        ratio = round(cdt / h)
        if ratio < 1 or abs(ratio * h - cdt) > 1e-9 * cdt:
            raise ConfigError(f"control_dt = {cdt} s must be an integer multiple of dt = {h} s")
    if hasattr(getattr(pl, "m", None), "reset_sign"):
        pl.m.reset_sign()
    q, dq = pl.initial_state(q0, dq0)
    meas = pl.measure(q, dq)
    frame = controller.frame
    om_law = meas.omega_body if frame == "body" else meas.omega_inertial
    controller.reset(t0f, meas.lam, om_law)
    chel = isinstance(controller, OrientationController)
    ns = len(controller.initial_states())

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
        return math.nan, math.nan

    def rhs(
        t: float, y: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, Measurement, FloatArray]:
        qq, dd, states, lsd = unpack(y)
        mm, lam_m, om, dq_est = sense(qq, dd, lsd)
        eps, srate = controller.evaluate(t, lam_m, om, states)
        ddq_raw, _ = pl.accelerations(qq, dd, eps, frame, mm, dq_est)
        ddq, flags = pl.apply_limits(qq, dd, ddq_raw)
        dy = np.empty(ny)
        dy[: pl.nq] = pl.qdot(qq, dd)
        dy[pl.nq : nx] = ddq
        dy[nx : nx + ns] = srate
        if gyro:
            assert lsd is not None
            dy[nx + ns :] = 0.5 * quat._mul1(lsd, quat._pure(mm.omega_body))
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

    def check(yy: FloatArray, t: float) -> None:
        if not np.isfinite(yy).all():
            raise ManipQuatError(f"simulation state became non-finite at t = {t:.6g} s")

    report_every = max(1, n_steps // 100)
    if mode == "continuous":
        y = np.empty(ny)
        y[: pl.nq] = q
        y[pl.nq : nx] = dq
        y[nx : nx + ns] = controller.initial_states()
        if gyro:
            y[nx + ns :] = meas.lam
        for i in range(n_steps + 1):
            t = t0f + i * h
            k1, eps, ddq, flags, mm, om = rhs(t, y)
            record(i, t, y, eps, ddq, flags, mm, om, unpack(y)[2])
            if i == n_steps:
                break
            k2 = rhs(t + 0.5 * h, y + 0.5 * h * k1)[0]
            k3 = rhs(t + 0.5 * h, y + 0.5 * h * k2)[0]
            k4 = rhs(t + h, y + h * k3)[0]
            y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            check(y, t + h)
            if progress is not None and i % report_every == 0:
                progress(i / n_steps)
        if hasattr(controller, "set_states"):  # leave the controller in the final state
            controller.set_states(t0f + n_steps * h, unpack(y)[2], rec["lam"][-1])
    else:
        x = np.concatenate((q, dq))
        cdt = ratio * h
        ddq_hold = np.zeros(pl.nv)
        eps = np.zeros(3)
        states_rec = controller.current_states()

        def prhs(xx: FloatArray, a: FloatArray) -> tuple[FloatArray, FloatArray]:
            qq, dd = xx[: pl.nq], xx[pl.nq :]
            aa, fl = pl.apply_limits(qq, dd, a)
            dx = np.empty(nx)
            dx[: pl.nq] = pl.qdot(qq, dd)
            dx[pl.nq :] = aa
            return dx, fl

        lam_sd = meas.lam.copy() if gyro else None
        for i in range(n_steps + 1):
            t = t0f + i * h
            qq, dd = x[: pl.nq], x[pl.nq :]
            mm, lam_m, om, dq_est = sense(qq, dd, lam_sd)
            if i % ratio == 0 and i < n_steps:
                states_rec = controller.current_states()  # the states at the tick, held
                eps = np.asarray(
                    controller.update(t, None if gyro else lam_m, om, cdt), dtype=float
                )
                if gyro:
                    lam_sd = controller.state.lam
                ddq_hold, _ = pl.accelerations(qq, dd, eps, frame, mm, dq_est)
            if i == n_steps:
                _, flags = prhs(x, ddq_hold)
                record(i, t, x, eps, ddq_hold, flags, mm, om, controller.current_states())
                break
            k1, flags = prhs(x, ddq_hold)
            record(i, t, x, eps, k1[pl.nq :], flags, mm, om, states_rec)
            k2 = prhs(x + 0.5 * h * k1, ddq_hold)[0]
            k3 = prhs(x + 0.5 * h * k2, ddq_hold)[0]
            k4 = prhs(x + h * k3, ddq_hold)[0]
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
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
    if hasattr(controller, "describe"):
        meta.update(controller.describe())
    return SimResult(mu=mu, mu_body=mu_body, meta=meta, **rec)
