"""Pose (position and orientation) programs and the :class:`PoseState` they return.

A pose program is any object with ``at(t) -> PoseState`` (:class:`PoseProgram`). The state holds
the program frame Z's orientation λ° in the base (unit, wxyz) and its origin r° on base axes,
the program screw on PROGRAM axes (ω°_Z, v°_Z = R°ᵀ dr°/dt) and the time derivatives of those
components (ε°_Z, a°_Z = d/dt v°_Z = R°ᵀ r°'' − ω°_Z × v°_Z). Those are exactly what the pose law
subtracts from the tool's Pinocchio ``LOCAL`` velocity and spatial acceleration.

Shipped programs:

* :class:`PoseHold`: one pose at rest.
* :class:`PoseLine`: a rest-to-rest straight-line move of the origin with a plane Euler turn of
  the axes, both on the quintic profile of :class:`~manipquat.programs.PlaneEulerTurn`.
* :class:`PoseWaypoints`: through a list of poses without stopping (C², starting and ending at
  rest, timed to the given speed and acceleration limits), or with ``stop=True`` as
  :class:`PoseLine` legs that rest at every waypoint.
* :class:`PoseSamples`: sampled poses, interpolated by C² cubic splines of the position and of
  the (sign-continuous) quaternion components, normalized; every derivative is the exact
  derivative of that interpolant.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .. import _validate as v
from .. import dualquat as dq
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import InvalidTimeError, InvalidValueError, ShapeError
from .motions import PlaneEulerTurn, ProgramState, RotationChain, _rotate_f

__all__ = ["PoseHold", "PoseLine", "PoseProgram", "PoseSamples", "PoseState", "PoseWaypoints"]

_Z3 = np.zeros(3)


def _zeros() -> FloatArray:
    return np.zeros(3)


@dataclass(frozen=True)
class PoseState:
    """A pose program at one instant (keyword construction only).

    Attributes:
        lam: orientation λ° of the program frame Z in the base (unit quaternion, wxyz).
        pos: origin r° of the program frame on base axes [m].
        omega_body: ω°_Z, the program angular velocity on program axes [rad/s].
        v_body: v°_Z = R°ᵀ dr°/dt, the origin velocity on program axes [m/s].
        eps_body: ε°_Z = d/dt ω°_Z [rad/s²].
        a_body: a°_Z = d/dt v°_Z (the derivative of the components, not R°ᵀ r°'') [m/s²].
        t: the time [s] the state belongs to (informational).

    Raises:
        InvalidQuaternionError: ``lam`` is not a finite unit quaternion (tolerance 1e-6).
        ShapeError, InvalidValueError: vectors not finite of shape (3,).
    """

    _: KW_ONLY
    lam: FloatArray
    pos: FloatArray = field(default_factory=_zeros)
    omega_body: FloatArray = field(default_factory=_zeros)
    v_body: FloatArray = field(default_factory=_zeros)
    eps_body: FloatArray = field(default_factory=_zeros)
    a_body: FloatArray = field(default_factory=_zeros)
    t: float = math.nan

    def __post_init__(self) -> None:
        lam = v.quat_exact(self.lam, "PoseState.lam")
        quat._check_unit(lam, "PoseState.lam")
        vals = {"lam": lam / math.sqrt(float(lam @ lam))}
        for name in ("pos", "omega_body", "v_body", "eps_body", "a_body"):
            vals[name] = v.vec3_exact(getattr(self, name), f"PoseState.{name}")
        for name, val in vals.items():
            a = np.array(val, dtype=np.float64)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @classmethod
    def _trusted(cls, lam: FloatArray, pos: FloatArray, omega_body: FloatArray,
                 v_body: FloatArray, eps_body: FloatArray, a_body: FloatArray,
                 t: float) -> PoseState:  # fmt: skip
        """Build without checks from values the package computed itself (hot path)."""
        self = object.__new__(cls)
        d = self.__dict__
        d.update(lam=lam, pos=pos, omega_body=omega_body, v_body=v_body, eps_body=eps_body,
                 a_body=a_body, t=t)  # fmt: skip
        return self

    def negated(self) -> PoseState:
        """The same pose with the other sign of λ° (Λ° → −Λ°); rates unchanged."""
        return PoseState._trusted(-self.lam, self.pos, self.omega_body, self.v_body,
                                  self.eps_body, self.a_body, self.t)  # fmt: skip

    @property
    def dual_quaternion(self) -> FloatArray:
        """Λ° = λ° + s ½ r°∘λ° (8,)."""
        return dq._from_pose(self.lam, self.pos)

    @property
    def screw(self) -> FloatArray:
        """W°_Z = ω°_Z + s v°_Z (6,) = [angular, linear], program axes."""
        return np.concatenate((self.omega_body, self.v_body))

    @property
    def screw_rate(self) -> FloatArray:
        """E°_Z = dW°_Z/dt = ε°_Z + s a°_Z (6,)."""
        return np.concatenate((self.eps_body, self.a_body))

    def orientation(self) -> ProgramState:
        """The orientation part as a :class:`~manipquat.programs.ProgramState`."""
        r = quat._matrix1(self.lam)
        return ProgramState._trusted(self.lam, self.omega_body, self.eps_body,
                                     r @ self.omega_body, r @ self.eps_body, self.t)  # fmt: skip


@runtime_checkable
class PoseProgram(Protocol):
    """Anything with ``at(t) -> PoseState`` is a pose program."""

    def at(self, t: float) -> PoseState:
        """The program pose at time t [s]."""
        ...


def _state(t: float, lam: FloatArray, pos: FloatArray, omega: FloatArray, eps: FloatArray,
           dpos: FloatArray, ddpos: FloatArray) -> PoseState:  # fmt: skip
    """The PoseState of orientation λ (ω, ε on program axes) and origin r, r', r'' (base)."""
    return _state_f(t, lam.tolist(), pos.tolist(), omega.tolist(), eps.tolist(), dpos.tolist(),
                    ddpos.tolist())  # fmt: skip


