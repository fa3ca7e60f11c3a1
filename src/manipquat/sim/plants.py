"""Plants of the kinematic problem: a free rigid body and a Pinocchio manipulator.

* :class:`RigidBody`: a free rigid body; its state is the unit orientation λ⁺
  (wxyz) and the body angular velocity ω_X, with 2λ⁺' = λ⁺∘ω_X and ω_X' = ε_X
  (an inertial-frame command is rotated into the body frame: ω_X' = Rᵀ ε_ξ).
  ``q0`` is λ⁺(t0), ``dq0`` is ω_X(t0).
* :class:`ManipulatorPlant` (built automatically from a
  :class:`~manipquat.robot.Manipulator`): joints as double integrators
  driven by q̈ = ``joint_accelerations(q, q̇, ε)``; position, velocity and
  acceleration limits are enforced and flagged (the kernel
  :func:`manipquat.kernels.limits.limits`, which the fused loop runs too).

:class:`Plant` is the protocol :func:`manipquat.simulate` needs from a plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import InvalidJointStateError

__all__ = ["ManipulatorPlant", "Measurement", "Plant", "RigidBody"]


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
    """The interface :func:`simulate` needs from a plant.

    Optional, for a plant driven by torques (:mod:`manipquat.sim.dynamics`): ``prepare(mode,
    dt, control_dt)`` (checks the set-up before a run), ``hold_command(x, command, t)`` (the
    command applied over the integration step at t, sampled mode), ``advance(x, command, t,
    h)`` (the plant integrates itself over the step, e.g. MuJoCo's ``mj_step``) and
    ``describe()`` (recorded as ``SimResult.meta["dynamics"]``).
    """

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
    The limits are read from the manipulator once, here, and enforced by the kernel
    :func:`~manipquat.kernels.limits.limits` of the manipulator's backend.
    """

    def __init__(self, manipulator: Any) -> None:
        self.m = manipulator
        self.nq = int(manipulator.nq)
        self.nv = self.nq
        self.name = getattr(manipulator, "name", "manipulator")
        from ..kernels import limits as kl  # here: importing manipquat does not load numba
        from ..kernels._jit import select

        m = manipulator
        #: the packed limits [a_max, v_max, q_lo, q_hi] (4n,) of the limits kernel
        self._L = np.ascontiguousarray(
            np.concatenate([m.accel_limit, m.velocity_limit, m.lower, m.upper]), dtype=np.float64
        )
        self._limits = select(kl.limits, getattr(m, "backend", "auto"))
        self._bits = (kl.POSITION, kl.VELOCITY, kl.ACCELERATION)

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
        """Enforce acceleration, velocity and position limits; flags (pos, vel, acc) as 0/1."""
        out = np.array(ddq, dtype=np.float64)  # a copy: the caller holds its q̈
        bits = self._limits(
            np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64), out, self._L
        )
        pos, vel, acc = self._bits
        flags = np.zeros(3)
        flags[0] = 1.0 if bits & pos else 0.0
        flags[1] = 1.0 if bits & vel else 0.0
        flags[2] = 1.0 if bits & acc else 0.0
        return out, flags

    def qdot(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        """dq/dt = q̇ (position limits stop outward motion)."""
        n = self.nq
        lo, hi = self._L[2 * n : 3 * n], self._L[3 * n :]  # the packed limits (no copies)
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


def rk4_step(f: Any, t: float, y: FloatArray, h: float, k1: FloatArray) -> FloatArray:
    """One classical RK4 step from (t, y), given k1 = f(t, y)[0].

    ``f(t, y)`` returns the rate first: the loops' right-hand sides also return what they record.
    """
    k2 = f(t + 0.5 * h, y + 0.5 * h * k1)[0]
    k3 = f(t + 0.5 * h, y + 0.5 * h * k2)[0]
    k4 = f(t + h, y + h * k3)[0]
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
