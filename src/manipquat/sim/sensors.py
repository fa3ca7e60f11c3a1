"""Sensor, actuator and disturbance models, faults, and the measurement gate.

The paper's exactness holds for perfect sensors and actuators. The models here
let :func:`manipquat.simulate` reproduce what a real loop sees; each is
a small frozen value, seeded where it is random, and they compose:
``simulate(..., sensors=SensorModel(...), actuator=ActuatorModel(...),
disturbance=Disturbance(...))``. With all of them off (the default ``None``)
the simulator is bit-identical to a run without them.

* :class:`SensorModel`: gyro white noise, a constant gyro bias and a bias random
  walk, encoder quantization, orientation-measurement noise, a fixed loop delay,
  timing jitter of the control ticks, scheduled :class:`Fault` injections, and a
  :class:`MeasurementGate` that rejects bad samples. The sample rate is the
  simulator's ``control_dt`` (zero-order hold of the command between ticks),
  which may differ from the integration step ``dt``.
* :class:`ActuatorModel`: the realized joint (or body) acceleration tracks the
  command through a first-order lag, τ a' = a_cmd − a; joints can get stuck.
* :class:`Disturbance`: an angular acceleration ε* added to the realized one
  (the paper's δε* of (2.1)); constant, a function of time, and/or white noise.

:class:`MeasurementGate` is shared with the controller's tolerant mode
(``OrientationController(..., on_bad_measurement="hold")``): a measurement that
is non-finite or jumps further from the predicted one than a physical bound is
rejected and replaced by the prediction; a sign flip of λ⁺ is absorbed; more
than ``max_consecutive`` rejections in a row raise :class:`BadMeasurementError`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..control.gate import MeasurementGate
from ..exceptions import BadMeasurementError, ConfigError

__all__ = [
    "ActuatorModel",
    "BadMeasurementError",
    "Disturbance",
    "Fault",
    "MeasurementGate",
    "SensorModel",
]

_log = logging.getLogger(__name__)

FAULT_KINDS = ("dropout", "spike", "flip", "wrap")


def _from_mapping(cls: Any, data: Any, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """Check a config mapping's keys against the dataclass fields (for config files)."""
    if not isinstance(data, dict):
        raise ConfigError(
            f"{cls.__name__}: expected a mapping of settings, got {type(data).__name__}"
        )
    valid = [f for f in cls.__dataclass_fields__ if f not in skip]
    bad = [k for k in data if k not in valid]
    if bad:
        raise ConfigError(
            f"{cls.__name__}: unknown setting(s) {bad}; valid settings are {', '.join(valid)}"
        )
    return dict(data)


def _nonneg(x: Any, name: str, unit: str) -> float:
    f = v.finite_float(x, name, ConfigError)
    if f < 0.0:
        raise ConfigError(f"{name}: expected a value >= 0 {unit}, got {f}")
    return f


def _vec3_or_scalar(x: Any, name: str) -> FloatArray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name}: expected a finite number or 3 finite numbers, got "
                          f"{x!r}") from None  # fmt: skip
    if a.ndim == 0:
        a = np.full(3, float(a))
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ConfigError(f"{name}: expected a finite number or 3 finite numbers, got {x!r}")
    return a