def _state_f(t: float, lam: Sequence[float], pos: Sequence[float], omega: Sequence[float],
             eps: Sequence[float], dpos: Sequence[float],
             ddpos: Sequence[float]) -> PoseState:  # fmt: skip
    """:func:`_state` from plain floats (the hot path: no numpy call on a (3,) array)."""
    w, x, y, z = lam
    v0, v1, v2 = _rotate_f(w, -x, -y, -z, dpos)  # R°ᵀ r'
    a0, a1, a2 = _rotate_f(w, -x, -y, -z, ddpos)
    o0, o1, o2 = omega
    p0, p1, p2 = pos
    e0, e1, e2 = eps
    # a°_Z = d/dt (Rᵀ r') = Rᵀ r'' − ω × Rᵀ r'
    buf = np.array((w, x, y, z, p0, p1, p2, o0, o1, o2, v0, v1, v2, e0, e1, e2,
                    a0 - (o1 * v2 - o2 * v1), a1 - (o2 * v0 - o0 * v2),
                    a2 - (o0 * v1 - o1 * v0)))  # fmt: skip
    return PoseState._trusted(buf[:4], buf[4:7], buf[7:10], buf[10:13], buf[13:16], buf[16:], t)


class PoseHold:
    """Hold one pose: orientation ``lam`` (wxyz, normalized) and origin ``pos`` [m], at rest."""

    def __init__(self, lam: Any = (1.0, 0.0, 0.0, 0.0), pos: Any = (0.0, 0.0, 0.0)) -> None:
        q = v.quat_exact(lam, "lam")
        self._state = PoseState(lam=q / np.linalg.norm(q), pos=v.vec3_exact(pos, "pos"))

    def at(self, t: float) -> PoseState:
        """The constant state (t is checked, not used)."""
        v.time(t)
        return self._state


#: kernels.profile.quintic, loaded on first use (importing the programs must not load numba)
_quintic: Any = None


def _profile(tau: float) -> tuple[float, float, float]:
    global _quintic
    if _quintic is None:
        from ..kernels.profile import quintic

        _quintic = quintic
    s, ds, dds = _quintic(tau)
    return float(s), float(ds), float(dds)


