"""The stateful pose controller: the dual (3.1)–(3.3) and dual (3.12) algorithms.

:class:`PoseController` commands the screw of accelerations of a tool frame so that its pose
error M (or M*) obeys an exactly linear equation, whatever the program motion. It is a thin
façade over its gains (:class:`~manipquat.paper.pose.PoseGains`), a packed state ``S``
(:mod:`manipquat.kernels.pose_layout`: the dual tensor T = t + s t_s, W0 = ω0 + s v0, the program
sign and the monitoring) and one update kernel chosen at construction
(:func:`manipquat.kernels.pose_law.pose_update`, compiled by numba or interpreted); what the
kernel refuses takes the checked path of :mod:`manipquat.control.pose_checks`. It reuses the
orientation controller's sign rule (:func:`~manipquat.control.sign.choose_sign` on the real part,
which is the orientation error), its health snapshot (:class:`ControllerHealth`) and its
measurement gate (:class:`MeasurementGate`).

The inputs are the tool's pose (λ wxyz of the tool in the base, r on base axes) and Pinocchio
``LOCAL`` velocity (ω_vX, v_vX on tool axes); the output is the screw rate (ε_vX, a_vX) on tool
axes, with a_vX = d/dt v_vX (Pinocchio's LOCAL *spatial* acceleration; the classical one is
a_vX + ω_vX × v_vX), for both laws.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from typing import Any, Literal

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidValueError, ManipQuatError, ShapeError
from ..kernels import pose_layout as lay
from ..kernels.layout import BAD_INPUT, NONFINITE_STATE, OK
from ..paper import pose as pp
from ..programs.motions import ConstantOrientation
from ..programs.pose import PoseHold, PoseLine, PoseState
from .engine import DT_MAX, _program_params
from .gate import MeasurementGate, Reacquirer
from .health import ControllerHealth
from .pose_checks import ACC_RUNAWAY, PoseChecks
from .settings import EPS_RUNAWAY, MAX_TIME_GAP, TENSOR_MAX
from .sign import choose_sign

__all__ = ["PoseController"]

_log = logging.getLogger("manipquat.control.pose")

Frame = Literal["body", "inertial"]
_F64 = np.dtype(np.float64)
_ND = np.ndarray  # (a global name: cheaper in the checks of the hot path)
_PLAIN_REAL = frozenset({float, int, np.float64})


def _gains(k_rot: Any, l_rot: Any, k_pos: Any, l_pos: Any, K: Any, L: Any,
           side: str) -> pp.PoseGains:  # fmt: skip
    """The gain operator from the constructor's arguments (see PoseController)."""
    split = any(g is not None for g in (k_rot, l_rot, k_pos, l_pos))
    if (K is None) != (L is None):
        raise ConfigError("K and L: give both (dual-number or dual-quaternion gains) or neither")
    if K is not None:
        if split:
            raise ConfigError("give either split gains (k_rot, l_rot, k_pos, l_pos) or K, L")
        if np.shape(K) == (8,) or np.shape(L) == (8,):
            kq = np.asarray(K, dtype=float) if np.shape(K) == (8,) else pp._dual_scalar8(
                pp._pair(K, "K"))  # fmt: skip
            lq = np.asarray(L, dtype=float) if np.shape(L) == (8,) else pp._dual_scalar8(
                pp._pair(L, "L"))  # fmt: skip
            return pp.PoseGains.dual_quaternion(kq, lq, side)
        return pp.PoseGains.dual(K, L)
    if k_rot is None or l_rot is None:
        raise ConfigError("PoseController: give k_rot and l_rot (and optionally k_pos, l_pos), "
                          "or K and L")  # fmt: skip
    return pp.PoseGains.split(k_rot, l_rot, k_rot if k_pos is None else k_pos,
                              l_rot if l_pos is None else l_pos)  # fmt: skip


