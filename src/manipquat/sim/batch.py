"""The rigid-body closed loop of law (2.14) vectorized over N independent bodies.

Each body i has its own program (a :class:`PlaneEulerTurnBatch` row: the paper's
rest-to-rest Euler turn), its own scalar gains k_i, l_i and its own initial
orientation λ⁺_i(t0) and body rate ω_X,i(t0). The loop is the continuous one of
:func:`manipquat.simulate` with a :class:`~manipquat.simulate.RigidBody` and
``mode="continuous"``: state y = (λ, ω_X, |λ|, ω0) per body,

    2λ' = λ∘ω_X,   ω_X' = ε_X (law (3.3)),   |λ|' = ½ ω0 |λ|,   ω0' (3.2),

integrated with the classical RK4 and the law evaluated in every stage. The
program sign is chosen per body by the ``"scal"`` rule (λ⁺(t0)·λ°(t0) >= 0)
unless given.

Layout: every quantity is a row of a (components, N) float64 array, so each
component is one contiguous vector; all work arrays are allocated once in
:class:`BatchEngine` and the step runs in place (``out=`` ufuncs, no
temporaries of size N in the hot loop).

Results per body (:class:`BatchResult`): the final state, and online metrics of
the attitude error φ(t) = angle(μ), μ = λ∘λ̄°: its peak, the settling time (last
time φ exceeds ``settle_tol`` times the larger of the initial error and the
program's turn angle), the overshoot (how far the
vector part of μ passes through zero against its initial direction, relative
to its initial size) and the peak commanded |ε|. Optionally μ is recorded every
``record_every`` steps.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidGainError, ShapeError
from ..programs.motions import PlaneEulerTurn

__all__ = ["BatchEngine", "BatchResult", "PlaneEulerTurnBatch", "simulate_batch"]


def _rows(x: Any, name: str, n: int, width: int | None) -> FloatArray:
    a = v.finite_array(x, name)
    if width is None:
        if a.ndim == 0:
            a = np.full(n, float(a))
        if a.shape != (n,):
            raise ShapeError(name, f"a scalar or shape ({n},)", a.shape)
        return np.ascontiguousarray(a, dtype=np.float64)
    if a.shape == (width,):
        a = np.broadcast_to(a, (n, width))
    if a.shape != (n, width):
        raise ShapeError(name, f"shape ({n}, {width}) or ({width},)", a.shape)
    return np.ascontiguousarray(a.T, dtype=np.float64)  # (width, n)


class PlaneEulerTurnBatch:
    """N :class:`~manipquat.program.PlaneEulerTurn` programs with per-body parameters.

    λ°_i(t) = λ_s,i ∘ exp(n_i θ_i(t)/2), θ_i = Θ_i s((t − t0_i)/T_i) with the quintic
    s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (rest before t0_i, at the target after t0_i + T_i).

    Args:
        start: λ_s, shape (N, 4) (normalized here).
        axis: unit Euler axes n_i in the program frame, shape (N, 3) (normalized).
        angle: Θ_i [rad], shape (N,) or a scalar.
        duration: T_i [s] > 0, shape (N,) or a scalar.
        t0: start times [s], shape (N,) or a scalar.
    """

    def __init__(self, start: Any, axis: Any, angle: Any, duration: Any, t0: Any = 0.0) -> None:
        st = v.finite_array(start, "start")
        if st.ndim != 2 or st.shape[1] != 4:
            raise ShapeError("start", "shape (N, 4)", st.shape)
        n = st.shape[0]
        self.n = n
        self.start = np.ascontiguousarray(quat.normalize(st).T)  # (4, N)
        ax = _rows(axis, "axis", n, 3)
        nrm = np.sqrt((ax * ax).sum(axis=0))
        if not (nrm > 1e-12).all():
            raise ConfigError("axis: every Euler axis must be non-zero")
        self.axis = ax / nrm  # (3, N), program frame
        self.angle = _rows(angle, "angle", n, None)
        self.duration = _rows(duration, "duration", n, None)
        if not (self.duration > 0).all():
            raise ConfigError("duration: every T_i must be > 0 [s]")
        self.t0 = _rows(t0, "t0", n, None)
        # λ_s ∘ (0, n): λ° = cos(θ/2) λ_s + sin(θ/2) (λ_s ∘ n)
        self._sn = np.ascontiguousarray(
            quat._mul(self.start.T, quat._pure(self.axis.T)).T
        )  # (4, N)
        self.axis_inertial = np.ascontiguousarray(quat._rotate(self.start.T, self.axis.T).T)
        self._w = np.empty((6, n))

    @classmethod
    def from_programs(cls, programs: Sequence[PlaneEulerTurn]) -> PlaneEulerTurnBatch:
        """Stack scalar :class:`PlaneEulerTurn` programs (same numbers as their ``at``)."""
        if not programs or not all(isinstance(p, PlaneEulerTurn) for p in programs):
            raise ConfigError("from_programs: expected a non-empty sequence of PlaneEulerTurn")
        return cls(
            np.array([p.start for p in programs]),
            np.array([p.axis for p in programs]),
            np.array([p.angle for p in programs]),
            np.array([p.duration for p in programs]),
            np.array([p.t0 for p in programs]),
        )

    def program(self, i: int) -> PlaneEulerTurn:
        """Body i's program as a scalar :class:`PlaneEulerTurn` (for references)."""
        p = object.__new__(PlaneEulerTurn)
        p.start = self.start[:, i].copy()
        p.axis = self.axis[:, i].copy()
        p.angle = float(self.angle[i])
        p.duration = float(self.duration[i])
        p.t0 = float(self.t0[i])
        p.target = quat._mul(p.start, quat.from_axis_angle(p.axis, p.angle))
        p.axis_inertial = self.axis_inertial[:, i].copy()
        return p

    def eval_into(self, t: float, out: FloatArray) -> None:
        """Write (λ° (4), ω°_Z (3), ε°_Z (3)) at time t into ``out`` (10, N), in place."""
        w = self._w
        tau, t2, th, dth, ddth, tmp = w[0], w[1], w[2], w[3], w[4], w[5]
        np.subtract(t, self.t0, out=tau)
        np.divide(tau, self.duration, out=tau)
        np.clip(tau, 0.0, 1.0, out=tau)
        np.multiply(tau, tau, out=t2)
        # s = τ³(10 − 15τ + 6τ²),  ds = 30τ²(1 − 2τ + τ²),  dds = 60τ(1 − 3τ + 2τ²)
        np.multiply(t2, 6.0, out=th)
        np.multiply(tau, -15.0, out=tmp)
        th += tmp
        th += 10.0
        th *= t2
        th *= tau
        th *= self.angle  # θ
        np.multiply(tau, -2.0, out=dth)
        dth += t2
        dth += 1.0
        dth *= t2
        dth *= 30.0
        dth *= self.angle
        dth /= self.duration  # θ'
        np.multiply(t2, 2.0, out=ddth)
        np.multiply(tau, -3.0, out=tmp)
        ddth += tmp
        ddth += 1.0
        ddth *= tau
        ddth *= 60.0
        ddth *= self.angle
        ddth /= self.duration
        ddth /= self.duration  # θ''
        np.multiply(th, 0.5, out=th)
        np.cos(th, out=tmp)
        np.sin(th, out=th)
        lam = out[0:4]
        np.multiply(self.start, tmp, out=lam)
        np.multiply(self._sn, th, out=out[4:8])  # scratch in the ω/ε rows
        lam += out[4:8]
        np.multiply(self.axis, dth, out=out[4:7])
        np.multiply(self.axis, ddth, out=out[7:10])


