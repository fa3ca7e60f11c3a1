"""The pose laws engineers use instead of the biquaternion law, behind the pose protocol.

Each law commands the screw rate [ε_X, a_X] on tool axes (a_X = d/dt v_X, the LOCAL spatial
acceleration), exactly like :class:`~manipquat.control.PoseController` with ``frame="body"``,
so it runs through the same q̈ map (:meth:`Manipulator.pose_joint_accelerations`), the same
limits and the same :func:`~manipquat.simulate`. Kinematic forms (unit inertia).

Notation: λ⁺, r the measured tool pose (base), W_X = [ω_X, v_X] its LOCAL screw; λ°, r° the
program pose, W°_Z = [ω°_Z, v°_Z] and E°_Z = [ε°_Z, a°_Z] its screw and screw rate on program
axes (a :class:`~manipquat.programs.PoseState`).

* :class:`DecoupledPD`: a position PD on base axes plus the quaternion feedback of
  :mod:`manipquat.control.alternatives` for the orientation:
  r̈_d = r°'' + K_d (ṙ° − ṙ) + K_p (r° − r), a_X = Rᵀ r̈_d − ω_X × v_X, and
  ε_X = ε_ff − K s vect(q_e) − C δω. The position error Δr = r − r° then obeys
  Δr'' + K_d Δr' + K_p Δr = 0 exactly (base axes); the orientation error only to first order.
* :class:`SE3LogPD`: the task-space PD of acceleration-level controllers (TSID's
  ``TaskSE3Equality`` in its LOCAL frame) on the error pose Q_e = Λ̄°∘Λ⁺ (the tool in the
  program frame): [ε_X, a_X] = E_ff − K_p ⊙ log₆(Q_e) − K_d ⊙ δW, with δW = W_X − W_d,
  W_d = Q̄_e∘W°_Z∘Q_e (the program screw moved to the tool) and either the exact feedforward
  E_ff = Q̄_e∘E°_Z∘Q_e − W_X × W_d (d/dt W_d, ``feedforward="exact"``) or TSID's
  Q̄_e∘E°_Z∘Q_e (``"tsid"``). ⊙ takes (k_rot, k_pos) on the angular and linear parts.

Small-signal equivalence with the biquaternion law with split gains (x'' + (k/2) x' +
(l/2) x = 0 on each part): ω_n² = l/2, 2ζω_n = k/2; the ``from_frequency`` constructors give
each law the gains of one (ω_n, ζ) per channel.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np

from .. import _validate as v
from .. import dualquat as dq8
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import InvalidTimeError, InvalidValueError
from ..programs.pose import PoseState
from .alternatives import _log3_error, _quaternion_feedback

__all__ = ["DecoupledPD", "SE3LogPD", "log6"]

_EMPTY = np.empty(0)
_EMPTY.setflags(write=False)


def log6(q_e: Any) -> FloatArray:
    """The SE(3) logarithm [θ n, ρ] (6,) of a unit pose Q (dual quaternion, (8,)).

    θ n = log₃(R) (principal, θ in [0, π]) and ρ = V(θ n)⁻¹ p, p the translation of Q on its
    base axes, V⁻¹ = I − ½[φ]× + (1 − (θ/2) cot(θ/2)) [φ]×²/θ², so that exp of the twist
    (φ, ρ) is Q (the convention of ``pinocchio.log6``, in the screw order [angular, linear]).
    """
    p = np.asarray(q_e, dtype=np.float64)
    phi = _log3_error(p[:4])
    pos = dq8._position(p)
    th2 = float(phi @ phi)
    if th2 < 1e-16:
        coef = 1.0 / 12.0 + th2 / 720.0
    else:
        th = math.sqrt(th2)
        coef = (1.0 - 0.5 * th / math.tan(0.5 * th)) / th2
    pxp = quat._cross1(phi, pos)
    rho = pos - 0.5 * pxp + coef * quat._cross1(phi, pxp)
    return np.concatenate((phi, rho))


class _PoseLaw:
    """Shared plumbing of a memoryless pose law: the pose controller protocol of simulate()."""

    law_name: ClassVar[str] = "pose-law"
    controls_pose = True
    frame = "body"
    sign = 1.0

    def __init__(self, program: Any) -> None:
        if not callable(getattr(program, "at", None)):
            raise TypeError(
                f"program: expected a pose program with .at(t) -> PoseState, got "
                f"{type(program).__name__}"
            )
        self.program = program
        self._t: float | None = None

    def program_state(self, t: float) -> PoseState:
        """The program pose at t (checked type)."""
        ps = self.program.at(t)
        if not isinstance(ps, PoseState):
            raise TypeError(
                f"program.at(t) must return a manipquat.PoseState, got {type(ps).__name__}"
            )
        return ps

    def _command(
        self, ps: PoseState, lam: FloatArray, pos: FloatArray, om: FloatArray, vel: FloatArray
    ) -> FloatArray:
        raise NotImplementedError

    def gains(self) -> dict[str, float]:
        """The law's gains by name."""
        raise NotImplementedError

    def reset(self, t0: Any, lam: Any, pos: Any = None, omega_body: Any = None,
              v_body: Any = None) -> None:  # fmt: skip
        """Start at t0 (the measurements are checked, not used: the law is memoryless)."""
        self._t = v.time(t0, "t0")
        v.quat_exact(lam, "lam")

    def initial_states(self) -> FloatArray:
        """No integrated states: an empty array."""
        return np.empty(0)

    def evaluate(
        self, t: float, states: FloatArray, lam: FloatArray, pos: FloatArray,
        omega_body: FloatArray, v_body: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:  # fmt: skip
        """Pure law: ([ε_X, a_X], empty state rates). Unchecked."""
        return self._command(self.program_state(t), lam, pos, omega_body, v_body), _EMPTY

    def update(self, t: Any, lam: Any, pos: Any, omega_body: Any, v_body: Any,
               dt: Any) -> FloatArray:  # fmt: skip
        """The command [ε_X, a_X] (6,) at time t for the measured pose and LOCAL screw.

        Args:
            t: time of the sample [s]; must not go backwards.
            lam: tool orientation λ⁺ in the base (wxyz).
            pos: tool origin on base axes [m].
            omega_body: ω_X [rad/s] (Pinocchio LOCAL).
            v_body: v_X [m/s] (Pinocchio LOCAL).
            dt: time until the next update [s], > 0 (checked, unused).
        """
        tf = v.time(t, "t")
        v.positive_time(dt, "dt")
        lam_a = v.quat_exact(lam, "lam")
        lam_u = lam_a / math.sqrt(float(lam_a @ lam_a))
        r, om, vel = (v.vec3_exact(x, n) for x, n in
                      ((pos, "pos"), (omega_body, "omega_body"), (v_body, "v_body")))  # fmt: skip
        if self._t is None:
            self.reset(tf, lam_u, r, om, vel)
        assert self._t is not None
        if tf < self._t - 1e-9 * max(1.0, abs(self._t)):
            raise InvalidTimeError(f"t: time went backwards: t = {tf} after {self._t}")
        cmd = self._command(self.program_state(tf), lam_u, r, om, vel)
        if not np.isfinite(cmd).all():
            raise InvalidValueError(f"law gave a non-finite command at t = {tf}")
        self._t = tf
        return np.array(cmd)

    def set_states(self, t: float, states: Any = None, lam: Any = None) -> None:
        """Record the time (there are no states)."""
        self._t = float(t)

    def describe(self) -> dict[str, Any]:
        """JSON-able description (merged into the run's ``meta``)."""
        return {"law": self.law_name, "gains": self.gains()}

    def __repr__(self) -> str:
        g = ", ".join(f"{k}={val:.6g}" for k, val in self.gains().items())
        return f"{type(self).__name__}({g})"


class DecoupledPD(_PoseLaw):
    """Position PD on base axes + quaternion feedback for the orientation (module docs).

    Args:
        program: a pose program (``at(t) -> PoseState``).
        k_rot [1/s²], c_rot [1/s]: quaternion feedback gains K, C (θ'' = −(K/2)θ − Cθ').
        k_pos [1/s²], d_pos [1/s]: position PD gains K_p, K_d.
    """

    law_name = "decoupled-pd"

    def __init__(self, program: Any, k_rot: float, c_rot: float, k_pos: float,
                 d_pos: float) -> None:  # fmt: skip
        super().__init__(program)
        self.k_rot = v.positive_float(k_rot, "k_rot")
        self.c_rot = v.positive_float(c_rot, "c_rot")
        self.k_pos = v.positive_float(k_pos, "k_pos")
        self.d_pos = v.positive_float(d_pos, "d_pos")

    @classmethod
    def from_frequency(cls, program: Any, omega_rot: float, zeta_rot: float, omega_pos: float,
                       zeta_pos: float) -> DecoupledPD:  # fmt: skip
        """The gains of (ω_n, ζ) per channel: K = 2ω_n², C = 2ζω_n; K_p = ω_n², K_d = 2ζω_n."""
        return cls(program, 2.0 * omega_rot**2, 2.0 * zeta_rot * omega_rot, omega_pos**2,
                   2.0 * zeta_pos * omega_pos)  # fmt: skip

    def gains(self) -> dict[str, float]:
        """K, C (orientation), K_p, K_d (position)."""
        return {"k_rot": self.k_rot, "c_rot": self.c_rot, "k_pos": self.k_pos,
                "d_pos": self.d_pos}  # fmt: skip

    def _command(
        self, ps: PoseState, lam: FloatArray, pos: FloatArray, om: FloatArray, vel: FloatArray
    ) -> FloatArray:
        eps = _quaternion_feedback(ps.orientation(), lam, om, self.k_rot, self.c_rot, None)
        r = quat._matrix1(lam)
        r_p = quat._matrix1(ps.lam)
        dpos_p = r_p @ ps.v_body  # ṙ°
        ddpos_p = r_p @ (ps.a_body + quat._cross1(ps.omega_body, ps.v_body))  # r°''
        ddpos = ddpos_p + self.d_pos * (dpos_p - r @ vel) + self.k_pos * (ps.pos - pos)
        a_body = r.T @ ddpos - quat._cross1(om, vel)  # classical -> d/dt v_X
        return np.concatenate((eps, a_body))


class SE3LogPD(_PoseLaw):
    """The SE(3) log-PD on the error pose Q_e = Λ̄°∘Λ⁺ (module docs).

    Args:
        program: a pose program.
        kp_rot, kp_pos [1/s²]: proportional gains on the angular and linear parts of log₆.
        kd_rot, kd_pos [1/s]: derivative gains on δW.
        feedforward: ``"exact"`` (d/dt W_d) or ``"tsid"`` (Q̄_e∘E°∘Q_e only).
    """

    law_name = "se3-log-pd"

    def __init__(self, program: Any, kp_rot: float, kd_rot: float, kp_pos: float,
                 kd_pos: float, *,
                 feedforward: Literal["exact", "tsid"] = "exact") -> None:  # fmt: skip
        super().__init__(program)
        self.kp_rot = v.positive_float(kp_rot, "kp_rot")
        self.kd_rot = v.positive_float(kd_rot, "kd_rot")
        self.kp_pos = v.positive_float(kp_pos, "kp_pos")
        self.kd_pos = v.positive_float(kd_pos, "kd_pos")
        if feedforward not in ("exact", "tsid"):
            raise InvalidValueError(f"feedforward: expected 'exact' or 'tsid', got {feedforward!r}")
        self.feedforward = feedforward

    @classmethod
    def from_frequency(cls, program: Any, omega_rot: float, zeta_rot: float, omega_pos: float,
                       zeta_pos: float, **kwargs: Any) -> SE3LogPD:  # fmt: skip
        """The gains of (ω_n, ζ) per channel: K_p = ω_n², K_d = 2ζω_n."""
        return cls(program, omega_rot**2, 2.0 * zeta_rot * omega_rot, omega_pos**2,
                   2.0 * zeta_pos * omega_pos, **kwargs)  # fmt: skip

    def gains(self) -> dict[str, float]:
        """K_p, K_d of each channel."""
        return {"kp_rot": self.kp_rot, "kd_rot": self.kd_rot, "kp_pos": self.kp_pos,
                "kd_pos": self.kd_pos}  # fmt: skip

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {**super().describe(), "feedforward": self.feedforward}

    def _command(
        self, ps: PoseState, lam: FloatArray, pos: FloatArray, om: FloatArray, vel: FloatArray
    ) -> FloatArray:
        q_e = dq8._mul8(dq8._conj8(dq8._from_pose(ps.lam, ps.pos)), dq8._from_pose(lam, pos))
        if q_e[0] < 0.0:  # the same pose, the shortest rotation
            q_e = -q_e
        qc = dq8._conj8(q_e)
        w_d = dq8._sandwich8(qc, ps.screw)  # W°_Z moved to the tool (on tool axes)
        w = np.concatenate((om, vel))
        ff = dq8._sandwich8(qc, ps.screw_rate)
        if self.feedforward == "exact":  # d/dt W_d = Q̄_e∘E°∘Q_e − W_X × W_d
            ff = ff - dq8.screw_cross(w, w_d)
        err = log6(q_e)
        dw = w - w_d
        out = np.empty(6)
        out[:3] = ff[:3] - self.kp_rot * err[:3] - self.kd_rot * dw[:3]
        out[3:] = ff[3:] - self.kp_pos * err[3:] - self.kd_pos * dw[3:]
        return out
