"""Program (desired) motions λ°(t) and the :class:`ProgramState` they return.

A program motion is any object with a method ``at(t) -> ProgramState`` (the
:class:`ProgramMotion` protocol); users may pass their own. The state holds the
program orientation λ° (unit, wxyz), the program angular velocity and
acceleration projected on the program frame Z (``omega_body`` = ω°_Z,
``eps_body`` = ε°_Z = dω°_Z/dt) and on the inertial frame ξ
(``omega_inertial`` = ω°_ξ = λ° ∘ ω°_Z ∘ λ̄°, ``eps_inertial`` = ε°_ξ), so that
2 λ°' = λ° ∘ ω°_Z = ω°_ξ ∘ λ°.

Shipped motions:

* :class:`PlaneEulerTurn`: the paper's program, a rest-to-rest rotation about one
  axis fixed in both frames (the Euler axis of start -> target).
* :class:`RotationChain`: λ°(t) = exp(n₁θ₁(t)/2) ∘ … ∘ exp(n_mθ_m(t)/2), each
  axis fixed in its own intermediate frame; a general motion with a
  time-varying rotation axis. :func:`precessing_spin` builds a spin about a
  body axis that precesses about an inertial axis.
* :class:`ConstantOrientation`: hold one attitude (stabilization).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import InvalidTimeError, InvalidValueError, ManipQuatError

__all__ = [
    "AngleProfile",
    "ConstantOrientation",
    "Linear",
    "PlaneEulerTurn",
    "ProgramMotion",
    "ProgramState",
    "RotationChain",
    "Sinusoid",
    "precessing_spin",
]


#: kernels.profile.quintic, loaded by PlaneEulerTurn.profile on first use (so that importing the
#: programs does not load numba)
_quintic: Any = None


def _rotate3(lam: FloatArray, w: FloatArray) -> FloatArray:
    """vect(λ ∘ w ∘ λ̄) for a unit λ (unchecked)."""
    return quat._to_matrix(lam) @ w


#: a 3-vector as plain floats (the hot paths avoid numpy calls on (3,) and (4,) arrays, which
#: cost ~1 µs each)
Vec3f = tuple[float, float, float]
Quatf = tuple[float, float, float, float]


def _mul_f(p0: float, p1: float, p2: float, p3: float, q0: float, q1: float, q2: float,
           q3: float) -> Quatf:  # fmt: skip
    """P ∘ q (Hamilton) in plain floats."""
    return (p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
            p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
            p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
            p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0)  # fmt: skip


def _rotate_f(w: float, x: float, y: float, z: float, a: Sequence[float]) -> Vec3f:
    """vect(q ∘ a ∘ q̄) for a unit q = (w, x, y, z), in plain floats (q̄: pass −x, −y, −z).

    a' = a + w t + u × t with u = (x, y, z), t = 2 u × a.
    """
    a0, a1, a2 = a
    t0, t1, t2 = 2.0 * (y * a2 - z * a1), 2.0 * (z * a0 - x * a2), 2.0 * (x * a1 - y * a0)
    return (a0 + w * t0 + (y * t2 - z * t1),
            a1 + w * t1 + (z * t0 - x * t2),
            a2 + w * t2 + (x * t1 - y * t0))  # fmt: skip


@dataclass(frozen=True)
class ProgramState:
    """The program motion at one instant.

    Only ``lam`` may be given positionally; the rates are keyword-only
    (``ProgramState(lam, omega_body=..., omega_inertial=...)``), so the order
    of the fields cannot be confused.

    Attributes:
        lam: program orientation λ° (unit quaternion, wxyz).
        omega_body: ω°_Z, program angular velocity on the program frame Z [rad/s].
        eps_body: ε°_Z = dω°_Z/dt [rad/s²].
        omega_inertial: ω°_ξ = λ°∘ω°_Z∘λ̄° [rad/s]; computed from ``omega_body`` if omitted.
        eps_inertial: ε°_ξ = dω°_ξ/dt = λ°∘ε°_Z∘λ̄° [rad/s²]; computed if omitted.
        t: the time [s] the state belongs to (informational).

    Raises:
        InvalidQuaternionError: ``lam`` is not a finite unit quaternion (tolerance 1e-6).
        ShapeError, InvalidValueError: vectors not finite of shape (3,).
        InvalidValueError: a given ``omega_inertial`` differs from R(λ°) ``omega_body``
            (or ``eps_inertial`` from R(λ°) ``eps_body``) by more than
            1e-9 (1 + |ω|) + |1 − |λ°|²| |ω| (the last term allows for a λ° that is
            unit only to within 1e-6).
    """

    lam: FloatArray
    _: KW_ONLY
    omega_body: FloatArray = field(default_factory=lambda: np.zeros(3))
    eps_body: FloatArray = field(default_factory=lambda: np.zeros(3))
    omega_inertial: FloatArray | None = None
    eps_inertial: FloatArray | None = None
    t: float = math.nan

    def __post_init__(self) -> None:
        lam = v.quat_exact(self.lam, "ProgramState.lam")
        quat._check_unit(lam, "ProgramState.lam")
        n2 = float(lam @ lam)
        lam = lam / math.sqrt(n2)
        wz = v.vec3_exact(self.omega_body, "ProgramState.omega_body")
        ez = v.vec3_exact(self.eps_body, "ProgramState.eps_body")
        r = quat._to_matrix(lam)
        wx = self._inertial(r @ wz, self.omega_inertial, "omega_inertial", "omega_body", n2)
        ex = self._inertial(r @ ez, self.eps_inertial, "eps_inertial", "eps_body", n2)
        for name, val in (
            ("lam", lam),
            ("omega_body", wz),
            ("eps_body", ez),
            ("omega_inertial", wx),
            ("eps_inertial", ex),
        ):
            val = np.array(val, dtype=np.float64)
            val.setflags(write=False)
            object.__setattr__(self, name, val)

    @staticmethod
    def _inertial(
        expected: FloatArray, given: Any, name: str, body_name: str, n2: float
    ) -> FloatArray:
        """The given inertial projections, checked against R(λ°) · body projections."""
        if given is None:
            return expected
        got = v.vec3_exact(given, f"ProgramState.{name}")
        mag = float(np.linalg.norm(expected))
        tol = 1e-9 * (1.0 + mag) + abs(1.0 - n2) * mag
        err = float(np.linalg.norm(got - expected))
        if not err <= tol:
            raise InvalidValueError(
                f"ProgramState.{name} = {got.tolist()} is not R(lam) {body_name} = "
                f"{expected.tolist()}: |difference| = {err:.3g} exceeds the tolerance "
                f"{tol:.3g} = 1e-9 (1 + |{body_name}|) + |1 - |lam|²| |{body_name}|; omit "
                f"{name} to have it computed"
            )
        return got

    @classmethod
    def _trusted(
        cls,
        lam: FloatArray,
        omega_body: FloatArray,
        eps_body: FloatArray,
        omega_inertial: FloatArray,
        eps_inertial: FloatArray,
        t: float,
    ) -> ProgramState:
        """Build without checks from values the package computed itself (hot path)."""
        self = object.__new__(cls)
        d = self.__dict__
        d["lam"] = lam
        d["omega_body"] = omega_body
        d["eps_body"] = eps_body
        d["omega_inertial"] = omega_inertial
        d["eps_inertial"] = eps_inertial
        d["t"] = t
        return self

    def negated(self) -> ProgramState:
        """The same program attitude with the other sign of λ° (−λ°); rates unchanged."""
        assert self.omega_inertial is not None and self.eps_inertial is not None
        return ProgramState._trusted(
            -self.lam,
            self.omega_body,
            self.eps_body,
            self.omega_inertial,
            self.eps_inertial,
            self.t,
        )


@runtime_checkable
class ProgramMotion(Protocol):
    """Anything with ``at(t) -> ProgramState`` is a program motion."""

    def at(self, t: float) -> ProgramState:
        """The program state at time t [s]."""
        ...


# ---------------------------------------------------------------------------
# Angle profiles: t -> (θ, θ', θ'')
# ---------------------------------------------------------------------------


class AngleProfile(Protocol):
    """A scalar angle θ(t) [rad] with its first two derivatives."""

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Return (θ, dθ/dt, d²θ/dt²) at t [s]."""
        ...


