"""The readable reference path of OrientationController.update.

:class:`ReferencePath` is the part of :class:`~manipquat.control.OrientationController` written
in numpy on top of the paper layer: the law of :mod:`manipquat.paper.laws`, one classical RK4
step of the predicted closed loop over the hold (:meth:`ReferencePath._step`), and everything
the compiled kernel does not do: quaternion gains (2.6)/(2.7), the strapdown algorithms
(3.1)–(3.6), saturation at ``eps_limit``, the measurement gate of the tolerant mode, and the
recoveries and re-anchoring an update triggers (:mod:`manipquat.control.lifecycle`). It reads
and writes the packed state S (:mod:`manipquat.kernels.controller_layout`) like the kernel
does; tests keep the two equal to 1e-12.

The hold: the law is evaluated at the sample (t, λ⁺, ω) and gives ε; the states then advance
over [t, t + dt] with the closed loop as the controller predicts it: the program at the stage
times and the body moving under the held ε (zero-order hold), 2λ⁺' = λ⁺∘ω_X (or ω_ξ∘λ⁺),
ω' = ε. In a sampled loop the next measurement replaces the predicted λ⁺ and ω (measured mode),
or only ω (strapdown mode).
"""

from __future__ import annotations

import logging
import math
from typing import Any, Literal

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import (
    BadMeasurementError,
    InvalidQuaternionError,
    InvalidTimeError,
    InvalidValueError,
    ManipQuatError,
    ShapeError,
)
from ..frames import Command
from ..kernels import controller_layout as lay
from ..paper.laws import LawOutput
from .engine import DT_MAX
from .gate import count_rejected, refused
from .lifecycle import Lifecycle, _check_omega_bound
from .state import put

__all__ = ["CLOCK_REACQUIRE_AFTER", "ReferencePath"]

#: samples in a row beyond max_time_gap, agreeing with one another, that re-acquire the clock
CLOCK_REACQUIRE_AFTER = 3

_log = logging.getLogger("manipquat.control.controller")

Frame = Literal["body", "inertial"]


def _shaped(x: Any, shape: tuple[int, ...], name: str, exc: type[ManipQuatError]) -> FloatArray:
    """Float64 array of exactly ``shape`` (values may be non-finite: the gate screens them)."""
    a = v._to_float_array(x, name)
    if a.shape != shape:
        if exc is ShapeError:
            raise ShapeError(name, f"shape {shape}", a.shape)
        raise exc(f"{name}: expected shape {shape}, got {a.shape}")
    return a


def error_of(frame: Frame, lam_full: FloatArray, lam_prog: FloatArray) -> FloatArray:
    """μ = λ∘λ̄° (body law) or μ* = λ̄°∘λ (inertial law) for the full λ and the signed λ°."""
    if frame == "body":
        return quat._mul1(lam_full, quat._conj(lam_prog))
    return quat._mul1(quat._conj(lam_prog), lam_full)


