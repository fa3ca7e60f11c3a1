"""The orientation laws engineers use instead of Chelnokov's, behind the same controller protocol.

Each law commands an angular acceleration ε (body axes X, or inertial axes ξ
with ``frame="inertial"``), exactly like :class:`~manipquat.OrientationController`,
so it goes through the same ε → q̈ map, the same limits and the same
:func:`~manipquat.simulate`. They are *kinematic* forms (unit inertia): the
feedforward terms are the ones of the cited papers with J = I. Equations and
derivations: ``docs/alternative_laws.md``.

Notation (body frame): λ⁺ the measured unit orientation, λ° the program,
q_e = λ̄°∘λ⁺ the error quaternion (its vector part has the same projections
on X and Z), R_e = R(q_e) = R_dᵀR, ω_X the measured body rate, ω°_Z, ε°_Z the
program rate and acceleration on the program frame Z, and

* ω_d = R_eᵀ ω°_Z, the program rate on the actual body axes X (ω°_X in docs/equations.md);
* δω = ω_X − ω_d, the rate error (the paper's Δω_X of (1.18)); 2q_e' = q_e∘δω;
* ε_ff = R_eᵀ ε°_Z − ω_X × ω_d, the exact feedforward: d/dt ω_d = ε_ff, so
  δω' = ε − ε_ff.

Laws (all with ε = ε_X; the inertial variant returns R ε_X = ε_ξ):

* :func:`quaternion_feedback` (Wie & Barba 1985; Wie, Weiss & Arapostathis 1989):
  ε = ε_ff − K s vect(q_e) − C δω, s = sgn scal(q_e) (shortest path).
* :func:`geometric_so3` (Lee, Leok & McClamroch 2010):
  ε = −k_R e_R − k_Ω e_Ω − ω_X × (R_eᵀ ω°_Z) + R_eᵀ ε°_Z,
  e_R = ½ vee(R_dᵀR − RᵀR_d), e_Ω = ω_X − RᵀR_d ω°_Z.
* :func:`log_pd` (the task-space PD of acceleration-level controllers such as TSID,
  ``TaskSE3Equality`` in its default local frame):
  ε = −K_p log₃(R_dᵀR) − K_d δω + Rᵀ ε°_ξ (``feedforward="tsid"``), or with the
  exact feedforward ε_ff (``feedforward="exact"``).

Small-signal equivalence (θ the error angle, n its axis, rotation about n):
quaternion feedback θ'' = −(K/2)θ − Cθ'; geometric θ'' = −k_R θ − k_Ω θ';
log-PD θ'' = −K_p θ − K_d θ'; Chelnokov x'' + (k/2)x' + (l/2)x = 0. The
``from_frequency`` constructors give each law the gains of one (ω_n, ζ).

The controller classes are stateless (``initial_states()`` is empty); only the
quaternion feedback with ``sign_rule="initial"`` keeps the sign chosen at reset.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidTimeError, InvalidValueError
from ..programs.motions import ProgramMotion, ProgramState

__all__ = [
    "GeometricSO3",
    "LogPD",
    "QuaternionFeedback",
    "geometric_so3",
    "log_pd",
    "quaternion_feedback",
]

Frame = Literal["body", "inertial"]
SignRule = Literal["step", "initial", "none"]

_EMPTY = np.empty(0)
_EMPTY.setflags(write=False)


# ---------------------------------------------------------------------------
# Shared kinematics of the error (unchecked)
# ---------------------------------------------------------------------------


def _error_terms(
    ps: ProgramState, lam_u: FloatArray, om_body: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(q_e, R_e, δω, ω_d): error quaternion λ̄°∘λ⁺, R_e = R_dᵀR, δω = ω_X − R_eᵀω°_Z, ω_d."""
    qe = quat._mul1(quat._conj(ps.lam), lam_u)
    re = quat._matrix1(qe)
    w_d = re.T @ ps.omega_body
    return qe, re, om_body - w_d, w_d