@dataclass(frozen=True)
class BatchResult:
    """Per-body outcome of :func:`simulate_batch` (arrays indexed by body along the last axis).

    Attributes:
        t_end: final time [s].
        lam: final unit orientation λ⁺ (4, N) (wxyz rows).
        omega: final body rate ω_X (3, N) [rad/s].
        tensor: final |λ| (N,); omega0: final ω0 (N,) [1/s].
        sign: program sign per body (N,).
        peak_error: max_t φ(t) [rad], φ = angle of μ = λ∘λ̄°.
        settling_time: last sampled time [s] after t0 with φ > settle_tol·max(φ(t0), Θ)
            (0 if never).
        overshoot: max_t max(0, −vect μ(t)·vect μ0)/|vect μ0|² (0 when μ0 = 1).
        peak_eps: max_t |ε_X(t)| [rad/s²] of the commanded acceleration.
        final_error: φ at the end [rad].
        t: recorded times (M,) or None; mu: recorded μ (M, 4, N) or None.
        steps: number of RK4 steps.
    """

    t_end: float
    lam: FloatArray
    omega: FloatArray
    tensor: FloatArray
    omega0: FloatArray
    sign: FloatArray
    peak_error: FloatArray
    settling_time: FloatArray
    overshoot: FloatArray
    peak_eps: FloatArray
    final_error: FloatArray
    t: FloatArray | None
    mu: FloatArray | None
    steps: int


