"""The controller's state: the packed array S and the :class:`ControllerState` snapshot of it.

S (float64, layout in :mod:`manipquat.kernels.controller_layout`) is the only copy of an
:class:`~manipquat.control.OrientationController`'s state: λ⁺, |λ|, ω0, the time, the program
sign, the bookkeeping of the last update (its inputs and outputs, which ``health``, ``last``,
``error`` and the measurement gate read), a pending recovery, the reset's initial error and the
anchor of the closed form. The update kernels and the controller's reference path both write it;
everything the controller reports is read from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import FloatArray
from ..kernels import controller_layout as lay

__all__ = ["ControllerState", "new_state", "put"]


@dataclass(frozen=True, eq=False)
class ControllerState:
    """The controller's integrated state (a snapshot).

    Two snapshots are equal when every field is (``lam`` compared elementwise).

    Attributes:
        t: time the states belong to [s].
        tensor: |λ| (the paper's scalar λ).
        omega0: ω0 [1/s].
        sign: the program sign s (λ° used = s·program.at(t).lam).
        lam: the unit λ⁺ the controller last used (measured, or integrated in strapdown mode).
    """

    t: float
    tensor: float
    omega0: float
    sign: int
    lam: FloatArray

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ControllerState):
            return NotImplemented
        return (self.t, self.tensor, self.omega0, self.sign) == (
            other.t,
            other.tensor,
            other.omega0,
            other.sign,
        ) and bool(np.array_equal(self.lam, other.lam))

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def of(cls, S: Any) -> ControllerState:
        """The snapshot of the packed state S (after a reset)."""
        s = S.tolist()
        return cls(
            t=s[lay.T_STATE],
            tensor=s[lay.TEN],
            omega0=s[lay.W0],
            sign=int(s[lay.SIGN]),
            lam=np.array(s[lay.LAM : lay.LAM + 4]),
        )


def new_state() -> FloatArray:
    """S of a controller that was never reset (sign 0, no update, min |λ| = 1)."""
    S = np.zeros(lay.S_LEN)
    S[lay.T_LAST] = -math.inf
    S[lay.MIN_TEN] = 1.0
    S[lay.T_STATE] = S[lay.T0] = S[lay.TA] = math.nan
    return S


def put(S: Any, offset: int, values: Any) -> None:
    """S[offset : offset + len(values)] = values."""
    S[offset : offset + len(values)] = values
