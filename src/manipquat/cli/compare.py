"""A fair benchmark of Chelnokov's law against the laws engineers use instead.

``manipquat compare`` (:func:`main`) runs every law of :data:`LAWS` through the same harness,
prints the tables and writes a report with plots (to ``--out DIR`` or a fresh folder; with
``--markdown docs/comparison.md`` it regenerates the documentation's report). The harness
is law-blind: :func:`setup` builds the plant, its limits, the initial state, the program
motions and the sensor model from a :class:`Case` alone, and :func:`run_case` only then
builds the law's controller. Every law therefore sees the same plant, limits, sensors, time step
and (seeded) noise sequence; each run records that harness in
:attr:`Run.harness` and the tests compare it across laws.

Gains are matched two ways (:func:`matched_gains`):

* ``"bandwidth"``: every law gets the gains whose linearized rotation-error dynamics
  have the same natural frequency ω_n and damping ζ (Chelnokov: k = 4ζω_n,
  l = 2ω_n²; quaternion feedback: K = 2ω_n², C = 2ζω_n; geometric: k_R = ω_n²,
  k_Ω = 2ζω_n; log-PD: K_p = ω_n², K_d = 2ζω_n);
* ``"peak"``: each alternative's ω_n is scaled (ζ kept) by bisection until its peak
  |ε| on the reference maneuver (:data:`PEAK_REFERENCE`) equals Chelnokov's.

Measures (:class:`Metrics`), from the true orientation λ⁺(t) and program λ°(t):

* error angle θ(t) = angle(λ⁺∘λ̄°) ∈ [0, π] (sign-independent);
* settling time: the last instant with θ > 2 % of θ(0) (NaN if not settled);
* overshoot: the largest θ after the first local minimum of θ that follows its peak
  (for a rotation through zero, the overshoot peak on the other side), in % of θ(0);
  0 for a monotone decay. Frame-free, so the same for every law;
* path length of the error rotation: Σ_k angle(q̄_e,k∘q_e,k+1), the length of the path
  R_e(t) travels on SO(3), = ∫|ω_X − R_eᵀω°_Z| dt [deg]. It is >= θ(0), equal for a
  monotone eigenaxis rotation, and close to 360° − θ(0) when the law unwinds;
* peak |ε| (the commanded acceleration), peak |q̈| (joint accelerations for a
  manipulator, |ω'| for a rigid body, after limits);
* steady error: mean θ over the last quarter of the run [deg] (bias cases);
* invariance residual: max_t |θ₁(t) − θ₂(t)| [rad] between the same case run under the
  fixed-axis and the time-varying-axis program, which start at the same λ°(0) at
  rest, so the two runs start with the same error μ0 and rate error μ0'.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .. import quaternion as quat
from .._validate import FloatArray
from ..control.alternatives import GeometricSO3, LogPD, QuaternionFeedback
from ..control.controller import OrientationController
from ..exceptions import ConfigError
from ..paper.response import gains_from_frequency
from ..programs.motions import PlaneEulerTurn, ProgramMotion, RotationChain, Sinusoid
from ..sim.simulate import RigidBody, SimResult, simulate

__all__ = [
    "CASES_FULL",
    "CASES_QUICK",
    "LAWS",
    "PEAK_REFERENCE",
    "BenchmarkResult",
    "Case",
    "GyroCorruption",
    "HarnessConfig",
    "Metrics",
    "Run",
    "Setup",
    "benchmark",
    "main",
    "make_controller",
    "matched_gains",
    "metrics",
    "run_case",
    "setup",
]

#: The laws of the benchmark, with a one-line description.
LAWS: dict[str, str] = {
    "chelnokov": "Chelnokov (1994): law (2.14), algorithm (3.1)-(3.3), 'predicted' sign rule",
    "quaternion-feedback": "Wie & Barba (1985) quaternion feedback + feedforward, sgn(q0) rule",
    "geometric-so3": "Lee, Leok & McClamroch (2010) geometric SO(3) tracking",
    "log-pd": "PD on log3(R_d^T R) + feedforward, TSID TaskSE3Equality form",
    "quaternion-pd-nosign": "quaternion feedback without the sign rule (s = +1): unwinds",
}

#: Short column labels for the tables.
SHORT: dict[str, str] = {
    "chelnokov": "Chelnokov",
    "quaternion-feedback": "quat. feedback",
    "geometric-so3": "geometric SO(3)",
    "log-pd": "log-PD (TSID)",
    "quaternion-pd-nosign": "quat. PD, no sign rule",
}

MAIN_LAWS = ("chelnokov", "quaternion-feedback", "geometric-so3", "log-pd")

Matching = Literal["bandwidth", "peak"]

#: Initial orientation of the rigid body: 0.7 rad about (0.3, −0.2, 1.0).
_LAM0_RIGID: tuple[float, float, float, float] = tuple(
    quat.from_axis_angle(np.array([0.3, -0.2, 1.0]), 0.7).tolist()
)


# ---------------------------------------------------------------------------
# Configuration and cases
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class HarnessConfig:
    """Everything the harness holds fixed across laws (SI units).

    Attributes:
        omega_n: small-signal natural frequency ω_n [rad/s] of every law.
        zeta: small-signal damping ratio ζ [-].
        duration: simulated time [s].
        duration_sensors: simulated time of the sensor cases [s] (long, so that the last
            quarter is steady state).
        dt: integration (and recording) step [s].
        control_dt: controller period [s] of the sampled (sensor) cases.
        rate_error: initial body-rate error ω_X(0) − ω°(0) [rad/s] of the "rate" cases.
        error_axis_rigid: axis of the initial error μ0 (inertial) for the rigid body.
        error_axis_wrist: the same for the wrist (chosen so that no law meets the
            wrist's gimbal lock or joint position limits).
        lam0_rigid: initial orientation of the rigid body (wxyz).
        q0_wrist: initial joint angles of the wrist [rad].
        turn_axis: inertial axis of the fixed-axis program (a 90° quintic turn).
        turn_duration: its duration [s].
        chain_rigid: (A1, w1, A2, w2) of the time-varying program
            θ_i = A_i (1 − cos w_i t) about x then y [rad, rad/s], rigid body.
        chain_wrist: the same for the wrist (milder: its program stays clear of cos β = 0).
        gyro_bias: constant gyro bias [rad/s] (body axes).
        gyro_noise: white-noise standard deviation per control tick [rad/s].
        gyro_noise_heavy: the same for the ``"heavy-noise"`` cases [rad/s].
        seed: seed of the noise generator (the same sequence for every law).
        max_accel_rigid: |ε| bound of the rigid body in the limit cases [rad/s²].
        accel_limit_wrist: joint acceleration bound of the wrist in the limit cases [rad/s²].
        dynamics: how the wrist moves: ``"kinematic"`` (q̈ realized exactly), ``"pinocchio"``
            or ``"mujoco"`` (the computed torque into that physics; the rigid body stays
            kinematic).
    """

    omega_n: float = 2.0
    zeta: float = 0.5
    duration: float = 8.0
    duration_sensors: float = 16.0
    dt: float = 0.005
    control_dt: float = 0.01
    rate_error: tuple[float, float, float] = (0.3, -0.5, 0.2)
    error_axis_rigid: tuple[float, float, float] = (0.6, -0.3, 0.5)
    error_axis_wrist: tuple[float, float, float] = (0.2, 0.1, 1.0)
    lam0_rigid: tuple[float, float, float, float] = field(default_factory=lambda: _LAM0_RIGID)
    q0_wrist: tuple[float, float, float] = (0.2, -0.3, 0.4)
    turn_axis: tuple[float, float, float] = (0.3, 0.5, 1.0)
    turn_duration: float = 4.0
    chain_rigid: tuple[float, float, float, float] = (0.8, 0.9, 0.5, 1.4)
    chain_wrist: tuple[float, float, float, float] = (0.5, 0.9, 0.3, 1.4)
    gyro_bias: tuple[float, float, float] = (0.02, -0.015, 0.01)
    gyro_noise: float = 0.01
    gyro_noise_heavy: float = 0.2
    seed: int = 20260
    max_accel_rigid: float = 3.0
    dynamics: str = "kinematic"
    accel_limit_wrist: float = 3.0


@dataclass(frozen=True)
class Case:
    """One benchmark scenario (law-independent).

    Attributes:
        group: table the case belongs to (``"angles"``, ``"sensors"``, ``"limits"``, ``"wrist"``).
        angle_deg: initial error angle θ(0) [deg].
        quat_sign: sign of the program quaternion λ°(0) (+1/−1: the two covers of one attitude).
        rate_error: whether the run starts with the rate error of the config.
        program: ``"fixed"`` (quintic turn about a fixed axis) or ``"varying"`` (rotation chain).
        plant: ``"rigid-body"`` or ``"wrist"``.
        sensor: ``"ideal"``, ``"bias"`` (gyro bias), ``"noise"`` (bias + white noise) or
            ``"heavy-noise"`` (bias + the heavy noise level); the non-ideal ones run sampled.
        limits: whether the acceleration limit of the config binds the plant.
    """

    group: str
    angle_deg: float
    quat_sign: int = 1
    rate_error: bool = False
    program: Literal["fixed", "varying"] = "fixed"
    plant: Literal["rigid-body", "wrist"] = "rigid-body"
    sensor: Literal["ideal", "bias", "noise", "heavy-noise"] = "ideal"
    limits: bool = False

    @property
    def label(self) -> str:
        """A short human-readable label (without the program)."""
        s = f"{self.angle_deg:g}°"
        if self.quat_sign < 0:
            s += " (−λ°)"
        if self.rate_error:
            s += " + rate"
        if self.sensor != "ideal":
            s += f", {self.sensor}"
        if self.limits:
            s += ", limited"
        return s

    @property
    def key(self) -> str:
        """A unique key including the plant and program."""
        return f"{self.group}|{self.plant}|{self.label}|{self.program}"


#: Reference maneuver of the peak-|ε| matching: 90°, no rate error, fixed axis, rigid body.
PEAK_REFERENCE = Case("reference", 90.0)


def _both_programs(cases: Iterable[Case]) -> list[Case]:
    out = []
    for c in cases:
        out.append(replace(c, program="fixed"))
        out.append(replace(c, program="varying"))
    return out


def _angle_cases(angles_signs: Sequence[tuple[float, int]]) -> list[Case]:
    return _both_programs(
        Case("angles", a, s, rate) for a, s in angles_signs for rate in (False, True)
    )


_ANGLES_FULL = (
    (10.0, 1),
    (90.0, 1),
    (90.0, -1),
    (170.0, 1),
    (179.9, 1),
    (179.9, -1),
    (180.0, 1),
    (180.0, -1),
)

#: The full benchmark (each case under both programs).
CASES_FULL: tuple[Case, ...] = tuple(
    _angle_cases(_ANGLES_FULL)
    + _both_programs(
        Case("sensors", a, sensor=s) for a in (10.0, 90.0) for s in ("bias", "noise", "heavy-noise")
    )
    + _both_programs(Case("limits", a, limits=True) for a in (90.0, 170.0))
    + _both_programs(
        Case("wrist", a, rate_error=r, plant="wrist")
        for a in (10.0, 90.0, 170.0)
        for r in (False, True)
    )
    + _both_programs(
        [
            Case("wrist", 90.0, plant="wrist", limits=True),
            Case("wrist", 90.0, plant="wrist", sensor="noise"),
        ]
    )
)

#: A reduced set for the tests and ``--quick``.
CASES_QUICK: tuple[Case, ...] = tuple(
    _both_programs(
        [
            Case("angles", 90.0),
            Case("angles", 180.0, rate_error=True),
            Case("sensors", 10.0, sensor="noise"),
            Case("limits", 170.0, limits=True),
            Case("wrist", 90.0, plant="wrist"),
        ]
    )
)


# ---------------------------------------------------------------------------
# Sensors: a law-blind wrapper
# ---------------------------------------------------------------------------


class GyroCorruption:
    """Wrap a controller so it sees ω + bias (+ white noise per ``update`` call).

    The plant and the recorded true rates are untouched; only the ω passed to the
    wrapped controller's ``reset``, ``update`` and ``evaluate`` is corrupted.
    ``update`` draws one N(0, σ²) sample per axis from a generator seeded with
    ``seed`` (so every law sees the same sequence); ``evaluate`` (the continuous
    mode) adds the bias only, since white noise has no meaning inside RK stages.

    Args:
        controller: any object with the :func:`~manipquat.simulate` controller protocol.
        bias: constant gyro bias [rad/s], (3,), in the law's frame.
        noise_std: white-noise standard deviation per update [rad/s], >= 0.
        seed: seed of ``numpy.random.default_rng``.

    Attributes:
        draws: the noise samples drawn so far (list of (3,) arrays).
    """

    def __init__(self, controller: Any, bias: Any, noise_std: float, seed: int) -> None:
        self.inner = controller
        self.frame = controller.frame
        self.bias = np.asarray(bias, dtype=float).reshape(3)
        self.noise_std = float(noise_std)
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.draws: list[FloatArray] = []

    def reset(self, t0: Any, lam: Any, omega: Any = None) -> None:
        """Reset the wrapped controller with the biased rate."""
        om = None if omega is None else np.asarray(omega, dtype=float) + self.bias
        self.inner.reset(t0, lam, om)

    def update(self, t: Any, lam: Any, omega: Any, dt: Any) -> FloatArray:
        """Corrupt ω (bias + one noise draw) and update the wrapped controller."""
        n = self.rng.normal(0.0, self.noise_std, 3) if self.noise_std > 0 else np.zeros(3)
        self.draws.append(n)
        return np.asarray(self.inner.update(t, lam, np.asarray(omega) + self.bias + n, dt))

    def evaluate(
        self, t: float, lam: FloatArray, omega: FloatArray, states: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Evaluate the wrapped law with the biased rate."""
        out: tuple[FloatArray, FloatArray] = self.inner.evaluate(t, lam, omega + self.bias, states)
        return out

    def initial_states(self) -> FloatArray:
        """The wrapped controller's initial states."""
        return np.asarray(self.inner.initial_states())

    def current_states(self) -> FloatArray:
        """The wrapped controller's current states."""
        return np.asarray(self.inner.current_states())

    def set_states(self, t: float, states: FloatArray, lam: FloatArray) -> None:
        """Forward to the wrapped controller (if it has ``set_states``)."""
        if hasattr(self.inner, "set_states"):
            self.inner.set_states(t, states, lam)

    def program_state(self, t: float) -> Any:
        """The wrapped controller's program state."""
        return self.inner.program_state(t)

    def describe(self) -> dict[str, Any]:
        """The wrapped description plus the sensor model."""
        d = dict(self.inner.describe()) if hasattr(self.inner, "describe") else {}
        d["gyro"] = {"bias": self.bias.tolist(), "noise_std": self.noise_std, "seed": self.seed}
        return d


# ---------------------------------------------------------------------------
# Setup (law-blind) and controllers
# ---------------------------------------------------------------------------


@dataclass
class Setup:
    """What :func:`setup` builds from a case: identical for every law.

    Attributes:
        plant: the plant object (a fresh one per run).
        q0, dq0: initial plant state.
        program: the program motion of the case.
        sim_kwargs: keyword arguments of :func:`~manipquat.simulate` (duration, dt, mode, ...).
        sensor: ``None`` (ideal) or (bias, noise_std, seed) of :class:`GyroCorruption`.
        harness: JSON-able record of all of the above.
    """

    plant: Any
    q0: FloatArray
    dq0: FloatArray
    program: ProgramMotion
    sim_kwargs: dict[str, Any]
    sensor: tuple[tuple[float, float, float], float, int] | None
    harness: dict[str, Any]


def _programs(case: Case, cfg: HarnessConfig, start: FloatArray) -> ProgramMotion:
    if case.program == "fixed":
        return PlaneEulerTurn.about_axis(
            cfg.turn_axis, math.pi / 2.0, cfg.turn_duration, start=start, t0=0.0
        )
    a1, w1, a2, w2 = cfg.chain_rigid if case.plant == "rigid-body" else cfg.chain_wrist
    half = -0.5 * math.pi  # θ = A (1 − cos wt): at rest at t = 0
    return RotationChain(
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        [Sinusoid(a1, w1, half, offset=a1), Sinusoid(a2, w2, half, offset=a2)],
        lam_const=start,
    )


def setup(case: Case, cfg: HarnessConfig | None = None) -> Setup:
    """Build plant, initial state, program, simulator settings and sensor for ``case``.

    The program starts at λ°(0) = s·μ̄0∘λ(0) with μ0 = exp(n θ0/2), so the body law's
    error at t0 is μ0 (angle θ0 about n, inertial axes) for either sign s; both
    programs of a case start at rest at the same λ°(0), so μ0 and μ0' coincide.
    """
    c = HarnessConfig() if cfg is None else cfg
    wrist = case.plant == "wrist"
    if wrist:
        from ..robot.manipulator import Manipulator

        plant: Any = Manipulator.wrist(accel_limit=c.accel_limit_wrist if case.limits else None)
        q0 = np.array(c.q0_wrist, dtype=float)
        st = plant.end_link(q0, np.zeros(3))
        lam0 = np.asarray(st.lam, dtype=float)
        dq0 = (
            np.linalg.solve(np.asarray(st.jac_body), np.array(c.rate_error))
            if case.rate_error
            else np.zeros(3)
        )
        axis = c.error_axis_wrist
        limits: dict[str, Any] = {
            "accel_limit": np.asarray(plant.accel_limit).tolist(),
            "velocity_limit": np.asarray(plant.velocity_limit).tolist(),
            "lower": np.asarray(plant.lower).tolist(),
            "upper": np.asarray(plant.upper).tolist(),
        }
    else:
        plant = RigidBody(max_accel=c.max_accel_rigid if case.limits else None)
        lam0 = quat.normalize(np.array(c.lam0_rigid))
        q0 = lam0.copy()
        dq0 = np.array(c.rate_error, dtype=float) if case.rate_error else np.zeros(3)
        axis = c.error_axis_rigid
        limits = {"max_accel": plant.max_accel}
    mu0 = quat.from_axis_angle(np.array(axis), math.radians(case.angle_deg))
    start = float(case.quat_sign) * quat.mul(quat.conj(mu0), lam0)
    program = _programs(case, c, start)
    sampled = case.sensor != "ideal"
    sim_kwargs: dict[str, Any] = {
        "duration": c.duration_sensors if sampled else c.duration,
        "dt": c.dt,
        "mode": "sampled" if sampled else "continuous",
        "control_dt": c.control_dt if sampled else None,
        "sensor": "state",
    }
    if wrist and c.dynamics != "kinematic":
        sim_kwargs["plant"] = c.dynamics  # the computed torque into Pinocchio or MuJoCo
    sensor = None
    if sampled:
        noise = {"bias": 0.0, "noise": c.gyro_noise, "heavy-noise": c.gyro_noise_heavy}[case.sensor]
        sensor = (c.gyro_bias, noise, c.seed)
    harness = {
        "case": asdict(case),
        "plant": type(plant).__name__ + ("(wrist3r)" if wrist else ""),
        "limits": limits,
        "q0": np.asarray(q0).tolist(),
        "dq0": np.asarray(dq0).tolist(),
        "lam_prog0": np.asarray(program.at(0.0).lam).tolist(),
        "sim": sim_kwargs,
        "sensor": None
        if sensor is None
        else {"bias": list(sensor[0]), "noise_std": sensor[1], "seed": sensor[2]},
    }
    return Setup(plant, q0, dq0, program, sim_kwargs, sensor, harness)


def matched_gains(law: str, omega_n: float, zeta: float) -> dict[str, float]:
    """The gains of ``law`` whose linearized error dynamics have ω_n [rad/s] and ζ.

    For a small rotation θ about a fixed axis: Chelnokov's components of μ − 1 (≈ θ/2)
    obey x'' + (k/2)x' + (l/2)x = 0 ⇒ k = 4ζω_n, l = 2ω_n²; quaternion feedback
    θ'' = −(K/2)θ − Cθ' ⇒ K = 2ω_n², C = 2ζω_n; geometric (e_R ≈ θ) and log-PD
    θ'' = −k θ − d θ' ⇒ k = ω_n², d = 2ζω_n.
    """
    _check_law(law)
    if law == "chelnokov":
        k, l = gains_from_frequency(omega_n, zeta)
        return {"k": k, "l": l}
    if law in ("quaternion-feedback", "quaternion-pd-nosign"):
        return {"K": 2.0 * omega_n**2, "C": 2.0 * zeta * omega_n}
    if law == "geometric-so3":
        return {"k_R": omega_n**2, "k_Omega": 2.0 * zeta * omega_n}
    return {"K_p": omega_n**2, "K_d": 2.0 * zeta * omega_n}


def _check_law(law: str) -> None:
    if law not in LAWS:
        raise ConfigError(f"unknown law {law!r}; choose one of: {', '.join(LAWS)}")


def make_controller(law: str, program: ProgramMotion, omega_n: float, zeta: float) -> Any:
    """A body-frame controller of ``law`` with the small-signal ω_n [rad/s], ζ."""
    g = matched_gains(law, omega_n, zeta)
    if law == "chelnokov":
        return OrientationController(program, g["k"], g["l"], frame="body")
    if law == "quaternion-feedback":
        return QuaternionFeedback(program, g["K"], g["C"], sign_rule="step")
    if law == "quaternion-pd-nosign":
        return QuaternionFeedback(program, g["K"], g["C"], sign_rule="none")
    if law == "geometric-so3":
        return GeometricSO3(program, g["k_R"], g["k_Omega"])
    return LogPD(program, g["K_p"], g["K_d"], feedforward="tsid")


# ---------------------------------------------------------------------------
# Metrics
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Metrics:
    """Measured figures of one run (units in the names; see module docs).

    Attributes:
        settling_s: 2 % settling time of θ [s] (NaN: not settled within the run).
        overshoot_pct: overshoot (θ after its first minimum) [% of θ(0)].
        path_deg: path length of the error rotation [deg].
        peak_eps: peak commanded |ε| [rad/s²].
        peak_ddq: peak |q̈_i| (manipulator) or |ω'| (rigid body) after limits [rad/s²].
        final_deg: θ at the end [deg].
        steady_deg: mean θ over the last quarter [deg].
        jitter_deg: standard deviation of θ over the last quarter [deg].
        rms_eps_tail: RMS |ε| over the last quarter [rad/s²].
        limited_frac: fraction of samples with the acceleration limit binding.
        min_singularity: smallest singularity measure (NaN for a rigid body).
    """

    settling_s: float
    overshoot_pct: float
    path_deg: float
    peak_eps: float
    peak_ddq: float
    final_deg: float
    steady_deg: float
    jitter_deg: float
    rms_eps_tail: float
    limited_frac: float
    min_singularity: float


def error_quaternion(result: SimResult) -> FloatArray:
    """q_e(t) = λ̄°∘λ⁺ (unit), sign-continuous from scal q_e(0) >= 0, (N, 4)."""
    qe = quat._mul(quat._conj(result.lam_prog), result.lam)
    qe = qe / np.linalg.norm(qe, axis=1, keepdims=True)
    if qe[0, 0] < 0.0:
        qe = -qe
    return quat.make_continuous(qe)


def _overshoot(th: FloatArray) -> float:
    """Largest θ after the first local minimum that follows the peak of θ (0 if monotone)."""
    i = int(np.argmax(th))
    d = np.diff(th[i:])
    falling = np.nonzero(d < 0.0)[0]
    if falling.size == 0:
        return 0.0
    rising = np.nonzero(d[falling[0] :] > 0.0)[0]
    if rising.size == 0:
        return 0.0
    j = i + falling[0] + rising[0]
    return float(np.max(th[j:]))


def metrics(result: SimResult, tol: float = 0.02) -> Metrics:
    """The :class:`Metrics` of a run (see the module docs for the definitions)."""
    t = result.t - result.t[0]
    qe = error_quaternion(result)
    th = quat.angle(qe)
    th0 = float(th[0])
    above = np.nonzero(th > tol * th0)[0]
    if above.size == 0:
        ts = 0.0
    elif above[-1] == len(t) - 1:
        ts = math.nan
    else:
        ts = float(t[above[-1] + 1])
    overshoot = 100.0 * _overshoot(th) / th0 if th0 > 0 else 0.0
    step = quat._mul(quat._conj(qe[:-1]), qe[1:])
    path = float(np.sum(quat.angle(step)))
    n = len(t)
    tail = slice(n - max(2, n // 4), n)
    eps_n = np.linalg.norm(result.eps, axis=1)
    if result.q.shape[1] == 4 and result.dq.shape[1] == 3:  # rigid body: |ω'|
        ddq_peak = float(np.max(np.linalg.norm(result.ddq, axis=1)))
    else:
        ddq_peak = float(np.max(np.abs(result.ddq)))
    sing = result.singularity[np.isfinite(result.singularity)]
    return Metrics(
        settling_s=ts,
        overshoot_pct=overshoot,
        path_deg=math.degrees(path),
        peak_eps=float(eps_n.max()),
        peak_ddq=ddq_peak,
        final_deg=math.degrees(float(th[-1])),
        steady_deg=math.degrees(float(np.mean(th[tail]))),
        jitter_deg=math.degrees(float(np.std(th[tail]))),
        rms_eps_tail=float(np.sqrt(np.mean(eps_n[tail] ** 2))),
        limited_frac=float(np.mean(result.limit_flags[:, 2])),
        min_singularity=float(sing.min()) if sing.size else math.nan,
    )


# ---------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------


@dataclass
class Run:
    """One law on one case.

    Attributes:
        law: the law's name (a key of :data:`LAWS`).
        case: the case.
        matching: ``"bandwidth"`` or ``"peak"``.
        omega_n: the ω_n [rad/s] the law's gains were built from.
        metrics: the measured figures.
        theta: error angle θ(t) [rad] at the recorded samples.
        t: sample times [s].
        harness: the law-blind harness record of :func:`setup` plus simulate's meta.
        result: the full :class:`~manipquat.sim.SimResult` (dropped by ``benchmark``).
        noise_draws: the noise samples the law received (sensor cases).
    """

    law: str
    case: Case
    matching: str
    omega_n: float
    metrics: Metrics
    theta: FloatArray
    t: FloatArray
    harness: dict[str, Any]
    result: SimResult | None = None
    noise_draws: FloatArray | None = None


def run_case(
    law: str,
    case: Case,
    cfg: HarnessConfig | None = None,
    *,
    omega_n: float | None = None,
    matching: str = "bandwidth",
    keep_result: bool = True,
) -> Run:
    """Run ``law`` on ``case``: :func:`setup` first (law-blind), then the controller."""
    import warnings

    from ..exceptions import ManipQuatWarning

    c = HarnessConfig() if cfg is None else cfg
    wn = c.omega_n if omega_n is None else float(omega_n)
    s = setup(case, c)
    ctrl = make_controller(law, s.program, wn, c.zeta)
    wrapped: Any = ctrl
    if s.sensor is not None:
        wrapped = GyroCorruption(ctrl, s.sensor[0], s.sensor[1], s.sensor[2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ManipQuatWarning)
        r = simulate(s.plant, wrapped, s.q0, s.dq0, **s.sim_kwargs)
    meta = {k: r.meta[k] for k in ("dt", "duration", "mode", "control_dt", "sensor", "plant")}
    harness = dict(s.harness, simulate=meta)
    draws = np.array(wrapped.draws) if isinstance(wrapped, GyroCorruption) else None
    return Run(
        law=law,
        case=case,
        matching=matching,
        omega_n=wn,
        metrics=metrics(r),
        theta=quat.angle(error_quaternion(r)),
        t=r.t,
        harness=harness,
        result=r if keep_result else None,
        noise_draws=draws,
    )


def peak_matched_omega_n(
    law: str, cfg: HarnessConfig | None = None, *, target: float | None = None, iters: int = 30
) -> float:
    """ω_n [rad/s] (ζ fixed) giving ``law`` the peak |ε| ``target`` on :data:`PEAK_REFERENCE`.

    ``target`` defaults to Chelnokov's peak |ε| at the config's ω_n. Bisection on
    log ω_n over [ω_n/16, 16 ω_n] (the peak grows monotonically with ω_n).
    """
    c = HarnessConfig() if cfg is None else cfg
    short = replace(c, duration=min(c.duration, 4.0))
    if target is None:
        target = run_case("chelnokov", PEAK_REFERENCE, short, keep_result=False).metrics.peak_eps
    if law == "chelnokov":
        return c.omega_n
    lo, hi = math.log(c.omega_n / 16.0), math.log(c.omega_n * 16.0)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        p = run_case(law, PEAK_REFERENCE, short, omega_n=math.exp(mid), keep_result=False)
        if p.metrics.peak_eps > target:
            hi = mid
        else:
            lo = mid
    return math.exp(0.5 * (lo + hi))


@dataclass
class BenchmarkResult:
    """All runs of a benchmark and the matched gains.

    Attributes:
        config: the harness configuration.
        laws: the laws run.
        omega_n_peak: ω_n [rad/s] of each law under peak-|ε| matching.
        peak_target: Chelnokov's peak |ε| on the reference maneuver [rad/s²].
        runs: every run (results dropped, θ(t) kept).
        elapsed_s: wall time [s].
    """

    config: HarnessConfig
    laws: tuple[str, ...]
    omega_n_peak: dict[str, float]
    peak_target: float
    runs: list[Run] = field(default_factory=list)
    elapsed_s: float = 0.0

    def find(self, law: str, case: Case, matching: str = "bandwidth") -> Run:
        """The run of ``law`` on ``case`` with ``matching``."""
        for r in self.runs:
            if r.law == law and r.case == case and r.matching == matching:
                return r
        raise KeyError((law, case.key, matching))

    def invariance(self, law: str, case: Case, matching: str = "bandwidth") -> float:
        """max_t |θ_fixed(t) − θ_varying(t)| [rad] of ``law`` for ``case``'s pair of programs."""
        a = self.find(law, replace(case, program="fixed"), matching)
        b = self.find(law, replace(case, program="varying"), matching)
        return float(np.max(np.abs(a.theta - b.theta)))


def _task(args: tuple[str, Case, HarnessConfig, float, str]) -> Run:
    law, case, cfg, wn, matching = args
    return run_case(law, case, cfg, omega_n=wn, matching=matching, keep_result=False)


def benchmark(
    cases: Sequence[Case] = CASES_FULL,
    laws: Sequence[str] = tuple(LAWS),
    cfg: HarnessConfig | None = None,
    *,
    jobs: int = 1,
    peak_matching: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> BenchmarkResult:
    """Run every law on every case (gains matched by bandwidth, and by peak |ε|).

    Peak-matched runs are made for the ``"angles"`` and ``"limits"`` groups (the
    others use the bandwidth match only). ``quaternion-pd-nosign`` runs only in the
    ``"angles"`` group, where its only difference (the sign rule) shows.

    Args:
        cases: the cases (each normally under both programs, for the invariance residual).
        laws: names from :data:`LAWS`.
        cfg: harness configuration.
        jobs: worker processes (1: run in this process).
        peak_matching: whether to compute the peak-matched gains and runs.
        progress: callback(done, total).
    """
    for law in laws:
        _check_law(law)
    c = HarnessConfig() if cfg is None else cfg
    t_start = time.perf_counter()
    target = run_case("chelnokov", PEAK_REFERENCE, replace(c, duration=min(c.duration, 4.0)))
    peak_target = target.metrics.peak_eps
    wn_peak = {law: c.omega_n for law in laws}
    if peak_matching:
        for law in laws:
            if law != "chelnokov":
                wn_peak[law] = peak_matched_omega_n(law, c, target=peak_target)
    tasks: list[tuple[str, Case, HarnessConfig, float, str]] = []
    for case in cases:
        for law in laws:
            if law == "quaternion-pd-nosign" and case.group != "angles":
                continue
            tasks.append((law, case, c, c.omega_n, "bandwidth"))
            if peak_matching and case.group in ("angles", "limits"):
                tasks.append((law, case, c, wn_peak[law], "peak"))
    runs: list[Run] = []
    if jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs) as ex:
            for i, run in enumerate(ex.map(_task, tasks, chunksize=4)):
                runs.append(run)
                if progress is not None:
                    progress(i + 1, len(tasks))
    else:
        for i, task in enumerate(tasks):
            runs.append(_task(task))
            if progress is not None:
                progress(i + 1, len(tasks))
    return BenchmarkResult(
        config=c,
        laws=tuple(laws),
        omega_n_peak=wn_peak,
        peak_target=peak_target,
        runs=runs,
        elapsed_s=time.perf_counter() - t_start,
    )


# ---------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------

BEGIN = "<!-- BEGIN GENERATED by `python -m manipquat.cli.compare` -->"
END = "<!-- END GENERATED -->"


def _fmt(x: float, spec: str = ".2f", nan: str = "—") -> str:
    return nan if not math.isfinite(x) else format(x, spec)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out + [""]


def _group_cases(res: BenchmarkResult, group: str, program: str = "fixed") -> list[Case]:
    seen: list[Case] = []
    for r in res.runs:
        if r.case.group == group and r.case.program == program and r.case not in seen:
            seen.append(r.case)
    return seen


def _laws_in(res: BenchmarkResult, group: str) -> list[str]:
    return [
        law for law in res.laws if any(r.law == law and r.case.group == group for r in res.runs)
    ]


def _metric_table(
    res: BenchmarkResult,
    group: str,
    attr: str,
    spec: str,
    matching: str = "bandwidth",
    program: str = "fixed",
) -> list[str]:
    laws = _laws_in(res, group)
    rows = []
    for case in _group_cases(res, group, program):
        row = [case.label]
        for law in laws:
            try:
                row.append(_fmt(getattr(res.find(law, case, matching).metrics, attr), spec))
            except KeyError:
                row.append("")
        rows.append(row)
    return _table(["case"] + [SHORT[x] for x in laws], rows)


def _invariance_table(res: BenchmarkResult) -> list[str]:
    rows = []
    groups = []
    for r in res.runs:
        if r.case.group not in groups:
            groups.append(r.case.group)
    laws = [law for law in res.laws if law != "quaternion-pd-nosign"]
    for g in groups:
        for case in _group_cases(res, g):
            row = [f"{g}: {case.label}" + (" (wrist)" if case.plant == "wrist" else "")]
            for law in laws:
                try:
                    row.append(_fmt(res.invariance(law, case), ".1e"))
                except KeyError:
                    row.append("")
            rows.append(row)
    return _table(["case (max_t |θ_fixed − θ_varying|, rad)"] + [SHORT[x] for x in laws], rows)


def render_markdown(res: BenchmarkResult, img_rel: str = "img") -> str:
    """The generated section of ``docs/comparison.md`` (tables and plot links)."""
    c = res.config
    lines = [
        BEGIN,
        "",
        f"Generated by `python -m manipquat.cli.compare` in {res.elapsed_s:.0f} s: "
        f"{len(res.runs)} runs, ω_n = {c.omega_n} rad/s, ζ = {c.zeta}, "
        f"{c.duration} s at dt = {c.dt * 1e3:g} ms (RK4; law inside every stage; sensor cases "
        f"sampled at {c.control_dt * 1e3:g} ms with zero-order hold).",
        "",
        "### Gains",
        "",
    ]
    rows = []
    for law in res.laws:
        gb = matched_gains(law, c.omega_n, c.zeta)
        gp = matched_gains(law, res.omega_n_peak[law], c.zeta)
        rows.append(
            [
                SHORT[law],
                ", ".join(f"{k} = {v:.4g}" for k, v in gb.items()),
                f"{res.omega_n_peak[law]:.4g}",
                ", ".join(f"{k} = {v:.4g}" for k, v in gp.items()),
            ]
        )
    lines += _table(
        ["law", "bandwidth-matched gains", "peak-matched ω_n", "peak-matched gains"], rows
    )
    lines += [
        f"Peak-|ε| target (Chelnokov on the reference maneuver, 90° at rest, fixed axis): "
        f"{res.peak_target:.3f} rad/s².",
        "",
    ]
    spec = [
        ("settling_s", ".2f", "2 % settling time [s] (— = not settled in the run)"),
        ("overshoot_pct", ".1f", "overshoot: largest θ after its first minimum [% of θ(0)]"),
        ("path_deg", ".0f", "path length of the error rotation [deg]"),
        ("peak_eps", ".2f", "peak commanded |ε| [rad/s²]"),
    ]
    if _group_cases(res, "angles"):
        lines += ["### Initial errors (rigid body, ideal sensors, fixed-axis program)", ""]
        for matching in ("bandwidth", "peak"):
            if not any(r.matching == matching and r.case.group == "angles" for r in res.runs):
                continue
            for attr, fs, title in spec:
                lines += [f"**{title}, gains matched by {matching}**", ""]
                lines += _metric_table(res, "angles", attr, fs, matching)
        lines += [f"![error angle, large errors]({img_rel}/compare_angles.png)", ""]
        lines += [f"![settling and path vs initial angle]({img_rel}/compare_vs_angle.png)", ""]
    lines += ["### Invariance residual (same μ0, μ0'; fixed- vs time-varying-axis program)", ""]
    lines += _invariance_table(res)
    if _group_cases(res, "sensors"):
        lines += ["### Gyro bias and noise (rigid body, sampled)", ""]
        for attr, fs, title in (
            ("steady_deg", ".3f", "steady error: mean θ over the last quarter [deg]"),
            ("jitter_deg", ".3f", "std of θ over the last quarter [deg]"),
            ("rms_eps_tail", ".3f", "RMS |ε| over the last quarter [rad/s²]"),
            ("settling_s", ".2f", "2 % settling time [s]"),
        ):
            lines += [f"**{title}**", ""] + _metric_table(res, "sensors", attr, fs)
        lines += [f"![noise]({img_rel}/compare_sensors.png)", ""]
    if _group_cases(res, "limits"):
        lines += [
            f"### Acceleration limit (rigid body, |ε| <= {c.max_accel_rigid} rad/s²)",
            "",
        ]
        for matching in ("bandwidth", "peak"):
            for attr, fs, title in (
                ("settling_s", ".2f", "2 % settling time [s]"),
                ("path_deg", ".0f", "path length [deg]"),
                ("limited_frac", ".2f", "fraction of time saturated"),
            ):
                lines += [f"**{title}, gains matched by {matching}**", ""]
                lines += _metric_table(res, "limits", attr, fs, matching)
        lines += [f"![limits]({img_rel}/compare_limits.png)", ""]
    if _group_cases(res, "wrist"):
        lines += [
            f"### The wrist (Pinocchio, joint limits; limited case |q̈_i| <= "
            f"{c.accel_limit_wrist} rad/s²)",
            "",
        ]
        for attr, fs, title in (
            ("settling_s", ".2f", "2 % settling time [s]"),
            ("path_deg", ".0f", "path length [deg]"),
            ("peak_ddq", ".2f", "peak |q̈_i| [rad/s²]"),
            ("steady_deg", ".3f", "steady error [deg]"),
            ("min_singularity", ".2f", "min σ_min(J)"),
        ):
            for program in ("fixed", "varying"):
                lines += [f"**{title}, {program}-axis program**", ""]
                lines += _metric_table(res, "wrist", attr, fs, program=program)
    lines += [END]
    return "\n".join(lines) + "\n"


def write_plots(res: BenchmarkResult, img_dir: Path) -> list[Path]:
    """PNG figures of the benchmark under ``img_dir`` (matplotlib, Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img_dir.mkdir(parents=True, exist_ok=True)
    out = []
    laws = list(res.laws)

    def traces(ax: Any, case: Case, matching: str, title: str, lawset: Sequence[str]) -> None:
        for law in lawset:
            try:
                r = res.find(law, case, matching)
            except KeyError:
                continue
            ax.plot(r.t, np.degrees(r.theta), label=SHORT[law])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("error angle θ [deg]")
        ax.grid(alpha=0.3)

    if _group_cases(res, "angles"):
        preferred = [
            (Case("angles", 170.0), "bandwidth"),
            (Case("angles", 170.0), "peak"),
            (Case("angles", 180.0, rate_error=True), "bandwidth"),
            (Case("angles", 180.0, -1, rate_error=True), "bandwidth"),
        ]
        others = [(c, m) for c in _group_cases(res, "angles") for m in ("bandwidth", "peak")]
        picks = _panels(res, preferred + others, 4)
        fig, axs = plt.subplots(*_grid(len(picks)), figsize=(10, 7), sharex=True, squeeze=False)
        for ax, (case, m) in zip(axs.ravel(), picks, strict=True):
            traces(ax, case, m, f"{case.label}, gains matched by {m}", laws)
        axs[0, 0].legend(fontsize=8)
        fig.tight_layout()
        p = img_dir / "compare_angles.png"
        fig.savefig(p, dpi=90, metadata=_PNG_META)
        plt.close(fig)
        out.append(p)

        fig, axs = plt.subplots(1, 3, figsize=(13, 3.8))
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for li, law in enumerate(laws):
            if law == "quaternion-pd-nosign":
                continue  # identical to quaternion feedback on the +λ° cover
            for m, style in (("bandwidth", "-o"), ("peak", "--x")):
                xs, ts, ps, es = [], [], [], []
                for case in _group_cases(res, "angles"):
                    if case.quat_sign < 0 or case.rate_error:
                        continue
                    try:
                        r = res.find(law, case, m)
                    except KeyError:
                        continue
                    xs.append(case.angle_deg)
                    ts.append(r.metrics.settling_s)
                    ps.append(r.metrics.path_deg)
                    es.append(r.metrics.peak_eps)
                if xs:
                    kw = {"color": colors[li % len(colors)], "ms": 4}
                    axs[0].plot(xs, ts, style, label=f"{SHORT[law]} ({m})", **kw)
                    axs[1].plot(xs, ps, style, **kw)
                    axs[2].plot(xs, es, style, **kw)
        axs[0].set_ylabel("2 % settling time [s]")
        axs[1].set_ylabel("path length [deg]")
        axs[2].set_ylabel("peak |ε| [rad/s²]")
        for ax in axs:
            ax.set_xlabel("initial error [deg] (no rate error; unsettled runs omitted)")
            ax.grid(alpha=0.3)
        if axs[0].get_legend_handles_labels()[0]:
            axs[0].legend(fontsize=6)
        fig.tight_layout()
        p = img_dir / "compare_vs_angle.png"
        fig.savefig(p, dpi=90, metadata=_PNG_META)
        plt.close(fig)
        out.append(p)

    for group, name, picks2 in (
        (
            "sensors",
            "compare_sensors.png",
            [Case("sensors", 10.0, sensor="noise"), Case("sensors", 90.0, sensor="noise")],
        ),
        (
            "limits",
            "compare_limits.png",
            [Case("limits", 90.0, limits=True), Case("limits", 170.0, limits=True)],
        ),
    ):
        pairs = _panels(res, [(c, "bandwidth") for c in picks2 + _group_cases(res, group)], 2)
        if not pairs:
            continue
        fig, axs = plt.subplots(1, len(pairs), figsize=(10, 3.8), squeeze=False)
        for ax, (case, _m) in zip(axs[0], pairs, strict=True):
            traces(ax, case, "bandwidth", case.label, _laws_in(res, group))
            if group == "sensors":
                ax.set_yscale("log")
        axs[0, 0].legend(fontsize=8)
        fig.tight_layout()
        p = img_dir / name
        fig.savefig(p, dpi=90, metadata=_PNG_META)
        plt.close(fig)
        out.append(p)
    return out


#: the PNG metadata that marks a figure as manipquat's (``cli._files.is_ours``)
_PNG_META = {"Software": "manipquat compare"}


def _panels(
    res: BenchmarkResult, candidates: Sequence[tuple[Case, str]], n: int
) -> list[tuple[Case, str]]:
    """The first ``n`` distinct (case, matching) of ``candidates`` that have runs in ``res``.

    The full benchmark has every preferred panel; a reduced set (``--quick``) fills the figure
    with the cases it has instead of leaving panels empty.
    """
    have = {(r.case, r.matching) for r in res.runs}
    out: list[tuple[Case, str]] = []
    for pick in candidates:
        if pick in have and pick not in out:
            out.append(pick)
    return out[:n]


def _grid(n: int) -> tuple[int, int]:
    """Rows and columns of a figure of ``n`` panels (one row of up to 3, or 2 x 2)."""
    return (1, n) if n <= 3 else (2, 2)


def update_markdown(path: Path, generated: str) -> None:
    """Replace the generated section of ``path`` (between the markers), keeping the rest."""
    if path.exists():
        text = path.read_text(encoding="utf-8")
        if BEGIN in text and END in text:
            pre = text.split(BEGIN)[0]
            post = text.split(END, 1)[1]
            path.write_text(pre + generated.rstrip("\n") + post, encoding="utf-8")
            return
        path.write_text(text.rstrip("\n") + "\n\n" + generated, encoding="utf-8")
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("# Comparison\n\n" + generated, encoding="utf-8")


def summary_json(res: BenchmarkResult) -> dict[str, Any]:
    """All metrics as JSON-able data (one entry per run)."""
    return {
        "config": asdict(res.config),
        "omega_n_peak": res.omega_n_peak,
        "peak_target": res.peak_target,
        "runs": [
            {
                "law": r.law,
                "case": asdict(r.case),
                "matching": r.matching,
                "omega_n": r.omega_n,
                "metrics": asdict(r.metrics),
            }
            for r in res.runs
        ],
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run the benchmark, print its tables, write the report where asked.

    The report (``comparison.md`` and its plots under ``img/``) goes to ``--out DIR``, or to a
    fresh folder whose path is printed; nothing is written into the current folder unasked.
    Regenerating the documentation's report is the explicit ``--markdown docs/comparison.md``
    (it replaces the generated section of that file and the plots in ``docs/img/``).
    Outputs follow the command line's rules (:mod:`manipquat.cli._files`), all checked before
    any run: an existing file that manipquat did not write is replaced only with ``--force``.

    Args:
        argv: arguments (default ``sys.argv[1:]``); see ``--help``.

    Returns:
        Exit code (0 on success, 2 on bad options).
    """
    from ._args import Parser, count, number
    from ._files import in_fresh

    args = list(sys.argv[1:] if argv is None else argv)
    for i, arg in enumerate(args):  # the full-pose comparison has its own module
        if arg == "--task=pose" or (arg == "--task" and args[i + 1 : i + 2] == ["pose"]):
            from .compare_pose import main as pose_main

            return pose_main(args[:i] + args[i + (1 if "=" in arg else 2) :])
    ap = Parser(
        prog="manipquat compare",
        description="Benchmark Chelnokov's law against quaternion feedback, geometric SO(3) "
        "and log-PD in one fair harness; print the tables and write a report with plots.",
    )
    ap.add_argument(
        "--task",
        default="orientation",
        choices=["orientation", "pose"],
        help="orientation (default), or pose: the full-pose laws (see --task pose --help)",
    )
    ap.add_argument("--quick", action="store_true", help="reduced case set (about 20 s)")
    ap.add_argument("--laws", default=",".join(LAWS), help="comma-separated law names")
    ap.add_argument("--omega-n", type=number(0.0), default=2.0, help="small-signal ω_n [rad/s]")
    ap.add_argument("--zeta", type=number(0.0), default=0.5, help="small-signal ζ")
    ap.add_argument("--jobs", type=count(1), default=2, help="worker processes")
    ap.add_argument(
        "--dynamics",
        default="kinematic",
        choices=["kinematic", "pinocchio", "mujoco"],
        help="how the wrist moves: q̈ realized exactly (default), or the computed torque into "
        "Pinocchio's dynamics or MuJoCo",
    )
    ap.add_argument(
        "--out",
        default=None,
        help="folder for comparison.md and img/ (default: a fresh folder, printed)",
    )
    ap.add_argument(
        "--markdown",
        default=None,
        help="instead, update the generated section of this report in place and its plots in "
        "<its folder>/img (how docs/comparison.md is regenerated)",
    )
    ap.add_argument("--img-dir", default=None, help="plot directory (default: <report dir>/img)")
    ap.add_argument("--json", default=None, help="also write all metrics to this JSON file")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    ap.add_argument("--no-write", action="store_true", help="print the tables, write nothing")
    ap.add_argument("--force", action="store_true", help="replace files not written by manipquat")
    a = ap.parse_args(args)  # a bad option: one line and SystemExit(2) (cli._args.Parser)
    laws = tuple(x.strip() for x in a.laws.split(",") if x.strip())
    cases = CASES_QUICK if a.quick else CASES_FULL
    try:
        for law in laws:
            _check_law(law)
        if "chelnokov" not in laws:
            raise ConfigError("--laws must include 'chelnokov' (the reference of the matching)")
        outputs = _outputs(a, cases)
    except ConfigError as exc:
        print(f"manipquat compare: error: {exc}", file=sys.stderr)
        return 2
    cfg = HarnessConfig(omega_n=a.omega_n, zeta=a.zeta, dynamics=a.dynamics)

    def prog(done: int, total: int) -> None:
        if done == total or done % 20 == 0:
            print(f"  {done}/{total} runs", file=sys.stderr, flush=True)

    def work() -> int:
        res = benchmark(cases, laws, cfg, jobs=a.jobs, progress=prog)
        md = outputs.report
        base = md.parent if md is not None else Path.cwd()
        text = render_markdown(res, img_rel=_relpath(outputs.img_dir or base / "img", base))
        print(text)
        if md is None:
            return 0
        if outputs.img_dir is not None:
            write_plots(res, outputs.img_dir)
        if outputs.replace_report:
            md.write_text("# Comparison\n\n" + text, encoding="utf-8")
        else:
            update_markdown(md, text)
        if outputs.json is not None:
            from ._files import JSON_MARK

            data = {JSON_MARK: "manipquat compare", **summary_json(res)}
            outputs.json.write_text(json.dumps(data, indent=1), encoding="utf-8")
        print(f"wrote {md} ({len(res.runs)} runs in {res.elapsed_s:.0f} s)")
        return 0

    return in_fresh(outputs.fresh, work)


@dataclass(frozen=True)
class _Outputs:
    """The checked outputs of ``manipquat compare`` (None: not written)."""

    report: Path | None
    fresh: Path | None  # the fresh folder made for the report, if any
    img_dir: Path | None
    json: Path | None
    replace_report: bool  # a forced --out report that manipquat did not write is replaced


def plot_names(cases: Iterable[Case]) -> list[str]:
    """The PNG files :func:`write_plots` draws for a case set (in ``img/``)."""
    groups = {c.group for c in cases}
    names = ["compare_angles.png", "compare_vs_angle.png"] if "angles" in groups else []
    return names + [f"compare_{g}.png" for g in ("sensors", "limits") if g in groups]


def _outputs(a: argparse.Namespace, cases: Sequence[Case]) -> _Outputs:
    """Check every output of the command line before any run (the rules of ``cli._files``)."""
    from ._files import check_output, is_ours, report_file

    if a.out is not None and a.markdown is not None:
        raise ConfigError("give --out DIR or --markdown FILE, not both")
    if a.no_write:
        if a.out is not None or a.markdown is not None or a.json is not None:
            raise ConfigError(
                "--no-write writes nothing: give it without --out, --markdown and --json"
            )
        return _Outputs(None, None, None, None, False)
    js = None if a.json is None else check_output(a.json, option="--json", force=a.force)
    fresh = None
    if a.markdown is not None:
        md = Path(a.markdown)
        if not md.parent.is_dir():
            raise ConfigError(f"--markdown {a.markdown!r}: its folder does not exist")
        md = check_output(md, option="--markdown", force=a.force)
    else:
        md, fresh = report_file(a.out, "comparison.md", prefix="manipquat-compare-",
                                force=a.force)  # fmt: skip
    if js is not None and js.resolve() == md.resolve():
        raise ConfigError(f"--json {a.json!r} is the report itself; give another file")
    replace = a.markdown is None and md.is_file() and not is_ours(md)
    img_dir = None
    if not a.no_plots:
        img_dir = Path(a.img_dir) if a.img_dir else md.parent / "img"
        if img_dir.exists() and not img_dir.is_dir():
            raise ConfigError(f"--img-dir {str(img_dir)!r} is a file; give a folder")
        for name in plot_names(cases):
            check_output(img_dir / name, option="plot", force=a.force)
    return _Outputs(md, fresh, img_dir, js, replace)


def _relpath(p: Path, base: Path) -> str:
    try:
        return str(p.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(p.resolve())


if __name__ == "__main__":
    raise SystemExit(main())