class PoseLine:
    """Rest-to-rest move: the origin on a straight line, the axes by a plane Euler turn.

    r°(t) = r_s + (r_t − r_s) s(τ) and λ°(t) = λ_s ∘ exp(n Θ s(τ)/2) with the quintic
    s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = (t − t0)/T clamped to [0, 1] (the profile and the turn of
    :class:`~manipquat.programs.PlaneEulerTurn`). The duration T is the largest of ``duration``
    and the smallest ones that meet each given limit (peak speed (15/8) d/T, peak acceleration
    (10/√3) d/T² for the distance d and likewise for the angle Θ).

    Args:
        start_lam, start_pos: the start pose (wxyz, [m]).
        target_lam, target_pos: the target pose (the turn takes the short way).
        duration: T [s] (optional when a limit is given).
        t0: start time [s].
        max_speed: bound on |dr°/dt| [m/s]; max_accel: on |r°''| [m/s²].
        max_rate: bound on |ω°| [rad/s]; max_ang_accel: on |ε°| [rad/s²].
    """

    def __init__(self, start_lam: Any, start_pos: Any, target_lam: Any, target_pos: Any,
                 duration: float | None = None, *, t0: float = 0.0,
                 max_speed: float | None = None, max_accel: float | None = None,
                 max_rate: float | None = None,
                 max_ang_accel: float | None = None) -> None:  # fmt: skip
        self.start_pos = v.vec3_exact(start_pos, "start_pos").copy()
        self.target_pos = v.vec3_exact(target_pos, "target_pos").copy()
        self.delta = self.target_pos - self.start_pos
        dist = float(np.linalg.norm(self.delta))
        cands = [] if duration is None else [v.positive_time(duration, "duration")]
        if max_speed is not None:
            cands.append(PlaneEulerTurn.PEAK_RATE * dist / v.positive_float(max_speed, "max_speed"))
        if max_accel is not None:
            a = v.positive_float(max_accel, "max_accel")
            cands.append(math.sqrt(PlaneEulerTurn.PEAK_ACCEL * dist / a))
        # the rotation's own limits: PlaneEulerTurn computes its shortest T
        if max_rate is not None or max_ang_accel is not None:
            rot = PlaneEulerTurn(start_lam, target_lam, None, max_rate=max_rate,
                                 max_accel=max_ang_accel)  # fmt: skip
            cands.append(rot.duration if rot.angle > 0.0 else 0.0)
        if not cands:
            raise InvalidValueError(
                "PoseLine: give a duration [s] and/or max_speed, max_accel, max_rate, "
                "max_ang_accel"
            )
        dur = max(max(cands), PlaneEulerTurn.MIN_DURATION)
        if not math.isfinite(dur):
            raise InvalidTimeError(f"PoseLine: the move would take T = {dur} s")
        self.turn = PlaneEulerTurn(start_lam, target_lam, dur, t0=t0)
        self.t0, self.duration = self.turn.t0, dur

    def at(self, t: float) -> PoseState:
        """The program pose at t [s]."""
        ps = self.turn.at(t)
        T = self.duration
        s, ds, dds = _profile((ps.t - self.t0) / T)
        d = self.delta
        return _state(ps.t, ps.lam, self.start_pos + d * s, ps.omega_body, ps.eps_body,
                      d * (ds / T), d * (dds / (T * T)))  # fmt: skip


def _waypoints(poses: Sequence[Any]) -> tuple[FloatArray, FloatArray]:
    """The waypoints as (N+1, 4) unit quaternions, sign-continuous, and (N+1, 3) positions [m].

    Raises:
        InvalidValueError: fewer than two poses, a pose that is not a pair, a non-finite
            position, or a pose that repeats the one before it.
        InvalidQuaternionError: a quaternion that is zero, non-finite or not unit (1e-6).
    """
    try:
        items = list(poses)
    except TypeError:
        raise InvalidValueError("poses: expected a sequence of (lam, pos) pairs") from None
    if len(items) < 2:
        raise InvalidValueError(f"PoseWaypoints: need at least two poses, got {len(items)}")
    lams, pos = np.empty((len(items), 4)), np.empty((len(items), 3))
    for i, p in enumerate(items):
        try:
            lam, r = p
        except (TypeError, ValueError):
            raise InvalidValueError(f"poses[{i}]: expected a pair (lam (4,), pos (3,))") from None
        q = v.quat_exact(lam, f"poses[{i}].lam")
        quat._check_unit(q, f"poses[{i}].lam")
        lams[i], pos[i] = q / math.sqrt(float(q @ q)), v.vec3_exact(r, f"poses[{i}].pos")
    lams = quat.make_continuous(lams)
    for i in range(1, len(items)):
        if (float(np.linalg.norm(pos[i] - pos[i - 1])) <= 1e-12
                and float(quat.angle(quat._mul1(quat._conj(lams[i - 1]), lams[i]))) <= 1e-12):
            raise InvalidValueError(
                f"poses[{i}] repeats poses[{i - 1}]: consecutive waypoints must differ (to rest "
                "at a pose, use stop=True with dwell)"
            )  # fmt: skip
    return lams, pos