class PoseController(PoseChecks):
    """The biquaternion pose controller (kinematic problem: the output is a screw rate).

    Args:
        program: the pose program (anything with ``at(t) -> PoseState``).
        k_rot, l_rot: split gains of the real (rotation) part: 2x'' + k_rot x' + l_rot x = 0
            [1/s, 1/s²].
        k_pos, l_pos: of the dual (translation) part: 2x'' + k_pos x' + l_pos x = 0 (default:
            the rotation's, which is the law with real gains K = k, L = l).
        frame: ``"body"`` (error M = Λ∘Λ̄°, dual (3.1)–(3.3)) or ``"inertial"`` (error
            M* = Λ̄°∘Λ, dual (3.12), commands rotated back to tool axes). The inertial law's
            error gives the position error on tool axes with no lever arm.
        K, L: instead of split gains, dual-number gains as (real, dual) pairs (K = k + s k',
            L = l + s l'; k' [m/s], l' [m/s²]), or dual quaternions (8,) (left-multiplied in the
            body law, right-multiplied in the inertial law).
        backend: ``"auto"``, ``"numba"`` or ``"python"`` (the same kernel interpreted).
        sign_rule: ``"predicted"`` or ``"scal"`` (:func:`~manipquat.control.sign.choose_sign`).
        eps_limit: optional bound on |ε| [rad/s²]; acc_limit: on |a| [m/s²]. A larger part is
            scaled down and flagged (the error dynamics are then not the designed ones).
        on_bad_measurement: ``"raise"`` or ``"hold"`` (a non-finite sample, or one that jumps
            from the prediction beyond the ``gate`` bounds or ``max_position_jump`` [m], is
            replaced by the prediction; more than ``gate.max_consecutive`` in a row raise).
        gate: the :class:`~manipquat.control.MeasurementGate` of the tolerant mode.
        max_position_jump: [m] bound of the tolerant mode on the position (default inf).
        recovery: ``"reset"`` (re-initialize T = 1, W0 = 0 and the sign when ω0 < −limit,
            t < ``tensor_min``, t > ``tensor_max``, the state is non-finite or the law's output
            is above ``eps_runaway``/``acc_runaway``) or ``"off"`` (raise instead).
        omega0_limit: runaway threshold [1/s]; default 10 (k/2 + √(l/2)) of the real part.
        tensor_min: runaway threshold on the real part t of T, in (0, 1).
        tensor_max: runaway threshold on t from above, > 1 (``math.inf`` disables); default 10.
            The real part of the law is the orientation law: rate noise with mean |δω|² above
            2 l_rot drives t without bound and the stiffness l/t in force fades
            (docs/robustness.md §4); above it the controller recovers at the next update.
        max_time_gap: the largest step t − t_last [s] the clock may take between updates
            (``math.inf`` disables; the first update after a reset may come at any time);
            default 1 s. A later t raises :class:`InvalidTimeError` and leaves the state
            untouched; 3 samples in a row beyond it that agree with one another (increasing,
            each within max_time_gap of the one before; in tolerant mode valid) re-acquire
            the clock: the first two are rejected, the third re-initializes there (a recovery).
        eps_runaway: the |ε| [rad/s²] above which a law output is a runaway, not a command;
            default 1e5. acc_runaway: the same for |a| [m/s²]; default 1e5 (the linear
            acceleration of eps_runaway at a lever arm of 1 m, about 10⁴ g). ``math.inf``
            disables. ``recovery="reset"`` re-initializes and evaluates the law again (what
            the measurements themselves ask for beyond the bound is scaled to it, flagged
            saturated); ``"off"`` raises :class:`InvalidValueError`, the state untouched.

    The measurements must have |ω| <= 1e4 rad/s (``OMEGA_MAX``), |v| <= 1e4 m/s
    (:data:`~manipquat.control.pose_checks.V_MAX`) and |r| <= 1e6 m
    (:data:`~manipquat.control.pose_checks.POS_MAX`): beyond them :meth:`update` raises
    :class:`InvalidValueError` (the tolerant mode holds such a sample on the prediction).

    Example:
        >>> ctrl = PoseController(PoseLine(lam0, r0, lam1, r1, 2.0), 4.0, 8.0, 6.0, 18.0)
        >>> cmd = ctrl.update(t, lam, pos, omega_body, v_body, dt)   # [ε_vX, a_vX]
    """

    #: number of integrated states (t, t_s, ω0, v0) exposed to simulators
    n_states = 4

    def __init__(self, program: Any, k_rot: Any = None, l_rot: Any = None, k_pos: Any = None,
                 l_pos: Any = None, *, frame: Frame = "body", K: Any = None, L: Any = None,
                 backend: Literal["auto", "numba", "python"] = "auto",
                 sign_rule: Literal["predicted", "scal"] = "predicted",
                 eps_limit: float | None = None, acc_limit: float | None = None,
                 on_bad_measurement: Literal["raise", "hold"] = "raise",
                 gate: MeasurementGate | None = None, max_position_jump: float = math.inf,
                 recovery: Literal["reset", "off"] = "reset",
                 omega0_limit: float | None = None, tensor_min: float = 1e-3,
                 tensor_max: float = TENSOR_MAX, max_time_gap: float = MAX_TIME_GAP,
                 eps_runaway: float = EPS_RUNAWAY,
                 acc_runaway: float = ACC_RUNAWAY) -> None:  # fmt: skip
        from ..kernels import _jit

        v.program_and_frame(program, frame)
        self._program = program
        self._frame: Frame = frame
        self._side = "left" if frame == "body" else "right"
        self.gains = _gains(k_rot, l_rot, k_pos, l_pos, K, L, self._side)
        self._backend = _jit.backend_name(backend)
        if sign_rule not in ("predicted", "scal"):
            raise ConfigError(f"sign_rule: expected 'predicted' or 'scal', got {sign_rule!r}")
        if on_bad_measurement not in ("raise", "hold"):
            raise ConfigError(
                f"on_bad_measurement: expected 'raise' or 'hold', got {on_bad_measurement!r}"
            )
        if recovery not in ("reset", "off"):
            raise ConfigError(f"recovery: expected 'reset' or 'off', got {recovery!r}")
        self._sign_rule = sign_rule
        self._limits = tuple(None if x is None else v.positive_float(x, name)
                             for x, name in ((eps_limit, "eps_limit"), (acc_limit, "acc_limit")))
        self._on_bad = on_bad_measurement
        self._gate = MeasurementGate() if gate is None else gate
        if not isinstance(self._gate, MeasurementGate):
            raise ConfigError(f"gate: expected a MeasurementGate, got {type(gate).__name__}")
        mpj = float(max_position_jump)
        if not mpj > 0.0:
            raise ConfigError(f"max_position_jump: expected a value > 0 [m], got {mpj}")
        self._max_pos_jump = mpj
        self._recovery = recovery
        kr, lr = self.gains.rotation
        ks = float(np.asarray(kr).ravel()[0])
        ls = float(np.asarray(lr).ravel()[0])
        self._kl = (ks, ls)
        self._omega0_limit = (10.0 * (0.5 * ks + math.sqrt(0.5 * ls)) if omega0_limit is None
                              else v.positive_float(omega0_limit, "omega0_limit"))  # fmt: skip
        tm = v.finite_float(tensor_min, "tensor_min", ConfigError)
        if not 0.0 < tm < 1.0:
            raise ConfigError(f"tensor_min: expected a value in (0, 1), got {tm}")
        self._views_of(np.zeros(lay.C_LEN))
        P = self.P
        P[lay.P_KR : lay.P_LD + 1] = self.gains.c
        P[lay.P_KQ : lay.P_KQ + 8] = self.gains.K
        P[lay.P_LQ : lay.P_LQ + 8] = self.gains.L
        P[lay.P_DQ] = 1.0 if self.gains.kind == "dq" else 0.0
        P[lay.P_BODY] = 1.0 if frame == "body" else 0.0
        P[lay.P_W0_LIMIT], P[lay.P_TEN_LIMIT] = self._omega0_limit, tm
        P[lay.P_RECOVERY] = 1.0 if recovery == "reset" else 0.0
        P[lay.P_DT_MAX] = DT_MAX
        self._set_guards(tensor_max, max_time_gap, eps_runaway, acc_runaway)
        self.S[lay.T_LAST] = -math.inf
        self._out = np.zeros(10)
        #: the program the kernel evaluates itself (a line move or a hold), else None
        self._native = program if type(program) in (PoseLine, PoseHold) else None
        P[lay.P_NATIVE] = 0.0 if self._native is None else 1.0
        self._bind()
        self._clear_monitor()

    #: what _bind builds (not pickled or copied: bound again on the copy's own arrays)
    _BOUND = ("_kernel", "_kernel_native", "_kernel_packed", "_eval", "_eval_native", "_run")
    #: the views of ``_C`` (pickled as ``_C`` alone, views taken again)
    _VIEWS = ("S", "P", "_G", "PR")

    def _views_of(self, C: FloatArray) -> None:
        """``_C`` = C and its views S, P, G, PR (kernels.pose_layout: one kernel argument)."""
        self._C = C
        self.S = C[lay.C_S : lay.C_P]
        self.P = C[lay.C_P : lay.C_G]
        self._G = C[lay.C_G : lay.C_PR]
        self.PR = C[lay.C_PR : lay.C_LEN]

    def _bind(self) -> None:
        """The kernels of the backend and the fast path ``_run`` of :meth:`update`.

        Compiled: the update kernels as entry points (:func:`manipquat.kernels._jit.entry_point`:
        no type resolution per call) for float64 times, 1-d float64 λ⁺, r, ω, v of any strides
        (what :meth:`update` and :meth:`_checked` hand on) and this controller's S, P, G, PR.
        ``_run`` (no limits, no screening) is a closure on those arrays:
        ``run(t, h, λ, r, ω, v, out) -> code``.
        """
        from ..kernels import _jit, pose_law

        if self._backend == "numba":
            v4, v3 = np.zeros(8)[::2], np.zeros(6)[::2]  # λ⁺, r, ω, v: any strides
            x = (0.0, 0.0, v4, v3, v3, v3, self.S, self.P, np.zeros(6), self._G)
            self._kernel = _jit.entry_point(pose_law.pose_update, *x)
            self._kernel_native = _jit.entry_point(pose_law.pose_update_native, *x, self.PR)
            self._kernel_packed = _jit.entry_point(pose_law.pose_update_packed, *x[:6], self._C,
                                                   np.zeros(6))  # fmt: skip
            self._eval, self._eval_native = pose_law.pose_evaluate, pose_law.pose_evaluate_native
        else:

            def pick(fn: Any) -> Any:
                return _jit.guarded(_jit.interpreted(fn), NONFINITE_STATE)

            self._kernel = pick(pose_law.pose_update)
            self._kernel_native = pick(pose_law.pose_update_native)
            self._kernel_packed = pick(pose_law.pose_update_packed)
            self._eval = pick(pose_law.pose_evaluate)
            self._eval_native = pick(pose_law.pose_evaluate_native)
        self._run: Any = None
        if self._limits == (None, None) and self._on_bad == "raise":
            C, kp = self._C, self._kernel_packed
            if self._native is not None:

                def run(t: Any, h: Any, lam: Any, p: Any, om: Any, vel: Any, out: Any) -> int:
                    code: int = kp(t, h, lam, p, om, vel, C, out)
                    return code

            else:
                fill = self._fill_program

                def run(t: Any, h: Any, lam: Any, p: Any, om: Any, vel: Any, out: Any) -> int:
                    if not 0.0 < h <= DT_MAX:  # the checked path names dt (the program, t)
                        return BAD_INPUT
                    fill(t, h)
                    code: int = kp(t, h, lam, p, om, vel, C, out)
                    return code

            self._run = run

    def __getstate__(self) -> dict[str, Any]:
        """Pickle/copy support: the settings and the arrays (the kernels are bound again)."""
        skip = self._BOUND + self._VIEWS
        return {k: val for k, val in self.__dict__.items() if k not in skip}

    def __setstate__(self, state: dict[str, Any]) -> None:
        from ..kernels import _jit

        self.__dict__.update(state)
        self._views_of(self._C)
        if self._backend == "numba" and not _jit.HAVE_NUMBA:
            self._backend = "python"  # unpickled where numba is missing or switched off
        self._bind()

    # ------------------------------------------------------------------ settings

    @property
    def frame(self) -> Frame:
        """``"body"`` or ``"inertial"``: which law (the command is on tool axes for both)."""
        return self._frame

    @property
    def program(self) -> Any:
        """The pose program."""
        return self._program

    @property
    def backend(self) -> str:
        """``"numba"`` or ``"python"``."""
        return self._backend

    # ------------------------------------------------------------------ lifecycle

    def program_state(self, t: float) -> PoseState:
        """The program state at t with the chosen sign applied."""
        ps = self._program.at(t)
        if not isinstance(ps, PoseState):
            raise TypeError(
                f"program.at(t) must return a manipquat.PoseState, got {type(ps).__name__}"
            )
        return ps.negated() if self.S[lay.SIGN] < 0.0 else ps

    def _clear_monitor(self) -> None:
        self.n_saturated = 0
        self.n_rejected = 0
        self.n_recoveries = 0
        self.consecutive_rejected = 0
        self.events: deque[tuple[float, str, str]] = deque(maxlen=1000)
        self._clock_run, self._clock_key = [], (math.nan, math.nan)
        self._reacq = Reacquirer()

    def reset(self, t0: Any, lam: Any, pos: Any, omega_body: Any, v_body: Any) -> None:
        """Start at t0 with T = 1, W0 = 0 and choose the program sign once.

        Args:
            t0: start time [s].
            lam: tool orientation λ⁺ (wxyz, normalized here).
            pos: tool origin on base axes [m].
            omega_body: the tool's LOCAL angular velocity [rad/s].
            v_body: the tool's LOCAL linear velocity (the origin's, on tool axes) [m/s].
        """
        tf = v.time(t0, "t0")
        lam_u, p, om, vel = self._checked(lam, pos, omega_body, v_body)
        self._clear_monitor()
        self._reinit(tf, lam_u, p, om, vel)

    def _reinit(self, tf: float, lam_u: FloatArray, p: FloatArray, om: FloatArray,
                vel: FloatArray) -> None:  # fmt: skip
        """T = 1, W0 = 0, a fresh sign and the initial error at tf (reset and recovery)."""
        ps = self._program.at(tf)
        if not isinstance(ps, PoseState):
            raise TypeError(
                f"program.at(t) must return a manipquat.PoseState, got {type(ps).__name__}"
            )
        om_law = om if self._frame == "body" else quat._matrix1(lam_u) @ om
        kr, lr = self.gains.rotation
        s = choose_sign(self._frame, lam_u, om_law, ps.orientation(), kr, lr, self._sign_rule)
        ps_s = ps if s > 0 else ps.negated()
        m0, dm0 = pp.initial_error(self._frame, ps_s, lam_u, p, om, vel)
        S = self.S
        S[lay.SIGN] = float(s)
        if self._native is not None:
            self._native_params(s)
        S[lay.LAM : lay.LAM + 4] = lam_u
        S[lay.TEN : lay.TEN + 2] = (1.0, 0.0)
        S[lay.W0 : lay.W0 + 2] = (0.0, 0.0)
        S[lay.T_LAST] = S[lay.T_STATE] = S[lay.T0] = S[lay.TA] = tf
        S[lay.ERR0 : lay.ERR0 + 8] = S[lay.ERRA : lay.ERRA + 8] = S[lay.ERR : lay.ERR + 8] = m0
        S[lay.DERR0 : lay.DERR0 + 8] = S[lay.DERRA : lay.DERRA + 8] = dm0
        S[lay.HOLD] = S[lay.PENDING] = S[lay.REANCHOR] = 0.0
        S[lay.SATURATED] = S[lay.REJECTED] = S[lay.RECOVERED] = 0.0
        S[lay.MIN_TEN] = 1.0

    def _native_params(self, sign: int) -> None:
        """PR: the native program's floats with the sign applied (kernels.pose_layout)."""
        prog, PR = self._native, self.PR
        if isinstance(prog, PoseLine):
            PR[lay.PR_TURN : lay.PR_START] = _program_params(prog.turn, sign)
            PR[lay.PR_START : lay.PR_DELTA] = prog.start_pos
            PR[lay.PR_DELTA :] = prog.delta
        elif prog is not None:
            ps = prog.at(0.0)
            PR[lay.PR_TURN : lay.PR_START] = _program_params(ConstantOrientation(ps.lam), sign)
            PR[lay.PR_START : lay.PR_DELTA] = ps.pos
            PR[lay.PR_DELTA :] = 0.0

    def _step(self, t: Any, h: Any, lam: Any, p: Any, om: Any, vel: Any, out: Any,
              P: Any = None) -> int:  # fmt: skip
        """One kernel update (program evaluated by the kernel, or here at t, t + h/2, t + h).

        ``P``: parameters in place of the controller's own (a copy with a guard lifted).
        """
        P = self.P if P is None else P
        if self._native is not None:
            code: int = self._kernel_native(t, h, lam, p, om, vel, self.S, P, out, self._G,
                                            self.PR)  # fmt: skip
            return code
        self._fill_program(t, h)
        code = self._kernel(t, h, lam, p, om, vel, self.S, P, out, self._G)
        return code

    def recover(self, t: Any, lam: Any, pos: Any, omega_body: Any, v_body: Any,
                reason: str = "requested") -> FloatArray:  # fmt: skip
        """Re-initialize from the measurement at t; returns the new states (1, 0, 0, 0)."""
        tf = v.time(t, "t")
        lam_u, p, om, vel = self._checked(lam, pos, omega_body, v_body)
        self._recover(tf, lam_u, p, om, vel, reason)
        return self.initial_states()

    def _recover(self, tf: float, lam_u: FloatArray, p: FloatArray, om: FloatArray,
                 vel: FloatArray, reason: str) -> None:  # fmt: skip
        self._reinit(tf, lam_u, p, om, vel)
        self._clock_run = []  # samples from before a recovery never re-acquire after it
        self._reacq.clear()
        self.S[lay.RECOVERED] = 1.0
        self.n_recoveries += 1
        self.events.append((tf, "recovery", reason))
        _log.warning("pose controller recovery at t = %.6g s: %s", tf, reason)

    @property
    def initialized(self) -> bool:
        """Whether :meth:`reset` has run (the first :meth:`update` calls it)."""
        return bool(self.S[lay.SIGN] != 0.0)

    def _require_reset(self) -> None:
        if self.S[lay.SIGN] == 0.0:
            raise ManipQuatError(
                "pose controller: call reset(t0, lam, pos, omega_body, v_body) or update first"
            )

    # ------------------------------------------------------------------ the update

    def _fill_program(self, t: float, h: float) -> None:
        """G = the signed program at t, t + h/2, t + h (kernels.pose_layout)."""
        for o, ti in ((0, t), (lay.G_STRIDE, t + 0.5 * h), (2 * lay.G_STRIDE, t + h)):
            self._fill_program_at(ti, o)

    def update(self, t: Any, lam: Any, pos: Any, omega_body: Any, v_body: Any,
               dt: Any) -> FloatArray:  # fmt: skip
        """The command at t, and the states advanced to t + dt.

        Args:
            t: sample time [s] (must not go backwards).
            lam: tool orientation λ⁺ in the base (wxyz, any sign and length).
            pos: tool origin on base axes [m].
            omega_body: the tool's Pinocchio LOCAL angular velocity [rad/s].
            v_body: the tool's Pinocchio LOCAL linear velocity [m/s].
            dt: time until the next update [s], in (0, 1].

        Returns:
            (6,) = [ε_vX (3) [rad/s²], a_vX (3) [m/s²]] on tool axes, a_vX = d/dt v_vX.

        Raises:
            InvalidTimeError, InvalidQuaternionError, ShapeError, InvalidValueError: a call
                that is rejected (the state is left unchanged): a clock step beyond
                ``max_time_gap``, |ω|, |v| or |r| out of range (class docs).
            BadMeasurementError: tolerant mode, too many rejected samples in a row.
            InvalidValueError: with ``recovery="off"``, a non-finite law output or state, or
                one above ``eps_runaway``/``acc_runaway`` (the state is left unchanged).
        """
        run = self._run
        if (
            run is not None
            and type(lam) is _ND
            and type(pos) is _ND
            and type(omega_body) is _ND
            and type(v_body) is _ND
            and lam.shape == (4,)
            and pos.shape == omega_body.shape == v_body.shape == (3,)
            and lam.dtype is _F64
            and pos.dtype is _F64
            and omega_body.dtype is _F64
            and v_body.dtype is _F64
            and type(t) in _PLAIN_REAL
            and type(dt) in _PLAIN_REAL
        ):
            out = np.empty(6)
            try:
                code = run(t, dt, lam, pos, omega_body, v_body, out)
            except (OverflowError, TypeError):  # a time the kernel cannot take (huge int)
                code = BAD_INPUT
            if code < 0:  # OK or RECOVERY_DUE
                return out
            # else: the checked path raises, recovers or rejects (S untouched)
        return self._update_checked(t, lam, pos, omega_body, v_body, dt)

    # ------------------------------------------------------------------ what it reports

    @property
    def error(self) -> FloatArray:
        """The error the law drives at the last update (8,): M = Λ∘Λ̄° (body) or M* = Λ̄°∘Λ.

        Λ = T∘Λ⁺ with the controller's T; before the first update, the error at the reset.
        """
        self._require_reset()
        return self.S[lay.ERR : lay.ERR + 8].copy()

    @property
    def position_error(self) -> FloatArray:
        """Δr = r − r° at the last update [m]: on base axes (body law), tool axes (inertial law).

        Read from the error as docs/equations.md describes (pose law, position error).
        """
        self._require_reset()
        pos_prog = self.program_state(float(self.S[lay.T_LAST])).pos
        return pp.position_error(self.error, self._frame, pos_prog)

    def initial_error(self) -> tuple[FloatArray, FloatArray]:
        """(M0, M0') at the reset (or the last recovery)."""
        self._require_reset()
        S = self.S
        return S[lay.ERR0 : lay.ERR0 + 8].copy(), S[lay.DERR0 : lay.DERR0 + 8].copy()

    def predicted_error(self, t: Any) -> FloatArray:
        """The closed-form error at time(s) t [s] from the reset, shape (..., 8)."""
        m0, dm0 = self.initial_error()
        tt = v.finite_array(t, "t") - float(self.S[lay.T0])
        r = pp.response_for(self.gains, m0, dm0, np.atleast_1d(tt).ravel(), self._side)
        return r.M.reshape(np.shape(tt) + (8,))

    @property
    def tensor(self) -> FloatArray:
        """The dual tensor T = (t, t_s) now."""
        self._require_reset()
        return self.S[lay.TEN : lay.TEN + 2].copy()

    @property
    def omega0(self) -> FloatArray:
        """W0 = (ω0, v0) now [1/s, m/s]."""
        self._require_reset()
        return self.S[lay.W0 : lay.W0 + 2].copy()

    @property
    def sign(self) -> int:
        """The program sign chosen at reset."""
        self._require_reset()
        return int(self.S[lay.SIGN])

    @property
    def health(self) -> ControllerHealth:
        """The monitoring figures after the last update.

        ``deviation`` is |M − M_pred| over the 8 components (radians and metres mixed: a
        consistency figure, ≈ 0 while the linear law holds) against the closed form from the
        last anchor; ``tensor``, ``omega0``, ``k_eff``, ``l_eff`` are the real parts.
        """
        self._require_reset()
        S = self.S
        if S[lay.HOLD] > 0.0:
            tau = max(float(S[lay.T_LAST] - S[lay.TA]), 0.0)
            pred = pp.response_for(self.gains, S[lay.ERRA : lay.ERRA + 8],
                                   S[lay.DERRA : lay.DERRA + 8], [tau],
                                   self._side).M[0]  # fmt: skip
            dev = float(np.linalg.norm(S[lay.ERR : lay.ERR + 8] - pred))
        else:
            dev = math.nan
        ten, w0 = float(S[lay.TEN]), float(S[lay.W0])
        sat, rej = bool(S[lay.SATURATED]), bool(S[lay.REJECTED])
        return ControllerHealth(
            t=float(S[lay.T_LAST]), deviation=dev, tensor=ten,
            min_tensor=min(float(S[lay.MIN_TEN]), ten), omega0=w0,
            k_eff=w0 + 0.5 * self._kl[0], l_eff=self._kl[1] / ten, saturated=sat, rejected=rej,
            n_saturated=self.n_saturated, n_rejected=self.n_rejected,
            n_recoveries=self.n_recoveries, consecutive_rejected=self.consecutive_rejected,
            linear=not (sat or rej or S[lay.RECOVERED] != 0.0),
        )  # fmt: skip

    def describe(self) -> dict[str, Any]:
        """JSON-able description of the law and its initial error (for SimResult.meta)."""
        m0, dm0 = self.initial_error()
        return {"law": "biquaternion-" + self._frame, "gains": self.gains.kind,
                "c": list(self.gains.c), "K": self.gains.K.tolist(), "L": self.gains.L.tolist(),
                "sign": self.sign, "M0": m0.tolist(), "dM0": dm0.tolist(),
                "eps_limit": self._limits[0], "acc_limit": self._limits[1],
                "recovery": self._recovery}  # fmt: skip

    # ------------------------------------------- continuous-time simulation

    def initial_states(self) -> FloatArray:
        """The integrated states at reset: (t, t_s, ω0, v0) = (1, 0, 0, 0)."""
        return np.array([1.0, 0.0, 0.0, 0.0])

    def current_states(self) -> FloatArray:
        """(t, t_s, ω0, v0) now."""
        self._require_reset()
        return self.S[lay.TEN : lay.TEN + 4].copy()

    def evaluate(self, t: float, states: FloatArray, lam: FloatArray, pos: FloatArray,
                 omega_body: FloatArray,
                 v_body: FloatArray) -> tuple[FloatArray, FloatArray]:  # fmt: skip
        """The pure law at the full state: (cmd (6,) = [ε_vX, a_vX], d/dt states (4,)).

        For simulators that integrate (t, t_s, ω0, v0) with the plant (call :meth:`reset`
        first, for the sign). Inputs are trusted, not validated: a finite λ⁺ (4,) kept
        sign-continuous by the caller (its sign is used as given), pos, omega_body, v_body
        (3,) float arrays and states with t > 0. Limits are applied as in :meth:`update`.
        """
        out = self._out
        args = (np.asarray(lam, dtype=float), np.asarray(pos, dtype=float),
                np.asarray(omega_body, dtype=float), np.asarray(v_body, dtype=float),
                np.asarray(states, dtype=float), self._G, self.P, out)  # fmt: skip
        if self._native is not None:
            code = self._eval_native(float(t), *args, self.PR)
        else:
            self._fill_program_at(t)
            code = self._eval(*args)
        if code != OK:
            raise ManipQuatError(f"pose controller: non-finite law output at t = {t}")
        cmd = out[:6].copy()
        for i, lim in enumerate(self._limits):
            if lim is not None:
                n = math.sqrt(float(cmd[3 * i : 3 * i + 3] @ cmd[3 * i : 3 * i + 3]))
                if n > lim:
                    cmd[3 * i : 3 * i + 3] *= lim / n * (1.0 - 2.0**-48)
        return cmd, out[6:10].copy()

    def _fill_program_at(self, t: float, o: int = 0) -> None:
        """G[o:o + 19] = the signed program at t."""
        ps = self.program_state(t)
        G = self._G
        G[o : o + 4], G[o + 4 : o + 7], G[o + 7 : o + 10] = ps.lam, ps.pos, ps.omega_body
        G[o + 10 : o + 13], G[o + 13 : o + 16] = ps.v_body, ps.eps_body
        G[o + 16 : o + 19] = ps.a_body

    def needs_recovery(self, states: Any) -> str | None:
        """The runaway test on integrated states (for simulators): a reason or ``None``."""
        if self._recovery == "off":
            return None
        ten, w0 = float(states[0]), float(states[2])
        if not np.isfinite(np.asarray(states, dtype=float)).all():
            return "non-finite state"
        if w0 < -self._omega0_limit or not self.P[lay.P_TEN_LIMIT] <= ten <= self.tensor_max:
            return f"runaway (ω0 = {w0:.4g}, t = {ten:.4g})"
        return None

    def set_states(self, t: float, states: Any, lam: Any) -> None:
        """Overwrite (t, t_s, ω0, v0) and the last λ⁺ (a simulator, at the end of a run).

        Raises:
            InvalidTimeError, ShapeError, InvalidValueError, InvalidQuaternionError: bad
                input; the state is left unchanged.
        """
        tf = v.time(t, "t")
        st = v._to_float_array(states, "states")
        if st.shape != (4,):
            raise ShapeError("states", "shape (4,) = (t, t_s, ω0, v0)", st.shape)
        if not (np.isfinite(st).all() and st[0] > 0.0):
            raise InvalidValueError(f"states: expected finite values with t > 0, got {st.tolist()}")
        la = v.quat_exact(lam, "lam")
        self._require_reset()
        S = self.S
        S[lay.T_STATE] = tf
        S[lay.TEN : lay.TEN + 4] = st
        S[lay.LAM : lay.LAM + 4] = la / math.sqrt(float(la @ la))