class BatchEngine:
    """Preallocated RK4 integrator of N rigid bodies under the body-frame law (3.2)/(3.3).

    Args:
        programs: a :class:`PlaneEulerTurnBatch` of N programs.
        k, l: gains per body, shape (N,) or scalars (> 0).
        lam0: initial orientations λ⁺ (N, 4) or one (4,) for all.
        omega0: initial body rates ω_X (N, 3) or one (3,) [rad/s]; default at rest.
        sign: program signs (N,) of ±1; default the ``"scal"`` rule.
        t0: start time [s].
        gyro_bias: constant bias b (N, 3) [rad/s] of the rate the law sees (ω + b).
        misalignment: constant unit quaternion δ (N, 4): the law sees λ⁺∘δ.
    """

    def __init__(
        self,
        programs: PlaneEulerTurnBatch,
        k: Any,
        l: Any,
        lam0: Any,
        omega0: Any = None,
        *,
        sign: Any = None,
        t0: float = 0.0,
        gyro_bias: Any = None,
        misalignment: Any = None,
    ) -> None:
        if not isinstance(programs, PlaneEulerTurnBatch):
            raise ConfigError(
                f"programs: expected a PlaneEulerTurnBatch, got {type(programs).__name__}"
            )
        n = programs.n
        self.n = n
        self.programs = programs
        self.k = _rows(k, "k", n, None)
        self.l = _rows(l, "l", n, None)
        if not ((self.k > 0).all() and (self.l > 0).all()):
            raise InvalidGainError("k, l: every gain must be > 0")
        lam = _rows(lam0, "lam0", n, 4)
        lam /= np.sqrt((lam * lam).sum(axis=0))
        om = np.zeros((3, n)) if omega0 is None else _rows(omega0, "omega0", n, 3)
        self.t = v.time(t0, "t0")
        p0 = np.empty((10, n))
        programs.eval_into(self.t, p0)
        if sign is None:
            self.sign = np.where((lam * p0[:4]).sum(axis=0) >= 0.0, 1.0, -1.0)
        else:
            sg = _rows(sign, "sign", n, None)
            if not np.isin(sg, (-1.0, 1.0)).all():
                raise ConfigError("sign: expected values +1 or -1")
            self.sign = sg
        # state y = (λ 0:4, ω 4:7, |λ| 7, ω0 8), (9, N)
        self.y = np.empty((9, n))
        self.y[0:4] = lam
        self.y[4:7] = om
        self.y[7] = 1.0
        self.y[8] = 0.0
        # work arrays (allocated once)
        self._ys = np.empty((9, n))
        self._k = np.empty((4, 9, n))
        # program at t, t + h/2, t + h (slot 0 holds the current time)
        self._p = [p0, np.empty((10, n)), np.empty((10, n))]
        self._p[0][0:4] *= self.sign
        self._p_t = self.t
        self.peak_eps2 = np.zeros(n)
        self._en = np.empty(n)
        self._eps = np.empty((3, n))
        self._s = np.empty((12, n))
        self._half_k = 0.5 * self.k
        self._bias = None if gyro_bias is None else _rows(gyro_bias, "gyro_bias", n, 3)
        self._wm = np.empty((3, n))
        if misalignment is None:
            self._mis: FloatArray | None = None
        else:
            self._mis = quat.normalize(_rows(misalignment, "misalignment", n, 4).T)
        # initial error μ0 = λ⁺∘λ̄°, its vector part for the overshoot metric
        mu0 = self.error()
        self.v0 = mu0[1:].copy()
        self.v0n = (self.v0 * self.v0).sum(axis=0)

    # -------------------------------------------------------------- kernels

    def _program(self, t: float, slot: int) -> FloatArray:
        p = self._p[slot]
        self.programs.eval_into(t, p)
        p[0:4] *= self.sign
        return p

    def _rhs(self, y: FloatArray, p: FloatArray, dy: FloatArray, eps: FloatArray) -> None:
        """Dy = f(y) for all bodies, in place; ε_X into ``eps`` (law (3.2)/(3.3))."""
        s = self._s
        ten, om0 = y[7], y[8]
        # what the law sees: λ_m = λ∘δ (misalignment), ω_m = ω + b (gyro bias)
        if self._mis is None:
            q = y[0:4]
        else:
            q = quat._mul(y[0:4].T, self._mis).T
        if self._bias is None:
            w = y[4:7]
        else:
            w = self._wm
            np.add(y[4:7], self._bias, out=w)
        q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
        w0, w1, w2 = w[0], w[1], w[2]
        L = p[0:4]
        inv, s0, lt, g, r = s[0], s[1], s[2], s[3], s[4]
        dw = s[5:8]
        tmp3 = s[8:11]
        a = s[11]
        # 1/|λ| (the state quaternion is not unit) and scal(λ̄⁺∘λ°) = λ⁺·λ°
        np.einsum("ij,ij->j", q, q, out=inv)
        np.sqrt(inv, out=inv)
        np.divide(1.0, inv, out=inv)
        np.einsum("ij,ij->j", q, L, out=s0)
        # lt = (l/|λ|_tensor)/|q|
        np.divide(self.l, ten, out=lt)
        lt *= inv
        # δω = ω − ω°_Z, dw² → r (the ω0 rate)
        np.subtract(w, p[4:7], out=dw)
        np.einsum("ij,ij->j", dw, dw, out=r)
        np.add(om0, self.k, out=a)
        a *= om0
        r -= a
        r *= 0.5
        np.multiply(lt, s0, out=a)
        r += a
        r -= self.l
        dy[8] = r
        # |λ|' = ½ ω0 |λ|
        np.multiply(om0, ten, out=dy[7])
        dy[7] *= 0.5
        # ε = ε°_Z − ω×δω − (ω0 + k/2) δω + lt vect(λ̄⁺∘λ°);  ω×δω = ω°_Z × ω
        wz0, wz1, wz2 = p[4], p[5], p[6]
        e0, e1, e2 = eps[0], eps[1], eps[2]
        np.multiply(wz1, w2, out=e0)
        np.multiply(wz2, w1, out=a)
        e0 -= a
        np.multiply(wz2, w0, out=e1)
        np.multiply(wz0, w2, out=a)
        e1 -= a
        np.multiply(wz0, w1, out=e2)
        np.multiply(wz1, w0, out=a)
        e2 -= a
        np.subtract(p[7:10], eps, out=eps)
        np.add(om0, self._half_k, out=g)
        np.multiply(dw, g, out=tmp3)
        eps -= tmp3
        # vect(λ̄⁺∘λ°) = q0 Lv − L0 qv − qv × Lv  (times lt)
        L0, L1, L2, L3 = L[0], L[1], L[2], L[3]
        np.multiply(L[1:4], q0, out=tmp3)
        np.multiply(q[1:4], L0, out=dw)  # dw no longer needed: scratch
        tmp3 -= dw
        d0, d1, d2 = dw[0], dw[1], dw[2]
        np.multiply(q2, L3, out=d0)
        np.multiply(q3, L2, out=a)
        d0 -= a
        np.multiply(q3, L1, out=d1)
        np.multiply(q1, L3, out=a)
        d1 -= a
        np.multiply(q1, L2, out=d2)
        np.multiply(q2, L1, out=a)
        d2 -= a
        tmp3 -= dw
        tmp3 *= lt
        eps += tmp3
        dy[4:7] = eps
        # λ' = ½ λ∘(0, ω): scalar −½ qv·ω, vector ½ (q0 ω + qv × ω)  (true λ, ω)
        if self._mis is not None or self._bias is not None:
            q, w = y[0:4], y[4:7]
            q0, q1, q2, q3 = y[0], y[1], y[2], y[3]
            w0, w1, w2 = y[4], y[5], y[6]
        np.einsum("ij,ij->j", q[1:4], w, out=dy[0])
        dy[0] *= -0.5
        dv = dy[1:4]
        np.multiply(w, q0, out=dv)
        np.multiply(q2, w2, out=a)
        dv[0] += a
        np.multiply(q3, w1, out=a)
        dv[0] -= a
        np.multiply(q3, w0, out=a)
        dv[1] += a
        np.multiply(q1, w2, out=a)
        dv[1] -= a
        np.multiply(q1, w1, out=a)
        dv[2] += a
        np.multiply(q2, w0, out=a)
        dv[2] -= a
        dv *= 0.5

    def error(self) -> FloatArray:
        """μ = λ∘λ̄° (4, N) at the current state (λ = |λ| λ⁺, program with its sign)."""
        y = self.y
        lam = y[0:4] * (y[7] / np.sqrt((y[0:4] * y[0:4]).sum(axis=0)))
        return quat._mul(lam.T, quat._conj(self._p[0][0:4].T)).T

    def step(self, h: float) -> None:
        """Advance all bodies by one RK4 step of length h (in place).

        Also updates :attr:`peak_eps2`, the running max of |ε_X|² at the step starts.
        """
        y, ys, K, P = self.y, self._ys, self._k, self._p
        t = self.t
        p_a = P[0]
        if t != self._p_t:
            self._program(t, 0)
        p_m = self._program(t + 0.5 * h, 1)
        p_e = self._program(t + h, 2)
        eps = self._eps
        self._rhs(y, p_a, K[0], eps)
        np.einsum("ij,ij->j", eps, eps, out=self._en)
        np.maximum(self.peak_eps2, self._en, out=self.peak_eps2)
        c = 0.5 * h
        np.multiply(K[0], c, out=ys)
        ys += y
        self._rhs(ys, p_m, K[1], eps)
        np.multiply(K[1], c, out=ys)
        ys += y
        self._rhs(ys, p_m, K[2], eps)
        np.multiply(K[2], h, out=ys)
        ys += y
        self._rhs(ys, p_e, K[3], eps)
        # y += h/6 (k1 + 2 k2 + 2 k3 + k4)
        k2 = K[1]
        k2 += K[2]
        k2 *= 2.0
        k2 += K[0]
        k2 += K[3]
        k2 *= h / 6.0
        y += k2
        self.t = t + h
        # the program at t + h becomes the next step's start (slot 0)
        P[0], P[2] = P[2], P[0]
        self._p_t = self.t