def _feedforward_exact(
    ps: ProgramState, re: FloatArray, om_body: FloatArray, w_d: FloatArray
) -> FloatArray:
    """ε_ff = d/dt (R_eᵀ ω°_Z) = R_eᵀ ε°_Z − ω_X × ω_d [rad/s²]."""
    return re.T @ ps.eps_body - quat._cross1(om_body, w_d)


def _sgn(x: float) -> float:
    return -1.0 if x < 0.0 else 1.0


def _quaternion_feedback(
    ps: ProgramState, lam_u: FloatArray, om: FloatArray, kk: float, cc: float, sign: float | None
) -> FloatArray:
    qe, re, dw, w_d = _error_terms(ps, lam_u, om)
    s = _sgn(float(qe[0])) if sign is None else sign
    return _feedforward_exact(ps, re, om, w_d) - (kk * s) * qe[1:] - cc * dw


def _geometric_so3(
    ps: ProgramState, lam_u: FloatArray, om: FloatArray, k_r: float, k_w: float
) -> FloatArray:
    r = quat._matrix1(lam_u)
    r_d = quat._matrix1(ps.lam)
    m = r_d.T @ r - r.T @ r_d  # R_dᵀR − RᵀR_d (skew)
    e_r = 0.5 * np.array((m[2, 1], m[0, 2], m[1, 0]))  # vee
    rt_rd = r.T @ r_d
    w_d = rt_rd @ ps.omega_body
    e_w = om - w_d
    return -k_r * e_r - k_w * e_w - quat._cross1(om, w_d) + rt_rd @ ps.eps_body


def _log3_error(qe: FloatArray) -> FloatArray:
    """log₃(R_e) = θ n with θ ∈ [0, π] (principal logarithm; shortest path)."""
    w = float(qe[0])
    vv = qe[1:] if w >= 0.0 else -qe[1:]
    s = math.sqrt(float(vv @ vv))
    if s < 1e-300:
        return np.zeros(3)
    th = 2.0 * math.atan2(s, abs(w))
    return (th / s) * vv


def _log_pd(
    ps: ProgramState, lam_u: FloatArray, om: FloatArray, kp: float, kd: float, exact: bool
) -> FloatArray:
    qe, re, dw, w_d = _error_terms(ps, lam_u, om)
    ff = _feedforward_exact(ps, re, om, w_d) if exact else re.T @ ps.eps_body
    return ff - kp * _log3_error(qe) - kd * dw


# ---------------------------------------------------------------------------
# Public pure laws (checked)
# ---------------------------------------------------------------------------


def _checked(
    program_state: Any, lam: Any, omega: Any
) -> tuple[ProgramState, FloatArray, FloatArray]:
    if not isinstance(program_state, ProgramState):
        raise TypeError(
            f"program_state: expected a manipquat.ProgramState, got {type(program_state).__name__}"
        )
    lam_a = v.quat_exact(lam, "lam")
    return program_state, lam_a / math.sqrt(float(lam_a @ lam_a)), v.vec3_exact(omega, "omega")


def quaternion_feedback(
    program_state: ProgramState,
    lam: Any,
    omega: Any,
    K: float,
    C: float,
    sign: float | None = None,
) -> FloatArray:
    """Quaternion feedback with feedforward, body frame (Wie & Barba 1985; Wie et al. 1989).

    ε_X = ε_ff − K s vect(q_e) − C δω, with q_e = λ̄°∘λ⁺, δω = ω_X − R_eᵀω°_Z,
    ε_ff = R_eᵀε°_Z − ω_X × R_eᵀω°_Z. The shortest-path rule s = sgn scal(q_e)
    (``sign=None``) makes the law a function of the attitude (q_e and −q_e give the
    same ε); it is discontinuous at 180°. The error obeys q_e' = ½ q_e∘δω,
    δω' = −K s vect(q_e) − C δω for any program; small angles: θ'' = −(K/2)θ − Cθ'.

    References: B. Wie, P. M. Barba, "Quaternion feedback for spacecraft large angle
    maneuvers", J. Guidance 8(3), 1985; B. Wie, H. Weiss, A. Arapostathis, "Quaternion
    feedback regulator for spacecraft eigenaxis rotations", J. Guidance 12(3), 1989.

    Args:
        program_state: the program λ°, ω°_Z, ε°_Z.
        lam: measured orientation λ⁺ (wxyz; normalized here).
        omega: measured body angular velocity ω_X [rad/s], (3,).
        K: attitude gain [1/s²], > 0.
        C: rate gain [1/s], > 0.
        sign: a fixed sign s (±1), or ``None`` for s = sgn scal(q_e).

    Returns:
        ε_X [rad/s²], (3,).
    """
    ps, lam_u, om = _checked(program_state, lam, omega)
    s = None if sign is None else _sign_value(sign)
    return _quaternion_feedback(
        ps, lam_u, om, v.positive_float(K, "K"), v.positive_float(C, "C"), s
    )