@dataclass(frozen=True)
class Fault:
    """A scheduled measurement fault over [t_start, t_start + duration).

    Kinds:

    * ``"dropout"``: every measured value is NaN (a lost sample).
    * ``"spike"``: λ⁺ is turned by ``magnitude`` [rad] about a fixed axis and
      ``rate`` [rad/s] is added to each component of the measured ω.
    * ``"flip"``: the measured quaternion is negated (same attitude; must be absorbed).
    * ``"wrap"``: joint ``joint`` reads 2π more than it is (manipulators only; must be
      absorbed by unwrapping).

    Args:
        kind: one of ``"dropout"``, ``"spike"``, ``"flip"``, ``"wrap"``.
        t_start: start [s].
        duration: length [s], >= 0; the fault hits every control tick in
            [t_start, t_start + duration), and a zero-length fault hits the first tick
            at or after ``t_start``.
        magnitude: spike angle [rad].
        rate: spike rate [rad/s].
        joint: joint index for ``"wrap"``.
    """

    kind: str
    t_start: float
    duration: float = 0.0
    magnitude: float = 1.0
    rate: float = 0.0
    joint: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in FAULT_KINDS:
            raise ConfigError(f"Fault.kind: expected one of {FAULT_KINDS}, got {self.kind!r}")
        object.__setattr__(self, "t_start", v.time(self.t_start, "Fault.t_start"))
        object.__setattr__(self, "duration", _nonneg(self.duration, "Fault.duration", "[s]"))
        object.__setattr__(
            self, "magnitude", v.finite_float(self.magnitude, "Fault.magnitude", ConfigError)
        )
        object.__setattr__(self, "rate", v.finite_float(self.rate, "Fault.rate", ConfigError))
        if isinstance(self.joint, bool) or not isinstance(self.joint, (int, np.integer)):
            raise ConfigError(f"Fault.joint: expected a joint index (int), got {self.joint!r}")
        if self.joint < 0:
            raise ConfigError(f"Fault.joint: expected an index >= 0, got {self.joint}")

    def active(self, t: float) -> bool:
        """Whether a tick at time t [s] falls in [t_start, t_start + duration) (1e-9 s slack)."""
        tol = 1e-9 * max(1.0, abs(t))
        return self.t_start - tol <= t < self.t_start + self.duration - tol


