"""The simulated sensor chain of a sampled run, and the checks of the models.

Delay, encoders, noise, faults and the measurement gate, as :func:`manipquat.simulate` applies
them at each control tick.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from typing import Any

import numpy as np

from .. import quaternion as quat
from .._validate import FloatArray
from ..control.gate import Reacquirer
from ..exceptions import ConfigError
from .plants import ManipulatorPlant, Measurement
from .sensors import ActuatorModel, BadMeasurementError, Disturbance, SensorModel, rotate_by_vector

_log = logging.getLogger(__name__)

__all__: list[str] = []


def _check_models(
    sensors: Any, actuator: Any, disturbance: Any, mode: str, pl: Any, cdt: float, h: float
) -> tuple[SensorModel | None, ActuatorModel | None, Disturbance | None]:
    if sensors is not None and not isinstance(sensors, SensorModel):
        raise ConfigError(
            f"sensors: expected a manipquat.sim.sensors.SensorModel or None, got "
            f"{type(sensors).__name__}"
        )
    if actuator is not None and not isinstance(actuator, ActuatorModel):
        raise ConfigError(
            f"actuator: expected a manipquat.sim.sensors.ActuatorModel or None, got "
            f"{type(actuator).__name__}"
        )
    if disturbance is not None and not isinstance(disturbance, Disturbance):
        raise ConfigError(
            f"disturbance: expected a manipquat.sim.sensors.Disturbance or None, got "
            f"{type(disturbance).__name__}"
        )
    if mode == "continuous":
        if sensors is not None and sensors.stochastic:
            raise ConfigError(
                "sensors: noise, quantization, delay, jitter and faults need mode='sampled' "
                "(continuous mode accepts a constant gyro_bias only)"
            )
        if actuator is not None and actuator.lag > 0.0:
            raise ConfigError("actuator: a lag needs mode='sampled'")
        if disturbance is not None and disturbance.noise > 0.0:
            raise ConfigError("disturbance: noise needs mode='sampled'")
    if actuator is not None:
        bad = [j for j in actuator.stuck_joints if j >= pl.nv]
        if bad:
            raise ConfigError(
                f"actuator.stuck_joints: indices {bad} out of range; valid 0..{pl.nv - 1}"
            )
    if sensors is not None:
        if sensors.jitter >= 0.5 * cdt:
            raise ConfigError(
                f"sensors.jitter = {sensors.jitter} s: expected < control_dt / 2 = {0.5 * cdt} s"
            )
        if sensors.encoder_resolution > 0.0 and not isinstance(pl, ManipulatorPlant):
            raise ConfigError("sensors.encoder_resolution: only a manipulator has joint encoders")
        nj = pl.nq
        for f in sensors.faults:
            if f.kind == "wrap" and (not isinstance(pl, ManipulatorPlant) or f.joint >= nj):
                raise ConfigError(
                    f"Fault('wrap', joint={f.joint}): needs a manipulator joint in 0..{nj - 1}"
                )
    return sensors, actuator, disturbance


class _Pipeline:
    """The simulated sensor chain of a sampled run (delay, encoders, noise, faults, gate)."""

    def __init__(
        self, sm: SensorModel, pl: Any, frame: str, gyro: bool, h: float, cdt: float
    ) -> None:
        self.sm, self.pl, self.frame, self.gyro, self.h, self.cdt = sm, pl, frame, gyro, h, cdt
        seq = np.random.SeedSequence(sm.seed)
        a, b = seq.spawn(2)
        self.rng = np.random.default_rng(a)
        self.dist_rng = np.random.default_rng(b)
        self.bias = np.array(sm.gyro_bias, dtype=float)
        self.delay_steps = round(sm.delay / h)
        self.hist: deque[FloatArray] = deque(maxlen=self.delay_steps + 1)
        self.manip = isinstance(pl, ManipulatorPlant)
        self.last_rejected = False
        self.consecutive = 0
        self.n_rejected = 0
        self.n_reacquired = 0
        self.reacq = Reacquirer()
        self.good: tuple[float, FloatArray, FloatArray, FloatArray, FloatArray] | None = None
        self.lam_ref: FloatArray | None = None
        self.fired: set[int] = set()
        self.spike_axis = {id(f): self._axis() for f in sm.faults if f.kind == "spike"}

    def _axis(self) -> FloatArray:
        a = np.array([0.48, -0.6, 0.64])
        return a / np.linalg.norm(a)

    def push(self, x: FloatArray) -> None:
        self.hist.append(x.copy())

    def period(self, ratio: int) -> int:
        if self.sm.jitter <= 0.0:
            return ratio
        u = self.rng.uniform(-self.sm.jitter, self.sm.jitter)
        return max(1, ratio + round(u / self.h))

    def sample(
        self, t: float, lam_sd: FloatArray | None, eps_last: FloatArray, ddq_last: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, Measurement, FloatArray | None]:
        """One screened measurement at tick t: (λ⁺, ω_law, q, q̇, Measurement, q̇ estimate)."""
        sm, pl, nq = self.sm, self.pl, self.pl.nq
        xs = self.hist[0]  # the state delay_steps ago (or the oldest available)
        q_m = xs[:nq].copy()
        dq_m = xs[nq : nq + pl.nv].copy()
        if sm.gyro_bias_drift > 0.0:
            self.bias = self.bias + sm.gyro_bias_drift * math.sqrt(self.cdt) * (
                self.rng.standard_normal(3)
            )
        if sm.encoder_resolution > 0.0:
            r = sm.encoder_resolution
            q_m = np.round(q_m / r) * r
        active = []
        for f in sm.faults:
            if f.duration > 0.0:
                if f.active(t):
                    active.append(f)
            elif id(f) not in self.fired and t >= f.t_start - 1e-9 * max(1.0, abs(t)):
                self.fired.add(id(f))  # a zero-length fault hits one tick
                active.append(f)
        for f in active:
            if f.kind == "wrap":
                q_m[f.joint] += 2.0 * math.pi
            elif f.kind == "dropout":
                q_m[:] = np.nan
                dq_m[:] = np.nan
        if self.manip and self.good is not None:  # absorb 2π wraps of the encoders
            qg = self.good[1]
            q_m = q_m + 2.0 * math.pi * np.round((qg - q_m) / (2.0 * math.pi))
        noise_g = self.rng.standard_normal(3) * sm.gyro_noise if sm.gyro_noise > 0.0 else None
        noise_o = (
            self.rng.standard_normal(3) * sm.orientation_noise
            if sm.orientation_noise > 0.0
            else None
        )
        if np.isfinite(q_m).all() and np.isfinite(dq_m).all():
            if self.manip:
                mm = pl.measure(q_m, dq_m)
            else:
                mm = pl.measure(q_m, dq_m)
            lam_true = mm.lam
            w_body = mm.omega_body + self.bias
            if noise_g is not None:
                w_body = w_body + noise_g
            lam_m = lam_true if noise_o is None else rotate_by_vector(lam_true, noise_o)
            for f in active:
                if f.kind == "spike":
                    lam_m = rotate_by_vector(lam_m, f.magnitude * self.spike_axis[id(f)])
                    w_body = w_body + f.rate
                elif f.kind == "flip":
                    lam_m = -lam_m
            lam_body = lam_m if lam_sd is None else lam_sd / math.sqrt(float(lam_sd @ lam_sd))
            om = w_body if self.frame == "body" else quat._matrix1(lam_body) @ w_body
        else:
            mm = Measurement(np.full(4, np.nan), np.full(3, np.nan), np.full(3, np.nan))
            lam_m = np.full(4, np.nan)
            w_body = np.full(3, np.nan)
            om = np.full(3, np.nan)
        # prediction: the last good sample propagated over the elapsed time
        gate = sm.gate
        ok = True
        if gate is not None:
            lam_pred = om_pred = None
            if self.good is not None:
                tg, qg, dqg, lamg, omg = self.good
                dtp = t - tg
                w_b = omg if self.frame == "body" else quat._matrix1(lamg).T @ omg
                if self.frame == "body":
                    lam_pred = rotate_by_vector(lamg, w_b * dtp)
                else:
                    lam_pred = quat._mul1(
                        rotate_by_vector(np.array([1.0, 0, 0, 0]), omg * dtp), lamg
                    )
                om_pred = omg + eps_last * dtp
            ok, lam_ok, reason = gate.check(None if self.gyro else lam_m, om, lam_pred, om_pred)
            if (
                not ok
                and self.good is not None
                and self.reacq.observe(gate, None if self.gyro else lam_m, om, reason)
            ):  # the last good sample is stale: re-acquire on the measurements (control.gate)
                ok, lam_ok = True, None
                self.n_reacquired += 1
                _log.warning("simulated gate re-acquired at t = %.6g s after %d rejected "
                             "samples (%s)", t, self.consecutive, reason)  # fmt: skip
            if ok:
                self.reacq.clear()
                self.consecutive = 0
                if lam_ok is not None:
                    lam_m = lam_ok
            else:
                if self.good is None:
                    raise BadMeasurementError(
                        f"simulated sample at t = {t} rejected ({reason}) before any good one",
                        1,
                        gate.max_consecutive,
                    )
                self.consecutive += 1
                self.n_rejected += 1
                if self.consecutive > gate.max_consecutive:
                    raise BadMeasurementError(
                        f"{self.consecutive} simulated samples in a row rejected (t = {t}: "
                        f"{reason}); the limit is gate.max_consecutive = {gate.max_consecutive}",
                        self.consecutive,
                        gate.max_consecutive,
                    )
                tg, qg, dqg, lamg, omg = self.good
                dtp = t - tg
                q_m = qg if not self.manip else qg + dqg * dtp
                dq_m = dqg if not self.manip else dqg + ddq_last * dtp
                if self.manip:
                    mm = pl.measure(q_m, dq_m)
                else:
                    mm = pl.measure(lam_pred, dq_m) if lam_pred is not None else mm
                lam_m = lam_pred if lam_pred is not None else lamg
                om = om_pred if om_pred is not None else omg
                if self.frame == "body":
                    w_body = om
                else:
                    w_body = quat._matrix1(lam_m).T @ om
        elif (
            self.lam_ref is not None
            and np.isfinite(lam_m).all()
            and float(lam_m @ self.lam_ref) < 0.0
        ):
            lam_m = -lam_m
        if ok and np.isfinite(lam_m).all():
            n = math.sqrt(float(lam_m @ lam_m))
            if n > 0.0:
                lam_m = lam_m / n
            if self.lam_ref is not None and float(lam_m @ self.lam_ref) < 0.0:
                lam_m = -lam_m
            self.good = (t, q_m.copy(), dq_m.copy(), lam_m.copy(), np.array(om, dtype=float))
        if np.isfinite(lam_m).all():
            self.lam_ref = lam_m
        self.last_rejected = not ok
        mm.lam = lam_m if np.isfinite(lam_m).all() else mm.lam
        dq_est = None
        if self.gyro:
            lam_m = lam_sd / math.sqrt(float(lam_sd @ lam_sd)) if lam_sd is not None else lam_m
            jb = mm.jac_body
            if jb is not None and jb.shape == (3, 3) and abs(np.linalg.det(jb)) > 1e-9:
                dq_est = np.linalg.solve(jb, w_body)
        return lam_m, np.asarray(om, dtype=float), q_m, dq_m, mm, dq_est
