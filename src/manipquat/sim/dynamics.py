"""A manipulator driven by joint torques: the computed torque through a rigid-body plant.

The kinematic plant (:class:`~manipquat.sim.plants.ManipulatorPlant`) realizes the commanded
q̈ exactly. A real arm takes torques. :class:`DynamicsPlant` closes the loop through them:

1. the controller's q̈ (from ``joint_accelerations``, or from any other controller through
   :meth:`TorquePlant.command`) is limited to ``accel_limit`` and turned into the computed
   torque τ = M(q) q̈ + h(q, q̇) of the *controller's* model
   (:meth:`~manipquat.robot.Manipulator.torques`, scaled to the effort limits and flagged);
2. the torque goes through the actuator path (:class:`TorqueChannel`: quantization, noise,
   a transport delay) and is held between samples;
3. the *true* arm integrates q̈ = M⁻¹ (τ − h − τ_f) (Pinocchio's ABA) with optional model
   mismatch (:class:`ModelMismatch`: a payload on the end link, link masses off by a factor)
   and joint friction τ_f (:class:`Friction`: viscous and Coulomb).

With a perfect model, no friction and continuous time, ABA(RNEA(q̈)) = q̈ and the loop is the
kinematic one to the integrator's precision. In sampled mode the torque is held over the control
period while the state moves, so the realized q̈ drifts from the commanded one by O(Δt) within a
hold; ``torque_dt`` runs the torque loop faster than the law (e.g. a 1 kHz law over a 4 kHz
torque loop): the held q̈ of the law is turned into τ again, from the current joint state,
every ``torque_dt``, so gravity and the Coriolis terms follow the state inside the hold.

``simulate(manipulator, controller, ..., plant="pinocchio")`` builds a DynamicsPlant;
``simulate(DynamicsPlant(manipulator, mismatch=..., friction=...), controller, ...)`` takes one
made by hand. The same sensors, limits and :class:`~manipquat.sim.SimResult` as every plant.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidTimeError, ManipQuatError
from .plants import ManipulatorPlant, Measurement

__all__ = ["DynamicsPlant", "Friction", "ModelMismatch", "TorqueChannel", "TorquePlant"]


@dataclass(frozen=True)
class ModelMismatch:
    """How the true arm differs from the model the controller's torques are computed with.

    Args:
        payload_mass: a payload on the end frame X [kg] (the controller does not know it).
        payload_com: its centre of mass in X [m].
        mass_scale: the true mass (and rotational inertia) of the body each controlled joint
            moves, as a factor of the model's: a scalar, or one per controlled joint.
    """

    payload_mass: float = 0.0
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mass_scale: float | tuple[float, ...] = 1.0

    def __post_init__(self) -> None:
        _set(self, "payload_mass",
             _number(self.payload_mass, "mismatch.payload_mass", most=v.MAX_PAYLOAD))  # fmt: skip
        com = _values(self.payload_com, "mismatch.payload_com", sign=None,
                      least=-v.MAX_PAYLOAD_OFFSET, most=v.MAX_PAYLOAD_OFFSET)  # fmt: skip
        if not (isinstance(com, tuple) and len(com) == 3):
            raise ConfigError(
                f"mismatch.payload_com: expected 3 values (x, y, z) [m], got {self.payload_com!r}"
            )
        _set(self, "payload_com", com)
        scale = _values(self.mass_scale, "mismatch.mass_scale", sign=1,
                        least=v.MIN_MASS_SCALE, most=v.MAX_MASS_SCALE)  # fmt: skip
        _set(self, "mass_scale", scale)

    @classmethod
    def random(
        cls, n: int, spread: float = 0.2, seed: int = 0, payload_mass: float = 0.0,
        payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> ModelMismatch:  # fmt: skip
        """Link masses off by a uniform random factor in [1 − spread, 1 + spread] (seeded)."""
        s = _number(spread, "spread")
        if not s < 1.0:
            raise ConfigError(f"spread: expected a value in [0, 1), got {s}")
        rng = np.random.default_rng(_count(seed, "seed"))
        f = rng.uniform(1.0 - s, 1.0 + s, _count(n, "n", MAX_JOINTS))
        return cls(payload_mass, payload_com, tuple(float(x) for x in f))


@dataclass(frozen=True)
class Friction:
    """Joint friction τ_f = b q̇ + τ_c tanh(q̇ / v_s), opposing the motion.

    Args:
        viscous: b [N m s/rad], a scalar or one per joint.
        coulomb: τ_c [N m], a scalar or one per joint.
        smoothing: v_s [rad/s], the velocity over which the Coulomb term changes sign
            (a smooth sign, so that the integrator sees a continuous right-hand side).
    """

    viscous: float | tuple[float, ...] = 0.0
    coulomb: float | tuple[float, ...] = 0.0
    smoothing: float = 1e-3

    def __post_init__(self) -> None:
        _set(self, "viscous", _values(self.viscous, "friction.viscous"))
        _set(self, "coulomb", _values(self.coulomb, "friction.coulomb"))
        _set(self, "smoothing", _number(self.smoothing, "friction.smoothing", sign=1))


@dataclass(frozen=True)
class TorqueChannel:
    """The torque path from the command to the joints: quantization, noise, delay.

    Each torque sample (at a control tick, or at a tick of the faster torque loop) is
    quantized to ``resolution``, gets white noise of standard deviation ``noise``, and
    reaches the joints ``delay`` later (rounded to integration steps); between samples it is
    held. Sampled mode only.

    Args:
        delay: transport delay [s], >= 0.
        noise: standard deviation of the torque noise [N m], >= 0.
        resolution: quantization step of the command [N m], >= 0 (0: none).
        seed: seed of the noise.
    """

    delay: float = 0.0
    noise: float = 0.0
    resolution: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("delay", "noise", "resolution"):
            _set(self, name, _number(getattr(self, name), f"torque.{name}"))
        _set(self, "seed", _count(self.seed, "torque.seed"))

    @property
    def active(self) -> bool:
        """Whether the channel changes anything."""
        return self.delay > 0.0 or self.noise > 0.0 or self.resolution > 0.0


class TorquePlant(ManipulatorPlant):
    """A manipulator plant whose input is a joint torque (the base of the torque plants).

    ``accelerations`` returns the torque the plant holds (not a q̈): the controller's q̈,
    limited to ``accel_limit``, through :meth:`command`. ``apply_limits(q, q̇, τ)`` returns the
    q̈ the arm realizes under τ (:meth:`forward`), with the position and velocity limits. A
    subclass gives :meth:`forward`; this class gives the command, the actuator path, the
    faster torque loop and the limits.

    Args:
        manipulator: the controller's :class:`~manipquat.robot.Manipulator` (its model is
            the one the computed torque uses).
        friction: joint friction of the true arm (:class:`Friction`), or None.
        torque: the actuator path (:class:`TorqueChannel`), or None.
        torque_dt: period of the torque loop [s] in sampled mode (an integer multiple of the
            integration step ``dt`` dividing ``control_dt``), or None: the torque is computed
            at each control tick and held over the control period.
        gravity: the computed torque includes g(q) (False: the drives compensate gravity
            themselves, and the true arm is simulated without it).
    """

    #: what the three columns of the run's limit_flags flag (the third: τ scaled to the effort
    #: limits, or the controller's q̈ to ``accel_limit``)
    limit_names = ("position", "velocity", "effort or acceleration")

    def __init__(
        self,
        manipulator: Any,
        *,
        friction: Friction | None = None,
        torque: TorqueChannel | None = None,
        torque_dt: float | None = None,
        gravity: bool = True,
    ) -> None:
        if not all(hasattr(manipulator, a) for a in ("nq", "joint_names", "torques")):
            raise ConfigError(
                f"manipulator: expected a manipquat.Manipulator, got {type(manipulator).__name__}"
            )
        super().__init__(manipulator)
        m = manipulator
        n = self.nv
        names = tuple(m.joint_names)
        if not isinstance(gravity, (bool, np.bool_)):
            raise ConfigError(f"gravity: expected True or False, got {gravity!r}")
        if friction is not None and not isinstance(friction, Friction):
            raise ConfigError(f"friction: expected a Friction or None, got {friction!r}")
        if torque is not None and not isinstance(torque, TorqueChannel):
            raise ConfigError(f"torque: expected a TorqueChannel or None, got {torque!r}")
        self.friction = friction
        self._b = self._tc = None
        if friction is not None:
            self._b = joint_factors(friction.viscous, n, names, "friction.viscous")
            self._tc = joint_factors(friction.coulomb, n, names, "friction.coulomb")
            self._vs = friction.smoothing  # > 0: checked by Friction
        self.torque = torque if torque is not None and torque.active else None
        self.torque_dt = None
        if torque_dt is not None:
            self.torque_dt = _number(torque_dt, "torque_dt", sign=1, exc=InvalidTimeError)
        self.gravity = bool(gravity)
        # the acceleration limit of the command alone (position and velocity limits act on
        # the realized q̈, in apply_limits)
        inf = np.full(n, np.inf)
        self._L_acc = np.concatenate([m.accel_limit, inf, -inf, inf])
        self._L_qv = self._L.copy()
        self._L_qv[:n] = np.inf
        self._zero = np.zeros(n)
        from ..kernels._jit import entry_point

        self._ep_acc = entry_point(self._limits, self._zero, self._zero, self._zero, self._L_acc)
        self._inner = 0
        self._reset(1.0)

    # ------------------------------------------------------------------ the command

    def command(self, q: FloatArray, dq: FloatArray, ddq: Any) -> FloatArray:
        """The torque realizing the joint accelerations q̈ of any controller at (q, q̇).

        q̈ is scaled to ``accel_limit`` (direction kept), then τ = M(q) q̈ + h(q, q̇) of the
        controller's model, scaled to the effort limits; either scaling flags the step.
        """
        a = np.array(ddq, dtype=np.float64)
        if a.shape == self._zero.shape:  # float64 vectors: the kernel's entry point
            bits = self._ep_acc(self._zero, self._zero, a, self._L_acc)
        else:
            bits = self._limits(self._zero, self._zero, a, self._L_acc)
        tau, limited = self._torque(q, dq, a)
        self._limited = bool(bits) or limited
        self._ddq_cmd = a
        self._fresh = True
        return tau

    def _torque(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> tuple[FloatArray, bool]:
        """(τ, whether it was scaled to the effort limits): the library's computed torque."""
        tau = self.m.torques(q, dq, ddq, gravity=self.gravity)
        return tau, self.m.last_torque_limited

    def accelerations(
        self,
        q: FloatArray,
        dq: FloatArray,
        eps: FloatArray,
        frame: str,
        meas: Measurement,
        dq_est: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """(τ, flags): the computed torque of the q̈ solving J q̈ = ε − J̇ q̇."""
        ddq, _ = super().accelerations(q, dq, eps, frame, meas, dq_est)
        return self.command(q, dq if dq_est is None else dq_est, ddq), np.zeros(3)

    def realize(self, q: FloatArray, dq: FloatArray, ddq: Any) -> tuple[FloatArray, FloatArray]:
        """(q̈ realized, flags) when q̈ is commanded at (q, q̇) and its torque applied at once.

        The continuous-time plant step for a loop of any controller that produces q̈.
        """
        return self.apply_limits(q, dq, self.command(q, dq, ddq))

    def pose_arm(self) -> Any:
        """This plant in the pose law's loop (:mod:`.pose`): its q̈ realized through torques."""
        from .pose import _Arm

        plant = self

        class _TorqueArm(_Arm):
            def apply_limits(
                self, q: FloatArray, dq: FloatArray, ddq: FloatArray
            ) -> tuple[FloatArray, FloatArray]:
                return plant.realize(q, dq, ddq)

        arm = _TorqueArm(self.m)
        arm.name = self.name
        return arm

    # ------------------------------------------------------------------ the true arm

    def forward(self, q: FloatArray, dq: FloatArray, tau: FloatArray) -> FloatArray:
        """q̈ of the true arm under the joint torque τ (friction included)."""
        raise NotImplementedError

    def friction_torque(self, dq: FloatArray) -> FloatArray | None:
        """τ_f(q̇) = b q̇ + τ_c tanh(q̇ / v_s), or None without friction."""
        if self._b is None or self._tc is None:
            return None
        return self._b * dq + self._tc * np.tanh(dq / self._vs)

    def apply_limits(
        self, q: FloatArray, dq: FloatArray, ddq: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(q̈ realized under the torque ``ddq`` = τ, flags (pos, vel, acc or effort))."""
        out = self.forward(q, dq, ddq)
        bits = self._limits(
            np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64), out, self._L_qv
        )
        pos, vel, _ = self._bits
        flags = np.zeros(3)
        flags[0] = 1.0 if bits & pos else 0.0
        flags[1] = 1.0 if bits & vel else 0.0
        flags[2] = 1.0 if self._limited else 0.0
        return out, flags

    # ------------------------------------------------------------------ the hold

    def prepare(self, mode: str, dt: float, control_dt: float) -> None:
        """Check the set-up for a run and reset the torque path (``simulate`` calls it)."""
        if mode != "sampled" and (self.torque is not None or self.torque_dt is not None):
            raise ConfigError(
                "a torque channel (delay, noise, quantization) and torque_dt need mode='sampled'"
            )
        self._inner = 0
        if self.torque_dt is not None and mode == "sampled":
            r = round(self.torque_dt / dt)
            k = round(control_dt / self.torque_dt)
            if (
                r < 1
                or abs(r * dt - self.torque_dt) > 1e-9 * self.torque_dt
                or (abs(k * self.torque_dt - control_dt) > 1e-9 * control_dt)
            ):
                raise ConfigError(
                    f"torque_dt = {self.torque_dt} s must be a multiple of dt = {dt} s and "
                    f"divide control_dt = {control_dt} s"
                )
            self._inner = r
        self._reset(dt)

    def _reset(self, dt: float) -> None:
        """Empty the torque path (the delay line, the noise, the held sample)."""
        tc = self.torque
        self._delay = 0 if tc is None else round(tc.delay / dt)
        self._queue: deque[FloatArray] = deque(maxlen=self._delay + 1)
        self._rng = np.random.default_rng(0 if tc is None else tc.seed)
        self._step = 0
        self._limited = False
        self._fresh = False
        self._ddq_cmd = np.zeros(self.nv)
        self._sample = np.zeros(self.nv)

    def hold_command(self, x: FloatArray, tau: FloatArray, t: float) -> FloatArray:
        """The torque applied over the integration step starting at t (sampled mode).

        ``tau`` is the torque of the last control tick. With ``torque_dt`` it is recomputed
        from the current joint state x = (q, q̇) and the held q̈ every ``torque_dt``; then the
        torque channel acts (quantization and noise per sample, the delay per step).
        """
        new = self._fresh
        if new:
            self._fresh = False
            self._step = 0
            sample = np.array(tau, dtype=np.float64)
        elif self._inner and self._step % self._inner == 0:
            n = self.nq
            sample = self._torque(x[:n], x[n : 2 * n], self._ddq_cmd)[0]
            new = True
        else:
            sample = self._sample
        self._step += 1
        tc = self.torque
        if new and tc is not None:
            if tc.resolution > 0.0:
                sample = np.round(sample / tc.resolution) * tc.resolution
            if tc.noise > 0.0:
                sample = sample + tc.noise * self._rng.standard_normal(self.nv)
        self._sample = sample
        if tc is None or self._delay == 0:
            return sample
        q = self._queue
        if not q:
            q.extend([sample] * (self._delay + 1))
        q.append(sample)
        return q[0]

    def describe(self) -> dict[str, Any]:
        """The plant's set-up, JSON-friendly (merged into ``SimResult.meta["dynamics"]``)."""
        return {
            "friction": None if self.friction is None else asdict(self.friction),
            "torque": None if self.torque is None else asdict(self.torque),
            "torque_dt": self.torque_dt,
            "gravity": self.gravity,
        }


class DynamicsPlant(TorquePlant):
    """The arm as a rigid-body system: Pinocchio's ABA under the commanded torque.

    Args:
        manipulator: the controller's :class:`~manipquat.robot.Manipulator`.
        mismatch: how the true arm differs from the model (:class:`ModelMismatch`), or None.
        friction, torque, torque_dt, gravity: see :class:`TorquePlant`.
    """

    def __init__(
        self,
        manipulator: Any,
        *,
        mismatch: ModelMismatch | None = None,
        friction: Friction | None = None,
        torque: TorqueChannel | None = None,
        torque_dt: float | None = None,
        gravity: bool = True,
    ) -> None:
        super().__init__(
            manipulator, friction=friction, torque=torque, torque_dt=torque_dt, gravity=gravity
        )
        if mismatch is not None and not isinstance(mismatch, ModelMismatch):
            raise ConfigError(f"mismatch: expected a ModelMismatch or None, got {mismatch!r}")
        self.mismatch = mismatch
        mm = mismatch or ModelMismatch()
        names = tuple(manipulator.joint_names)
        joint_factors(mm.mass_scale, self.nv, names, "mismatch.mass_scale", sign=1)
        from ..robot.dynamics import RigidBodyDynamics  # here: importing manipquat stays light

        #: the true arm's dynamics (the manipulator's own model when there is no mismatch)
        self.true_dynamics = RigidBodyDynamics(
            manipulator,
            payload_mass=mm.payload_mass,
            payload_com=mm.payload_com,
            mass_scale=mm.mass_scale,
        )
        self.name = f"{self.name} (dynamics)"

    def forward(self, q: FloatArray, dq: FloatArray, tau: FloatArray) -> FloatArray:
        """q̈ = M⁻¹ (τ − h − τ_f) of the true arm (``pin.aba``)."""
        tf = self.friction_torque(dq)
        net = tau if tf is None else tau - tf
        dyn = self.true_dynamics
        if not self.gravity:  # the drives compensate the true gravity
            net = net + dyn.gravity_torques(q)
        return dyn.forward(q, dq, net)

    def describe(self) -> dict[str, Any]:
        """The plant's set-up, with the model mismatch."""
        out = super().describe()
        out["engine"] = "pinocchio"
        out["mismatch"] = self.true_dynamics.describe()
        return out


def joint_factors(x: Any, n: int, names: Sequence[str], what: str, *, sign: int = 0) -> FloatArray:
    """A scalar or one value per joint as a float vector (n,), each finite and >= 0.

    ``sign=1``: each > 0. Anything else raises a one-line :class:`ConfigError` naming ``what``.
    """
    vals = _values(x, what, sign=sign)
    if isinstance(vals, float):
        return np.full(n, vals)
    if len(vals) != n:
        raise ConfigError(
            f"{what}: expected a value or {n} values (one per joint: {', '.join(names)}), "
            f"got {len(vals)} values"
        )
    return np.array(vals)


def _set(obj: Any, name: str, value: Any) -> None:
    """Store a checked value on a frozen dataclass."""
    object.__setattr__(obj, name, value)


def _number(
    x: Any, what: str, *, sign: int | None = 0, exc: type[ManipQuatError] = ConfigError,
    least: float = -math.inf, most: float = math.inf,
) -> float:  # fmt: skip
    """A finite real number in [least, most]: >= 0 (``sign=0``), > 0 (``sign=1``) or any."""
    try:
        val = v.finite_float(x, what, exc)
    except TypeError as err:  # a string, a bool, None: ours, in one line
        raise exc(str(err)) from None
    if sign is not None and not (val > 0.0 if sign else val >= 0.0):
        raise exc(f"{what}: expected a value {'> 0' if sign else '>= 0'}, got {val}")
    if not least <= val <= most:
        raise exc(f"{what}: expected a value in [{least:g}, {most:g}], got {val}")
    return val


def _values(x: Any, what: str, *, sign: int | None = 0, least: float = -math.inf,
            most: float = math.inf) -> float | tuple[float, ...]:  # fmt: skip
    """A number, or a flat sequence of numbers each checked by :func:`_number`."""
    kw: dict[str, Any] = {"sign": sign, "least": least, "most": most}
    if isinstance(x, (list, tuple)) or (isinstance(x, np.ndarray) and x.ndim == 1):
        return tuple(_number(e, f"{what}[{i}]", **kw) for i, e in enumerate(x))
    return _number(x, what, **kw)


#: the most joints ModelMismatch.random draws factors for
MAX_JOINTS = 10_000


def _count(x: Any, what: str, most: int | None = None) -> int:
    """An integer >= 0 (a seed, a number of joints: at most ``most``)."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) or x < 0:
        raise ConfigError(f"{what}: expected an integer >= 0, got {x!r}")
    if most is not None and x > most:
        shown = repr(x) if len(repr(x)) <= 24 else repr(x)[:21] + "..."
        raise ConfigError(f"{what}: expected at most {most}, got {shown}")
    return int(x)
