"""SimResult: the recorded closed loop, its error quaternions, and its .npz file format."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ConfigError
from ..paper.response import error_response

__all__ = ["SimResult"]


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
        tensor: |λ| (N,); omega0: ω0 [1/s] (N,). For a controller without these states
            (the alternative laws) ``tensor`` is 1 (λ is unit) and ``omega0`` NaN, unless it
            provides ``tensor_omega0(states) -> (|λ|, ω0)``.
        singularity: the plant's singularity measure (N,) (NaN for a rigid body).
        limit_flags: (N,3) booleans: position, velocity, acceleration limit bound.
        meta: run description (frame, gains, dt, mode, sensor, plant, initial error μ0, μ0',
            sensor/actuator/disturbance models, counts, health anchors).
        saturated: (N,) the command was scaled down at this step (the controller's
            ``eps_limit`` or the plant's acceleration limit); count: :attr:`n_saturated`.
        linear: (N,) the designed linear error dynamics held over this step (no
            saturation, no limit, no rejected sample, no recovery, no stuck joint, no
            damped least-squares solve).
        damped: (N,) the map ε → q̈ used damped least squares at this step (near a
            singularity J q̈ ≠ ε − J̇ q̇); count: :attr:`n_damped`.
        rejected: (N,) the sample of this control tick was rejected by the gate.
        recovered: (N,) the controller re-initialized (runaway recovery) at this step.
        health: (N,) |error − closed form| from the last anchor (t0, a recovery, or the
            end of an off-design stretch; ``meta["anchors"]``): ≈ 0 while the paper's
            exactness holds, the figure to alarm on.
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
    saturated: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    linear: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    rejected: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    recovered: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    health: FloatArray = field(default_factory=lambda: np.zeros(0))
    damped: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def n_damped(self) -> int:
        """Number of steps whose ε → q̈ map was damped (near a singularity)."""
        return int(np.count_nonzero(self.damped))

    @property
    def n_saturated(self) -> int:
        """Number of steps whose command was scaled down."""
        return int(np.count_nonzero(self.saturated))

    @property
    def n_rejected(self) -> int:
        """Number of rejected samples (control ticks)."""
        return int(np.count_nonzero(self.rejected))

    @property
    def n_recoveries(self) -> int:
        """Number of runaway recoveries."""
        return int(np.count_nonzero(self.recovered))

    @property
    def k_eff(self) -> FloatArray:
        """Effective damping gain ω0 + k/2 [1/s] (Remark 7; scalar part of k), (N,)."""
        return self.omega0 + 0.5 * float(np.asarray(self.meta["k"]).ravel()[0])

    @property
    def l_eff(self) -> FloatArray:
        """Effective stiffness gain l/|λ| [1/s²] (Remark 7; scalar part of l), (N,)."""
        return float(np.asarray(self.meta["l"]).ravel()[0]) / self.tensor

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
        missing = [key for key in ("k", "l", "mu0", "dmu0") if key not in m]
        if missing:
            raise ConfigError(
                f"predicted_error: meta has no {missing} (needed for the closed form of "
                f"(2.2)/(2.3)); this run is not of the Chelnokov law "
                f"(law = {m.get('law', 'unknown')!r})"
            )
        k = np.asarray(m["k"], dtype=float)
        l = np.asarray(m["l"], dtype=float)
        kk: Any = float(k) if k.ndim == 0 else k
        ll: Any = float(l) if l.ndim == 0 else l
        side = "left" if m.get("frame", "body") == "body" else "right"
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
        missing = [n for n in names if n not in data and n not in _OPTIONAL_FIELDS]
        if missing:
            raise ConfigError(f"{str(p)!r} is not a manipquat SimResult (missing {missing})")
        try:
            meta = json.loads(str(data.pop("meta")))
        except ValueError as exc:
            raise ConfigError(f"{str(p)!r}: metadata is not valid JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise ConfigError(f"{str(p)!r}: metadata is not a JSON object")
        arrays = {n: data[n] for n in names if n != "meta" and n in data}
        _check_shapes(p, arrays)
        return cls(meta=meta, **arrays)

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


#: Trailing shape of each SimResult array (``None``: the plant's coordinate count).
_TRAILING: dict[str, tuple[int | None, ...]] = {
    "t": (),
    "q": (None,),
    "dq": (None,),
    "ddq": (None,),
    "lam": (4,),
    "lam_prog": (4,),
    "mu": (4,),
    "mu_body": (4,),
    "omega": (3,),
    "eps": (3,),
    "tensor": (),
    "omega0": (),
    "singularity": (),
    "limit_flags": (3,),
    "saturated": (),
    "linear": (),
    "rejected": (),
    "recovered": (),
    "health": (),
    "damped": (),
}


def _check_shapes(p: Path, arrays: dict[str, Any]) -> None:
    """Raise ConfigError (naming the file) unless the arrays share N and their trailing shapes.

    Optional fields may be empty (files written before they existed).
    """
    t = np.asarray(arrays["t"])
    if t.ndim != 1 or t.size == 0:
        raise ConfigError(f"{str(p)!r}: 't' must be a non-empty 1-D array, got shape {t.shape}")
    n = t.shape[0]
    for name, a in arrays.items():
        a = np.asarray(a)
        if name in _OPTIONAL_FIELDS and a.size == 0:
            continue
        want = _TRAILING.get(name)
        if want is None:
            continue
        ok = a.ndim == 1 + len(want) and a.shape[0] == n
        ok = ok and all(w is None or w == g for w, g in zip(want, a.shape[1:], strict=False))
        if not ok:
            shape = ", ".join(["N"] + ["n" if w is None else str(w) for w in want])
            raise ConfigError(
                f"{str(p)!r}: array {name!r} has shape {a.shape}, expected ({shape},) "
                f"with N = {n} (the length of 't'); the file is truncated or not a SimResult"
            )


#: SimResult fields added after the first file format (files without them still load).
_OPTIONAL_FIELDS = ("saturated", "linear", "rejected", "recovered", "health", "damped")