def _quintic_coefficients(y0: FloatArray, v0: FloatArray, a0: FloatArray, y1: FloatArray,
                          v1: FloatArray, a1: FloatArray, h: float) -> FloatArray:  # fmt: skip
    """Quintic Hermite interpolation on one segment of duration h [s].

    The (6, m) coefficients in τ = (t − t_i)/h of the quintics with the given values, first and
    second time derivatives at both ends (each of shape (m,)).
    """
    c1, c2 = v0 * h, a0 * (0.5 * h * h)
    y = y1 - (y0 + c1 + c2)
    dy = v1 * h - (c1 + 2.0 * c2)
    ddy = a1 * (h * h) - 2.0 * c2
    return np.stack((y0, c1, c2, 10.0 * y - 4.0 * dy + 0.5 * ddy,
                     -15.0 * y + 7.0 * dy - ddy, 6.0 * y - 3.0 * dy + 0.5 * ddy))  # fmt: skip


_Channel = tuple[float, ...]


def _channel(coefficients: FloatArray, h: float) -> _Channel:
    """The 15 floats of one quintic Σ c_k τ^k on a segment of duration h [s] (:func:`_channels`).

    The c_k, then the coefficients of its time derivatives, k c_k / h and k (k − 1) c_k / h².
    """
    c0, c1, c2, c3, c4, c5 = coefficients.tolist()
    hh = h * h
    return (c0, c1, c2, c3, c4, c5, c1 / h, 2.0 * c2 / h, 3.0 * c3 / h, 4.0 * c4 / h,
            5.0 * c5 / h, 2.0 * c2 / hh, 6.0 * c3 / hh, 12.0 * c4 / hh, 20.0 * c5 / hh)  # fmt: skip


def _channels(channels: Sequence[_Channel], x: float) -> list[tuple[float, float, float]]:
    """(y, dy/dt, d²y/dt²) of each channel's quintic at τ = x (Horner)."""
    return [(a0 + x * (a1 + x * (a2 + x * (a3 + x * (a4 + x * a5)))),
             b1 + x * (b2 + x * (b3 + x * (b4 + x * b5))), e2 + x * (e3 + x * (e4 + x * e5)))
            for a0, a1, a2, a3, a4, a5, b1, b2, b3, b4, b5, e2, e3, e4, e5 in channels]  # fmt: skip


class _Quintic:
    """One channel of a segment as an angle profile t -> (θ, θ', θ'') (for RotationChain)."""

    __slots__ = ("c", "h", "t0")

    def __init__(self, coefficients: FloatArray, t0: float, h: float) -> None:
        self.c, self.t0, self.h = (_channel(coefficients, h),), t0, h

    def __call__(self, t: float) -> tuple[float, float, float]:
        return _channels(self.c, min(max((t - self.t0) / self.h, 0.0), 1.0))[0]


