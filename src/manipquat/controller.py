"""The stateful orientation controller: algorithms (3.1)–(3.3), (3.4)–(3.6) and (3.12).

:class:`OrientationController` is a thin wrapper around the pure laws of
:mod:`manipquat.laws`. It holds the controller's two scalar states, the tensor
|λ| and ω0 (|λ|(t0) = 1, ω0(t0) = 0), the sign chosen once for the program
quaternion, and, in strapdown mode, the unit orientation λ⁺ integrated from the
gyro by (3.1).

One call of :meth:`OrientationController.update` evaluates the law at the
sample (t, λ⁺, ω) and returns the commanded ε. It then advances the states
over [t, t + dt] with one classical Runge–Kutta (4th order) step of the
closed loop as the controller predicts it during the step: the program at the
stage times, and the body moving under the commanded ε held constant
(zero-order hold), 2λ⁺' = λ⁺∘ω_X (or ω_ξ∘λ⁺), ω' = ε. In a real sampled loop
the next measurement then replaces the predicted λ⁺ and ω (measured mode), or
only ω (strapdown mode).

Sign of the program (EQUATIONS.md §5): λ° and −λ° are the same attitude, but
the error μ0 = λ⁺∘λ̄° and −μ0 lead to different motions of |λ|. At reset the
controller picks the sign s once and keeps it. Rule ``"predicted"`` (default)
evaluates min_t |μ(t)| of the closed-form error response for both signs and
takes the larger (it reduces to scal μ0 >= 0 with zero initial rate error);
rule ``"scal"`` takes scal(μ0) >= 0. The measured λ⁺ is kept sign-continuous
(λ⁺_k · λ⁺_{k−1} >= 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from . import _validate as v
from . import quaternion as quat
from ._validate import FloatArray
from .exceptions import ConfigError, InvalidTimeError, InvalidValueError, ManipQuatError
from .laws import Gain, LawOutput, _body_frame, _inertial_frame
from .program import ProgramMotion, ProgramState
from .response import error_response, validate_gains

__all__ = ["ControllerState", "OrientationController", "choose_sign", "initial_error"]

Frame = Literal["body", "inertial"]


def initial_error(
    frame: Frame, lam: FloatArray, omega: FloatArray, ps: ProgramState
) -> tuple[FloatArray, FloatArray]:
    """The law's error quaternion and its rate at reset (|λ| = 1, ω0 = 0).

    Body law: μ0 = λ⁺∘λ̄°, μ0' = ½ λ⁺∘(ω_vX − ω°_Z)∘λ̄° (from (1.13)).
    Inertial law: μ*0 = λ̄°∘λ⁺, μ*0' = ½ λ̄°∘(ω_vξ − ω°_ξ)∘λ⁺ (from (1.15)).
    """
    if frame == "body":
        d = quat._pure(omega - ps.omega_body)
        mu0 = quat._mul(lam, quat._conj(ps.lam))
        dmu0 = 0.5 * quat._mul(quat._mul(lam, d), quat._conj(ps.lam))
    else:
        assert ps.omega_inertial is not None
        d = quat._pure(omega - ps.omega_inertial)
        mu0 = quat._mul(quat._conj(ps.lam), lam)
        dmu0 = 0.5 * quat._mul(quat._mul(quat._conj(ps.lam), d), lam)
    return mu0, dmu0


def choose_sign(
    frame: Frame,
    lam: FloatArray,
    omega: FloatArray | None,
    ps: ProgramState,
    k: Gain,
    l: Gain,
    rule: str = "predicted",
) -> int:
    """Sign s in {+1, −1} for the program quaternion (EQUATIONS.md §5); see module docs."""
    d = float(lam @ ps.lam)
    if rule == "scal" or omega is None:
        return 1 if d >= 0.0 else -1
    mu0, dmu0 = initial_error(frame, lam, omega, ps)
    kk, ll = (k, l)
    # Horizon: several slow time constants of x'' + (k/2)x' + (l/2)x = 0.
    ks = float(np.asarray(kk).ravel()[0])
    ls = float(np.asarray(ll).ravel()[0])
    wn = math.sqrt(max(ls, 1e-12) / 2.0)
    horizon = 10.0 / min(wn, max(ks / 4.0, 1e-6)) if ks > 0 else 10.0 / wn
    tt = np.linspace(0.0, min(horizon, 1e3), 801)
    side = "left" if frame == "body" else "right"
    best = (-1.0, 1)
    for s in (1, -1):
        r = error_response(s * mu0, s * dmu0, kk, ll, tt, side=side)
        m = float(np.min(r.tensor))
        if m > best[0] + 1e-12 or (abs(m - best[0]) <= 1e-12 and s * d >= 0.0):
            best = (m, s)
    return best[1]


@dataclass(frozen=True)
class ControllerState:
    """The controller's integrated state (a snapshot).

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


