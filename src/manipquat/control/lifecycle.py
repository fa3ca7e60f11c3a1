"""The transitions of the controller's state: reset, recovery and the closed form's anchor.

:class:`Lifecycle` is the part of :class:`~manipquat.control.OrientationController` that starts
the controller (the program sign chosen once, :mod:`manipquat.control.sign`, |λ| = 1, ω0 = 0,
the initial error the closed form starts from), clears its monitoring, re-initializes it on a
recovery, and moves the anchor of the closed form. All of it writes the packed state S
(:mod:`manipquat.kernels.controller_layout`); the kernel never does any of it.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import InvalidValueError
from ..kernels import controller_layout as lay
from ..paper.laws import Gain, LawOutput
from ..programs.motions import ProgramState
from .engine import OMEGA_MAX
from .gate import MeasurementGate, Reacquirer
from .sign import choose_sign, initial_error
from .state import put

__all__ = ["Lifecycle"]

_log = logging.getLogger("manipquat.control.controller")

Frame = Literal["body", "inertial"]


def _check_omega_bound(om: FloatArray, name: str = "omega") -> None:
    a, b, c = om.tolist()
    n2 = a * a + b * b + c * c  # Python floats: overflows to inf without warnings
    if not n2 <= OMEGA_MAX * OMEGA_MAX:
        raise InvalidValueError(
            f"{name}: |ω| = {math.sqrt(n2):.6g} rad/s is outside the valid range "
            f"[0, {OMEGA_MAX:g}] rad/s (got {om.tolist()})"
        )


class Lifecycle:
    """Reset, recovery and re-anchoring of the controller (a mixin).

    The controller provides the settings (the private attributes annotated here), the packed
    state ``S`` and :meth:`_sign_changed` (it rebuilds the parameters ``P``).
    """

    S: FloatArray
    _program: Any
    _k: Gain
    _l: Gain
    _frame: Frame
    _mode: str
    _state_form: str
    _sign_rule: str
    _eps_limit: float | None
    _on_bad: str
    _gate: MeasurementGate
    _recovery: str
    _omega0_limit: float
    _tensor_min: float
    _tensor_max: float
    _max_time_gap: float
    _eps_runaway: float
    _law: Callable[..., LawOutput]
    #: the run of agreeing rejected samples (tolerant mode's re-acquisition)
    _reacq: Reacquirer
    #: the far samples (beyond max_time_gap) in a row, and the last update they follow
    _clock_run: list[float]
    _clock_key: tuple[float, float]
    n_saturated: int
    n_rejected: int
    n_recoveries: int
    consecutive_rejected: int
    #: (t, kind, detail) of the last 1000 recoveries and rejections since reset.
    events: deque[tuple[float, str, str]]

    def _sign_changed(self) -> None:  # pragma: no cover - provided by the controller
        raise NotImplementedError

    # ------------------------------------------------------------------ lifecycle

    def program_state(self, t: float) -> ProgramState:
        """The program state at t with the chosen sign applied."""
        ps = self._program.at(t)
        if not isinstance(ps, ProgramState):
            raise TypeError(
                f"program.at(t) must return a manipquat.ProgramState, got {type(ps).__name__}"
            )
        if self.S[lay.SIGN] < 0.0:
            return ps.negated()
        return ps

    def reset(self, t0: Any, lam: Any, omega: Any = None) -> None:
        """Start (or restart) at t0 with |λ| = 1, ω0 = 0 and choose the program sign once.

        Also clears the monitoring counters (saturations, rejections, recoveries).

        Args:
            t0: start time [s].
            lam: orientation λ⁺(t0) (wxyz, normalized here).
            omega: angular velocity at t0 in the law's frame [rad/s] (optional; with
                it the "predicted" sign rule accounts for the initial rate error).
                Without it the initial rate error is taken as zero; if the first
                :meth:`update` is at t0 (to 1e-12 s), the controller resets again
                there with that update's ω, so the sign and the closed-form anchor
                include the rate error.
        """
        t0f = v.time(t0, "t0")
        lam_a = v.quat_exact(lam, "lam")
        lam_u = lam_a / math.sqrt(float(lam_a @ lam_a))
        om = None if omega is None else v.vec3_exact(omega, "omega")
        if om is not None:
            _check_omega_bound(om)
        with np.errstate(all="ignore"):
            self._reinit(t0f, lam_u, om)
        self._clear_monitor()
        S = self.S
        S[lay.T_LAST] = t0f
        S[lay.NO_OMEGA] = 1.0 if om is None else 0.0
        put(S, lay.MU, S[lay.MU0 : lay.MU0 + 4].copy())  # the error at the reset

    def _reinit(self, t0f: float, lam_u: FloatArray, om: FloatArray | None) -> None:
        """|λ| = 1, ω0 = 0 and a fresh sign at t0f (reset and recovery)."""
        ps = self._program.at(t0f)
        if not isinstance(ps, ProgramState):
            raise TypeError(
                f"program.at(t) must return a manipquat.ProgramState, got {type(ps).__name__}"
            )
        s = choose_sign(self._frame, lam_u, om, ps, self._k, self._l, self._sign_rule)
        ps_s = ps if s > 0 else ps.negated()
        om0 = (
            om
            if om is not None
            else (ps_s.omega_body if self._frame == "body" else np.asarray(ps_s.omega_inertial))
        )
        mu0, dmu0 = initial_error(self._frame, lam_u, om0, ps_s)
        S = self.S
        S[lay.T0] = S[lay.TA] = S[lay.T_STATE] = t0f
        put(S, lay.MU0, mu0)
        put(S, lay.DMU0, dmu0)
        put(S, lay.MUA, mu0)
        put(S, lay.DMUA, dmu0)
        put(S, lay.LAM, lam_u)
        S[lay.TEN], S[lay.W0] = 1.0, 0.0
        S[lay.HOLD] = 0.0  # no update since: no `last`, no prediction, no deviation
        S[lay.PENDING] = lay.PENDING_NONE
        if s != S[lay.SIGN]:
            S[lay.SIGN] = float(s)
            self._sign_changed()

    def _clear_monitor(self) -> None:
        self.n_saturated = 0
        self.n_rejected = 0
        self.n_recoveries = 0
        self.consecutive_rejected = 0
        self.events = deque(maxlen=1000)
        self._clear_runs()
        S = self.S
        S[lay.SATURATED] = S[lay.REJECTED] = S[lay.RECOVERED] = 0.0
        S[lay.MIN_TEN] = 1.0
        S[lay.T_LAST] = -math.inf
        S[lay.PENDING] = lay.PENDING_NONE
        S[lay.HOLD] = 0.0
        S[lay.REANCHOR] = 0.0  # the previous step was saturated or held: re-anchor when clean

    def _clear_runs(self) -> None:
        """Forget the runs of the clock's and the gate's re-acquisition.

        New objects, not cleared ones: the snapshot a failing first update restores keeps
        the old ones.
        """
        self._reacq = Reacquirer()
        self._clock_run = []
        self._clock_key = (math.nan, math.nan)

    def _recover(self, tf: float, lam_u: FloatArray, om: FloatArray, reason: str) -> None:
        """Re-initialize |λ| = 1, ω0 = 0 (and the sign) from the current error, and log it.

        The re-acquisition runs start afresh: samples from before the recovery (far ones of
        the clock, rejected ones of the gate) never re-acquire after it.
        """
        self._reinit(tf, lam_u, om)
        self._clear_runs()
        self.n_recoveries += 1
        self.events.append((tf, "recovery", reason))
        _log.warning("controller recovery at t = %.6g s: %s", tf, reason)

    def _pending_reason(self) -> str:
        S = self.S
        if S[lay.PENDING] == lay.PENDING_RUNAWAY:
            return f"runaway (ω0 = {S[lay.PEND_W0]:.4g}, |λ| = {S[lay.PEND_TEN]:.4g})"
        if S[lay.PENDING] == lay.PENDING_REACQUIRE:
            return "re-acquired on the measurement (rejected samples agreed with one another)"
        if S[lay.PENDING] == lay.PENDING_CLOCK:
            return "re-acquired the clock (samples beyond max_time_gap agreed with one another)"
        return "non-finite state"

    def _anchor_here(
        self, t: float, lam_u: FloatArray, om: FloatArray, ten: float, w0: float, ps: ProgramState
    ) -> None:
        mu, dmu = initial_error(self._frame, lam_u, om, ps, ten, w0)
        self.S[lay.TA] = t
        put(self.S, lay.MUA, mu)
        put(self.S, lay.DMUA, dmu)