class _Blend:
    """The C² blend through the waypoints at the knot times (see :class:`PoseWaypoints`)."""

    def __init__(self, lams: FloatArray, pos: FloatArray, times: FloatArray) -> None:
        n = len(times) - 1
        self.times, self.knots = times, times.tolist()
        self.t0, self.t_end = float(times[0]), float(times[-1])
        axes, angles = [], []
        for k in range(1, n + 1):  # the increments λ_{k−1} → λ_k = λ_{k−1}∘exp(n_k Θ_k/2)
            rel = quat._mul1(quat._conj(lams[k - 1]), lams[k])
            s = float(np.linalg.norm(rel[1:]))
            angles.append(2.0 * math.atan2(s, rel[0]))
            axes.append(rel[1:] / s if s > 0.0 else np.array([1.0, 0.0, 0.0]))
        # one scheme for every channel: the positions and the steps S_jk = [j >= k] whose
        # interpolants are the cumulative basis functions s_k(t) of the orientation
        data = np.hstack((pos, np.tri(n + 1, n, -1)))
        h = np.diff(times)
        d = np.diff(data, axis=0) / h[:, None]
        vel, acc = np.zeros_like(data), np.zeros_like(data)
        w = (h[:-1] + h[1:])[:, None]
        vel[1:-1] = (h[1:, None] * d[:-1] + h[:-1, None] * d[1:]) / w
        acc[1:-1] = 2.0 * (d[1:] - d[:-1]) / w
        # per segment: start, duration, the channels (3 of the position, then the angles of the
        # increments that move) and the chain of those increments
        self.segments: list[tuple[float, float, list[_Channel], RotationChain]] = []
        for i in range(n):
            c = _quintic_coefficients(data[i], vel[i], acc[i], data[i + 1], vel[i + 1],
                                      acc[i + 1], float(h[i]))  # fmt: skip
            ks = [k for k in (i, i + 1, i + 2) if 1 <= k <= n]  # the increments that move
            ang = [c[:, 2 + k] * angles[k - 1] for k in ks]
            chain = RotationChain([axes[k - 1] for k in ks],
                                  [_Quintic(a, float(times[i]), float(h[i])) for a in ang],
                                  lam_const=lams[max(i - 1, 0)])  # fmt: skip
            chans = [_channel(a, float(h[i])) for a in [*c[:, :3].T, *ang]]
            self.segments.append((self.knots[i], self.knots[i + 1] - self.knots[i], chans, chain))
        held = [np.array(x) for x in (lams[0], pos[0], lams[-1], pos[-1], _Z3)]
        for x in held:
            x.setflags(write=False)
        self.ends = (held[0], held[1]), (held[2], held[3])
        self.rest = held[4]

    def at(self, t: float) -> PoseState:
        tf = t if t.__class__ is float and math.isfinite(t) else v.time(t)
        if not self.t0 < tf < self.t_end:
            lam, pos = self.ends[tf > self.t0]
            z = self.rest
            return PoseState._trusted(lam, pos, z, z, z, z, tf)
        i = min(bisect.bisect_right(self.knots, tf) - 1, len(self.segments) - 1)
        t_i, h, chans, chain = self.segments[i]
        vals = _channels(chans, (tf - t_i) / h)
        (p0, v0, a0), (p1, v1, a1), (p2, v2, a2) = vals[:3]
        q, omega, eps = chain._rates(vals[3:])  # the angles: finite by construction
        return _state_f(tf, q, (p0, p1, p2), omega, eps, (v0, v1, v2), (a0, a1, a2))


class _Legs:
    """Rest-to-rest legs one after the other, with ``dwell`` [s] at each intermediate pose."""

    def __init__(self, legs: list[PoseLine]) -> None:
        self.legs = legs
        self.starts = [leg.t0 for leg in legs]
        self.t0, self.t_end = self.starts[0], legs[-1].t0 + legs[-1].duration

    def at(self, t: float) -> PoseState:
        tf = v.time(t)
        i = max(bisect.bisect_right(self.starts, tf) - 1, 0)
        return self.legs[i].at(tf)


def _limit_ratios(program: _Blend, limits: FloatArray, per_segment: int) -> FloatArray:
    """The (N,) factors by which each segment exceeds the limits (1: a limit is just reached).

    The peaks of |r°'|, |r°''|, |ω°|, |ε°| over ``per_segment`` samples of each segment, divided
    by ``limits``; the acceleration ratios under a square root (they scale with 1/T²).
    """
    k = program.knots
    out = np.zeros(len(k) - 1)
    for i in range(len(k) - 1):
        peaks = np.zeros(4)
        for t in np.linspace(k[i], k[i + 1], per_segment, endpoint=False).tolist():
            s = program.at(t)
            acc = s.a_body + quat._cross1(s.omega_body, s.v_body)  # R°ᵀ r°''
            peaks = np.maximum(peaks, [float(np.linalg.norm(x)) for x in
                                       (s.v_body, acc, s.omega_body, s.eps_body)])  # fmt: skip
        ratio = peaks / limits
        ratio[1::2] = np.sqrt(ratio[1::2])
        out[i] = ratio.max()
    return out


