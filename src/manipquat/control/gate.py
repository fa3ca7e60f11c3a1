"""The measurement gate: screens a sample against the controller's own prediction.

Shared by the controller's tolerant mode
(``OrientationController(..., on_bad_measurement="hold")``) and the simulated
sensors of :mod:`manipquat.sim.sensors`: a measurement that is non-finite or
jumps further from the predicted one than a physical bound is rejected and
replaced by the prediction; a sign flip of λ⁺ is absorbed; more than
``max_consecutive`` rejections in a row raise
:class:`~manipquat.exceptions.BadMeasurementError`.

Re-acquisition (:class:`Reacquirer`): a prediction that has drifted away from the truth (after
a long dropout, or when the sensor has a new, constant offset) would reject every later sample.
So when ``reacquire_after`` valid samples in a row were rejected and each agrees with the one
before it (within the same bounds), the last of them is accepted and the controller re-anchors
on it, counted and logged as a recovery. A lone spike never re-acquires: it agrees with no
neighbour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import BadMeasurementError, ConfigError

__all__ = ["MeasurementGate", "Reacquirer"]

#: the reasons of :meth:`MeasurementGate.check` for a valid sample that jumped
JUMP_REASONS = ("attitude jump", "rate jump", "position jump")


@dataclass(frozen=True)
class MeasurementGate:
    """Rejects measurements that are non-finite or jump beyond a physical bound.

    A sample is compared with the prediction (the last good state propagated
    over the sample interval): it is rejected if any value is non-finite, if
    the attitude differs from the predicted one by more than
    ``max_attitude_jump`` [rad] (after absorbing a sign flip of λ⁺), or if the
    rate differs by more than ``max_rate_jump`` [rad/s]. A rejected sample is
    replaced by the prediction. ``max_consecutive`` rejections in a row raise
    :class:`BadMeasurementError` (the prediction drifts without measurements).
    ``reacquire_after`` valid rejected samples in a row that agree with one another make
    the gate accept the last one (module docs).

    Args:
        max_attitude_jump: [rad], in (0, π]; ``math.pi`` disables the check.
        max_rate_jump: [rad/s], > 0; ``math.inf`` disables the check.
        max_consecutive: >= 1 rejections in a row before raising.
        reacquire_after: >= 1 agreeing valid rejected samples in a row before the gate
            re-acquires on the measurement (at most ``max_consecutive`` + 1 to take effect: the
            sample after ``max_consecutive`` rejections raises unless it re-acquires), or
            ``None`` (never re-acquire). A controller with ``recovery="off"``
            raises :class:`BadMeasurementError` there instead (it never re-initializes
            itself).
    """

    max_attitude_jump: float = 0.5
    max_rate_jump: float = 20.0
    max_consecutive: int = 100
    reacquire_after: int | None = 10

    def __post_init__(self) -> None:
        a = v.finite_float(self.max_attitude_jump, "max_attitude_jump", ConfigError)
        if not 0.0 < a <= math.pi:
            raise ConfigError(f"max_attitude_jump: expected a value in (0, π] [rad], got {a}")
        r = float(self.max_rate_jump) if not isinstance(self.max_rate_jump, (str, bytes)) else -1
        if not r > 0.0 or math.isnan(r):
            raise ConfigError(
                f"max_rate_jump: expected a value > 0 [rad/s] (inf disables), got "
                f"{self.max_rate_jump!r}"
            )
        n = self.max_consecutive
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ConfigError(f"max_consecutive: expected an integer >= 1, got {n!r}")
        ra = self.reacquire_after
        if ra is not None and (
            isinstance(ra, bool) or not isinstance(ra, (int, np.integer)) or ra < 1
        ):
            raise ConfigError(f"reacquire_after: expected an integer >= 1 or None, got {ra!r}")
        object.__setattr__(self, "max_attitude_jump", a)
        object.__setattr__(self, "max_rate_jump", r)

    def check(
        self,
        lam: FloatArray | None,
        omega: FloatArray,
        lam_pred: FloatArray | None,
        omega_pred: FloatArray | None,
    ) -> tuple[bool, FloatArray | None, str]:
        """Screen one sample.

        Args:
            lam: measured λ⁺ (4,) (any norm, any sign), or ``None`` if not measured.
            omega: measured rate (3,) [rad/s].
            lam_pred: predicted unit λ⁺ (4,) or ``None`` (no prediction yet).
            omega_pred: predicted rate (3,) [rad/s] or ``None``.

        Returns:
            (ok, λ⁺ normalized and sign-continuous with the prediction (or ``None``), reason).
        """
        if not np.isfinite(omega).all():
            return False, None, "non-finite rate"
        lam_u = None
        if lam is not None:
            if not np.isfinite(lam).all():
                return False, None, "non-finite quaternion"
            w, x, y, z = lam.tolist()
            n2 = w * w + x * x + y * y + z * z
            if not 1e-200 < n2 < 1e300:
                return False, None, "zero or huge quaternion"
            lam_u = lam / math.sqrt(n2)
            if lam_pred is not None:
                d = float(lam_u @ lam_pred)
                if d < 0.0:
                    lam_u = -lam_u
                    d = -d
                if 2.0 * math.acos(min(1.0, d)) > self.max_attitude_jump:
                    return False, None, "attitude jump"
        if omega_pred is not None:
            dw = omega - omega_pred
            if math.hypot(*dw.tolist()) > self.max_rate_jump:  # no overflow warning
                return False, None, "rate jump"
        return True, lam_u, ""


class Reacquirer:
    """The run of valid rejected samples that agree with one another (module docs).

    Attributes:
        run: how many such samples in a row so far.
    """

    def __init__(self) -> None:
        self.run = 0
        self._lam: FloatArray | None = None
        self._omega: FloatArray | None = None
        self._pos: FloatArray | None = None

    def clear(self) -> None:
        """Forget the run (an accepted sample, a reset)."""
        self.run = 0
        self._lam = self._omega = self._pos = None

    def observe(
        self,
        gate: MeasurementGate,
        lam: FloatArray | None,
        omega: FloatArray,
        reason: str,
        keep: bool = False,
        pos: FloatArray | None = None,
        max_pos_jump: float = math.inf,
    ) -> bool:
        """Count one rejected sample; True when the gate re-acquires on it (the run is cleared).

        Only a valid sample that jumped (``reason`` one of :data:`JUMP_REASONS`) counts: it
        extends the run when it agrees with the previous one within the gate's bounds
        (:meth:`MeasurementGate.check` with the previous sample as the prediction), and
        starts a new run otherwise. Non-finite samples leave the run as it is. ``keep``: the
        run is not cleared when it is complete (a caller that raises instead of
        re-acquiring: every further agreeing sample returns True as well). ``pos``: the
        position of a pose sample [m]; it agrees with the previous one within
        ``max_pos_jump`` too.
        """
        if gate.reacquire_after is None or reason not in JUMP_REASONS:
            return False
        lam_u = None
        if lam is not None:
            lam_u = lam / math.sqrt(float(lam @ lam))
        if self.run > 0:
            ok, lam_ok, _ = gate.check(lam_u, omega, self._lam, self._omega)
            if ok and pos is not None and self._pos is not None:
                ok = math.hypot(*(pos - self._pos).tolist()) <= max_pos_jump
            self.run = self.run + 1 if ok else 1
            lam_u = lam_ok if ok and lam_ok is not None else lam_u
        else:
            self.run = 1
        self._lam = None if lam_u is None else np.array(lam_u)
        self._omega = np.array(omega)
        self._pos = None if pos is None else np.array(pos)
        if self.run >= gate.reacquire_after:
            if not keep:
                self.clear()
            return True
        return False


def refused(run: int, tf: float, reason: str, gate: MeasurementGate,
            reset: str = "reset(t, lam)") -> BadMeasurementError:  # fmt: skip
    """The error where a controller with ``recovery="off"`` would re-acquire on ``run`` samples.

    It never re-initializes itself: a prediction that drifted from a measurement stream agreeing
    with itself is an error the caller settles (``reset``, or a gate that holds the prediction).
    """
    return BadMeasurementError(
        f"{run} measurements in a row agree with one another but not with the prediction (last "
        f"at t = {tf}: {reason}): recovery='off' does not re-acquire on them; call {reset}, or "
        "use a gate with reacquire_after=None to hold the prediction instead",
        run,
        gate.reacquire_after or 0,
    )


def count_rejected(owner: Any, tf: float, reason: str, gate: MeasurementGate) -> None:
    """Count one held (rejected) sample on a controller, or raise past ``gate.max_consecutive``.

    ``owner`` has ``consecutive_rejected``, ``n_rejected`` and ``events``; the sample that raises
    is not counted (both controllers' tolerant modes).

    Raises:
        BadMeasurementError: ``max_consecutive`` samples in a row were held already.
    """
    n = owner.consecutive_rejected + 1
    if n > gate.max_consecutive:
        raise BadMeasurementError(
            f"{n} measurements in a row rejected (last at t = {tf}: {reason}); the limit is "
            f"gate.max_consecutive = {gate.max_consecutive}",
            n,
            gate.max_consecutive,
        )
    owner.consecutive_rejected = n
    owner.n_rejected += 1
    owner.events.append((tf, "rejected", reason))