def _finite_fields(obj: Any, cls_name: str) -> None:
    """Replace each dataclass field of a frozen profile by a checked finite float."""
    for name in obj.__dataclass_fields__:
        val = v.finite_float(getattr(obj, name), f"{cls_name}.{name}")
        object.__setattr__(obj, name, val)


@dataclass(frozen=True)
class Linear:
    """θ(t) = offset + rate·t [rad]."""

    rate: float
    offset: float = 0.0

    def __post_init__(self) -> None:
        _finite_fields(self, "Linear")

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Return (θ, θ', θ'')."""
        return self.offset + self.rate * t, self.rate, 0.0


@dataclass(frozen=True)
class Sinusoid:
    """θ(t) = offset + rate·t + amplitude·sin(frequency·t + phase) [rad]."""

    amplitude: float
    frequency: float
    phase: float = 0.0
    offset: float = 0.0
    rate: float = 0.0

    def __post_init__(self) -> None:
        _finite_fields(self, "Sinusoid")

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Return (θ, θ', θ'')."""
        a, w = self.amplitude, self.frequency
        s, c = math.sin(w * t + self.phase), math.cos(w * t + self.phase)
        return (self.offset + self.rate * t + a * s, self.rate + a * w * c, -a * w * w * s)


# ---------------------------------------------------------------------------
# Motions
# ---------------------------------------------------------------------------


class ConstantOrientation:
    """Hold the attitude ``lam`` (the stabilization problem: ω° = ε° = 0)."""

    def __init__(self, lam: Any = (1.0, 0.0, 0.0, 0.0)) -> None:
        q = v.quat_exact(lam, "lam")
        self._state = ProgramState(lam=q / np.linalg.norm(q))

    def at(self, t: float) -> ProgramState:
        """The constant state (t is checked, not used)."""
        v.time(t)
        return self._state


class PlaneEulerTurn:
    """Rest-to-rest turn about the Euler axis from ``start`` to ``target`` (the paper's program).

    λ°(t) = λ_s ∘ exp(n θ(t)/2), where λ_s∘exp(nΘ/2) = λ_t, n is the unit Euler
    axis (the same projections in the program frame and, rotated by λ_s, a
    fixed inertial axis) and Θ ∈ [0, π] the short-way angle. The angle follows
    the quintic minimum-jerk profile

        θ(t) = Θ s(τ),  s(τ) = 10τ³ − 15τ⁴ + 6τ⁵,  τ = (t − t0)/T ∈ [0, 1],

    which starts and ends with zero rate and acceleration (C² in time; λ°, ω°
    and ε° are continuous). Its peaks are |θ'|max = (15/8) Θ/T and
    |θ''|max = (10/√3) Θ/T². With ``max_rate`` and/or ``max_accel`` the
    duration T is the smallest one that meets every given bound (and at least
    ``duration``, if given), but at least 1e-9 s. A turn (angle > 0) whose T
    would be infinite, or whose given ``duration`` is below 1e-9 s, raises
    InvalidTimeError; a zero-angle turn (a hold) accepts any positive duration.
    Before t0 the program rests at ``start``, after t0 + T at ``target``.

    Args:
        start: start orientation λ_s (quaternion, wxyz; normalized).
        target: target orientation λ_t (quaternion, wxyz; normalized). Its sign is
            irrelevant: the short way is taken.
        duration: T [s]; optional when a limit is given.
        t0: start time [s].
        max_rate: bound on |ω°| [rad/s].
        max_accel: bound on |ε°| [rad/s²].
    """

    PEAK_RATE = 15.0 / 8.0
    PEAK_ACCEL = 10.0 / math.sqrt(3.0)
    MIN_DURATION = 1e-9

    def __init__(
        self,
        start: Any,
        target: Any,
        duration: float | None = None,
        *,
        t0: float = 0.0,
        max_rate: float | None = None,
        max_accel: float | None = None,
    ) -> None:
        ls = quat.normalize(v.quat_exact(start, "start"))
        lt = quat.normalize(v.quat_exact(target, "target"))
        rel = quat._mul(quat._conj(ls), lt)
        if rel[0] < 0.0:
            rel = -rel
        s = float(np.linalg.norm(rel[1:]))
        self.angle = 2.0 * math.atan2(s, rel[0])
        self.axis = rel[1:] / s if s > 0.0 else np.array([1.0, 0.0, 0.0])
        self.start = ls
        self.target = quat._mul(ls, rel)
        self.t0 = v.time(t0, "t0")
        candidates = []
        if duration is not None:
            candidates.append(v.positive_time(duration, "duration"))
        if max_rate is not None:
            candidates.append(self.PEAK_RATE * self.angle / v.positive_float(max_rate, "max_rate"))
        if max_accel is not None:
            a = v.positive_float(max_accel, "max_accel")
            candidates.append(math.sqrt(self.PEAK_ACCEL * self.angle / a))
        if not candidates:
            raise InvalidValueError(
                "PlaneEulerTurn: give a duration [s] and/or max_rate [rad/s] / max_accel [rad/s²]"
            )
        dur = max(candidates)
        if self.angle == 0.0:
            dur = dur if math.isfinite(dur) and dur > 0.0 else self.MIN_DURATION  # a hold
        elif duration is None and math.isfinite(dur):
            # Limits only bound T from below: a longer T still meets them.
            dur = max(dur, self.MIN_DURATION)
        if not (math.isfinite(dur) and (self.angle == 0.0 or dur >= self.MIN_DURATION)):
            raise InvalidTimeError(
                f"PlaneEulerTurn: the turn by {self.angle:.6g} rad would take T = {dur:.6g} s "
                f"(duration={duration}, max_rate={max_rate}, max_accel={max_accel}); "
                f"T must be finite and >= {self.MIN_DURATION:g} s"
            )
        self.duration = dur
        self.axis_inertial = _rotate3(ls, self.axis)

    @classmethod
    def about_axis(
        cls,
        axis: Any,
        angle: float,
        duration: float | None = None,
        *,
        start: Any = (1.0, 0.0, 0.0, 0.0),
        **kw: Any,
    ) -> PlaneEulerTurn:
        """Turn by ``angle`` [rad] about ``axis`` given in INERTIAL projections, from ``start``.

        Angles above π are taken the short way (the attitude is what counts).
        """
        ls = quat.normalize(v.quat_exact(start, "start"))
        turn = quat.from_axis_angle(v.vec3_exact(axis, "axis"), v.finite_float(angle, "angle"))
        return cls(ls, quat._mul(turn, ls), duration, **kw)

    def profile(self, t: float) -> tuple[float, float, float]:
        """(θ [rad], θ' [rad/s], θ'' [rad/s²]) of the quintic profile at t [s].

        θ = Θ s(τ) with s from :func:`manipquat.kernels.profile.quintic` (the one definition,
        loaded on first use so that importing the programs does not load numba).
        """
        global _quintic
        quintic = _quintic
        if quintic is None:  # the first call (an import statement per call costs ~1 µs)
            from ..kernels.profile import quintic

            _quintic = quintic
        th, T = self.angle, self.duration
        s, ds, dds = quintic((t - self.t0) / T)
        return th * s, th * ds / T, th * dds / (T * T)

    def at(self, t: float) -> ProgramState:
        """Program state at t [s] (Eq. 2λ°' = λ°∘ω°_Z with ω°_Z = θ' n)."""
        t = v.time(t)
        th, dth, ddth = self.profile(t)
        half = 0.5 * th
        step = np.empty(4)
        step[0] = math.cos(half)
        step[1:] = self.axis * math.sin(half)
        lam = quat._mul1(self.start, step)
        return ProgramState._trusted(
            lam,
            self.axis * dth,
            self.axis * ddth,
            self.axis_inertial * dth,
            self.axis_inertial * ddth,
            t,
        )


class RotationChain:
    """λ°(t) = λ_c ∘ exp(n₁θ₁/2) ∘ … ∘ exp(n_mθ_m/2), each axis fixed in its own frame.

    With two or more non-parallel, moving factors the angular velocity changes
    direction in both frames (a time-varying rotation axis). With
    P_i = q_{i+1} ∘ … ∘ q_m (the tail after factor i) and C_i its rotation matrix,

        ω°_Z = Σ_i C_iᵀ n_i θ_i',
        ε°_Z = Σ_i (C_iᵀ n_i θ_i'' − w_i × C_iᵀ n_i θ_i'),  w_i = Σ_{j>i} C_jᵀ n_j θ_j'

    (w_i is the body angular velocity of P_i; d/dt (C_iᵀ a) = −w_i × C_iᵀ a).

    Args:
        axes: m axes n_i (each normalized), the i-th in the frame after factors < i.
        angles: m angle profiles, callables t -> (θ, θ', θ'').
        lam_const: constant leading factor λ_c (wxyz, normalized).

    Attributes:
        axes: the m unit axes (a tuple of read-only (3,) arrays).
        angles: the m angle profiles (a tuple).
        lam_const: λ_c (a read-only (4,) unit quaternion).
    """

    def __init__(
        self,
        axes: Sequence[Any],
        angles: Sequence[Callable[[float], tuple[float, float, float]]],
        lam_const: Any = (1.0, 0.0, 0.0, 0.0),
    ) -> None:
        if len(axes) != len(angles) or len(axes) == 0:
            raise InvalidValueError(
                f"RotationChain: need as many axes as angle profiles (>= 1), got "
                f"{len(axes)} axes and {len(angles)} profiles"
            )
        ax = [v.vec3_exact(a, f"axes[{i}]") for i, a in enumerate(axes)]
        for i, a in enumerate(ax):
            n = float(np.linalg.norm(a))
            if n < 1e-12:
                raise InvalidValueError(f"axes[{i}]: a rotation axis must be non-zero")
            ax[i] = a / n
            ax[i].setflags(write=False)
        for i, f in enumerate(angles):
            if not callable(f):
                raise TypeError(f"angles[{i}]: expected a callable t -> (θ, θ', θ''), got {f!r}")
        lam_c = quat.normalize(v.quat_exact(lam_const, "lam_const"))
        lam_c.setflags(write=False)
        self._axes, self._angles, self._lam_c = tuple(ax), tuple(angles), lam_c
        # the same numbers as plain floats for the hot path (read once here, not per call)
        lists = [a.tolist() for a in ax]
        self._axes_f: tuple[Vec3f, ...] = tuple((a[0], a[1], a[2]) for a in lists)
        w, x, y, z = lam_c.tolist()
        self._lam_f: Quatf = (w, x, y, z)

    @property
    def axes(self) -> tuple[FloatArray, ...]:
        """The m unit axes n_i (read-only)."""
        return self._axes

    @property
    def angles(self) -> tuple[Callable[[float], tuple[float, float, float]], ...]:
        """The m angle profiles t -> (θ, θ', θ'')."""
        return self._angles

    @property
    def lam_const(self) -> FloatArray:
        """The constant leading factor λ_c (read-only, unit)."""
        return self._lam_c

    def at(self, t: float) -> ProgramState:
        """Program state at t [s]."""
        if t.__class__ is not float or not math.isfinite(t):
            t = v.time(t)
        vals = []
        for i, f in enumerate(self._angles):
            try:
                th, dth, ddth = f(t)
                th, dth, ddth = float(th), float(dth), float(ddth)
            except ManipQuatError:
                raise
            except Exception as exc:
                raise InvalidValueError(
                    f"RotationChain: angles[{i}] ({f!r}) failed at t={t}: "
                    f"{type(exc).__name__}: {exc} (a profile must return three finite "
                    "floats (θ, θ', θ''))"
                ) from exc
            if not (math.isfinite(th) and math.isfinite(dth) and math.isfinite(ddth)):
                raise InvalidValueError(
                    f"RotationChain: angles[{i}] gave non-finite values "
                    f"({th}, {dth}, {ddth}) at t={t}"
                )
            vals.append((th, dth, ddth))
        lam, wz, ez = self._rates(vals)
        w, x, y, z = lam
        buf = np.array((w, x, y, z, *wz, *ez, *_rotate_f(w, x, y, z, wz),
                        *_rotate_f(w, x, y, z, ez)))  # fmt: skip
        return ProgramState._trusted(buf[:4], buf[4:7], buf[7:10], buf[10:13], buf[13:], t)

    def _rates(self, vals: Sequence[tuple[float, float, float]]) -> tuple[Quatf, Vec3f, Vec3f]:
        """(λ°, ω°_Z, ε°_Z) in plain floats from the m checked (θ_i, θ_i', θ_i'').

        The hot path of :meth:`at` (and of the waypoint programs, which evaluate their angles
        themselves): scalar arithmetic, one backward pass over the factors that builds the
        tails P_i as quaternions, n_b = C_iᵀ n_i = vect(P̄_i ∘ n_i ∘ P_i), and at the end
        λ° = λ_c ∘ P_0 (normalized).
        """
        axes = self._axes_f
        last = len(axes) - 1
        n0, n1, n2 = axes[last]
        th, dth, ddth = vals[last]
        sh = math.sin(0.5 * th)
        pw, px, py, pz = math.cos(0.5 * th), n0 * sh, n1 * sh, n2 * sh  # the tail P = q_m
        o0, o1, o2 = n0 * dth, n1 * dth, n2 * dth  # ω of the tail (on Z)
        e0, e1, e2 = n0 * ddth, n1 * ddth, n2 * ddth
        for i in range(last - 1, -1, -1):
            n = axes[i]
            b0, b1, b2 = _rotate_f(pw, -px, -py, -pz, n)  # C_iᵀ n_i
            th, dth, ddth = vals[i]
            e0 += b0 * ddth - (o1 * b2 - o2 * b1) * dth  # ε += n_b θ'' − w × n_b θ'
            e1 += b1 * ddth - (o2 * b0 - o0 * b2) * dth
            e2 += b2 * ddth - (o0 * b1 - o1 * b0) * dth
            o0 += b0 * dth
            o1 += b1 * dth
            o2 += b2 * dth
            sh = math.sin(0.5 * th)
            q0, q1, q2, q3 = math.cos(0.5 * th), n[0] * sh, n[1] * sh, n[2] * sh
            pw, px, py, pz = _mul_f(q0, q1, q2, q3, pw, px, py, pz)  # P ← q_i ∘ P
        w, x, y, z = self._lam_f
        w, x, y, z = _mul_f(w, x, y, z, pw, px, py, pz)  # λ° = λ_c ∘ P
        n2 = math.sqrt(w * w + x * x + y * y + z * z)
        return (w / n2, x / n2, y / n2, z / n2), (o0, o1, o2), (e0, e1, e2)


def precessing_spin(
    spin_rate: float = 1.0,
    precession_rate: float = 0.4,
    cone_angle: float = 0.5,
    *,
    precession_axis: Any = (0.0, 0.0, 1.0),
    spin_axis: Any = (0.0, 0.0, 1.0),
    tilt_axis: Any = (1.0, 0.0, 0.0),
    lam_const: Any = (1.0, 0.0, 0.0, 0.0),
) -> RotationChain:
    """A spin about a body axis that itself precesses about an inertial axis.

    λ°(t) = λ_c ∘ exp(a ψ/2) ∘ exp(b β/2) ∘ exp(e φ/2) with ψ = precession_rate·t,
    a constant cone angle β about ``tilt_axis`` and φ = spin_rate·t. The
    rotation axis of the program moves in both frames.

    Args:
        spin_rate: φ' [rad/s].
        precession_rate: ψ' [rad/s].
        cone_angle: β [rad], the angle between spin axis and precession axis.
        precession_axis: a, inertial axis of the precession (normalized).
        spin_axis: e, body axis of the spin (normalized).
        tilt_axis: b, axis of the constant tilt β (normalized).
        lam_const: leading constant orientation.
    """
    return RotationChain(
        [precession_axis, tilt_axis, spin_axis],
        [
            Linear(v.finite_float(precession_rate, "precession_rate")),
            Linear(0.0, v.finite_float(cone_angle, "cone_angle")),
            Linear(v.finite_float(spin_rate, "spin_rate")),
        ],
        lam_const=lam_const,
    )