@dataclass(frozen=True)
class SensorModel:
    """Imperfect sensors of the simulated loop (used with ``mode="sampled"``).

    All random effects draw from one ``numpy.random.default_rng(seed)``, so a
    run is reproducible. Angular velocities are measured by a body gyro; in an
    inertial-frame loop the measured body rate is rotated by the measured λ⁺.

    Args:
        gyro_noise: white noise on each gyro axis, standard deviation per sample [rad/s].
        gyro_bias: constant gyro bias b, a number or (3,) [rad/s] (body axes).
        gyro_bias_drift: bias random walk, b_{k+1} = b_k + σ √Δt n_k, σ [rad/s/√s].
        encoder_resolution: joint encoder quantum [rad] (manipulators; 0 = off).
        orientation_noise: rotation noise of the measured λ⁺, standard deviation
            per axis per sample [rad].
        delay: fixed loop delay [s]: the sample used at tick t was taken at t − delay
            (rounded to the integration step dt).
        jitter: timing jitter [s]: each control period is T + u, u uniform in
            [−jitter, jitter], resolved on the integration grid dt (< control_dt / 2).
        faults: scheduled :class:`Fault` injections.
        gate: the :class:`MeasurementGate` screening every sample (``None``: no
            screening, bad samples go to the controller).
        seed: seed of the random generator.
    """

    gyro_noise: float = 0.0
    gyro_bias: Any = 0.0
    gyro_bias_drift: float = 0.0
    encoder_resolution: float = 0.0
    orientation_noise: float = 0.0
    delay: float = 0.0
    jitter: float = 0.0
    faults: Sequence[Fault] = ()
    gate: MeasurementGate | None = field(default_factory=MeasurementGate)
    seed: int | None = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gyro_noise", _nonneg(self.gyro_noise, "gyro_noise", "[rad/s]"))
        object.__setattr__(self, "gyro_bias", _vec3_or_scalar(self.gyro_bias, "gyro_bias"))
        object.__setattr__(
            self, "gyro_bias_drift", _nonneg(self.gyro_bias_drift, "gyro_bias_drift", "[rad/s/√s]")
        )
        object.__setattr__(
            self,
            "encoder_resolution",
            _nonneg(self.encoder_resolution, "encoder_resolution", "[rad]"),
        )
        object.__setattr__(
            self,
            "orientation_noise",
            _nonneg(self.orientation_noise, "orientation_noise", "[rad]"),
        )
        object.__setattr__(self, "delay", _nonneg(self.delay, "delay", "[s]"))
        object.__setattr__(self, "jitter", _nonneg(self.jitter, "jitter", "[s]"))
        if isinstance(self.faults, Fault):
            object.__setattr__(self, "faults", (self.faults,))
        try:
            faults = tuple(self.faults)
        except TypeError:
            raise ConfigError(
                f"faults: expected a sequence of Fault, got {self.faults!r}"
            ) from None
        for f in faults:
            if not isinstance(f, Fault):
                raise ConfigError(f"faults: expected Fault objects, got {type(f).__name__}")
        object.__setattr__(self, "faults", faults)
        if self.gate is not None and not isinstance(self.gate, MeasurementGate):
            raise ConfigError(
                f"gate: expected a MeasurementGate or None, got {type(self.gate).__name__}"
            )
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer))
        ):
            raise ConfigError(f"seed: expected an integer or None, got {self.seed!r}")
        if self.seed is not None and self.seed < 0:
            raise ConfigError(f"seed: expected an integer >= 0 (numpy's seeds), got {self.seed}")

    @classmethod
    def from_dict(cls, data: Any) -> SensorModel:
        """Build from a config mapping (e.g. a TOML or JSON table).

        ``faults`` is a list of mappings and ``gate`` a mapping or ``None``. Unknown
        keys raise ConfigError listing the valid ones.
        """
        d = _from_mapping(cls, data)
        if "faults" in d:
            fl = d["faults"]
            if not isinstance(fl, (list, tuple)):
                raise ConfigError(f"faults: expected a list of fault tables, got {fl!r}")
            d["faults"] = tuple(
                f if isinstance(f, Fault) else Fault(**_from_mapping(Fault, f)) for f in fl
            )
        if isinstance(d.get("gate"), dict):
            d["gate"] = MeasurementGate(**_from_mapping(MeasurementGate, d["gate"]))
        return cls(**d)

    @property
    def stochastic(self) -> bool:
        """Whether anything random or discontinuous is on (these need ``mode="sampled"``)."""
        return bool(
            self.gyro_noise
            or self.gyro_bias_drift
            or self.encoder_resolution
            or self.orientation_noise
            or self.delay
            or self.jitter
            or self.faults
        )

    def describe(self) -> dict[str, Any]:
        """JSON-able description (for ``SimResult.meta``)."""
        return {
            "gyro_noise": self.gyro_noise,
            "gyro_bias": np.asarray(self.gyro_bias).tolist(),
            "gyro_bias_drift": self.gyro_bias_drift,
            "encoder_resolution": self.encoder_resolution,
            "orientation_noise": self.orientation_noise,
            "delay": self.delay,
            "jitter": self.jitter,
            "faults": [f.__dict__.copy() for f in self.faults],
            "gate": None if self.gate is None else self.gate.__dict__.copy(),
            "seed": None if self.seed is None else int(self.seed),
        }