def _limit(x: Any, name: str) -> float:
    """A finite, strictly positive limit."""
    val = v.finite_float(x, name)
    if not val > 0.0:
        raise InvalidValueError(f"{name}: expected a limit > 0, got {val}")
    return val


class PoseWaypoints:
    """A pose program through waypoints, within speed and acceleration limits.

    By default (``stop=False``) the motion passes through the intermediate waypoints without
    stopping. It starts at rest at the first pose at ``t0`` and ends at rest at the last one at
    ``t_end`` (holding them before and after), and reaches pose k at ``times[k]``. It is C² in
    time: position, orientation, their rates and accelerations are continuous, also at ``t0``
    and ``t_end``.

    * Position: on each segment [t_k, t_k+1] a quintic with the waypoints' positions, and at
      each knot the velocity and acceleration of the parabola through the knot and its two
      neighbours (zero at the first and last waypoints). A segment depends on four waypoints.
    * Orientation: the cumulative form of Kim, Kim and Shin (1995),
      λ°(t) = λ_0 ∘ Π_k exp(n_k Θ_k s_k(t)/2), with exp(n_k Θ_k/2) = λ̄_{k−1}∘λ_k (short way) and
      s_k the same interpolation applied to the steps [j >= k]: s_k(t_j) = 1 for j >= k, 0 for
      j < k, so λ°(t_j) = λ_j exactly, and λ° is C² because each s_k is. At most three factors
      move on a segment (a :class:`~manipquat.programs.RotationChain` gives ω°_Z and ε°_Z
      exactly). For rotations about one axis it is the position scheme applied to the angle.
    * Times: each segment starts with the rest-to-rest :class:`PoseLine` time of its leg under
      the limits; four times over, each segment's duration is then multiplied by the factor
      by which its sampled peaks (64 samples) of |r°'|, |r°''|, |ω°|, |ε°| exceed or miss the
      limits (|r°''| and |ε°| under a square root; factors clipped to [0.5, 2]), which evens
      the segments out. Finally all durations are scaled by one common factor, the smallest
      that keeps the peaks sampled at 256 points a segment within the limits, plus 0.1 % for
      what the samples miss; so one limit is reached (within 0.1 %). With ``durations`` the
      segments keep those proportions and only get longer (the common factor is >= 1).

    With ``stop=True`` each leg is a :class:`PoseLine` of the shortest time that meets the
    limits (or ``durations[k]``): the motion comes to rest at every waypoint and rests there
    for ``dwell`` seconds.

    Args:
        poses: N + 1 >= 2 waypoints (lam (4,) unit quaternion wxyz, pos (3,) [m]); consecutive
            ones must differ. The orientation turns the short way between consecutive poses.
        durations: optional segment durations [s] (N), lower bounds when limits are given too.
        t0: start time [s].
        stop: rest at every waypoint (legs of :class:`PoseLine`) instead of passing through.
        dwell: rest at each intermediate pose [s] (``stop=True`` only).
        max_speed [m/s], max_accel [m/s²], max_rate [rad/s], max_ang_accel [rad/s²]: bounds on
            |r°'|, |r°''|, |ω°|, |ε°|.

    Attributes:
        times: (N + 1,) the times [s] the waypoints are reached (with ``stop=True``, the end of
            each leg). t0, t_end: start and end [s]. legs: the :class:`PoseLine` legs
            (``stop=True``; empty otherwise).

    Raises:
        InvalidValueError: fewer than two poses, a repeated pose, a non-finite position, a
            limit that is not positive and finite, no durations and no limits, ``dwell``
            without ``stop``, limits that bound none of the moving quantities.
        InvalidQuaternionError: a quaternion that is zero, non-finite or not unit (1e-6).
        InvalidTimeError: a duration that is not positive and finite, a negative ``dwell``.
    """

    SAMPLES_PER_SEGMENT = 256
    COARSE_SAMPLES = 64
    ITERATIONS = 4
    MARGIN = 1e-3

    def __init__(self, poses: Sequence[Any], *, durations: Sequence[float] | None = None,
                 t0: float = 0.0, stop: bool = False, dwell: float = 0.0,
                 max_speed: float | None = None, max_accel: float | None = None,
                 max_rate: float | None = None,
                 max_ang_accel: float | None = None) -> None:  # fmt: skip
        lams, pos = _waypoints(poses)
        n = len(lams) - 1
        durs = None
        if durations is not None:
            if len(durations) != n:
                raise InvalidValueError(
                    f"PoseWaypoints: durations needs {n} entries, got {len(durations)}"
                )
            durs = [v.positive_time(d, f"durations[{i}]") for i, d in enumerate(durations)]
        limits = {"max_speed": max_speed, "max_accel": max_accel, "max_rate": max_rate,
                  "max_ang_accel": max_ang_accel}  # fmt: skip
        lim = np.array([math.inf if x is None else _limit(x, name) for name, x in limits.items()])
        if durs is None and not np.isfinite(lim).any():
            raise InvalidValueError(
                "PoseWaypoints: give durations [s] and/or max_speed, max_accel, max_rate, "
                "max_ang_accel"
            )
        dw = v.time(dwell, "dwell")
        if dw < 0.0:
            raise InvalidTimeError(f"dwell: expected a duration >= 0 [s], got {dw}")
        if dw > 0.0 and not stop:
            raise InvalidValueError("dwell: the motion rests at the waypoints only with stop=True")
        start = v.time(t0, "t0")
        self.stop = bool(stop)
        self.legs: list[PoseLine] = []
        t = start
        if self.stop or durs is None:
            for k in range(n):
                leg = PoseLine(lams[k], pos[k], lams[k + 1], pos[k + 1],
                               None if durs is None else durs[k], t0=t,
                               **limits)  # fmt: skip
                self.legs.append(leg)
                t = t + leg.duration + dw
        self._impl: _Blend | _Legs
        if self.stop:
            self._impl = _Legs(self.legs)
            self.times = np.array([start] + [leg.t0 + leg.duration for leg in self.legs])
        else:
            shape = np.array(durs if durs is not None else [leg.duration for leg in self.legs])
            self.legs = []
            knots = np.concatenate(([0.0], np.cumsum(shape)))
            scale = 1.0 if durs is not None else 0.0
            if np.isfinite(lim).any():
                for _ in range(self.ITERATIONS if durs is None else 0):
                    r = _limit_ratios(_Blend(lams, pos, knots), lim, self.COARSE_SAMPLES)
                    shape = shape * np.clip(r, 0.5, 2.0)
                    knots = np.concatenate(([0.0], np.cumsum(shape)))
                r = _limit_ratios(_Blend(lams, pos, knots), lim, self.SAMPLES_PER_SEGMENT)
                scale = max(scale, float(r.max()) * (1.0 + self.MARGIN))
            if not (scale > 0.0 and math.isfinite(start + scale * knots[-1])):
                given = {k: x for k, x in limits.items() if x is not None}
                raise InvalidValueError(
                    "PoseWaypoints: the given limits bound none of the quantities that move "
                    f"({given}); give a limit on what moves, or durations"
                )
            self.times = start + scale * knots
            self.times.setflags(write=False)
            self._impl = _Blend(lams, pos, self.times)
        self.t0, self.t_end = self._impl.t0, self._impl.t_end

    def at(self, t: float) -> PoseState:
        """The program pose at t [s]."""
        return self._impl.at(t)


