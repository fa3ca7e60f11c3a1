"""Joint coordinates: one number per controlled joint <-> Pinocchio's configuration ``q``.

The controlled joint vector has one entry per joint (``nq == nv``), in the joint order of the
(reduced) Pinocchio model. Revolute and prismatic joints are used as they are; a continuous
joint (Pinocchio nq = 2, (cos θ, sin θ)) is represented by its unwrapped angle θ. Other joint
types are rejected. Also here: the checks that turn a user's joint vector into a float64 array.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._validate import FloatArray
from ..exceptions import InvalidJointStateError, RobotModelError

_HUGE = 1e300  # Pinocchio's "no limit" is ±DBL_MAX; reported as ±inf

_REVOLUTE = frozenset(
    {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
)
_CONTINUOUS = frozenset(
    {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"}
)
_PRISMATIC = frozenset(
    {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
)


class Coords:
    """Map between one-number-per-joint coordinates and a Pinocchio ``q`` of one model.

    Revolute and prismatic joints: q_pin[idx_q] = x[idx_v]. Continuous joints:
    q_pin[idx_q : idx_q + 2] = (cos x[idx_v], sin x[idx_v]).

    Attributes:
        nq, nv: Pinocchio's configuration and velocity sizes.
        names: joint names in model order (without the universe joint).
        kinds: ``"revolute"``, ``"prismatic"`` or ``"continuous"`` per joint.
        identity: True when x is Pinocchio's q as it is (no continuous joint).
        lower, upper: position limits per coordinate [rad or m] (±inf: none).
        velocity: velocity limits per coordinate [rad/s or m/s] (inf: none).
    """

    def __init__(self, model: Any) -> None:
        self.nq = int(model.nq)
        self.nv = int(model.nv)
        self.names: list[str] = [str(n) for n in list(model.names)[1:]]
        kinds: list[str] = []
        one_q: list[int] = []
        one_v: list[int] = []
        cont_q: list[int] = []
        cont_v: list[int] = []
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            short = jm.shortname()
            if short in _REVOLUTE or short in _PRISMATIC:
                kinds.append("revolute" if short in _REVOLUTE else "prismatic")
                one_q.append(jm.idx_q)
                one_v.append(jm.idx_v)
            elif short in _CONTINUOUS:
                kinds.append("continuous")
                cont_q.append(jm.idx_q)
                cont_v.append(jm.idx_v)
            else:
                raise RobotModelError(
                    f"joint {self.names[jid - 1]!r} has Pinocchio type {short} (nq={jm.nq}, "
                    f"nv={jm.nv}); only 1-dof revolute, continuous and prismatic joints are "
                    "supported (lock it with locked_joints=[...] or remove it from the URDF)"
                )
        self.kinds = kinds
        self.one_q = np.array(one_q, dtype=np.intp)
        self.one_v = np.array(one_v, dtype=np.intp)
        self.cont_q = np.array(cont_q, dtype=np.intp)
        self.cont_v = np.array(cont_v, dtype=np.intp)
        self.identity = self.nq == self.nv
        self._buf = np.zeros(self.nq)
        lo = np.asarray(model.lowerPositionLimit, dtype=np.float64)
        hi = np.asarray(model.upperPositionLimit, dtype=np.float64)
        vel = np.asarray(model.velocityLimit, dtype=np.float64)
        self.lower = np.full(self.nv, -np.inf)
        self.upper = np.full(self.nv, np.inf)
        self.lower[self.one_v] = lo[self.one_q]
        self.upper[self.one_v] = hi[self.one_q]
        self.lower[self.lower <= -_HUGE] = -np.inf
        self.upper[self.upper >= _HUGE] = np.inf
        self.velocity = vel.copy()
        self.velocity[self.velocity >= _HUGE] = np.inf

    def to_pin(self, x: FloatArray) -> FloatArray:
        """Pinocchio configuration(s) (..., nq) of coordinates (..., nv) (new array)."""
        if self.identity:
            return np.array(x, dtype=np.float64)
        out = np.zeros((*x.shape[:-1], self.nq))
        out[..., self.one_q] = x[..., self.one_v]
        th = x[..., self.cont_v]
        out[..., self.cont_q] = np.cos(th)
        out[..., self.cont_q + 1] = np.sin(th)
        return out

    def to_pin_fast(self, x: FloatArray) -> FloatArray:
        """Like :meth:`to_pin` for one vector; may return ``x`` itself or a reused buffer."""
        if self.identity:
            return x
        b = self._buf
        b[self.one_q] = x[self.one_v]
        th = x[self.cont_v]
        b[self.cont_q] = np.cos(th)
        b[self.cont_q + 1] = np.sin(th)
        return b


def check_finite(a: FloatArray, name: str) -> None:
    """Raise InvalidJointStateError if ``a`` (a float64 vector) has a non-finite entry."""
    # a sum of finite numbers is finite unless it overflows; then the exact test decides
    if not math.isfinite(sum(a.tolist())) and not np.isfinite(a).all():
        raise InvalidJointStateError(f"{name}: expected finite values, got {a.tolist()}")


def numeric(x: Any) -> bool:
    """True if ``x`` converts to a float array (strings do not count)."""
    if isinstance(x, (str, bytes)):
        return False
    try:
        np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return True


def joint_vector(x: Any, name: str, names: tuple[str, ...]) -> FloatArray:
    """``x`` as a float64 array of shape (n,), n = len(names) (finiteness is not checked).

    Raises:
        InvalidJointStateError: not n real numbers (complex, strings, wrong shape).
    """
    n = len(names)
    if isinstance(x, (str, bytes)) or (
        isinstance(x, (np.ndarray, np.generic)) and x.dtype.kind not in "fiu"
    ):
        what = type(x).__name__ if isinstance(x, (str, bytes)) else f"dtype {x.dtype}"
        raise InvalidJointStateError(
            f"{name}: expected {n} real numbers (joints {', '.join(names)}), got {what}"
        )
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidJointStateError(
            f"{name}: expected {n} real numbers (joints {', '.join(names)}), got {type(x).__name__}"
        ) from None
    if a.shape != (n,):
        raise InvalidJointStateError(
            f"{name}: expected shape ({n},) (joints {', '.join(names)}), got shape {a.shape}"
        )
    return a
