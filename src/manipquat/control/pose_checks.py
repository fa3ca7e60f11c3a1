"""The checked path of PoseController.update: validation, screening, guards, limits, recoveries.

:class:`PoseChecks` is the part of :class:`~manipquat.control.pose.PoseController` that takes
every update the kernel fast path refuses (``kernels.pose_law.pose_update`` returns BAD_INPUT
or NONFINITE_STATE with the packed state untouched) or does not run (limits, the tolerant
mode). It validates the inputs, screens them against the prediction in the tolerant mode, and
applies the guards the orientation controller has, with the same names and defaults:

* ``max_time_gap`` (1 s): a clock step t − t_last above it is rejected with
  :class:`InvalidTimeError`, the state untouched; 3 samples in a row beyond it that agree with
  one another re-acquire the clock there (a recovery), as
  :class:`~manipquat.control.OrientationController` does;
* ``eps_runaway`` (1e5 rad/s²) and ``acc_runaway`` (:data:`ACC_RUNAWAY` m/s²): a law output
  above either is a runaway, not a command: ``recovery="reset"`` re-initializes and evaluates
  the law again (a command the measurements themselves ask for beyond the bound is scaled to
  it, flagged saturated), ``"off"`` raises :class:`InvalidValueError`, the state untouched;
* ``tensor_max`` (10): the real part t of the dual tensor T grows under rate noise as |λ| does
  (the real part of the pose law is the orientation law), checked by the kernel;
* the measured rates and position: |ω| <= OMEGA_MAX, |v| <= :data:`V_MAX`, |r| <=
  :data:`POS_MAX`, else :class:`InvalidValueError` (the tolerant mode holds such a sample on
  the prediction, as a non-finite one).
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import (
    InvalidTimeError,
    InvalidValueError,
    ManipQuatError,
    ShapeError,
)
from ..kernels import pose_layout as lay
from ..kernels.layout import BAD_INPUT, NONFINITE_STATE, OK, RECOVERY_DUE
from ..paper import pose as pp
from .engine import DT_MAX, OMEGA_MAX
from .gate import JUMP_REASONS, MeasurementGate, Reacquirer, count_rejected, refused
from .reference import CLOCK_REACQUIRE_AFTER
from .settings import _bound

__all__ = ["ACC_RUNAWAY", "POS_MAX", "V_MAX", "PoseChecks"]

#: Largest accepted |v| of a measured tool velocity [m/s] (as OMEGA_MAX for ω: far above any
#: manipulator; larger values are sensor faults or unit errors and would overflow the law).
V_MAX = 1e4
#: Largest accepted |r| of a measured tool position [m] (1000 km: beyond any workspace; the
#: inertial law rotates r × ω, which would lose all its digits).
POS_MAX = 1e6
#: Default of ``acc_runaway`` [m/s²]: the linear acceleration of the default ``eps_runaway``
#: (1e5 rad/s²) at a lever arm of 1 m, about 10⁴ g, far above what any arm follows.
ACC_RUNAWAY = 1e5

_log = logging.getLogger("manipquat.control.pose")

_RECLOCK = "re-acquired the clock (samples beyond max_time_gap agreed with one another)"
_REGATE = "re-acquired the measurement (rejected samples agreed with one another)"


def _norm(x: Any) -> float:
    """|x| of a (3,) array without overflow to inf (math.hypot)."""
    return math.hypot(*x.tolist())


class PoseChecks:
    """The checked update path and the guards of the pose controller (a mixin, module docs)."""

    S: FloatArray
    P: FloatArray
    _frame: str
    _on_bad: str
    _gate: MeasurementGate
    _max_pos_jump: float
    _limits: tuple[float | None, ...]
    _recovery: str
    #: the far samples (beyond max_time_gap) in a row, and the last update they follow
    _clock_run: list[float]
    _clock_key: tuple[float, float]
    #: the tolerant mode's run of rejected samples that agree with one another (re-acquisition)
    _reacq: Reacquirer
    n_saturated: int
    n_rejected: int
    consecutive_rejected: int
    events: Any

    if TYPE_CHECKING:  # provided by PoseController

        @property
        def initialized(self) -> bool:
            """Whether the controller was reset."""

        def program_state(self, t: float) -> Any:
            """The signed program state at t."""

        def _reinit(self, tf: float, lam_u: FloatArray, p: FloatArray, om: FloatArray,
                    vel: FloatArray) -> None: ...  # fmt: skip

        def _recover(self, tf: float, lam_u: FloatArray, p: FloatArray, om: FloatArray,
                     vel: FloatArray, reason: str) -> None: ...  # fmt: skip

        def _step(self, t: Any, h: Any, lam: Any, p: Any, om: Any, vel: Any, out: Any,
                  P: Any = None) -> int: ...  # fmt: skip

    # ------------------------------------------------------------------ the settings

    def _set_guards(self, tensor_max: Any, max_time_gap: Any, eps_runaway: Any,
                    acc_runaway: Any) -> None:  # fmt: skip
        """Validate the guards (a number above its lower bound; inf disables) and write P."""
        P = self.P
        P[lay.P_TEN_MAX] = _bound(tensor_max, "tensor_max", 1.0)
        P[lay.P_TIME_GAP] = _bound(max_time_gap, "max_time_gap [s]", 0.0)
        P[lay.P_EPS_RUNAWAY] = _bound(eps_runaway, "eps_runaway [rad/s²]", 0.0)
        P[lay.P_ACC_RUNAWAY] = _bound(acc_runaway, "acc_runaway [m/s²]", 0.0)
        P[lay.P_OMEGA_MAX], P[lay.P_V_MAX], P[lay.P_POS_MAX] = OMEGA_MAX, V_MAX, POS_MAX
        self._clock_run, self._clock_key = [], (math.nan, math.nan)
        self._reacq = Reacquirer()

    @property
    def tensor_max(self) -> float:
        """Runaway threshold on the real part t of T from above."""
        return float(self.P[lay.P_TEN_MAX])

    @property
    def max_time_gap(self) -> float:
        """The largest step t − t_last the clock may take in one update [s]."""
        return float(self.P[lay.P_TIME_GAP])

    @property
    def eps_runaway(self) -> float:
        """|ε| above which a law output is a runaway [rad/s²]."""
        return float(self.P[lay.P_EPS_RUNAWAY])

    @property
    def acc_runaway(self) -> float:
        """|a| above which a law output is a runaway [m/s²]."""
        return float(self.P[lay.P_ACC_RUNAWAY])

    # ------------------------------------------------------------------ the inputs

    def _checked(self, lam: Any, pos: Any, om: Any, vel: Any) -> tuple[FloatArray, ...]:
        """(unit λ⁺, r, ω, v) validated, or our error naming the value and its range."""
        la = v.quat_exact(lam, "lam")
        o, p, w = (
            v.vec3_exact(om, "omega_body"),
            v.vec3_exact(pos, "pos"),
            v.vec3_exact(vel, "v_body"),
        )
        for x, name, bound, unit in ((o, "omega_body: |ω|", OMEGA_MAX, "rad/s"),
                                     (w, "v_body: |v|", V_MAX, "m/s"),
                                     (p, "pos: |r|", POS_MAX, "m")):  # fmt: skip
            n = _norm(x)
            if not n <= bound:
                raise InvalidValueError(f"{name} = {n:.6g} {unit} is outside the valid range "
                                        f"[0, {bound:g}] {unit}")  # fmt: skip
        return la / math.sqrt(float(la @ la)), p, o, w

    @staticmethod
    def _arrays(lam: Any, pos: Any, om: Any, vel: Any) -> list[FloatArray]:
        """The four inputs as float arrays of their shapes (values unchecked: screened)."""
        arrs = []
        for x, n, name in ((lam, 4, "lam"), (pos, 3, "pos"), (om, 3, "omega_body"),
                           (vel, 3, "v_body")):  # fmt: skip
            a = v._to_float_array(x, name)
            if a.shape != (n,):
                raise ShapeError(name, f"shape ({n},)", a.shape)
            arrs.append(a)
        return arrs

    def _problem(self, arrs: list[FloatArray], pr: FloatArray | None) -> str:
        """Why the tolerant mode rejects a sample ('' if it takes it); ``pr`` the prediction.

        An invalid sample (non-finite, out of range) is named before a jump, so that only a
        valid sample counts towards re-acquiring (:class:`~manipquat.control.gate.Reacquirer`).
        """
        ok, _, reason = self._gate.check(arrs[0], arrs[2], None if pr is None else pr[:4],
                                         None if pr is None else pr[7:10])  # fmt: skip
        if not ok and reason not in JUMP_REASONS:
            return reason  # a non-finite or zero quaternion, a non-finite rate
        if not (np.isfinite(arrs[1]).all() and np.isfinite(arrs[3]).all()):
            return "non-finite position or velocity"
        if not (_norm(arrs[2]) <= OMEGA_MAX and _norm(arrs[3]) <= V_MAX
                and _norm(arrs[1]) <= POS_MAX):  # fmt: skip
            return "rate, velocity or position out of range"
        if not ok:
            return reason  # an attitude or rate jump of a valid sample
        if pr is not None and not _norm(arrs[1] - pr[4:7]) <= self._max_pos_jump:
            return "position jump"
        return ""

    def _screen(self, tf: float, arrs: list[FloatArray]) -> tuple[tuple[Any, ...], bool]:
        """Tolerant mode: (the sample or the prediction in its place, re-acquired?).

        A rejected sample is replaced by the prediction (counted); (the sample, True) when the
        gate re-acquires on it (a recovery at this update). As the orientation controller's
        gate: ``gate.reacquire_after`` valid rejected samples in a row that agree with one
        another (attitude, rate, and position within ``max_position_jump``) re-acquire; with
        ``recovery="off"`` that raises instead.
        """
        S = self.S
        have = S[lay.HOLD] > 0.0
        pr = S[lay.PRED : lay.PRED + 13]
        reason = self._problem(arrs, pr if have else None)
        if not reason:
            self.consecutive_rejected = 0
            self._reacq.clear()
            S[lay.REJECTED] = 0.0
            return tuple(arrs), False
        if not have:
            raise InvalidValueError(f"measurement rejected ({reason}) and no prediction yet")
        gate, off = self._gate, self._recovery == "off"
        if self._reacq.observe(gate, arrs[0], arrs[2], reason, keep=off, pos=arrs[1],
                               max_pos_jump=self._max_pos_jump):  # fmt: skip
            if off:  # it never re-initializes itself: the drifted prediction is an error
                raise refused(self._reacq.run, tf, reason, gate, "reset")
            n = self.consecutive_rejected
            self.consecutive_rejected = 0
            self.events.append((tf, "reacquired", f"after {n} rejected samples ({reason})"))
            _log.warning("pose measurement gate re-acquired at t = %.6g s after %d rejected "
                         "samples (%s)", tf, n, reason)  # fmt: skip
            S[lay.REJECTED] = 0.0
            return tuple(arrs), True
        count_rejected(self, tf, reason, gate)
        S[lay.REJECTED] = 1.0
        return (pr[:4].copy(), pr[4:7].copy(), pr[7:10].copy(), pr[10:13].copy()), False

    def _clock_jump(self, tf: float, valid: bool) -> bool:
        """False for a clock step within max_time_gap; True when a far sample re-acquires it.

        A far sample (t − t_last above max_time_gap after an update) raises InvalidTimeError
        unless it is the CLOCK_REACQUIRE_AFTER-th of a run of valid far samples since the last
        accepted update, each later than the one before by at most max_time_gap. With
        ``recovery="off"`` (the controller never re-initializes itself) every one raises.
        """
        S = self.S
        tl, gap = float(S[lay.T_LAST]), float(self.P[lay.P_TIME_GAP])
        if S[lay.SIGN] == 0.0 or S[lay.HOLD] == 0.0 or not tf - tl > gap:
            return False
        off = self._recovery == "off"
        if not off:
            key = (tl, float(S[lay.T_STATE]))
            run = self._clock_run if self._clock_key == key else []
            if not (run and 0.0 < tf - run[-1] <= gap):
                run = []
            self._clock_key, self._clock_run = key, run + [tf] if valid else []
            if len(self._clock_run) >= CLOCK_REACQUIRE_AFTER:
                self._clock_run = []
                return True
        raise InvalidTimeError(
            f"t: the clock stepped {tf - tl:.6g} s in one update (t = {tf} after the previous "
            f"sample at {tl}), more than max_time_gap = {gap:g} s: the sample is rejected and "
            "the state kept ("
            + ("recovery='off' does not re-acquire the clock: call reset" if off else
               f"{CLOCK_REACQUIRE_AFTER} samples in a row on the new clock re-acquire it; or "
               "call reset") + ")"
        )  # fmt: skip

    def _runaway(self, out: FloatArray) -> str:
        """Why the law's output ``out`` is no command ('' if it is one): above a runaway bound."""
        P = self.P
        ne, na = _norm(out[:3]), _norm(out[3:6])
        if ne > P[lay.P_EPS_RUNAWAY]:
            return (f"a runaway command |ε| = {ne:.4g} rad/s² > eps_runaway = "
                    f"{P[lay.P_EPS_RUNAWAY]:g}")  # fmt: skip
        if na > P[lay.P_ACC_RUNAWAY]:
            return (f"a runaway command |a| = {na:.4g} m/s² > acc_runaway = "
                    f"{P[lay.P_ACC_RUNAWAY]:g}")  # fmt: skip
        return ""

    # ------------------------------------------------------------------ the update

    def _update_checked(self, t: Any, lam: Any, pos: Any, omega_body: Any, v_body: Any,
                        dt: Any) -> FloatArray:  # fmt: skip
        """:meth:`update` with every input checked, the screening, guards, limits, recoveries."""
        tf = v.time(t, "t")
        h = v.positive_time(dt, "dt")
        if h > DT_MAX:
            raise InvalidTimeError(f"dt: {h:.6g} s is outside the valid range (0, {DT_MAX:g}] s")
        S = self.S
        if S[lay.SIGN] != 0.0 and not tf >= S[lay.T_LAST] - 1e-9 * max(1.0, abs(S[lay.T_LAST])):
            raise InvalidTimeError(f"t: {tf} s is before the last update at {S[lay.T_LAST]} s")
        snap = S.copy()  # what a call that raises leaves
        hold = self._on_bad == "hold"
        if hold:  # only valid samples count towards re-acquiring the clock
            arrs = self._arrays(lam, pos, omega_body, v_body)
            clock = self._clock_jump(tf, not self._problem(arrs, None))
            reacquired = False
            if self.initialized and not clock:
                screened, reacquired = self._screen(tf, arrs)
                arrs = list(screened)
            lam_u, p, om, vel = self._checked(*arrs)
        else:
            lam_u, p, om, vel = self._checked(lam, pos, omega_body, v_body)
            clock, reacquired = self._clock_jump(tf, True), False
        S[lay.RECOVERED] = 0.0  # the flag is this update's (the kernel path clears it too)
        if S[lay.SIGN] == 0.0:
            self._reinit(tf, lam_u, p, om, vel)
        if clock:
            self.consecutive_rejected = 0
            self._recover(tf, lam_u, p, om, vel, _RECLOCK)
        elif reacquired:
            self._recover(tf, lam_u, p, om, vel, _REGATE)
        elif S[lay.PENDING] != 0.0:
            self._recover(tf, lam_u, p, om, vel,
                          f"runaway (ω0 = {S[lay.W0]:.4g}, t = {S[lay.TEN]:.4g})")  # fmt: skip
        states_t = S[lay.TEN : lay.TEN + 4].copy()
        rejected, recovered = S[lay.REJECTED], S[lay.RECOVERED]
        out = np.zeros(6)
        code = self._step(tf, h, lam_u, p, om, vel, out)
        bad = self._runaway(out) if code == BAD_INPUT else ""
        if code == NONFINITE_STATE or (bad and not recovered):
            if self._recovery == "off":
                S[:] = snap
                what = bad or "a non-finite command or state"
                raise InvalidValueError(
                    f"pose controller: the law gave {what} at t = {tf}; no "
                    "arm follows it (recovery='off'; the state is kept)"
                )
            self._recover(tf, lam_u, p, om, vel, bad or "non-finite state")
            states_t, recovered = S[lay.TEN : lay.TEN + 4].copy(), 1.0
            code = self._step(tf, h, lam_u, p, om, vel, out)
            bad = self._runaway(out) if code == BAD_INPUT else ""
        lifted = bool(bad)
        if lifted:  # after a recovery: the measurements themselves ask for it (scaled below)
            P = self.P.copy()
            P[lay.P_EPS_RUNAWAY] = P[lay.P_ACC_RUNAWAY] = math.inf
            code = self._step(tf, h, lam_u, p, om, vel, out, P)
        if code not in (OK, RECOVERY_DUE):
            S[:] = snap
            raise ManipQuatError(f"pose controller: update failed at t = {tf} (code {code})")
        S[lay.REJECTED], S[lay.RECOVERED] = rejected, recovered
        saturated = self._saturate(out, lifted)
        if saturated or rejected:
            S[lay.REANCHOR] = 1.0
        elif S[lay.REANCHOR] != 0.0:  # the first clean update after a saturated/held stretch
            m, dm = pp.pose_error(self._frame, self.program_state(tf), lam_u, p, om, vel,
                                  states_t[:2], states_t[2:])  # fmt: skip
            S[lay.TA] = tf
            S[lay.ERRA : lay.ERRA + 8], S[lay.DERRA : lay.DERRA + 8] = m, dm
            S[lay.REANCHOR] = 0.0
        return out

    def _saturate(self, out: FloatArray, runaway: bool = False) -> bool:
        """Scale each part of ``out`` to its limit (and to the runaway bounds); flag it."""
        P = self.P
        sat = False
        bounds = [self._limits]
        if runaway:
            bounds.append((P[lay.P_EPS_RUNAWAY], P[lay.P_ACC_RUNAWAY]))
        for limits in bounds:
            for i, lim in enumerate(limits):
                if lim is None:
                    continue
                part = out[3 * i : 3 * i + 3]
                n = _norm(part)
                if n > lim:
                    # 1 − 2⁻⁴⁸: the scaled norm never rounds above the limit
                    out[3 * i : 3 * i + 3] = part * (lim / n * (1.0 - 2.0**-48))
                    sat = True
        if sat:
            self.S[lay.SATURATED] = 1.0
            self.S[lay.CMD : lay.CMD + 6] = out
            self.n_saturated += 1
        return sat