def _spline_second_derivatives(x: FloatArray, y: FloatArray, clamped: bool) -> FloatArray:
    """The knot second derivatives m (N, d) of the C² cubic spline through (x, y).

    ``clamped``: zero first derivative at both ends; else natural (m = 0 at the ends).
    Tridiagonal system solved by the Thomas algorithm.
    """
    n = len(x)
    h = np.diff(x)
    dy = np.diff(y, axis=0) / h[:, None]
    a = np.zeros(n)
    b = np.ones(n)
    c = np.zeros(n)
    r = np.zeros_like(y)
    a[1:-1], b[1:-1], c[1:-1] = h[:-1] / 6.0, (h[:-1] + h[1:]) / 3.0, h[1:] / 6.0
    r[1:-1] = dy[1:] - dy[:-1]
    if clamped:
        b[0], c[0], r[0] = h[0] / 3.0, h[0] / 6.0, dy[0]
        a[-1], b[-1], r[-1] = h[-1] / 6.0, h[-1] / 3.0, -dy[-1]
    for i in range(1, n):
        w = a[i] / b[i - 1]
        b[i] = b[i] - w * c[i - 1]
        r[i] = r[i] - w * r[i - 1]
    m = np.empty_like(y)
    m[-1] = r[-1] / b[-1]
    for i in range(n - 2, -1, -1):
        m[i] = (r[i] - c[i] * m[i + 1]) / b[i]
    return m