def geometric_so3(
    program_state: ProgramState, lam: Any, omega: Any, k_R: float, k_Omega: float
) -> FloatArray:
    """Geometric tracking on SO(3), body frame (Lee, Leok & McClamroch 2010), unit inertia.

    e_R = ½ vee(R_dᵀR − RᵀR_d) (= sin θ n), e_Ω = ω_X − RᵀR_d ω°_Z, and
    ε_X = −k_R e_R − k_Ω e_Ω − ω_X × (RᵀR_d ω°_Z) + RᵀR_d ε°_Z (the paper's moment
    with J = I, R = R(λ⁺), R_d = R(λ°), Ω_d = ω°_Z). Small angles: θ'' = −k_R θ − k_Ω θ'.
    Evaluated with rotation matrices, as in the paper.

    Reference: T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a
    quadrotor UAV on SE(3)", IEEE CDC 2010, eqs. (10), (11), (16).

    Args:
        program_state: the program λ°, ω°_Z, ε°_Z.
        lam: measured orientation λ⁺ (wxyz; normalized here).
        omega: measured body angular velocity ω_X [rad/s], (3,).
        k_R: attitude gain [1/s²], > 0.
        k_Omega: rate gain [1/s], > 0.

    Returns:
        ε_X [rad/s²], (3,).
    """
    ps, lam_u, om = _checked(program_state, lam, omega)
    return _geometric_so3(
        ps, lam_u, om, v.positive_float(k_R, "k_R"), v.positive_float(k_Omega, "k_Omega")
    )


def log_pd(
    program_state: ProgramState,
    lam: Any,
    omega: Any,
    K_p: float,
    K_d: float,
    feedforward: Literal["tsid", "exact"] = "tsid",
) -> FloatArray:
    """PD on the rotation logarithm with feedforward, body (local) frame.

    ε_X = ff − K_p log₃(R_dᵀR) − K_d (ω_X − RᵀR_d ω°_Z), log₃ the principal
    logarithm θn, θ ∈ [0, π] (shortest path, discontinuous at 180°).
    ``feedforward="tsid"``: ff = Rᵀ ε°_ξ = R_eᵀ ε°_Z, the reference acceleration
    expressed in the local frame, as TSID's ``TaskSE3Equality::compute`` does in its
    default local-frame mode (a_des = −K_p e_p − K_d e_v + ᵂM_l⁻¹ a_ref). It lacks the
    −ω_X × ω_d term of d/dt(Rᵀω°_ξ), so the error dynamics depend on the program rate.
    ``feedforward="exact"``: ff = ε_ff, error dynamics independent of the program.
    Small angles: θ'' = −K_p θ − K_d θ'.

    Reference: A. Del Prete et al., TSID, github.com/stack-of-tasks/tsid,
    ``src/tasks/task-se3-equality.cpp``.

    Args:
        program_state: the program λ°, ω°_Z, ε°_Z.
        lam: measured orientation λ⁺ (wxyz; normalized here).
        omega: measured body angular velocity ω_X [rad/s], (3,).
        K_p: attitude gain [1/s²], > 0.
        K_d: rate gain [1/s], > 0.
        feedforward: ``"tsid"`` or ``"exact"``.

    Returns:
        ε_X [rad/s²], (3,).
    """
    ps, lam_u, om = _checked(program_state, lam, omega)
    exact = _feedforward_choice(feedforward)
    return _log_pd(ps, lam_u, om, v.positive_float(K_p, "K_p"), v.positive_float(K_d, "K_d"), exact)