def simulate_batch(
    programs: PlaneEulerTurnBatch,
    k: Any,
    l: Any,
    lam0: Any,
    omega0: Any = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    *,
    t0: float = 0.0,
    sign: Any = None,
    settle_tol: float = 0.02,
    metric_dt: float = 0.01,
    record_every: int | None = None,
    gyro_bias: Any = None,
    misalignment: Any = None,
    backend: str = "auto",
    progress: Callable[[float], None] | None = None,
) -> BatchResult:
    """Integrate N rigid bodies under law (3.2)/(3.3), each with its program and gains.

    The numbers equal :func:`manipquat.simulate` (``RigidBody()``,
    ``mode="continuous"``, a body-frame controller with ``sign_rule="scal"``)
    body by body, to rounding.

    Args:
        programs: N programs (:class:`PlaneEulerTurnBatch`).
        k: damping gains (N,) or a scalar [1/s].
        l: stiffness gains (N,) or a scalar [1/s²].
        lam0: initial λ⁺ (N, 4) or (4,).
        omega0: initial ω_X (N, 3) or (3,) [rad/s]; default at rest.
        duration: simulated time [s].
        dt: RK4 step [s].
        t0: start time [s].
        sign: program signs (N,), default the "scal" rule.
        settle_tol: settling band as a fraction of the larger of each body's initial
            error angle and program turn angle Θ.
        metric_dt: the error metrics are sampled every this long [s] (and at the end).
        record_every: record μ every this many steps (None: no recording).
        gyro_bias: constant gyro bias per body (N, 3) [rad/s] (see :class:`BatchEngine`).
        misalignment: attitude misalignment quaternions per body (N, 4).
        backend: ``"numpy"`` (in-place ufuncs), ``"numba"`` (compiled loop per body,
            bodies in parallel; optional dependency) or ``"auto"`` (numba when it is
            installed and nothing is recorded). Both give the same numbers (1e-12).
        progress: callback receiving the fraction done.

    Returns:
        :class:`BatchResult`.
    """
    T = v.positive_time(duration, "duration")
    h = v.positive_time(dt, "dt")
    n_steps = round(T / h)
    if n_steps < 1:
        raise ConfigError(f"duration {T} s is shorter than one step dt = {h} s")
    tol = v.positive_float(settle_tol, "settle_tol")
    every = max(1, round(v.positive_time(metric_dt, "metric_dt") / h))
    eng = BatchEngine(
        programs,
        k,
        l,
        lam0,
        omega0,
        sign=sign,
        t0=t0,
        gyro_bias=gyro_bias,
        misalignment=misalignment,
    )
    n = eng.n
    t_start = eng.t
    phi = _angle(eng.error())
    peak = phi.copy()
    # settling band: settle_tol x the larger of the initial error and the program turn
    band = tol * np.maximum(np.maximum(phi, np.abs(programs.angle)), 1e-12)
    last = np.where(phi > band, 0.0, -1.0)  # time (from t0) of the last exceedance
    over = np.zeros(n)
    if backend not in ("auto", "numpy", "numba"):
        raise ConfigError(f"backend: expected 'auto', 'numpy' or 'numba', got {backend!r}")
    kernel: Any = None
    if backend != "numpy" and record_every is None:
        try:
            kernel = importlib.import_module("manipquat.kernels.batch")
        except ImportError:
            if backend == "numba":
                raise ConfigError("backend='numba' needs numba (pip install numba)") from None
    elif backend == "numba":
        raise ConfigError("backend='numba' does not record μ: use record_every=None")
    if kernel is not None:
        return _run_numba(kernel, eng, programs, n_steps, h, every, band, peak, last, over, phi)
    vn = np.where(eng.v0n > 0.0, eng.v0n, 1.0)
    a = np.empty(n)
    rec_t: list[float] = []
    rec_mu: list[FloatArray] = []
    if record_every is not None:
        rec_t.append(eng.t)
        rec_mu.append(eng.error())
    report = max(1, n_steps // 100)
    for i in range(1, n_steps + 1):
        eng.step(h)
        if i % every == 0 or i == n_steps:
            mu = eng.error()
            phi = _angle(mu)
            np.maximum(peak, phi, out=peak)
            np.copyto(last, eng.t - t_start, where=phi > band)
            np.einsum("ij,ij->j", mu[1:], eng.v0, out=a)
            a /= -vn
            np.maximum(over, a, out=over)
        if record_every is not None and i % record_every == 0:
            rec_t.append(eng.t)
            rec_mu.append(eng.error())
        if progress is not None and i % report == 0:
            progress(i / n_steps)
    if progress is not None:
        progress(1.0)
    over[eng.v0n == 0.0] = 0.0
    y = eng.y
    lam = y[0:4] / np.sqrt((y[0:4] * y[0:4]).sum(axis=0))
    return BatchResult(
        t_end=eng.t,
        lam=lam,
        omega=y[4:7].copy(),
        tensor=y[7].copy(),
        omega0=y[8].copy(),
        sign=eng.sign.copy(),
        peak_error=peak,
        settling_time=np.maximum(last, 0.0),
        overshoot=over,
        peak_eps=np.sqrt(eng.peak_eps2),
        final_error=phi,
        t=np.array(rec_t) if record_every is not None else None,
        mu=np.array(rec_mu) if record_every is not None else None,
        steps=n_steps,
    )


def _run_numba(
    kernel: Any,
    eng: BatchEngine,
    programs: PlaneEulerTurnBatch,
    n_steps: int,
    h: float,
    every: int,
    band: FloatArray,
    peak: FloatArray,
    last: FloatArray,
    over: FloatArray,
    phi: FloatArray,
) -> BatchResult:
    n = eng.n
    bias = np.zeros((3, n)) if eng._bias is None else np.ascontiguousarray(eng._bias)
    mis = (
        np.tile(np.array([[1.0], [0.0], [0.0], [0.0]]), (1, n))
        if eng._mis is None
        else np.ascontiguousarray(eng._mis.T)
    )
    sensor = eng._bias is not None or eng._mis is not None
    peps = np.zeros(n)
    y = eng.y
    kernel.run(
        y, programs.start, programs._sn, programs.axis, programs.angle, programs.duration,
        programs.t0, eng.k, eng.l, eng.sign, bias, mis, sensor, eng.t, h, n_steps, every, band,
        np.ascontiguousarray(eng.v0), eng.v0n, peak, last, over, peps, phi,
    )  # fmt: skip
    t = eng.t
    for _ in range(n_steps):
        t = t + h
    eng.t = t
    over[eng.v0n == 0.0] = 0.0
    lam = y[0:4] / np.sqrt((y[0:4] * y[0:4]).sum(axis=0))
    return BatchResult(
        t_end=t,
        lam=lam,
        omega=y[4:7].copy(),
        tensor=y[7].copy(),
        omega0=y[8].copy(),
        sign=eng.sign.copy(),
        peak_error=peak,
        settling_time=np.maximum(last, 0.0),
        overshoot=over,
        peak_eps=np.sqrt(peps),
        final_error=phi,
        t=None,
        mu=None,
        steps=n_steps,
    )


def _angle(mu: FloatArray) -> FloatArray:
    """Attitude angle [rad] in [0, π] of the (non-unit) quaternions μ (4, N)."""
    vn = np.sqrt((mu[1:] * mu[1:]).sum(axis=0))
    return 2.0 * np.arctan2(vn, np.abs(mu[0]))