class _Spline:
    """A C² cubic spline through (x_i, y_i) (y (N, d)), with its first two derivatives."""

    def __init__(self, x: FloatArray, y: FloatArray, clamped: bool) -> None:
        self.x, self.y, self.knots = x, y, x.tolist()
        self.m = _spline_second_derivatives(x, y, clamped)

    def __call__(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        x, y, m = self.x, self.y, self.m
        i = min(max(bisect.bisect_right(self.knots, t) - 1, 0), len(x) - 2)
        h = x[i + 1] - x[i]
        A = (x[i + 1] - t) / h
        B = 1.0 - A
        val = A * y[i] + B * y[i + 1] + ((A**3 - A) * m[i] + (B**3 - B) * m[i + 1]) * (h * h / 6.0)
        d1 = (y[i + 1] - y[i]) / h + (
            -(3.0 * A * A - 1.0) * m[i] + (3.0 * B * B - 1.0) * m[i + 1]
        ) * (h / 6.0)
        d2 = A * m[i] + B * m[i + 1]
        return val, d1, d2


class PoseSamples:
    """A pose program through sampled poses, with consistent derivatives.

    The position is a C² cubic spline of the samples; the orientation is q(t)/|q(t)| with q a
    C² cubic spline of the quaternion components (made sign-continuous first). ω°_Z, ε°_Z,
    v°_Z and a°_Z are the exact derivatives of these interpolants, so the program is C² and
    satisfies 2λ°' = λ°∘ω°_Z to rounding. Outside [t_0, t_N] it holds the end pose at rest
    (with ``bc="clamped"``, the default, the velocity is continuous there).

    Args:
        times: N >= 2 strictly increasing sample times [s].
        lams: (N, 4) orientations (wxyz, any sign and non-zero length).
        positions: (N, 3) origins on base axes [m].
        bc: ``"clamped"`` (zero velocity at both ends) or ``"natural"`` (zero second derivative).
    """

    def __init__(self, times: Any, lams: Any, positions: Any, *, bc: str = "clamped") -> None:
        t = v.finite_array(times, "times")
        if t.ndim != 1 or len(t) < 2:
            raise ShapeError("times", "a 1-D array of at least 2 sample times", t.shape)
        if not np.all(np.diff(t) > 0.0):
            raise InvalidTimeError("times: the sample times must increase strictly")
        q = v.quat(lams, "lams")
        p = v.vec3(positions, "positions")
        if q.shape != (len(t), 4) or p.shape != (len(t), 3):
            raise ShapeError("lams, positions", f"shapes ({len(t)}, 4) and ({len(t)}, 3)",
                             f"{q.shape} and {p.shape}")  # fmt: skip
        if bc not in ("clamped", "natural"):
            raise InvalidValueError(f"bc: expected 'clamped' or 'natural', got {bc!r}")
        q = quat.make_continuous(q / np.linalg.norm(q, axis=-1, keepdims=True))
        self.times = t
        self._q = _Spline(t, q, bc == "clamped")
        self._p = _Spline(t, p, bc == "clamped")

    def at(self, t: float) -> PoseState:
        """The program pose at t [s]."""
        tf = v.time(t)
        t0, t1 = float(self.times[0]), float(self.times[-1])
        tc = min(max(tf, t0), t1)
        q, dq_, ddq = self._q(tc)
        p, dp, ddp = self._p(tc)
        if tf != tc:
            dq_, ddq, dp, ddp = (np.zeros(4), np.zeros(4), _Z3.copy(), _Z3.copy())
        n = math.sqrt(float(q @ q))
        u = q / n
        dn = float(u @ dq_)
        du = (dq_ - u * dn) / n
        ddn = float(du @ dq_ + u @ ddq)
        ddu = (ddq - u * ddn - 2.0 * dn * du) / n
        ub = quat._conj(u)
        omega = 2.0 * quat._mul1(ub, du)[1:]
        eps = 2.0 * (quat._mul1(quat._conj(du), du) + quat._mul1(ub, ddu))[1:]
        return _state(tf, u, p, omega, eps, dp, ddp)