def _sign_value(sign: Any) -> float:
    s = v.finite_float(sign, "sign")
    if s not in (1.0, -1.0):
        raise InvalidValueError(f"sign: expected +1 or -1 (or None for sgn scal(q_e)), got {s}")
    return s


def _feedforward_choice(ff: Any) -> bool:
    if ff not in ("tsid", "exact"):
        raise ConfigError(f"feedforward: expected 'tsid' or 'exact', got {ff!r}")
    return bool(ff == "exact")


def _frequency(omega_n: Any, zeta: Any) -> tuple[float, float]:
    return v.positive_float(omega_n, "omega_n"), v.positive_float(zeta, "zeta")


# ---------------------------------------------------------------------------
# Controllers (simulate() protocol)
# ---------------------------------------------------------------------------


class _StatelessLaw:
    """Shared controller plumbing for a memoryless law ε = f(t, λ⁺, ω).

    Implements the protocol :func:`manipquat.simulate` uses: ``frame``,
    ``reset``, ``update``, ``evaluate``, ``initial_states``, ``current_states``,
    ``set_states``, ``program_state`` and ``describe``.
    """

    law_name: ClassVar[str] = "stateless"
    n_states = 0

    def __init__(self, program: ProgramMotion, frame: Frame = "body") -> None:
        v.program_and_frame(program, frame)
        self.program = program
        self.frame: Frame = frame
        self._t: float | None = None

    # -- to be provided by subclasses ------------------------------------

    def _eps_body(self, ps: ProgramState, lam_u: FloatArray, om_body: FloatArray) -> FloatArray:
        raise NotImplementedError

    def gains(self) -> dict[str, float]:
        """The law's gains by name."""
        raise NotImplementedError

    def _on_reset(self, ps: ProgramState, lam_u: FloatArray) -> None:
        """Hook run at reset (after the program state at t0 is known)."""

    # -- protocol -----------------------------------------------------------

    @property
    def initialized(self) -> bool:
        """Whether :meth:`reset` has run (``update`` calls it on first use)."""
        return self._t is not None

    def program_state(self, t: float) -> ProgramState:
        """The program state at t (checked type)."""
        ps = self.program.at(t)
        if not isinstance(ps, ProgramState):
            raise TypeError(
                f"program.at(t) must return a manipquat.ProgramState, got {type(ps).__name__}"
            )
        return ps

    def reset(self, t0: Any, lam: Any, omega: Any = None) -> None:
        """Start at t0 with the measured orientation λ⁺ (wxyz) and rate (optional, unused)."""
        t0f = v.time(t0, "t0")
        lam_a = v.quat_exact(lam, "lam")
        if omega is not None:
            v.vec3_exact(omega, "omega")
        self._on_reset(self.program_state(t0f), lam_a / math.sqrt(float(lam_a @ lam_a)))
        self._t = t0f

    def _eps(self, t: float, lam_u: FloatArray, om: FloatArray) -> FloatArray:
        ps = self.program_state(t)
        if self.frame == "body":
            return self._eps_body(ps, lam_u, om)
        r = quat._matrix1(lam_u)  # ε_ξ = R ε_X and ω_X = Rᵀ ω_ξ (ω × ω = 0)
        return r @ self._eps_body(ps, lam_u, r.T @ om)

    def evaluate(
        self, t: float, lam: FloatArray, omega: FloatArray, states: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Pure law at (t, λ⁺, ω): returns (ε, empty state rates). Unchecked."""
        return self._eps(t, lam, omega), _EMPTY

    def update(self, t: Any, lam: Any, omega: Any, dt: Any) -> FloatArray:
        """Command ε at time t (a thin checked wrapper of :meth:`evaluate`).

        Args:
            t: time of the sample [s]; must not go backwards.
            lam: measured orientation λ⁺ (wxyz).
            omega: measured angular velocity in the law's frame [rad/s], (3,).
            dt: time until the next update [s], > 0 (checked, unused: the law is memoryless).

        Returns:
            ε, the commanded angular acceleration (3,) in the law's frame [rad/s²].
        """
        tf = v.time(t, "t")
        v.positive_time(dt, "dt")
        om = v.vec3_exact(omega, "omega")
        if lam is None:
            raise InvalidValueError("lam: a measured orientation is required (no strapdown mode)")
        lam_a = v.quat_exact(lam, "lam")
        lam_u = lam_a / math.sqrt(float(lam_a @ lam_a))
        if self._t is None:
            self.reset(tf, lam_u, om)
        t_prev = tf if self._t is None else self._t
        if tf < t_prev - 1e-9 * max(1.0, abs(t_prev)):
            raise InvalidTimeError(f"t: time went backwards: t = {tf} after {t_prev}")
        eps = self._eps(tf, lam_u, om)
        if not np.isfinite(eps).all():
            raise InvalidValueError(f"law gave a non-finite command at t = {tf}")
        self._t = tf
        return np.array(eps)

    def initial_states(self) -> FloatArray:
        """No integrated states: an empty array."""
        return np.empty(0)

    def current_states(self) -> FloatArray:
        """No integrated states: an empty array."""
        return np.empty(0)

    def set_states(self, t: float, states: FloatArray, lam: FloatArray) -> None:
        """Record the time (there are no states to set)."""
        self._t = float(t)

    def describe(self) -> dict[str, Any]:
        """JSON-able description (merged into ``SimResult.meta``)."""
        return {"law": f"{self.law_name}-{self.frame}", "gains": self.gains()}

    def __repr__(self) -> str:
        g = ", ".join(f"{k}={val:.6g}" for k, val in self.gains().items())
        return f"{type(self).__name__}({g}, frame={self.frame!r})"


class QuaternionFeedback(_StatelessLaw):
    """Quaternion feedback with feedforward (Wie & Barba 1985; Wie, Weiss, Arapostathis 1989).

    ε_X = ε_ff − K s vect(q_e) − C δω (see :func:`quaternion_feedback`).

    Args:
        program: the program motion.
        K: attitude gain [1/s²], > 0 (small angles: ω_n² = K/2).
        C: rate gain [1/s], > 0 (2ζω_n = C).
        frame: ``"body"`` or ``"inertial"`` (ε_ξ = R ε_X, ω_X = Rᵀ ω_ξ).
        sign_rule: ``"step"``: s = sgn scal(q_e) at every evaluation (shortest path,
            memoryless, discontinuous at 180°); ``"initial"``: s fixed at reset
            from q_e(t0); ``"none"``: s = +1 (the naive law, which unwinds).
    """

    law_name = "quaternion-feedback"

    def __init__(
        self,
        program: ProgramMotion,
        K: float,
        C: float,
        frame: Frame = "body",
        *,
        sign_rule: SignRule = "step",
    ) -> None:
        super().__init__(program, frame)
        if sign_rule not in ("step", "initial", "none"):
            raise ConfigError(f"sign_rule: expected 'step', 'initial' or 'none', got {sign_rule!r}")
        self.K = v.positive_float(K, "K")
        self.C = v.positive_float(C, "C")
        self.sign_rule: SignRule = sign_rule
        self._sign: float | None = None if sign_rule == "step" else 1.0

    @classmethod
    def from_frequency(
        cls, program: ProgramMotion, omega_n: float, zeta: float, **kw: Any
    ) -> QuaternionFeedback:
        """Gains with small-signal ω_n [rad/s], ζ: K = 2ω_n², C = 2ζω_n."""
        wn, z = _frequency(omega_n, zeta)
        return cls(program, 2.0 * wn * wn, 2.0 * z * wn, **kw)

    def _on_reset(self, ps: ProgramState, lam_u: FloatArray) -> None:
        if self.sign_rule == "initial":
            self._sign = _sgn(float(lam_u @ ps.lam))  # scal(λ̄°∘λ⁺) = λ⁺·λ°

    def _eps_body(self, ps: ProgramState, lam_u: FloatArray, om_body: FloatArray) -> FloatArray:
        return _quaternion_feedback(ps, lam_u, om_body, self.K, self.C, self._sign)

    def gains(self) -> dict[str, float]:
        """K [1/s²], C [1/s]."""
        return {"K": self.K, "C": self.C}

    def describe(self) -> dict[str, Any]:
        """Law, gains and sign rule."""
        d = super().describe()
        d["sign_rule"] = self.sign_rule
        return d


class GeometricSO3(_StatelessLaw):
    """Geometric tracking on SO(3) (Lee, Leok & McClamroch 2010), unit inertia.

    ε_X = −k_R e_R − k_Ω e_Ω − ω_X × RᵀR_dω°_Z + RᵀR_dε°_Z (see :func:`geometric_so3`).

    Args:
        program: the program motion.
        k_R: attitude gain [1/s²], > 0 (small angles: ω_n² = k_R).
        k_Omega: rate gain [1/s], > 0 (2ζω_n = k_Ω).
        frame: ``"body"`` or ``"inertial"``.
    """

    law_name = "geometric-so3"

    def __init__(
        self, program: ProgramMotion, k_R: float, k_Omega: float, frame: Frame = "body"
    ) -> None:
        super().__init__(program, frame)
        self.k_R = v.positive_float(k_R, "k_R")
        self.k_Omega = v.positive_float(k_Omega, "k_Omega")

    @classmethod
    def from_frequency(
        cls, program: ProgramMotion, omega_n: float, zeta: float, **kw: Any
    ) -> GeometricSO3:
        """Gains with small-signal ω_n [rad/s], ζ: k_R = ω_n², k_Ω = 2ζω_n."""
        wn, z = _frequency(omega_n, zeta)
        return cls(program, wn * wn, 2.0 * z * wn, **kw)

    def _eps_body(self, ps: ProgramState, lam_u: FloatArray, om_body: FloatArray) -> FloatArray:
        return _geometric_so3(ps, lam_u, om_body, self.k_R, self.k_Omega)

    def gains(self) -> dict[str, float]:
        """k_R [1/s²], k_Omega [1/s]."""
        return {"k_R": self.k_R, "k_Omega": self.k_Omega}


class LogPD(_StatelessLaw):
    """PD on the rotation logarithm with feedforward (TSID ``TaskSE3Equality`` form).

    ε_X = ff − K_p log₃(R_dᵀR) − K_d δω (see :func:`log_pd`).

    Args:
        program: the program motion.
        K_p: attitude gain [1/s²], > 0 (small angles: ω_n² = K_p).
        K_d: rate gain [1/s], > 0 (2ζω_n = K_d).
        frame: ``"body"`` or ``"inertial"``.
        feedforward: ``"tsid"`` (Rᵀε°_ξ, as TSID) or ``"exact"`` (d/dt of Rᵀω°_ξ).
    """

    law_name = "log-pd"

    def __init__(
        self,
        program: ProgramMotion,
        K_p: float,
        K_d: float,
        frame: Frame = "body",
        *,
        feedforward: Literal["tsid", "exact"] = "tsid",
    ) -> None:
        super().__init__(program, frame)
        self.K_p = v.positive_float(K_p, "K_p")
        self.K_d = v.positive_float(K_d, "K_d")
        self.feedforward = feedforward
        self._exact = _feedforward_choice(feedforward)

    @classmethod
    def from_frequency(
        cls, program: ProgramMotion, omega_n: float, zeta: float, **kw: Any
    ) -> LogPD:
        """Gains with small-signal ω_n [rad/s], ζ: K_p = ω_n², K_d = 2ζω_n."""
        wn, z = _frequency(omega_n, zeta)
        return cls(program, wn * wn, 2.0 * z * wn, **kw)

    def _eps_body(self, ps: ProgramState, lam_u: FloatArray, om_body: FloatArray) -> FloatArray:
        return _log_pd(ps, lam_u, om_body, self.K_p, self.K_d, self._exact)

    def gains(self) -> dict[str, float]:
        """K_p [1/s²], K_d [1/s]."""
        return {"K_p": self.K_p, "K_d": self.K_d}

    def describe(self) -> dict[str, Any]:
        """Law, gains and feedforward form."""
        d = super().describe()
        d["feedforward"] = self.feedforward
        return d