class ReferencePath(Lifecycle):
    """The numpy update path, the measurement gate's screening and the RK4 hold (a mixin)."""

    P: FloatArray

    # ------------------------------------------------------------------ the update

    def _update_reference(self, t: Any, lam: Any, omega: Any, dt: Any) -> Command:
        """The readable reference implementation of :meth:`update` (same contract).

        numpy floating-point warnings are silenced: every result is checked for
        finiteness and a failure raises (or recovers). A failing first call (the
        one that resets) restores the controller as it was before the call.
        """
        S = self.S
        first = S[lay.SIGN] == 0.0 or S[lay.NO_OMEGA] != 0.0
        snap = (dict(self.__dict__), S.copy(), self.P.copy()) if first else None
        try:
            with np.errstate(all="ignore"):
                return self._update_reference_impl(t, lam, omega, dt)
        except Exception:
            if snap is not None:
                self.__dict__.clear()
                self.__dict__.update(snap[0])
                self.S[:] = snap[1]
                self.P[:] = snap[2]
            raise

    def _update_reference_impl(self, t: Any, lam: Any, omega: Any, dt: Any) -> Command:
        S = self.S
        tf = v.time(t, "t")
        dtf = v.positive_time(dt, "dt")
        if dtf > DT_MAX:
            raise InvalidTimeError(
                f"dt: {dtf:.6g} s is outside the valid range (0, {DT_MAX:g}] s for one update"
            )
        hold = self._on_bad == "hold"
        if hold:
            om = _shaped(omega, (3,), "omega", ShapeError)
            lam_in = None if lam is None else _shaped(lam, (4,), "lam", InvalidQuaternionError)
        else:
            om = v.vec3_exact(omega, "omega")
            _check_omega_bound(om)
        initialized = S[lay.SIGN] != 0.0
        measured = self._mode == "measured"
        if not measured:
            if lam is not None and not initialized:
                lam_u = quat.normalize(v.quat_exact(lam, "lam"))
            elif not initialized:
                raise ManipQuatError(
                    "controller (strapdown): call reset(t0, lam0) first, "
                    "or pass lam on the first update"
                )
            else:
                if lam is not None:
                    v.quat_exact(lam, "lam")  # validated, then ignored (λ⁺ is integrated)
                lam_u = S[lay.LAM : lay.LAM + 4].copy()
        else:
            if lam is None:
                raise InvalidValueError("lam: a measured orientation is required in measured mode")
            if hold:
                lam_u = lam_in  # type: ignore[assignment]  # screened below
            else:
                lam_a = v.quat_exact(lam, "lam")
                lam_u = lam_a / math.sqrt(float(lam_a @ lam_a))
        t_last = float(S[lay.T_LAST])
        if tf < t_last - 1e-9 * max(1.0, abs(t_last)):
            raise InvalidTimeError(
                f"t: time went backwards: t = {tf} after the previous sample at {t_last}"
            )
        clock_jump = False
        if initialized and S[lay.HOLD] != 0.0 and tf - t_last > self._max_time_gap:
            # (the first update after a reset may come at any later time)
            if self._recovery == "off":  # it never re-initializes itself: no run is counted
                why = "recovery='off' does not re-acquire the clock: call reset(t, lam)"
                raise InvalidTimeError(self._far(tf, t_last, why))
            countable, valid = True, None
            if hold:  # only valid samples count towards re-acquiring the clock
                countable, valid, _ = self._gate.check(lam_u if measured else None, om, None, None)
                if not countable:
                    self._clock_run = []
            if countable and self._clock_agrees(tf):
                clock_jump = True
                if valid is not None:
                    lam_u = valid
            else:
                why = f"{CLOCK_REACQUIRE_AFTER} samples in a row on the new clock re-acquire it"
                raise InvalidTimeError(self._far(tf, t_last, why + "; or call reset(t, lam)"))
        rejected = False
        if hold and not clock_jump:
            lam_u, om, rejected = self._screen(tf, lam_u, om)
            _check_omega_bound(om)
        elif hold:
            _check_omega_bound(om)
        if not initialized:
            self.reset(tf, lam_u, om)
        elif S[lay.NO_OMEGA] != 0.0 and abs(tf - S[lay.T0]) <= 1e-12:
            # reset(t0, lam) had no ω: re-anchor (and re-choose the sign) with this ω
            self.reset(tf, lam_u if measured else S[lay.LAM : lay.LAM + 4].copy(), om)
        S[lay.NO_OMEGA] = 0.0
        if measured and float(lam_u @ S[lay.LAM : lay.LAM + 4]) < 0.0:
            lam_u = -lam_u  # keep λ⁺ sign-continuous
        recovered = False
        if clock_jump:  # re-anchor on the new clock (a recovery at this update)
            self.consecutive_rejected = 0
            S[lay.PENDING] = lay.PENDING_CLOCK
        if S[lay.PENDING] != lay.PENDING_NONE:
            self._recover(tf, lam_u, om, self._pending_reason())
            recovered = True
        quat_form = self._state_form == "quaternion"
        if quat_form:  # (3.4): the state is λ = |λ| λ⁺ itself
            lam_u = S[lay.LAM : lay.LAM + 4].copy()
        ps = self.program_state(tf)
        ten, w0 = float(S[lay.TEN]), float(S[lay.W0])
        out = self._law(ps, lam_u, om, ten, w0, self._k, self._l)
        saturated = False
        bad = self._runaway_output(out)
        if bad and not recovered:
            if self._recovery == "off":
                raise InvalidValueError(
                    f"law gave {bad} at t = {tf} (|λ| = {ten}, ω0 = {w0}); no arm follows it"
                )
            self._recover(tf, lam_u, om, bad)
            recovered = True
            ps = self.program_state(tf)
            ten, w0 = 1.0, 0.0
            if quat_form:
                lam_u = S[lay.LAM : lay.LAM + 4].copy()
            out = self._law(ps, lam_u, om, ten, w0, self._k, self._l)
            bad = self._runaway_output(out)
        if bad:  # after a recovery: the measurements themselves ask for it
            if not (np.isfinite(out.eps).all() and math.isfinite(out.omega0_rate)):
                raise InvalidValueError(
                    f"law gave {bad} at t = {tf} (|λ| = {ten}, ω0 = {w0}); no arm follows it"
                )
            n = math.hypot(*out.eps.tolist())  # bounded, direction kept, flagged
            out = out._replace(eps=out.eps * (self._eps_runaway / n * (1.0 - 2.0**-48)))
            saturated = True
        if self._eps_limit is not None:
            n = math.sqrt(float(out.eps @ out.eps))
            if n > self._eps_limit:
                # 1 − 2⁻⁴⁸: the scaled norm never rounds above the limit
                out = out._replace(eps=out.eps * (self._eps_limit / n * (1.0 - 2.0**-48)))
                saturated = True
        lam0 = ten * lam_u if quat_form else lam_u
        y = self._step(tf, dtf, lam0, om, ten, w0, out)
        lam_n = y[:4]
        ten_n = math.sqrt(float(lam_n @ lam_n)) if quat_form else float(y[7])
        w0_n = float(y[8])
        pending = lay.PENDING_NONE
        if not (np.isfinite(y).all() and ten_n > 0.0):
            if self._recovery == "off":
                raise InvalidValueError(
                    f"controller state became non-finite or |λ| <= 0 at t = {tf}"
                )
            # the hold ran into the finite-time blow-up: restart at the next sample
            pending = lay.PENDING_NONFINITE
            y = self._step(tf, dtf, lam_u, om, 1.0, 0.0, out._replace(omega0_rate=0.0))
            lam_n, ten_n, w0_n = y[:4], 1.0, 0.0
        elif self._recovery == "reset" and (
            w0_n < -self._omega0_limit or ten_n < self._tensor_min or ten_n > self._tensor_max
        ):
            pending = lay.PENDING_RUNAWAY
        lam_keep = lam_u if measured else lam_n / math.sqrt(float(lam_n @ lam_n))
        # the closed form's anchor, the flags and the inputs health / last / the gate read
        off = saturated or rejected
        if S[lay.REANCHOR] != 0.0 and not off and not recovered:
            self._anchor_here(tf, lam_u, om, ten, w0, ps)
        if saturated:
            self.n_saturated += 1
        put(S, lay.MU, error_of(self._frame, ten * lam_u, ps.lam))
        put(S, lay.EPS, out.eps)
        put(S, lay.OM, om)
        put(S, lay.LAM_T, lam_u)
        S[lay.TEN_T], S[lay.W0_T], S[lay.RATE] = ten, w0, out.omega0_rate
        lp = y[:4]
        put(S, lay.PRED, lp / math.sqrt(float(lp @ lp)))
        put(S, lay.PRED + 4, y[4:7])
        S[lay.PRED_OK] = 1.0
        S[lay.REANCHOR] = 1.0 if off else 0.0
        S[lay.SATURATED], S[lay.REJECTED] = float(saturated), float(rejected)
        S[lay.RECOVERED] = float(recovered)
        S[lay.MIN_TEN] = min(S[lay.MIN_TEN], ten)
        S[lay.T_LAST], S[lay.HOLD] = tf, dtf
        S[lay.T_STATE], S[lay.TEN], S[lay.W0] = tf + dtf, ten_n, w0_n
        put(S, lay.LAM, lam_keep)
        S[lay.PENDING] = pending
        if pending == lay.PENDING_RUNAWAY:  # as the kernel: the values the runaway test saw
            S[lay.PEND_W0], S[lay.PEND_TEN] = w0_n, ten_n
        return Command._new(out.eps, self._frame)

    def _far(self, tf: float, t_last: float, what_next: str) -> str:
        """The message for a sample beyond max_time_gap, ending with what to do next."""
        return (
            f"t: the clock stepped {tf - t_last:.6g} s in one update (t = {tf} after the "
            f"previous sample at {t_last}), more than max_time_gap = {self._max_time_gap:g} s: "
            f"the sample is rejected and the state kept ({what_next})"
        )

    def _clock_agrees(self, tf: float) -> bool:
        """Count a sample beyond max_time_gap; True when the clock is to be re-acquired.

        A run is the far samples since the last accepted update, each later than the one
        before by at most max_time_gap; a sample that does not extend the run starts a new
        one. The run's CLOCK_REACQUIRE_AFTER-th sample re-acquires (the run is cleared).
        """
        S = self.S
        key = (float(S[lay.T_LAST]), float(S[lay.T_STATE]))
        run = self._clock_run
        if not (run and self._clock_key == key and 0.0 < tf - run[-1] <= self._max_time_gap):
            run = []
        run.append(tf)
        self._clock_key = key
        if len(run) >= CLOCK_REACQUIRE_AFTER:
            self._clock_run = []
            return True
        self._clock_run = run
        return False

    def _runaway_output(self, out: LawOutput) -> str:
        """Why the law's output is no command ('' if it is one): non-finite, or |ε| too large."""
        if not (np.isfinite(out.eps).all() and math.isfinite(out.omega0_rate)):
            return "a non-finite command"
        n = math.hypot(*out.eps.tolist())  # no overflow to inf for |ε| ~ 1e300
        if n > self._eps_runaway:
            return f"a runaway command |ε| = {n:.4g} rad/s² > eps_runaway = {self._eps_runaway:g}"
        return ""

    def _prediction(self) -> tuple[FloatArray | None, FloatArray | None]:
        """The gate's anchor: the predicted unit λ⁺ and ω at the end of the last update's hold.

        The reference path stores it; after a kernel update it is computed here from that
        update's inputs, with the same RK4 step (:meth:`_step`).
        """
        S = self.S
        if S[lay.HOLD] == 0.0:
            return None, None
        if S[lay.PRED_OK] == 0.0:
            lam_t = S[lay.LAM_T : lay.LAM_T + 4].copy()
            ten, w0 = float(S[lay.TEN_T]), float(S[lay.W0_T])
            out = LawOutput(S[lay.EPS : lay.EPS + 3].copy(), float(S[lay.RATE]), 0.5 * w0 * ten)
            lam0 = ten * lam_t if self._state_form == "quaternion" else lam_t
            with np.errstate(all="ignore"):
                y = self._step(float(S[lay.T_LAST]), float(S[lay.HOLD]), lam0,
                               S[lay.OM : lay.OM + 3].copy(), ten, w0, out)  # fmt: skip
            lp = y[:4]
            put(S, lay.PRED, lp / math.sqrt(float(lp @ lp)))
            put(S, lay.PRED + 4, y[4:7])
            S[lay.PRED_OK] = 1.0
        return S[lay.PRED : lay.PRED + 4].copy(), S[lay.PRED + 4 : lay.PRED + 7].copy()

    def _screen(
        self, tf: float, lam: FloatArray | None, om: FloatArray
    ) -> tuple[FloatArray, FloatArray, bool]:
        """Tolerant mode: screen (λ⁺, ω) against the prediction of the last step."""
        lam_pred, om_pred = self._prediction()
        gate = self._gate
        ok, lam_ok, reason = gate.check(
            lam if self._mode == "measured" else None, om, lam_pred, om_pred
        )
        if ok:
            self.consecutive_rejected = 0
            self._reacq.clear()
            return (lam_ok if lam_ok is not None else lam), om, False  # type: ignore[return-value]
        off = self._recovery == "off"
        if (
            lam_pred is not None
            and om_pred is not None
            and self._reacq.observe(
                gate, lam if self._mode == "measured" else None, om, reason, keep=off
            )
        ):
            if off:  # it never re-initializes itself: the drifted prediction is an error
                raise refused(self._reacq.run, tf, reason, gate)
            # the prediction has drifted from a measurement stream that agrees with itself:
            # re-anchor on it (a recovery at this update, module docs of control.gate)
            n = self.consecutive_rejected
            self.consecutive_rejected = 0
            self.S[lay.PENDING] = lay.PENDING_REACQUIRE
            self.events.append((tf, "reacquired", f"after {n} rejected samples ({reason})"))
            _log.warning("measurement gate re-acquired at t = %.6g s after %d rejected samples "
                         "(%s)", tf, n, reason)  # fmt: skip
            if lam is None or self._mode != "measured":  # strapdown: λ⁺ is the integrated one
                return lam, om, False  # type: ignore[return-value]
            return lam / math.sqrt(float(lam @ lam)), om, False
        if lam_pred is None or om_pred is None:
            raise BadMeasurementError(
                f"measurement at t = {tf} rejected ({reason}) and there is no good state to "
                "hold yet: the first sample must be valid",
                1,
                gate.max_consecutive,
            )
        count_rejected(self, tf, reason, gate)
        if self.consecutive_rejected == 1:
            _log.info("measurement rejected at t = %.6g s: %s (holding)", tf, reason)
        return lam_pred, np.array(om_pred), True

    # ------------------------------------------------------------------ the hold (RK4)

    def _rhs(self, t: float, y: FloatArray, eps_hold: FloatArray) -> FloatArray:
        """Predicted closed loop during one hold: y = (λ, ω, |λ|, ω0)."""
        lam = y[:4]
        om = y[4:7]
        w0 = float(y[8])
        n = math.sqrt(float(lam @ lam))
        if self._state_form == "quaternion":
            ten = n
            wq = np.empty(4)
            wq[0] = w0
            wq[1:] = om
            dlam = 0.5 * quat._mul(lam, wq)  # (3.4)
        else:
            ten = float(y[7])
            wq = quat._pure(om)
            dlam = 0.5 * (quat._mul(lam, wq) if self._frame == "body" else quat._mul(wq, lam))
        ps = self.program_state(t)
        out = self._law(ps, lam / n, om, ten, w0, self._k, self._l)
        dy = np.empty(9)
        dy[:4] = dlam
        dy[4:7] = eps_hold
        dy[7] = 0.5 * w0 * ten
        dy[8] = out.omega0_rate
        return dy

    def _step(
        self,
        t: float,
        dt: float,
        lam0: FloatArray,
        om: FloatArray,
        ten: float,
        w0: float,
        out: LawOutput,
    ) -> FloatArray:
        """One RK4 step of y = (λ, ω, |λ|, ω0) over [t, t + dt] under the held ε = out.eps.

        ``lam0`` is the unit λ⁺ (tensor states) or the full λ (quaternion state (3.4)); ``out``
        the law at t (its ω0' is the first stage's rate).
        """
        y0 = np.empty(9)
        y0[:4] = lam0
        y0[4:7] = om
        y0[7] = ten
        y0[8] = w0
        eps = out.eps
        k1 = np.empty(9)
        k1[:4] = (
            0.5 * quat._mul(lam0, np.concatenate(([w0], om)))
            if self._state_form == "quaternion"
            else 0.5
            * (
                quat._mul(lam0, quat._pure(om))
                if self._frame == "body"
                else quat._mul(quat._pure(om), lam0)
            )
        )
        k1[4:7] = eps
        k1[7] = 0.5 * w0 * ten
        k1[8] = out.omega0_rate
        h = dt
        k2 = self._rhs(t + 0.5 * h, y0 + 0.5 * h * k1, eps)
        k3 = self._rhs(t + 0.5 * h, y0 + 0.5 * h * k2, eps)
        k4 = self._rhs(t + h, y0 + h * k3, eps)
        return y0 + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