class OrientationController:
    """Chelnokov's orientation controller (kinematic problem: the output is ε).

    Args:
        program: the program motion (anything with ``at(t) -> ProgramState``).
        k, l: gains; positive scalars, or quaternions (4,) for the laws (2.6)/(2.7).
            The error's characteristic equation is s² + (k/2)s + l/2 = 0
            (see :func:`manipquat.response.gains_from_frequency`).
        frame: ``"body"`` (law (2.14), algorithm (3.1)–(3.3); ω and ε in the body
            frame X) or ``"inertial"`` (law (2.15), algorithm (3.12); ω and ε in ξ).
        mode: ``"measured"`` (λ⁺ and ω measured at each update: the paper's
            Variant 1/2) or ``"strapdown"`` (only the body gyro ω_vX is measured;
            λ⁺ is integrated by (3.1) inside the controller; body frame only).
        state: ``"tensor"`` (states |λ|, ω0: (3.2)) or ``"quaternion"``
            (state the non-normalized λ itself, 2λ' = λ∘(ω0 + ω_vX): algorithm
            (3.4)–(3.6); strapdown mode only).
        sign_rule: ``"predicted"`` or ``"scal"`` (module docs).

    Example:
        >>> ctrl = OrientationController(program, k=4.0, l=8.0)
        >>> eps = ctrl.update(t, lam_measured, omega_body_measured, dt)
    """

    def __init__(
        self,
        program: ProgramMotion,
        k: Any,
        l: Any,
        frame: Frame = "body",
        *,
        mode: Literal["measured", "strapdown"] = "measured",
        state: Literal["tensor", "quaternion"] = "tensor",
        sign_rule: Literal["predicted", "scal"] = "predicted",
    ) -> None:
        if not callable(getattr(program, "at", None)):
            raise TypeError(
                "program: expected an object with .at(t) -> ProgramState, got "
                f"{type(program).__name__}"
            )
        if frame not in ("body", "inertial"):
            raise ConfigError(f"frame: expected 'body' or 'inertial', got {frame!r}")
        if mode not in ("measured", "strapdown"):
            raise ConfigError(f"mode: expected 'measured' or 'strapdown', got {mode!r}")
        if state not in ("tensor", "quaternion"):
            raise ConfigError(f"state: expected 'tensor' or 'quaternion', got {state!r}")
        if sign_rule not in ("predicted", "scal"):
            raise ConfigError(f"sign_rule: expected 'predicted' or 'scal', got {sign_rule!r}")
        if mode == "strapdown" and frame != "body":
            raise ConfigError(
                "mode='strapdown' integrates (3.1) from a body gyro: use frame='body'"
            )
        if state == "quaternion" and mode != "strapdown":
            raise ConfigError(
                "state='quaternion' is algorithm (3.4)-(3.6), which integrates λ from the gyro: "
                "use mode='strapdown'"
            )
        self.program = program
        self.frame: Frame = frame
        self.mode = mode
        self.state_form = state
        self.sign_rule = sign_rule
        self.k, self.l = validate_gains(k, l, side="left" if frame == "body" else "right")
        self._law = _body_frame if frame == "body" else _inertial_frame
        self._state: ControllerState | None = None
        self._lam_full: FloatArray | None = None  # (3.4) state
        self._last: LawOutput | None = None
        self._t0 = math.nan
        self._mu0: FloatArray | None = None
        self._dmu0: FloatArray | None = None

    # ------------------------------------------------------------------ state

    @property
    def initialized(self) -> bool:
        """Whether :meth:`reset` has run (``update`` calls it on first use)."""
        return self._state is not None

    @property
    def state(self) -> ControllerState:
        """The current state snapshot (raises if the controller was never reset)."""
        if self._state is None:
            raise ManipQuatError("controller: call reset(t0, lam) or update(...) first")
        return self._state

    @property
    def tensor(self) -> float:
        """|λ|."""
        return self.state.tensor

    @property
    def omega0(self) -> float:
        """ω0 [1/s]."""
        return self.state.omega0

    @property
    def sign(self) -> int:
        """The program sign s chosen at reset."""
        return self.state.sign

    @property
    def last(self) -> LawOutput | None:
        """The law output of the last update."""
        return self._last

    @property
    def initial_error(self) -> tuple[FloatArray, FloatArray]:
        """(μ0, μ0') of the law's error quaternion at reset (μ* for the inertial law)."""
        if self._mu0 is None or self._dmu0 is None:
            raise ManipQuatError("controller: call reset(t0, lam) or update(...) first")
        return self._mu0.copy(), self._dmu0.copy()

    def program_state(self, t: float) -> ProgramState:
        """The program state at t with the chosen sign applied."""
        ps = self.program.at(t)
        if not isinstance(ps, ProgramState):
            raise TypeError(
                f"program.at(t) must return a manipquat.ProgramState, got {type(ps).__name__}"
            )
        if self._state is not None and self._state.sign < 0:
            return ps.negated()
        return ps

    def reset(self, t0: Any, lam: Any, omega: Any = None) -> None:
        """Start (or restart) at t0 with |λ| = 1, ω0 = 0 and choose the program sign once.

        Args:
            t0: start time [s].
            lam: orientation λ⁺(t0) (wxyz, normalized here).
            omega: angular velocity at t0 in the law's frame [rad/s] (optional; with
                it the "predicted" sign rule accounts for the initial rate error).
        """
        t0f = v.time(t0, "t0")
        lam_a = v.quat_exact(lam, "lam")
        lam_u = lam_a / math.sqrt(float(lam_a @ lam_a))
        om = None if omega is None else v.vec3_exact(omega, "omega")
        ps = self.program.at(t0f)
        if not isinstance(ps, ProgramState):
            raise TypeError(
                f"program.at(t) must return a manipquat.ProgramState, got {type(ps).__name__}"
            )
        s = choose_sign(self.frame, lam_u, om, ps, self.k, self.l, self.sign_rule)
        ps_s = ps if s > 0 else ps.negated()
        om0 = (
            om
            if om is not None
            else (ps_s.omega_body if self.frame == "body" else np.asarray(ps_s.omega_inertial))
        )
        self._mu0, self._dmu0 = initial_error(self.frame, lam_u, om0, ps_s)
        self._state = ControllerState(t=t0f, tensor=1.0, omega0=0.0, sign=s, lam=lam_u)
        self._lam_full = lam_u.copy() if self.state_form == "quaternion" else None
        self._t0 = t0f
        self._last = None

    # ---------------------------------------------------------------- update

    def update(self, t: Any, lam: Any, omega: Any, dt: Any) -> FloatArray:
        """Command ε at time t and advance the controller states to t + dt.

        Args:
            t: time of the sample [s]; must not go backwards.
            lam: measured orientation λ⁺ (wxyz), or ``None`` in strapdown mode.
            omega: measured angular velocity in the law's frame [rad/s], (3,).
            dt: time until the next update [s], > 0.

        Returns:
            ε, the commanded angular acceleration (3,) in the law's frame [rad/s²].

        Raises:
            InvalidTimeError, InvalidQuaternionError, ShapeError, InvalidValueError:
                the call is rejected and the state is left unchanged.
        """
        tf = v.time(t, "t")
        dtf = v.positive_time(dt, "dt")
        om = v.vec3_exact(omega, "omega")
        if self.mode == "strapdown":
            if lam is not None and self._state is None:
                lam_u = quat.normalize(v.quat_exact(lam, "lam"))
            elif self._state is None:
                raise ManipQuatError(
                    "controller (strapdown): call reset(t0, lam0) first, "
                    "or pass lam on the first update"
                )
            else:
                lam_u = self._state.lam
        else:
            if lam is None:
                raise InvalidValueError("lam: a measured orientation is required in measured mode")
            lam_a = v.quat_exact(lam, "lam")
            lam_u = lam_a / math.sqrt(float(lam_a @ lam_a))
        if self._state is None:
            self.reset(tf, lam_u, om)
        st = self.state
        if tf < st.t - 1e-9 * max(1.0, abs(st.t)):
            raise InvalidTimeError(f"t: time went backwards: t = {tf} after state time {st.t}")
        if self.mode == "measured" and float(lam_u @ st.lam) < 0.0:
            lam_u = -lam_u  # keep λ⁺ sign-continuous
        ps = self.program_state(tf)
        if self.state_form == "quaternion":
            assert self._lam_full is not None
            lf = self._lam_full
            ten = math.sqrt(float(lf @ lf))
            lam_u = lf / ten
        else:
            ten = st.tensor
        out = self._law(ps, lam_u, om, ten, st.omega0, self.k, self.l)
        if not (np.isfinite(out.eps).all() and math.isfinite(out.omega0_rate)):
            raise InvalidValueError(
                f"law gave a non-finite command at t = {tf} (|λ| = {ten}, ω0 = {st.omega0})"
            )
        y = self._step(tf, dtf, lam_u, om, ten, st.omega0, out)
        lam_n = y[:4]
        ten_n = math.sqrt(float(lam_n @ lam_n)) if self.state_form == "quaternion" else y[7]
        w0_n = float(y[8])
        if not (np.isfinite(y).all() and ten_n > 0.0):
            raise InvalidValueError(f"controller state became non-finite or |λ| <= 0 at t = {tf}")
        if self.state_form == "quaternion":
            self._lam_full = lam_n.copy()
            lam_keep = lam_n / ten_n
        elif self.mode == "strapdown":
            lam_keep = lam_n / math.sqrt(float(lam_n @ lam_n))
        else:
            lam_keep = lam_u
        self._state = ControllerState(
            t=tf + dtf, tensor=float(ten_n), omega0=w0_n, sign=st.sign, lam=lam_keep
        )
        self._last = out
        return np.array(out.eps)

    def _rhs(self, t: float, y: FloatArray, eps_hold: FloatArray) -> FloatArray:
        """Predicted closed loop during one hold: y = (λ, ω, |λ|, ω0)."""
        lam = y[:4]
        om = y[4:7]
        w0 = float(y[8])
        n = math.sqrt(float(lam @ lam))
        if self.state_form == "quaternion":
            ten = n
            wq = np.empty(4)
            wq[0] = w0
            wq[1:] = om
            dlam = 0.5 * quat._mul(lam, wq)  # (3.4)
        else:
            ten = float(y[7])
            wq = quat._pure(om)
            dlam = 0.5 * (quat._mul(lam, wq) if self.frame == "body" else quat._mul(wq, lam))
        ps = self.program_state(t)
        out = self._law(ps, lam / n, om, ten, w0, self.k, self.l)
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
        lam_u: FloatArray,
        om: FloatArray,
        ten: float,
        w0: float,
        out: LawOutput,
    ) -> FloatArray:
        y0 = np.empty(9)
        y0[:4] = self._lam_full if self.state_form == "quaternion" else lam_u
        y0[4:7] = om
        y0[7] = ten
        y0[8] = w0
        eps = out.eps
        k1 = np.empty(9)
        k1[:4] = (
            0.5 * quat._mul(y0[:4], np.concatenate(([w0], om)))
            if self.state_form == "quaternion"
            else 0.5
            * (
                quat._mul(lam_u, quat._pure(om))
                if self.frame == "body"
                else quat._mul(quat._pure(om), lam_u)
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

    # ------------------------------------------- interface used by simulate()

    #: Number of integrated controller states (|λ|, ω0) exposed to simulators.
    n_states = 2

    def initial_states(self) -> FloatArray:
        """The integrated states at reset: (|λ|, ω0) = (1, 0)."""
        return np.array([1.0, 0.0])

    def evaluate(
        self, t: float, lam: FloatArray, omega: FloatArray, states: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Pure law at (t, λ⁺, ω, (|λ|, ω0)): returns (ε, d/dt (|λ|, ω0)).

        Unchecked: for simulators that integrate the controller's states
        together with the plant (call :meth:`reset` first for the sign).
        """
        ten = float(states[0])
        w0 = float(states[1])
        out = self._law(self.program_state(t), lam, omega, ten, w0, self.k, self.l)
        return out.eps, np.array((0.5 * w0 * ten, out.omega0_rate))

    def current_states(self) -> FloatArray:
        """(|λ|, ω0) now."""
        st = self.state
        return np.array([st.tensor, st.omega0])

    def set_states(self, t: float, states: FloatArray, lam: FloatArray) -> None:
        """Overwrite the state (used by a simulator at the end of a continuous run)."""
        self._state = ControllerState(
            t=float(t),
            tensor=float(states[0]),
            omega0=float(states[1]),
            sign=self.sign,
            lam=np.array(lam, dtype=float),
        )

    def describe(self) -> dict[str, Any]:
        """JSON-able description of the law and its initial error (for SimResult.meta)."""
        mu0, dmu0 = self.initial_error

        def g(x: Gain) -> Any:
            return float(x) if isinstance(x, float) else np.asarray(x, dtype=float).tolist()

        return {
            "law": "chelnokov-" + self.frame,
            "k": g(self.k),
            "l": g(self.l),
            "sign": self.sign,
            "mu0": mu0.tolist(),
            "dmu0": dmu0.tolist(),
        }

    # ------------------------------------------------------------ prediction

    def predicted_error(self, t: Any) -> FloatArray:
        """Closed-form prediction of the law's error quaternion at time(s) t [s].

        μ(t) for the body law (2.2), μ*(t) for the inertial law (2.3), from the
        error at reset, shape (..., 4).
        """
        mu0, dmu0 = self.initial_error
        tt = v.finite_array(t, "t") - self._t0
        side = "left" if self.frame == "body" else "right"
        r = error_response(mu0, dmu0, self.k, self.l, np.atleast_1d(tt).ravel(), side=side)
        return r.mu.reshape(np.shape(tt) + (4,))