@dataclass(frozen=True)
class ActuatorModel:
    """Actuator imperfections: a first-order lag and stuck joints.

    Lag: the realized acceleration a (q̈ per joint for a manipulator, ε_X for a
    rigid body) tracks the command through τ a' = a_cmd − a, starting at zero.
    Stuck joints: over [``stuck_from``, ``stuck_until``), the listed joints (for a rigid body:
    body axes of ω_X) have zero velocity and acceleration whatever is commanded.

    Args:
        lag: time constant τ [s], >= 0 (0 = no lag).
        stuck_joints: indices of stuck joints.
        stuck_from: time the joints get stuck [s].
        stuck_until: time they are free again [s] (``math.inf``: never).
    """

    lag: float = 0.0
    stuck_joints: Sequence[int] = ()
    stuck_from: float = 0.0
    stuck_until: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "lag", _nonneg(self.lag, "ActuatorModel.lag", "[s]"))
        try:
            js = tuple(self.stuck_joints)
        except TypeError:
            raise ConfigError(
                f"stuck_joints: expected a sequence of joint indices, got {self.stuck_joints!r}"
            ) from None
        for j in js:
            if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or j < 0:
                raise ConfigError(f"stuck_joints: expected indices >= 0, got {j!r}")
        object.__setattr__(self, "stuck_joints", tuple(int(j) for j in js))
        object.__setattr__(self, "stuck_from", v.time(self.stuck_from, "stuck_from"))
        until = (
            v.finite_float(self.stuck_until, "stuck_until", ConfigError)
            if not (isinstance(self.stuck_until, float) and self.stuck_until == math.inf)
            else math.inf
        )
        if not until > self.stuck_from:
            raise ConfigError(
                f"stuck_until: expected a time > stuck_from = {self.stuck_from} [s], got {until}"
            )
        object.__setattr__(self, "stuck_until", until)

    @classmethod
    def from_dict(cls, data: Any) -> ActuatorModel:
        """Build from a config mapping; unknown keys raise ConfigError listing the valid ones."""
        return cls(**_from_mapping(cls, data))

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "lag": self.lag,
            "stuck_joints": list(self.stuck_joints),
            "stuck_from": self.stuck_from,
            "stuck_until": None if math.isinf(self.stuck_until) else self.stuck_until,
        }


@dataclass(frozen=True)
class Disturbance:
    """Angular-acceleration disturbance ε* added to the realized ε ((2.1)), in the law's frame.

    ε*(t) = ``constant`` + ``function(t)`` + white noise (std ``noise`` per
    control tick, held between ticks, seeded). For a manipulator ε* passes
    through the ε → q̈ map with the command.

    Args:
        constant: constant ε* [rad/s²], a number or (3,).
        function: optional callable t [s] -> (3,) [rad/s²].
        noise: white-noise standard deviation [rad/s²] (sampled mode only).
        seed: seed of the noise.
    """

    constant: Any = 0.0
    function: Callable[[float], Any] | None = None
    noise: float = 0.0
    seed: int | None = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "constant", _vec3_or_scalar(self.constant, "constant"))
        if self.function is not None and not callable(self.function):
            raise ConfigError(
                f"Disturbance.function: expected a callable t -> (3,), got "
                f"{type(self.function).__name__}"
            )
        object.__setattr__(self, "noise", _nonneg(self.noise, "Disturbance.noise", "[rad/s²]"))
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer))
        ):
            raise ConfigError(f"Disturbance.seed: expected an integer or None, got {self.seed!r}")

    @classmethod
    def from_dict(cls, data: Any) -> Disturbance:
        """Build from a config mapping (no ``function``); unknown keys raise ConfigError."""
        return cls(**_from_mapping(cls, data, skip=("function",)))

    def deterministic(self, t: float) -> FloatArray:
        """ε*(t) without the noise [rad/s²]."""
        c: FloatArray = self.constant
        if self.function is None:
            return c
        try:
            f = np.asarray(self.function(t), dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"Disturbance.function({t}) failed: {exc}") from None
        if f.shape != (3,) or not np.isfinite(f).all():
            raise ConfigError(
                f"Disturbance.function({t}): expected 3 finite numbers, got {f.tolist()}"
            )
        return c + f

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "constant": np.asarray(self.constant).tolist(),
            "function": None if self.function is None else repr(self.function),
            "noise": self.noise,
        }


def rotate_by_vector(lam: FloatArray, rotvec: FloatArray) -> FloatArray:
    """λ⁺ ∘ exp(rotvec/2): λ⁺ turned by the rotation vector ``rotvec`` [rad] (body axes)."""
    a = math.sqrt(float(rotvec @ rotvec))
    d = np.empty(4)
    if a < 1e-300:
        return lam.copy()
    d[0] = math.cos(0.5 * a)
    d[1:] = (math.sin(0.5 * a) / a) * rotvec
    return quat._mul1(lam, d)
