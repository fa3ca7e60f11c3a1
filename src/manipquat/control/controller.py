"""The stateful orientation controller: algorithms (3.1)–(3.3), (3.4)–(3.6) and (3.12).

:class:`OrientationController` is a thin façade over three parts: its settings (validated once,
changed through :meth:`OrientationController.configure`), its packed state ``S`` (the only copy
of the state, :mod:`manipquat.control.state`) and its update engine, chosen once at
construction (:mod:`manipquat.control.engine`: the law + hold kernel compiled by numba, or the
same kernel interpreted). Updates the kernel does not implement take the readable numpy path of
:mod:`manipquat.control.reference`, which is also the reference that tests hold the kernel to.

The controller holds the two scalar states, the tensor |λ| and ω0 (|λ|(t0) = 1, ω0(t0) = 0),
the sign chosen once for the program quaternion (:mod:`manipquat.control.sign`) and, in
strapdown mode, the unit orientation λ⁺ integrated from the gyro by (3.1). One call of
:meth:`OrientationController.update` evaluates the law at the sample (t, λ⁺, ω), returns the
commanded ε as a :class:`~manipquat.frames.Command` tagged with the law's frame, and advances
the states over [t, t + dt] with one RK4 step of the closed loop the controller predicts
(:mod:`manipquat.control.reference`). The measured λ⁺ is kept sign-continuous
(λ⁺_k · λ⁺_{k−1} >= 0).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidValueError, ManipQuatError, ShapeError
from ..frames import Command
from ..kernels import controller_layout as lay
from ..kernels.layout import BAD_INPUT, OK, RECOVERY_DUE
from ..paper.laws import Gain, LawOutput, _body_frame, _inertial_frame
from ..paper.response import error_response
from ..programs.motions import ProgramMotion
from .gate import MeasurementGate
from .health import ControllerHealth, read_health
from .reference import ReferencePath
from .settings import EPS_RUNAWAY, MAX_TIME_GAP, TENSOR_MAX, Settings
from .sign import choose_sign, initial_error
from .state import ControllerState, new_state, put

__all__ = [
    "ControllerHealth",
    "ControllerState",
    "OrientationController",
    "choose_sign",
    "initial_error",
]

Frame = Literal["body", "inertial"]
_F64 = np.dtype(np.float64)
#: number types the kernel takes for t and dt as they are (others: the reference path)
_PLAIN_REAL = frozenset({float, int, np.float64})


class OrientationController(Settings, ReferencePath):
    """Chelnokov's orientation controller (kinematic problem: the output is ε).

    Args:
        program: the program motion (anything with ``at(t) -> ProgramState``).
        k, l: gains; positive scalars, or quaternions (4,) for the laws (2.6)/(2.7).
            The error's characteristic equation is s² + (k/2)s + l/2 = 0
            (see :func:`manipquat.paper.response.gains_from_frequency`).
        frame: ``"body"`` (law (2.14), algorithm (3.1)–(3.3); ω and ε in the body
            frame X) or ``"inertial"`` (law (2.15), algorithm (3.12); ω and ε in ξ).
        mode: ``"measured"`` (λ⁺ and ω measured at each update: the paper's
            Variant 1/2) or ``"strapdown"`` (only the body gyro ω_vX is measured;
            λ⁺ is integrated by (3.1) inside the controller; body frame only).
        state: ``"tensor"`` (states |λ|, ω0: (3.2)) or ``"quaternion"``
            (state the non-normalized λ itself, 2λ' = λ∘(ω0 + ω_vX): algorithm
            (3.4)–(3.6); strapdown mode only).
        sign_rule: ``"predicted"`` or ``"scal"`` (:mod:`manipquat.control.sign`).
        eps_limit: optional bound on |ε| [rad/s²]. A larger command is scaled down
            (direction kept, not clipped per component) and flagged; the error
            dynamics are then not the designed ones (``health.linear`` is False).
        on_bad_measurement: ``"raise"`` (default: an invalid measurement raises and
            leaves the state unchanged) or ``"hold"`` (tolerant: a non-finite sample, or
            one that jumps from the controller's own prediction by more than the
            ``gate`` bounds, is replaced by the prediction and counted; more than
            ``gate.max_consecutive`` in a row raise :class:`BadMeasurementError`).
            Wrong shapes and types always raise.
        gate: the :class:`~manipquat.control.MeasurementGate` of the tolerant mode.
        recovery: ``"reset"`` (default) or ``"off"``. When ω0 < −``omega0_limit``,
            |λ| < ``tensor_min`` (the −ω0²/2 runaway when the plant does not follow,
            docs/equations.md §4–5), |λ| > ``tensor_max`` (the growth under rate noise),
            or the law's output is non-finite or above ``eps_runaway``, the controller
            re-initializes |λ| = 1, ω0 = 0 and the program sign from the current
            error (at the next update; at once for the law's output), which restores the
            linear error law from that instant, and counts it. ``"off"`` raises instead
            of producing such a command, and the controller never re-initializes itself:
            a pause beyond ``max_time_gap`` and samples on which the gate would re-acquire
            (``gate.reacquire_after``) raise as well and leave the state as it was (until
            :meth:`reset`, or a sample that agrees with the prediction again).
        omega0_limit: runaway threshold [1/s]; default 10 (k/2 + √(l/2)).
        tensor_min: runaway threshold on |λ|, in (0, 1); default 1e-3.
        tensor_max: runaway threshold on |λ| from above, > 1 (``math.inf`` disables); default
            10. |λ| grows while ω0 > 0, and the stiffness in force is l/|λ|: gyro noise with
            mean |δω|² above 2l drives |λ| without bound (docs/robustness.md §4). Above it the
            controller recovers (``recovery="reset"``), as for the ω0 runaway.
        max_time_gap: the largest step t − t_last [s] the clock may take from one update to
            the next (``math.inf`` disables; the first update after :meth:`reset` may come at
            any later time); default 1 s. A later t is rejected with
            :class:`InvalidTimeError` and leaves the state untouched (a clock glitch is not
            kept). After a real pause the clock is re-acquired as the gate re-acquires a
            measurement: when 3 samples in a row lie beyond the gap and agree with one
            another (increasing, each within max_time_gap of the one before; in tolerant
            mode valid), the first two are rejected and the third re-initializes the
            controller there, counted and logged as a recovery (a recovery in between
            starts the run afresh; ``recovery="off"``: every such sample raises); or call
            :meth:`reset`.
        eps_runaway: the |ε| [rad/s²] above which a law output is a runaway, not a command
            (no arm follows it; ``math.inf`` disables); default 1e5. ``recovery="reset"``
            re-initializes and evaluates the law again; ``"off"`` raises
            :class:`InvalidValueError` and leaves the state untouched.
        fast: run :meth:`update` on the law + hold kernel when it applies (scalar
            gains, measured mode, tensor states, ``on_bad_measurement="raise"``, no
            ``eps_limit``, float64 array inputs); it gives the reference path's numbers to
            1e-12 (tested). ``fast=False`` always runs the reference path.
        backend: the kernel's backend, chosen here once: ``"auto"`` (numba where it is
            installed, else the interpreted kernel), ``"numba"`` (numba required) or
            ``"python"`` (the same kernel run as plain Python).

    Settings (``program``, ``k``, ``l``, ``sign_rule``, ``eps_limit``,
    ``on_bad_measurement``, ``gate``, ``recovery``, ``omega0_limit``, ``tensor_min``,
    ``tensor_max``, ``max_time_gap``, ``eps_runaway``) change
    through :meth:`configure` or by assignment (``ctrl.k = 5.0`` calls it); ``frame``,
    ``mode`` and ``state_form`` are fixed.

    Example:
        >>> ctrl = OrientationController(program, k=4.0, l=8.0)
        >>> eps = ctrl.update(t, lam_measured, omega_body_measured, dt)
        >>> eps.frame
        'body'
    """

    #: Number of integrated controller states (|λ|, ω0) exposed to simulators.
    n_states = 2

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
        tensor_max: float = TENSOR_MAX,
        max_time_gap: float = MAX_TIME_GAP,
        eps_runaway: float = EPS_RUNAWAY,
        fast: bool = True,
        backend: Literal["auto", "numba", "python"] = "auto",
    ) -> None:
        from ..kernels._jit import backend_name

        v.program_and_frame(program, frame)
        self._backend = backend_name(backend)
        if mode not in ("measured", "strapdown"):
            raise ConfigError(f"mode: expected 'measured' or 'strapdown', got {mode!r}")
        if state not in ("tensor", "quaternion"):
            raise ConfigError(f"state: expected 'tensor' or 'quaternion', got {state!r}")
        if mode == "strapdown" and frame != "body":
            raise ConfigError(
                "mode='strapdown' integrates (3.1) from a body gyro: use frame='body'"
            )
        if state == "quaternion" and mode != "strapdown":
            raise ConfigError(
                "state='quaternion' is algorithm (3.4)-(3.6), which integrates λ from the gyro: "
                "use mode='strapdown'"
            )
        self._frame: Frame = frame
        self._mode = mode
        self._state_form = state
        self._fast = bool(fast)
        self._law = _body_frame if frame == "body" else _inertial_frame
        self._proto = Command._new(np.zeros(3), frame)  # copied for every command
        self.S = new_state()
        self.P = np.zeros(lay.P_LEN)
        self.configure(program=program, k=k, l=l, sign_rule=sign_rule, eps_limit=eps_limit,
                       on_bad_measurement=on_bad_measurement, gate=gate, recovery=recovery,
                       omega0_limit=omega0_limit, tensor_min=tensor_min, tensor_max=tensor_max,
                       max_time_gap=max_time_gap, eps_runaway=eps_runaway)  # fmt: skip
        self._clear_monitor()

    # ------------------------------------------------------------------ the update

    def update(self, t: Any, lam: Any, omega: Any, dt: Any) -> Command:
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
            ε, the commanded angular acceleration (3,) in the law's frame [rad/s²], as a
            :class:`~manipquat.frames.Command` whose ``frame`` is the controller's, with
            |ε| <= ``eps_limit`` if set.

        Raises:
            InvalidTimeError, InvalidQuaternionError, ShapeError, InvalidValueError:
                the call is rejected and the state is left unchanged (in tolerant
                mode only for wrong shapes, types, times and out-of-range values;
                a rejected first call leaves the controller uninitialized).
            BadMeasurementError: tolerant mode, too many rejected samples in a row.
        """
        run = self._run
        if (
            run is not None
            and type(lam) is np.ndarray
            and type(omega) is np.ndarray
            and lam.shape == (4,)
            and omega.shape == (3,)
            and lam.dtype is _F64
            and omega.dtype is _F64
            and type(t) in _PLAIN_REAL
            and type(dt) in _PLAIN_REAL
        ):
            out = self._proto.copy()
            try:
                code = run(t, dt, lam, omega, out)
            except (OverflowError, TypeError):  # a time the kernel cannot take (huge int)
                code = BAD_INPUT
            if code < 0:
                return out
            # else: the reference path raises, recovers or rejects (S untouched)
        return self._update_reference(t, lam, omega, dt)

    def _kernel_done(self, code: int) -> None:
        """The Python-side bookkeeping after a successful kernel call on ``_engine.S``/``P``.

        For a fused loop that calls :func:`~manipquat.kernels.law.controller_update` itself.
        The kernel keeps everything the controller reports in S (a due recovery included), so
        there is nothing left to do for OK or RECOVERY_DUE; any other code is an error here.
        """
        if code not in (OK, RECOVERY_DUE):
            raise ManipQuatError(
                f"_kernel_done: code {code} is not a successful update (OK or RECOVERY_DUE)"
            )

    # ------------------------------------------------------------------ what it reports

    @property
    def initialized(self) -> bool:
        """Whether :meth:`reset` has run (``update`` calls it on first use)."""
        return bool(self.S[lay.SIGN] != 0.0)

    def _require_reset(self) -> None:
        if self.S[lay.SIGN] == 0.0:
            raise ManipQuatError("controller: call reset(t0, lam) or update(...) first")

    @property
    def state(self) -> ControllerState:
        """The current state snapshot (raises if the controller was never reset)."""
        self._require_reset()
        return ControllerState.of(self.S)

    @property
    def tensor(self) -> float:
        """|λ|."""
        self._require_reset()
        return float(self.S[lay.TEN])

    @property
    def omega0(self) -> float:
        """ω0 [1/s]."""
        self._require_reset()
        return float(self.S[lay.W0])

    @property
    def sign(self) -> int:
        """The program sign s chosen at reset."""
        self._require_reset()
        return int(self.S[lay.SIGN])

    @property
    def min_tensor(self) -> float:
        """The smallest |λ| at an update since reset (docs/equations.md §4.2)."""
        return float(self.S[lay.MIN_TEN])

    @property
    def last_saturated(self) -> bool:
        """The last command was scaled down to ``eps_limit``."""
        return bool(self.S[lay.SATURATED] != 0.0)

    @property
    def last_rejected(self) -> bool:
        """The last measurement was rejected (tolerant mode)."""
        return bool(self.S[lay.REJECTED] != 0.0)

    @property
    def last_recovered(self) -> bool:
        """The last update (or :meth:`recover`) re-initialized the controller."""
        return bool(self.S[lay.RECOVERED] != 0.0)

    @property
    def last(self) -> LawOutput | None:
        """The law output of the last update (``None`` before one, or after a recovery)."""
        S = self.S
        if S[lay.HOLD] == 0.0:
            return None
        ten, w0 = float(S[lay.TEN_T]), float(S[lay.W0_T])
        return LawOutput(S[lay.EPS : lay.EPS + 3].copy(), float(S[lay.RATE]), 0.5 * w0 * ten)

    @property
    def error(self) -> FloatArray:
        """The error quaternion the law drives, at the last update (wxyz, (4,)).

        μ = λ∘λ̄° for the body law, μ* = λ̄°∘λ for the inertial law, with the full
        λ = |λ|λ⁺ (|λ| and the sign-continuous λ⁺ at that update) and the program λ° with the
        controller's sign s applied; before the first update after a reset it is the error
        at the reset (|λ| = 1). The closed form of (2.2)/(2.3) predicts it
        (:meth:`predicted_error`; their difference is ``health.deviation``).
        """
        self._require_reset()
        return self.S[lay.MU : lay.MU + 4].copy()

    @property
    def health(self) -> ControllerHealth:
        """The monitoring figures after the last update (a few µs to read, scalar gains).

        Quaternion gains evaluate the closed form with a matrix exponential per read.
        """
        self._require_reset()
        counts = (self.n_saturated, self.n_rejected, self.n_recoveries, self.consecutive_rejected)
        return read_health(self.S, self._closed_form, counts)

    @property
    def initial_error(self) -> tuple[FloatArray, FloatArray]:
        """(μ0, μ0') of the law's error quaternion at reset (μ* for the inertial law)."""
        self._require_reset()
        S = self.S
        return S[lay.MU0 : lay.MU0 + 4].copy(), S[lay.DMU0 : lay.DMU0 + 4].copy()

    def predicted_error(self, t: Any) -> FloatArray:
        """Closed-form prediction of the law's error quaternion at time(s) t [s].

        μ(t) for the body law (2.2), μ*(t) for the inertial law (2.3), from the
        error at reset, shape (..., 4).
        """
        mu0, dmu0 = self.initial_error
        tt = v.finite_array(t, "t") - float(self.S[lay.T0])
        side = "left" if self._frame == "body" else "right"
        r = error_response(mu0, dmu0, self._k, self._l, np.atleast_1d(tt).ravel(), side=side)
        return r.mu.reshape(np.shape(tt) + (4,))

    def describe(self) -> dict[str, Any]:
        """JSON-able description of the law and its initial error (for SimResult.meta)."""
        mu0, dmu0 = self.initial_error

        def g(x: Gain) -> Any:
            return float(x) if isinstance(x, float) else np.asarray(x, dtype=float).tolist()

        return {
            "law": "chelnokov-" + self._frame,
            "k": g(self._k),
            "l": g(self._l),
            "sign": self.sign,
            "mu0": mu0.tolist(),
            "dmu0": dmu0.tolist(),
            "eps_limit": self._eps_limit,
            "on_bad_measurement": self._on_bad,
            "recovery": self._recovery,
        }

    # ------------------------------------------- interface used by simulate()

    def needs_recovery(self, states: Any) -> str | None:
        """Runaway test on integrated states (|λ|, ω0) (for simulators); a reason or ``None``."""
        if self._recovery == "off":
            return None
        ten, w0 = float(states[0]), float(states[1])
        if not (math.isfinite(ten) and math.isfinite(w0)):
            return "non-finite state"
        if w0 < -self._omega0_limit or ten < self._tensor_min or ten > self._tensor_max:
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
        self.S[lay.RECOVERED] = 1.0
        return self.initial_states()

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
        out = self._law(self.program_state(t), lam, omega, ten, w0, self._k, self._l)
        eps = out.eps
        if self._eps_limit is not None:
            n = math.sqrt(float(eps @ eps))
            if n > self._eps_limit:
                eps = eps * (self._eps_limit / n * (1.0 - 2.0**-48))
        return eps, np.array((0.5 * w0 * ten, out.omega0_rate))

    def current_states(self) -> FloatArray:
        """(|λ|, ω0) now."""
        self._require_reset()
        return self.S[lay.TEN : lay.W0 + 1].copy()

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
        self._require_reset()
        S = self.S
        S[lay.T_STATE], S[lay.TEN], S[lay.W0] = tf, ten, w0
        put(S, lay.LAM, lam_a / math.sqrt(float(lam_a @ lam_a)))
