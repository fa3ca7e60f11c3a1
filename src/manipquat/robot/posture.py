"""The null-space posture and the joint-limit terms of the solve, and the episodes they live in.

A redundant arm (n > 3 joints for the three-dimensional orientation task) moves in the null
space of J as the null-space acceleration z asks (:mod:`manipquat.kernels.solve`):

* the posture term −K_p (q − q_posture) − K_d q̇ holds a posture. The default posture is
  ``"start"``: the configuration the arm is in at the start of an *episode*, taken from q at
  the first ``joint_accelerations`` call of the episode (``simulate`` takes it from ``q0``).
  ``"reference"`` holds ``reference_q``; an array holds that array;
* the limit term keeps joints off their position limits: inside the margin
  ``limit_margin`` (h) of a joint's range [q_lo, q_hi], from the edge e = q_hi − h (q_hi −
  q_lo) (or q_lo + h (q_hi − q_lo)) on, it adds −K_l d / max(1 − d/w, 0.05) − 2√K_l q̇_out
  (d = q − e, w = q_hi − e: a spring that stiffens to 20 K_l at the limit; q̇_out the
  velocity towards the limit), with K_l = ``limit_kp``.

Both act in the null space only: J q̈ = ε − J̇ q̇ holds exactly (away from singularities).
An episode starts when the manipulator is built, at ``capture_posture()`` and at each
``simulate``; within one, each joint found at or beyond a position limit with q̇ or q̈
pushing further is reported once by a :class:`~manipquat.exceptions.JointLimitWarning` (the
solve returns q̈ as computed: a loop that integrates it without limits leaves the range).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import InvalidValueError, JointLimitWarning
from ..kernels.solve import settings_length

__all__ = [
    "DEFAULT_LIMIT_KP",
    "DEFAULT_LIMIT_MARGIN",
    "Offsets",
    "limit_edges",
    "new_episode",
    "settings",
    "warn_limits",
]

DEFAULT_LIMIT_MARGIN = 0.1
"""Margin h of the limit term, as a fraction of each joint's range [dimensionless]."""

DEFAULT_LIMIT_KP = 100.0
"""Stiffness K_l of the limit term [1/s²] (damping 2√K_l [1/s])."""


class Offsets:
    """The offsets in the settings array ``M`` of n joints (:mod:`~manipquat.kernels.solve`)."""

    def __init__(self, n: int) -> None:
        self.posture = slice(4, 4 + n)
        self.capture = 4 + n
        self.kl = 5 + n
        self.dl = 6 + n
        b = 7 + n
        self.lo = slice(b, b + n)
        self.hi = slice(b + n, b + 2 * n)
        self.edge_lo = slice(b + 2 * n, b + 3 * n)
        self.edge_hi = slice(b + 3 * n, b + 4 * n)
        self.warned = slice(b + 4 * n, b + 5 * n)


def settings(m: Any) -> FloatArray:
    """A new settings array for the manipulator ``m``: its limits, posture ``reference_q``."""
    n = m.nq
    off = Offsets(n)
    M = np.zeros(settings_length(n))
    M[off.posture] = m.reference_q
    M[off.lo], M[off.hi] = m.lower, m.upper
    lo, hi = limit_edges(m.lower, m.upper, DEFAULT_LIMIT_MARGIN)
    M[off.edge_lo], M[off.edge_hi] = lo, hi
    M[off.kl], M[off.dl] = DEFAULT_LIMIT_KP, 2.0 * math.sqrt(DEFAULT_LIMIT_KP)
    return M


def limit_edges(lower: FloatArray, upper: FloatArray, margin: float) -> tuple[Any, Any]:
    """(edge_lo, edge_hi): where the limit term starts, h = ``margin`` of each finite range.

    A joint without two finite limits has no limit term (edges −inf, inf); ``margin`` = 0
    switches the term off.
    """
    rng = upper - lower
    finite = np.isfinite(rng) & (margin > 0.0)
    lo = np.where(finite, lower + margin * np.where(finite, rng, 0.0), -np.inf)
    hi = np.where(finite, upper - margin * np.where(finite, rng, 0.0), np.inf)
    return lo, hi


def check_margin(value: Any) -> float:
    """A limit margin h in [0, 0.5) (InvalidValueError otherwise)."""
    h = v.finite_float(value, "limit_margin", InvalidValueError)
    if not 0.0 <= h < 0.5:
        raise InvalidValueError(f"limit_margin: expected a number in [0, 0.5), got {h}")
    return h


def new_episode(m: Any, q: Any) -> None:
    """Start an episode on ``m`` (one thread's state).

    The limit reports are re-armed; with the posture ``"start"`` it is taken from ``q`` now,
    or (``q`` None) at the next solve.
    """
    off = Offsets(m.nq)
    qa = None if q is None else m._joint_vector(q, "q")
    M = m._M
    M[off.warned] = 0.0
    m._limit_reported = set()
    if m.__dict__.get("_posture_mode", "start") != "start":
        return
    if qa is None:
        M[off.capture] = 1.0
    else:
        M[off.posture] = qa
        M[off.capture] = 0.0


def warn_limits(m: Any, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> None:
    """One JointLimitWarning per joint the solve marked and that was not reported yet."""
    off = Offsets(m.nq)
    marked = m._M[off.warned]
    lower, upper = m._M[off.lo], m._M[off.hi]
    done: set[int] = m._limit_reported
    for j in np.flatnonzero(marked).tolist():
        if j in done:
            continue
        done.add(j)
        side, lim = ("upper", upper[j]) if q[j] >= upper[j] else ("lower", lower[j])
        warnings.warn(
            f"{m.name}: joint {m.joint_names[j]!r} is at or beyond its {side} limit {lim:.6g} "
            f"(q = {q[j]:.6g}, q̇ = {dq[j]:.3g}, q̈ = {ddq[j]:.3g}) and joint_accelerations "
            "drives it further; a loop that integrates q̈ without limits leaves the joint's "
            "range (reported once per joint until capture_posture())",
            JointLimitWarning,
            stacklevel=3,
        )
