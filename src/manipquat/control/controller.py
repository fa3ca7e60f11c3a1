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

Sign of the program (docs/equations.md §5): λ° and −λ° are the same attitude, but
the error μ0 = λ⁺∘λ̄° and −μ0 lead to different motions of |λ|. At reset the
controller picks the sign s once and keeps it. Rule ``"predicted"`` (default)
evaluates min_t |μ(t)| of the closed-form error response for both signs and
takes the larger (it reduces to scal μ0 >= 0 with zero initial rate error);
rule ``"scal"`` takes scal(μ0) >= 0. The measured λ⁺ is kept sign-continuous
(λ⁺_k · λ⁺_{k−1} >= 0).
"""

from __future__ import annotations

import importlib
import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import (
    BadMeasurementError,
    ConfigError,
    InvalidQuaternionError,
    InvalidTimeError,
    InvalidValueError,
    ManipQuatError,
    ShapeError,
)
from ..paper.laws import Gain, LawOutput, _body_frame, _inertial_frame
from ..paper.response import error_response, validate_gains
from ..programs.motions import ProgramMotion, ProgramState
from .engine import DT_MAX, OMEGA_MAX, CompiledController, FastController
from .gate import MeasurementGate

__all__ = [
    "ControllerHealth",
    "ControllerState",
    "OrientationController",
    "choose_sign",
    "initial_error",
]

_log = logging.getLogger(__name__)



def _check_omega_bound(om: FloatArray, name: str = "omega") -> None:
    a, b, c = om.tolist()
    n2 = a * a + b * b + c * c  # Python floats: overflows to inf without warnings
    if not n2 <= OMEGA_MAX * OMEGA_MAX:
        raise InvalidValueError(
            f"{name}: |ω| = {math.sqrt(n2):.6g} rad/s is outside the valid range "
            f"[0, {OMEGA_MAX:g}] rad/s (got {om.tolist()})"
        )


def _check_dt_bound(dtf: float) -> None:
    if dtf > DT_MAX:
        raise InvalidTimeError(
            f"dt: {dtf:.6g} s is outside the valid range (0, {DT_MAX:g}] s for one update"
        )


def _scalar_part(g: Gain) -> float:
    return float(g) if isinstance(g, float) else float(np.asarray(g).ravel()[0])


Frame = Literal["body", "inertial"]
_F64 = np.dtype(np.float64)
#: number types the fast paths take for t and dt as they are (others: the reference path)
_PLAIN_REAL = frozenset({float, int, np.float64})
_C1 = (8,)  # the strides of a contiguous float64 vector


def initial_error(
    frame: Frame,
    lam: FloatArray,
    omega: FloatArray,
    ps: ProgramState,
    tensor: float = 1.0,
    omega0: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """The law's error quaternion and its rate from the state (λ⁺, ω, |λ|, ω0).

    With λ = |λ|λ⁺ and the whole rate quaternion ω0 + δω_v:
    body law μ = λ∘λ̄°, μ' = ½ λ∘(ω0 + ω_vX − ω°_Z)∘λ̄° (1.13);
    inertial law μ* = λ̄°∘λ, μ*' = ½ λ̄°∘(ω0 + ω_vξ − ω°_ξ)∘λ (1.15).
    At reset |λ| = 1 and ω0 = 0.
    """
    lam_f = tensor * lam
    if frame == "body":
        d = quat._pure(omega - ps.omega_body)
        d[0] = omega0
        mu0 = quat._mul(lam_f, quat._conj(ps.lam))
        dmu0 = 0.5 * quat._mul(quat._mul(lam_f, d), quat._conj(ps.lam))
    else:
        if ps.omega_inertial is None:  # pragma: no cover - ProgramState fills it
            raise ManipQuatError("program state without omega_inertial")
        d = quat._pure(omega - ps.omega_inertial)
        d[0] = omega0
        mu0 = quat._mul(quat._conj(ps.lam), lam_f)
        dmu0 = 0.5 * quat._mul(quat._mul(quat._conj(ps.lam), d), lam_f)
    return mu0, dmu0


def _shaped(x: Any, shape: tuple[int, ...], name: str, exc: type[ManipQuatError]) -> FloatArray:
    """Float64 array of exactly ``shape`` (values may be non-finite: the gate screens them)."""
    a = v._to_float_array(x, name)
    if a.shape != shape:
        if exc is ShapeError:
            raise ShapeError(name, f"shape {shape}", a.shape)
        raise exc(f"{name}: expected shape {shape}, got {a.shape}")
    return a


def choose_sign(
    frame: Frame,
    lam: FloatArray,
    omega: FloatArray | None,
    ps: ProgramState,
    k: Gain,
    l: Gain,
    rule: str = "predicted",
) -> int:
    """Sign s in {+1, −1} for the program quaternion (docs/equations.md §5); see module docs."""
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


@dataclass(frozen=True)
class ControllerHealth:
    """What the controller knows about its own health (see ``docs/robustness.md``).

    Attributes:
        t: time of the last update [s].
        deviation: |μ(t) − μ_pred(t)|, the measured error quaternion (μ for the
            body law, μ* for the inertial law, with λ = |λ|λ⁺) against the closed
            form of (2.2)/(2.3) from the last anchor (reset, recovery, or the end of
            a saturated or held stretch). ≈ 0 while the designed linear error
            dynamics hold; alarm on it.
        tensor: |λ| now; min_tensor: its minimum since reset (docs/equations.md §4.2).
        omega0: ω0 [1/s].
        k_eff: effective damping gain ω0 + k/2 [1/s] (Remark 7; scalar part of k).
        l_eff: effective stiffness gain l/|λ| [1/s²] (Remark 7; scalar part of l).
        saturated: the last command was scaled down to ``eps_limit``.
        rejected: the last measurement was rejected (tolerant mode).
        n_saturated, n_rejected, n_recoveries: counts since reset.
        consecutive_rejected: rejections in a row now.
        linear: the designed linear error dynamics held over the last step (no
            saturation, no rejected sample, no recovery).
    """

    t: float
    deviation: float
    tensor: float
    min_tensor: float
    omega0: float
    k_eff: float
    l_eff: float
    saturated: bool
    rejected: bool
    n_saturated: int
    n_rejected: int
    n_recoveries: int
    consecutive_rejected: int
    linear: bool


class _Pulled:
    """An OrientationController attribute the compiled kernel holds while it runs (live).

    Reading or assigning it first pulls the kernel's bookkeeping back into Python
    (``OrientationController._pull``); the value lives in ``__dict__["_<name>_v"]``.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.key = "_" + name.lstrip("_") + "_v"

    def __get__(self, obj: Any, objtype: type | None = None) -> Any:
        if obj is None:
            return self
        obj._pull()
        return obj.__dict__[self.key]

    def __set__(self, obj: Any, value: Any) -> None:
        obj._pull()
        obj.__dict__[self.key] = value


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
        eps_limit: optional bound on |ε| [rad/s²]. A larger command is scaled down
            (direction kept, not clipped per component) and flagged; the error
            dynamics are then not the designed ones (``health.linear`` is False).
        on_bad_measurement: ``"raise"`` (default: an invalid measurement raises and
            leaves the state unchanged) or ``"hold"`` (tolerant: a non-finite sample, or
            one that jumps from the controller's own prediction by more than the
            ``gate`` bounds, is replaced by the prediction and counted; more than
            ``gate.max_consecutive`` in a row raise :class:`BadMeasurementError`).
            Wrong shapes and types always raise.
        gate: the :class:`~manipquat.sensors.MeasurementGate` of the tolerant mode.
        recovery: ``"reset"`` (default) or ``"off"``. When ω0 < −``omega0_limit``,
            |λ| < ``tensor_min`` or the law's output is non-finite (the −ω0²/2 runaway
            when the plant does not follow, docs/equations.md §4–5), the controller
            re-initializes |λ| = 1, ω0 = 0 and the program sign from the current
            error at the next update, which restores the linear error law from that
            instant, and counts it. ``"off"`` raises instead of producing a
            non-finite command.
        omega0_limit: runaway threshold [1/s]; default 10 (k/2 + √(l/2)).
        tensor_min: runaway threshold on |λ|, in (0, 1); default 1e-3.
        fast: use the plain-float kernel (:class:`manipquat.fastsim.FastController`)
            for :meth:`update` in the common case (scalar gains, measured mode,
            ``on_bad_measurement="raise"``, no ``eps_limit``, float64 array inputs);
            it gives the same numbers as the readable reference path to 1e-12
            (tested). ``fast=False`` always runs the reference path.
        backend: the fast path's engine: ``"auto"`` (default: compiled with numba
            when it is installed, ``pip install manipquat[fast]``, and the program is
            a PlaneEulerTurn or a ConstantOrientation; else plain floats),
            ``"numba"`` (numba required) or ``"python"`` (plain floats).

    Example:
        >>> ctrl = OrientationController(program, k=4.0, l=8.0)
        >>> eps = ctrl.update(t, lam_measured, omega_body_measured, dt)
    """

    _pending: str | None
    _hin: tuple[float, FloatArray, float, ProgramState] | None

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
        eps_limit: float | None = None,
        on_bad_measurement: Literal["raise", "hold"] = "raise",
        gate: MeasurementGate | None = None,
        recovery: Literal["reset", "off"] = "reset",
        omega0_limit: float | None = None,
        tensor_min: float = 1e-3,
        fast: bool = True,
        backend: Literal["auto", "numba", "python"] = "auto",
    ) -> None:
        v.program_and_frame(program, frame)
        if backend not in ("auto", "numba", "python"):
            raise ConfigError(f"backend: expected 'auto', 'numba' or 'python', got {backend!r}")
        self.__dict__["_live"] = False  # see _pull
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
        # plain-float kernel of update() (see `fast`); rebuilt whenever _state is set
        self._fast_allowed = bool(fast)
        self._compiled = False  # whether update() may use the compiled kernel (numba)
        if fast and backend != "python":
            try:
                importlib.import_module("manipquat.kernels.api")
                self._compiled = True
            except ImportError:
                if backend == "numba":
                    raise ConfigError(
                        "backend='numba' needs numba (pip install manipquat[fast])"
                    ) from None
        self._fk: Any = None
        self._fk_dirty = False
        self._fk_hin = None
        self._fk_last = None
        self._state = None
        self._lam_full: FloatArray | None = None  # (3.4) state
        self._last: LawOutput | None = None
        self._t0 = math.nan
        self._mu0: FloatArray | None = None
        self._dmu0: FloatArray | None = None
        self._reset_without_omega = False  # re-anchor with ω at the first update (see reset)
        # ---- robustness (issue 5); every check below is a float comparison when off
        self.eps_limit = (
            None if eps_limit is None else v.positive_float(eps_limit, "eps_limit [rad/s²]")
        )
        if on_bad_measurement not in ("raise", "hold"):
            raise ConfigError(
                f"on_bad_measurement: expected 'raise' or 'hold', got {on_bad_measurement!r}"
            )
        self.on_bad_measurement = on_bad_measurement
        if gate is not None and not isinstance(gate, MeasurementGate):
            raise ConfigError(
                f"gate: expected a MeasurementGate or None, got {type(gate).__name__}"
            )
        self.gate = gate if gate is not None else MeasurementGate()
        if recovery not in ("reset", "off"):
            raise ConfigError(f"recovery: expected 'reset' or 'off', got {recovery!r}")
        self.recovery = recovery
        ks, ls = _scalar_part(self.k), _scalar_part(self.l)
        self.omega0_limit = (
            10.0 * (0.5 * ks + math.sqrt(0.5 * ls))
            if omega0_limit is None
            else v.positive_float(omega0_limit, "omega0_limit [1/s]")
        )
        tmin = v.finite_float(tensor_min, "tensor_min", ConfigError)
        if not 0.0 < tmin < 1.0:
            raise ConfigError(f"tensor_min: expected a value in (0, 1), got {tmin}")
        self.tensor_min = tmin
        self._clear_monitor()

    # ------------------------------------------------------- fast-path plumbing

    #: settings the fast kernels copy when they are built: assigning one rebuilds them
    _KERNEL_CONFIG = frozenset(
        {"program", "frame", "mode", "state_form", "k", "l", "eps_limit",
         "on_bad_measurement", "recovery", "omega0_limit", "tensor_min"}
    )  # fmt: skip

    #: settings that choose the algorithm itself: fixed when the controller is built
    _FIXED = frozenset({"frame", "mode", "state_form"})

    def __setattr__(self, name: str, value: Any) -> None:
        if name in OrientationController._FIXED and name in self.__dict__:
            raise ConfigError(
                f"{name} is fixed when an OrientationController is built (it selects the law, "
                "the side of the gains and the meaning of the measurements): build a new one"
            )
        if name in OrientationController._KERNEL_CONFIG and self.__dict__.get("_fk") is not None:
            self._state = self._state  # sync the kernel's states, then drop the kernel
        object.__setattr__(self, name, value)

    def __getstate__(self) -> dict[str, Any]:
        """Pickle/copy support: the states synced into Python, without the fast kernel."""
        if self.__dict__.get("_fk") is not None:
            self._state = self._state  # sync, then drop the kernel (rebuilt on demand)
        return dict(self.__dict__)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    @property
    def _state(self) -> ControllerState | None:
        if self._fk_dirty:
            fk = self._fk
            st = self.__dict__["_st"]
            self.__dict__["_st"] = ControllerState(
                t=fk.t, tensor=fk.tensor, omega0=fk.omega0, sign=st.sign, lam=np.array(fk.lam)
            )
            self._fk_dirty = False
        st_: ControllerState | None = self.__dict__["_st"]
        return st_

    @_state.setter
    def _state(self, value: ControllerState | None) -> None:
        self._pull()  # the compiled kernel's bookkeeping, before the kernel is dropped
        self.__dict__["_st"] = value
        self._fk_dirty = False
        self._fk = None  # states (or the sign) changed outside the kernel: rebuild on demand

    def _fast_kernel(self) -> Any:
        """The float kernel if the fast path applies now, else ``None``."""
        d = self.__dict__
        fk = d["_fk"]
        if fk is not None:  # built for these settings (assigning one drops it)
            if d["_pending"] is None and not d["_was_off"] and not d["_reset_without_omega"]:
                return fk
            return None
        if not (
            self._fast_allowed
            and self.mode == "measured"
            and self.state_form == "tensor"
            and self.on_bad_measurement == "raise"
            and self.eps_limit is None
            and isinstance(self.k, float)
            and isinstance(self.l, float)
            and self.__dict__["_st"] is not None
            and self._pending is None
            and not self._was_off
            and not self._reset_without_omega
        ):
            return None
        if self._fk is None:

            if self._compiled and CompiledController.native(self.program):
                kernel = importlib.import_module("manipquat.kernels.api")
                self._fk = CompiledController(self, kernel)
            else:
                self._fk = FastController(self)
        return self._fk

    # While the compiled kernel runs update() (``_live``), the time of the last
    # update, min |λ| and the health/last inputs live in its state vector S; any
    # access to them pulls them back into Python first (and ends the live mode).

    def _pull(self) -> None:
        d = self.__dict__
        if d.get("_live"):
            d["_live"] = False
            S = d["_fk"].S.tolist()
            ten = S[8]
            d["_t_last_v"], d["_min_tensor_v"] = S[6], S[7]
            d["_fk_hin_v"] = (S[6], tuple(S[0:4]), ten, tuple(S[12:28]))
            # (ε, ω0', |λ|', and for _y_last: ω at t, dt, ω0 at t)
            d["_fk_last_v"] = (
                tuple(S[28:31]),
                S[10],
                0.5 * S[9] * ten,
                tuple(S[31:34]),
                S[34],
                S[9],
            )

    _t_last = _Pulled()
    #: The smallest |λ| at an update since reset (docs/equations.md §4.2).
    min_tensor = _Pulled()
    _fk_hin = _Pulled()
    _fk_last = _Pulled()

    @property
    def _y_last(self) -> FloatArray | None:
        """The predicted (λ, ω, |λ|, ω0) at the end of the last update's hold (the gate's anchor).

        The reference path stores it; after a fast update it is computed on demand from
        that update's inputs, with the same RK4 step (:meth:`_step`).
        """
        self._pull()
        d = self.__dict__
        y: FloatArray | None = d["_y_last_v"]
        hin, last = d.get("_fk_hin_v"), d.get("_fk_last_v")
        if y is None and hin is not None and last is not None:
            tf, lam_t, ten, _ = hin
            e, r, tr, om, dtf, w0 = last
            y = d["_y_last_v"] = self._step(
                tf, dtf, np.array(lam_t), np.array(om), ten, w0, LawOutput(np.array(e), r, tr)
            )
        return y

    @_y_last.setter
    def _y_last(self, value: FloatArray | None) -> None:
        self._pull()
        self.__dict__["_y_last_v"] = value

    def _update_fast(self, fk: Any, t: Any, lam: Any, omega: Any, dt: Any) -> FloatArray | None:
        """update() on plain floats; ``None`` when the reference path must handle the call.

        ``lam``, ``omega`` are float64 arrays (4,), (3,) and t, dt plain numbers (update()).
        """
        try:
            tf, dtf = float(t), float(dt)
        except OverflowError:  # a huge int: the reference path rejects it
            return None
        la, om = lam.tolist(), omega.tolist()
        n2 = la[0] * la[0] + la[1] * la[1] + la[2] * la[2] + la[3] * la[3]
        d = self.__dict__  # never live here: the bookkeeping is in Python
        tl = d["_t_last_v"]
        if not (
            math.isfinite(tf + dtf + om[0] + om[1] + om[2])
            and 1e-290 < n2 < 1e290
            and 0.0 < dtf <= DT_MAX
            and om[0] * om[0] + om[1] * om[1] + om[2] * om[2] <= OMEGA_MAX * OMEGA_MAX
            and tf >= tl - 1e-9 * max(1.0, abs(tl))
        ):
            return None  # the reference path raises the right error
        ten_pre = fk.tensor
        try:
            e = fk.update(tf, la, om, dtf)
        except ManipQuatError:
            return None  # the reference path recovers or raises (kernel state untouched)
        # (plain attributes written through the dict: __setattr__ is for the settings)
        d["_fk_dirty"] = True
        w0_n, ten_n = fk.omega0, fk.tensor
        if self.recovery == "reset" and (w0_n < -self.omega0_limit or ten_n < self.tensor_min):
            d["_pending"] = f"runaway (ω0 = {w0_n:.4g}, |λ| = {ten_n:.4g})"
        d["last_saturated"] = d["last_rejected"] = d["last_recovered"] = False
        if ten_pre < d["_min_tensor_v"]:
            d["_min_tensor_v"] = ten_pre
        d["_t_last_v"] = tf
        d["_fk_hin_v"] = (tf, fk.lam, ten_pre, fk.last_program)
        d["_fk_last_v"] = (e, fk.last_omega0_rate, 0.5 * fk.last_omega0 * ten_pre, tuple(om), dtf,
                           fk.last_omega0)  # fmt: skip
        d["_y_last_v"] = None  # the prediction, computed from these if the gate asks for it
        d["_hin"] = d["_last"] = None
        return np.array(e)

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
        if self._last is None and self._fk_last is not None:
            e, r, tr = self._fk_last[:3]
            self._last = LawOutput(np.array(e), float(r), float(tr))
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
        self._t_last = t0f
        self._reset_without_omega = om is None

    def _reinit(self, t0f: float, lam_u: FloatArray, om: FloatArray | None) -> None:
        """|λ| = 1, ω0 = 0 and a fresh sign at t0f (reset and recovery)."""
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
        self._anchor = (t0f, self._mu0, self._dmu0)
        self._state = ControllerState(t=t0f, tensor=1.0, omega0=0.0, sign=s, lam=lam_u)
        self._lam_full = lam_u.copy() if self.state_form == "quaternion" else None
        self._t0 = t0f
        self._last = None
        self._y_last: FloatArray | None = None
        self._pending: str | None = None

    def _clear_monitor(self) -> None:
        self.n_saturated = 0
        self.n_rejected = 0
        self.n_recoveries = 0
        self.consecutive_rejected = 0
        self.last_saturated = False
        self.last_rejected = False
        self.last_recovered = False
        self.min_tensor = 1.0
        #: (t, kind, detail) of the last 1000 recoveries and rejections since reset.
        self.events: deque[tuple[float, str, str]] = deque(maxlen=1000)
        self._t_last = -math.inf
        self._pending = None
        self._y_last = None
        self._hin: tuple[float, FloatArray, float, ProgramState] | None = None
        self._was_off = False  # previous step was saturated or held: re-anchor when clean

    # ---------------------------------------------------------------- update

    def update(self, t: Any, lam: Any, omega: Any, dt: Any) -> FloatArray:
        """Command ε at time t and advance the controller states to t + dt.

        Args:
            t: time of the sample [s]; must not go backwards (it may differ from the
                previous t + dt, e.g. with a jittery loop).
            lam: measured orientation λ⁺ (wxyz), or ``None`` in strapdown mode (there a
                λ⁺ given after the first update is validated and then ignored: the
                controller integrates its own by (3.1)).
            omega: measured angular velocity in the law's frame [rad/s], (3,),
                |ω| <= ``OMEGA_MAX`` (1e4 rad/s).
            dt: time until the next update [s], in (0, ``DT_MAX``] = (0, 1] s.

        Returns:
            ε, the commanded angular acceleration (3,) in the law's frame [rad/s²],
            with |ε| <= ``eps_limit`` if set.

        Raises:
            InvalidTimeError, InvalidQuaternionError, ShapeError, InvalidValueError:
                the call is rejected and the state is left unchanged (in tolerant
                mode only for wrong shapes, types, times and out-of-range values;
                a rejected first call leaves the controller uninitialized).
            BadMeasurementError: tolerant mode, too many rejected samples in a row.
        """
        if not (
            type(lam) is np.ndarray
            and type(omega) is np.ndarray
            and lam.shape == (4,)
            and omega.shape == (3,)
            and lam.dtype is _F64
            and omega.dtype is _F64
            and type(t) in _PLAIN_REAL
            and type(dt) in _PLAIN_REAL
        ):  # only float64 arrays and plain numbers take the fast paths
            return self._update_reference(t, lam, omega, dt)
        fk = self._fast_kernel()  # None when the reference path must run
        if fk is not None and not fk.compiled:
            eps_fast = self._update_fast(fk, t, lam, omega, dt)
            if eps_fast is not None:
                return eps_fast
        elif fk is not None and abs(t) < 1e300:  # (float(t) of a huge int would overflow)
            d = self.__dict__
            S = fk.S
            live = d["_live"]
            if not live:  # hand the bookkeeping to the kernel
                S[6], S[7] = d["_t_last_v"], d["_min_tensor_v"]
            out = np.empty(3)
            tf, dtf = float(t), float(dt) if abs(dt) < 1e300 else math.inf
            if lam.strides == _C1 and omega.strides == _C1:  # the entry point's types
                code = fk.update_kernel(tf, dtf, lam, omega, S, fk.P, out)
            else:
                code = fk.update_dispatch(tf, dtf, lam, omega, S, fk.P, out)
            if code < 0:
                if not live:
                    d["_live"] = True
                    d["_hin"] = d["_last"] = d["_y_last_v"] = None
                    d["last_saturated"] = d["last_rejected"] = d["last_recovered"] = False
                d["_fk_dirty"] = True
                if code == -2:
                    d["_pending"] = f"runaway (ω0 = {S[5]:.4g}, |λ| = {S[4]:.4g})"
                return out
            # else: the reference path raises, recovers or rejects (S untouched)
        return self._update_reference(t, lam, omega, dt)

    def _update_reference(self, t: Any, lam: Any, omega: Any, dt: Any) -> FloatArray:
        """The readable reference implementation of :meth:`update` (same contract).

        numpy floating-point warnings are silenced: every result is checked for
        finiteness and a failure raises (or recovers). A failing first call (the
        one that resets) restores the controller as it was before the call.
        """
        first = self.__dict__["_st"] is None or self._reset_without_omega
        snap = dict(self.__dict__) if first else None
        try:
            with np.errstate(all="ignore"):
                return self._update_reference_impl(t, lam, omega, dt)
        except Exception:
            if snap is not None:
                self.__dict__.clear()
                self.__dict__.update(snap)
            raise

    def _update_reference_impl(self, t: Any, lam: Any, omega: Any, dt: Any) -> FloatArray:
        tf = v.time(t, "t")
        dtf = v.positive_time(dt, "dt")
        _check_dt_bound(dtf)
        hold = self.on_bad_measurement == "hold"
        if hold:
            om = _shaped(omega, (3,), "omega", ShapeError)
            lam_in = None if lam is None else _shaped(lam, (4,), "lam", InvalidQuaternionError)
        else:
            om = v.vec3_exact(omega, "omega")
            _check_omega_bound(om)
        if self.mode == "strapdown":
            if lam is not None and self._state is None:
                lam_u = quat.normalize(v.quat_exact(lam, "lam"))
            elif self._state is None:
                raise ManipQuatError(
                    "controller (strapdown): call reset(t0, lam0) first, "
                    "or pass lam on the first update"
                )
            else:
                if lam is not None:
                    v.quat_exact(lam, "lam")  # validated, then ignored (λ⁺ is integrated)
                lam_u = self._state.lam
        else:
            if lam is None:
                raise InvalidValueError("lam: a measured orientation is required in measured mode")
            if hold:
                lam_u = lam_in  # type: ignore[assignment]  # screened below
            else:
                lam_a = v.quat_exact(lam, "lam")
                lam_u = lam_a / math.sqrt(float(lam_a @ lam_a))
        if tf < self._t_last - 1e-9 * max(1.0, abs(self._t_last)):
            raise InvalidTimeError(
                f"t: time went backwards: t = {tf} after the previous sample at {self._t_last}"
            )
        rejected = False
        if hold:
            lam_u, om, rejected = self._screen(tf, lam_u, om)
            _check_omega_bound(om)
        if self._state is None:
            self.reset(tf, lam_u, om)
        elif self._reset_without_omega and abs(tf - self._t0) <= 1e-12:
            # reset(t0, lam) had no ω: re-anchor (and re-choose the sign) with this ω
            self.reset(tf, lam_u if self.mode == "measured" else self._state.lam, om)
        self._reset_without_omega = False
        st = self.state
        if self.mode == "measured" and float(lam_u @ st.lam) < 0.0:
            lam_u = -lam_u  # keep λ⁺ sign-continuous
        recovered = False
        if self._pending is not None:
            self._recover(tf, lam_u, om, self._pending)
            st = self.state
            recovered = True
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
            if self.recovery == "off" or recovered:
                raise InvalidValueError(
                    f"law gave a non-finite command at t = {tf} (|λ| = {ten}, ω0 = {st.omega0})"
                )
            self._recover(tf, lam_u, om, "non-finite law output")
            st, recovered = self.state, True
            ps = self.program_state(tf)
            ten = st.tensor
            if self.state_form == "quaternion":
                lam_u = self.state.lam
            out = self._law(ps, lam_u, om, ten, st.omega0, self.k, self.l)
        saturated = False
        if self.eps_limit is not None:
            n = math.sqrt(float(out.eps @ out.eps))
            if n > self.eps_limit:
                # 1 − 2⁻⁴⁸: the scaled norm never rounds above the limit
                out = out._replace(eps=out.eps * (self.eps_limit / n * (1.0 - 2.0**-48)))
                saturated = True
        y = self._step(tf, dtf, lam_u, om, ten, st.omega0, out)
        lam_n = y[:4]
        ten_n = math.sqrt(float(lam_n @ lam_n)) if self.state_form == "quaternion" else y[7]
        w0_n = float(y[8])
        if not (np.isfinite(y).all() and ten_n > 0.0):
            if self.recovery == "off":
                raise InvalidValueError(
                    f"controller state became non-finite or |λ| <= 0 at t = {tf}"
                )
            # the hold ran into the finite-time blow-up: restart at the next sample
            self._pending = "non-finite state"
            y = self._step(tf, dtf, lam_u, om, 1.0, 0.0, out._replace(omega0_rate=0.0))
            lam_n, ten_n, w0_n = y[:4], 1.0, 0.0
        elif self.recovery == "reset" and (w0_n < -self.omega0_limit or ten_n < self.tensor_min):
            self._pending = f"runaway (ω0 = {w0_n:.4g}, |λ| = {ten_n:.4g})"
        if self.state_form == "quaternion":
            self._lam_full = lam_n.copy()
            lam_keep = lam_n / ten_n
        elif self.mode == "strapdown":
            lam_keep = lam_n / math.sqrt(float(lam_n @ lam_n))
        else:
            lam_keep = lam_u
        # monitoring: plain float work only
        off = saturated or rejected
        if self._was_off and not off and not recovered:
            self._anchor_here(tf, lam_u, om, ten, st.omega0, ps)
        self._was_off = off
        self.last_saturated = saturated
        self.last_rejected = rejected
        self.last_recovered = recovered
        if saturated:
            self.n_saturated += 1
        if ten < self.min_tensor:
            self.min_tensor = ten
        self._hin = (tf, lam_u, ten, ps)
        self._fk_hin = self._fk_last = None
        self._y_last = y
        self._t_last = tf
        self._state = ControllerState(
            t=tf + dtf, tensor=float(ten_n), omega0=w0_n, sign=st.sign, lam=lam_keep
        )
        self._last = out
        return np.array(out.eps)

    def _screen(
        self, tf: float, lam: FloatArray | None, om: FloatArray
    ) -> tuple[FloatArray, FloatArray, bool]:
        """Tolerant mode: screen (λ⁺, ω) against the prediction of the last step."""
        y = self._y_last
        lam_pred = om_pred = None
        if y is not None:
            lp = y[:4]
            lam_pred = lp / math.sqrt(float(lp @ lp))
            om_pred = y[4:7]
        ok, lam_ok, reason = self.gate.check(
            lam if self.mode == "measured" else None, om, lam_pred, om_pred
        )
        if ok:
            self.consecutive_rejected = 0
            return (lam_ok if lam_ok is not None else lam), om, False  # type: ignore[return-value]
        if lam_pred is None or om_pred is None:
            raise BadMeasurementError(
                f"measurement at t = {tf} rejected ({reason}) and there is no good state to "
                "hold yet: the first sample must be valid",
                1,
                self.gate.max_consecutive,
            )
        if self.consecutive_rejected + 1 > self.gate.max_consecutive:
            raise BadMeasurementError(
                f"{self.consecutive_rejected + 1} measurements in a row rejected (last at t = "
                f"{tf}: {reason}); the limit is gate.max_consecutive = "
                f"{self.gate.max_consecutive}",
                self.consecutive_rejected + 1,
                self.gate.max_consecutive,
            )
        self.consecutive_rejected += 1
        self.n_rejected += 1
        self.events.append((tf, "rejected", reason))
        if self.consecutive_rejected == 1:
            _log.info("measurement rejected at t = %.6g s: %s (holding)", tf, reason)
        return lam_pred, np.array(om_pred), True

    def _recover(self, tf: float, lam_u: FloatArray, om: FloatArray, reason: str) -> None:
        """Re-initialize |λ| = 1, ω0 = 0 (and the sign) from the current error, and log it."""
        self._reinit(tf, lam_u, om)
        self.n_recoveries += 1
        self.events.append((tf, "recovery", reason))
        _log.warning("controller recovery at t = %.6g s: %s", tf, reason)

    def _anchor_here(
        self, t: float, lam_u: FloatArray, om: FloatArray, ten: float, w0: float, ps: ProgramState
    ) -> None:
        self._anchor = (t, *initial_error(self.frame, lam_u, om, ps, ten, w0))

    # ------------------------------------------------------------ monitoring

    def needs_recovery(self, states: Any) -> str | None:
        """Runaway test on integrated states (|λ|, ω0) (for simulators); a reason or ``None``."""
        if self.recovery == "off":
            return None
        ten, w0 = float(states[0]), float(states[1])
        if not (math.isfinite(ten) and math.isfinite(w0)):
            return "non-finite state"
        if w0 < -self.omega0_limit or ten < self.tensor_min:
            return f"runaway (ω0 = {w0:.4g}, |λ| = {ten:.4g})"
        return None

    def recover(self, t: Any, lam: Any, omega: Any, reason: str = "requested") -> FloatArray:
        """Re-initialize from the measurement (λ⁺, ω) at t; returns the new states (1, 0).

        Used by simulators that integrate the states themselves; counts as a recovery.
        """
        tf = v.time(t, "t")
        lam_a = v.quat_exact(lam, "lam")
        om = v.vec3_exact(omega, "omega")
        self._recover(tf, lam_a / math.sqrt(float(lam_a @ lam_a)), om, reason)
        self.last_recovered = True
        return self.initial_states()

    @property
    def health(self) -> ControllerHealth:
        """The monitoring figures after the last update (computed on access)."""
        st = self.state
        dev = math.nan
        if self._hin is None and self._fk_hin is not None:
            tf, lam_t, ten_h, pfl = self._fk_hin
            self._hin = (
                tf,
                np.array(lam_t),
                ten_h,
                ProgramState._trusted(
                    np.array(pfl[:4]),
                    np.array(pfl[4:7]),
                    np.array(pfl[7:10]),
                    np.array(pfl[10:13]),
                    np.array(pfl[13:16]),
                    tf,
                ),
            )
        if self._hin is not None:
            t, lam_u, ten, ps = self._hin
            ta, ma, dma = self._anchor
            lam_f = ten * lam_u
            mu = (
                quat._mul1(lam_f, quat._conj(ps.lam))
                if self.frame == "body"
                else quat._mul1(quat._conj(ps.lam), lam_f)
            )
            side = "left" if self.frame == "body" else "right"
            pred = error_response(ma, dma, self.k, self.l, np.array([t - ta]), side=side).mu[0]
            dev = float(np.linalg.norm(mu - pred))
        ks, ls = _scalar_part(self.k), _scalar_part(self.l)
        return ControllerHealth(
            t=self._t_last,
            deviation=dev,
            tensor=st.tensor,
            min_tensor=min(self.min_tensor, st.tensor),
            omega0=st.omega0,
            k_eff=st.omega0 + 0.5 * ks,
            l_eff=ls / st.tensor,
            saturated=self.last_saturated,
            rejected=self.last_rejected,
            n_saturated=self.n_saturated,
            n_rejected=self.n_rejected,
            n_recoveries=self.n_recoveries,
            consecutive_rejected=self.consecutive_rejected,
            linear=not (self.last_saturated or self.last_rejected or self.last_recovered),
        )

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

        Internal, for simulators that integrate the controller's states together
        with the plant (call :meth:`reset` first for the sign): the inputs are
        trusted and NOT validated (it runs in every Runge–Kutta stage). Pass a unit
        λ⁺ (4,), a finite ω (3,) and states (|λ| > 0, ω0); otherwise the result is
        undefined (it may raise a bare numpy/Python error or return non-finite values).
        """
        ten = float(states[0])
        w0 = float(states[1])
        out = self._law(self.program_state(t), lam, omega, ten, w0, self.k, self.l)
        eps = out.eps
        if self.eps_limit is not None:
            n = math.sqrt(float(eps @ eps))
            if n > self.eps_limit:
                eps = eps * (self.eps_limit / n * (1.0 - 2.0**-48))
        return eps, np.array((0.5 * w0 * ten, out.omega0_rate))

    def current_states(self) -> FloatArray:
        """(|λ|, ω0) now."""
        st = self.state
        return np.array([st.tensor, st.omega0])

    def set_states(self, t: float, states: FloatArray, lam: FloatArray) -> None:
        """Overwrite the state (used by a simulator at the end of a continuous run).

        Args:
            t: time of the state [s] (finite).
            states: (|λ|, ω0) with |λ| > 0 finite and ω0 finite.
            lam: unit λ⁺ (4,), finite and non-zero (normalized here).

        Raises:
            InvalidTimeError, InvalidValueError, ShapeError, InvalidQuaternionError:
                bad input; the state is left unchanged.
        """
        tf = v.time(t, "t")
        st = v._to_float_array(states, "states")
        if st.shape != (2,):
            raise ShapeError("states", "shape (2,) = (|λ|, ω0)", st.shape)
        ten, w0 = float(st[0]), float(st[1])
        if not (math.isfinite(ten) and ten > 0.0):
            raise InvalidValueError(f"states[0] = |λ|: expected a finite value > 0, got {ten}")
        if not math.isfinite(w0):
            raise InvalidValueError(f"states[1] = ω0: expected a finite value, got {w0}")
        lam_a = v.quat_exact(lam, "lam")
        sign = self.sign
        self._state = ControllerState(
            t=tf,
            tensor=ten,
            omega0=w0,
            sign=sign,
            lam=lam_a / math.sqrt(float(lam_a @ lam_a)),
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
            "eps_limit": self.eps_limit,
            "on_bad_measurement": self.on_bad_measurement,
            "recovery": self.recovery,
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
