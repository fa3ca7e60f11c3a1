"""The rigid-body closed loop of law (2.14) over N independent bodies: the batch engine.

Each body i has its own program (a :class:`PlaneEulerTurnBatch` row: the paper's
rest-to-rest Euler turn), its own scalar gains k_i, l_i and its own initial
orientation λ⁺_i(t0) and body rate ω_X,i(t0). The loop is the continuous one of
:func:`manipquat.simulate` with a :class:`~manipquat.sim.RigidBody` and
``mode="continuous"``: state y = (λ, ω_X, |λ|, ω0) per body,

    2λ' = λ∘ω_X,   ω_X' = ε_X (law (3.3)),   |λ|' = ½ ω0 |λ|,   ω0' (3.2),

integrated with the classical RK4 and the law evaluated in every stage. The
program sign is chosen per body by the ``"scal"`` rule (λ⁺(t0)·λ°(t0) >= 0)
unless given.

The step is written once (:mod:`manipquat.kernels.batch`) and runs in two engines:
``backend="numba"`` compiles it into one loop per body, bodies in parallel;
``backend="numpy"`` runs the same functions as plain Python on rows of shape (N,),
one array operation for all bodies. Tests keep both equal (1e-12) and equal to
:func:`manipquat.simulate` body by body.

Layout: every quantity is a row of a (components, N) float64 array.

Results per body (:class:`BatchResult`): the final state, and online metrics of
the attitude error φ(t) = angle(μ), μ = λ∘λ̄°: its peak, the settling time (last
time φ exceeds ``settle_tol`` times the larger of the initial error and the
program's turn angle), the overshoot (how far the
vector part of μ passes through zero against its initial direction, relative
to its initial size) and the peak commanded |ε|. Optionally μ is recorded every
``record_every`` steps (numpy engine).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidGainError, ShapeError
from ..kernels import batch as kb
from ..kernels._jit import HAVE_NUMBA, interpreted
from ..programs.motions import PlaneEulerTurn
from .result import step_count

__all__ = ["BatchEngine", "BatchResult", "PlaneEulerTurnBatch", "simulate_batch"]

#: the engine names of :func:`simulate_batch`
BACKENDS = ("auto", "numpy", "numba")

# the numpy engine: the batch kernels as plain Python, applied to rows of shape (N,)
_rk4 = interpreted(kb.rk4)
_turn = interpreted(kb.turn)
_error = interpreted(kb.error)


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
    """N :class:`~manipquat.programs.PlaneEulerTurn` programs with per-body parameters.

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
        p = _turn(t, tuple(self._params(np.ones(self.n))), False)
        for c in range(10):
            out[c] = p[c]

    def _params(self, sign: FloatArray) -> FloatArray:
        """The (16, N) program columns of :mod:`manipquat.kernels.batch` with the signs applied."""
        half = 0.5 * self.angle
        return np.concatenate(
            (
                self.start * sign,
                self._sn * sign,
                self.axis,
                self.t0[None],
                1.0 / self.duration[None],
                self.angle[None],
                np.cos(half)[None],
                np.sin(half)[None],
            )
        )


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
    """N rigid bodies under the body-frame law (3.2)/(3.3), advanced by RK4 (numpy engine).

    :meth:`step` runs the batch kernel (:mod:`manipquat.kernels.batch`) as plain Python on rows
    of shape (N,); :func:`simulate_batch` also runs it compiled. The state :attr:`y` (9, N) =
    (λ (4), ω_X (3), |λ|, ω0) is the only copy of the bodies' state.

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
        if sign is None:
            p0 = np.empty((10, n))
            programs.eval_into(self.t, p0)
            self.sign = np.where((lam * p0[:4]).sum(axis=0) >= 0.0, 1.0, -1.0)
        else:
            sg = _rows(sign, "sign", n, None)
            if not np.isin(sg, (-1.0, 1.0)).all():
                raise ConfigError("sign: expected values +1 or -1")
            self.sign = sg
        #: the program columns (16, N) and the sensor columns (7, N) of the batch kernel
        self.PR = np.ascontiguousarray(programs._params(self.sign))
        self.SEN = np.zeros((7, n))
        self.SEN[3] = 1.0
        self.sensor = gyro_bias is not None or misalignment is not None
        if gyro_bias is not None:
            self.SEN[0:3] = _rows(gyro_bias, "gyro_bias", n, 3)
        if misalignment is not None:
            mis = _rows(misalignment, "misalignment", n, 4)
            self.SEN[3:7] = mis / np.sqrt((mis * mis).sum(axis=0))
        # state y = (λ 0:4, ω 4:7, |λ| 7, ω0 8), (9, N)
        self.y = np.empty((9, n))
        self.y[0:4] = lam
        self.y[4:7] = om
        self.y[7] = 1.0
        self.y[8] = 0.0
        self._pr = tuple(self.PR)
        self._sen = tuple(self.SEN)
        self._pa = _turn(self.t, self._pr, False)  # the program at self._pa_t
        self._pa_t = self.t
        self.peak_eps2 = np.zeros(n)
        # initial error μ0 = λ⁺∘λ̄°, its vector part for the overshoot metric
        mu0 = self.error()
        self.v0 = mu0[1:].copy()
        self.v0n = (self.v0 * self.v0).sum(axis=0)

    def _program_now(self) -> Any:
        if self._pa_t != self.t:  # t was set from outside
            self._pa, self._pa_t = _turn(self.t, self._pr, False), self.t
        return self._pa

    def error(self) -> FloatArray:
        """μ = λ∘λ̄° (4, N) at the current state (λ = |λ| λ⁺, program with its sign)."""
        return np.array(_error(tuple(self.y), self._program_now())[:4])

    def angle(self) -> FloatArray:
        """The error angle φ of μ [rad] in [0, π] (N,) at the current state."""
        return np.asarray(_error(tuple(self.y), self._program_now())[4])

    def step(self, h: float) -> None:
        """Advance all bodies by one RK4 step of length h (in place).

        Also updates :attr:`peak_eps2`, the running max of |ε_X|² at the step starts.
        """
        y, en, pe = _rk4(
            self.t, h, tuple(self.y), self._program_now(), self._pr, self.k, self.l, self._sen,
            self.sensor, False,
        )  # fmt: skip
        for c in range(9):
            self.y[c] = y[c]
        np.maximum(self.peak_eps2, en, out=self.peak_eps2)
        self.t = self.t + h
        self._pa, self._pa_t = pe, self.t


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
        record_every: record μ every this many steps (None: no recording; numpy engine).
        gyro_bias: constant gyro bias per body (N, 3) [rad/s] (see :class:`BatchEngine`).
        misalignment: attitude misalignment quaternions per body (N, 4).
        backend: ``"numpy"`` (the batch kernel as plain Python on rows (N,)), ``"numba"``
            (the same kernel compiled, one loop per body, bodies in parallel) or ``"auto"``
            (numba when it is available and nothing is recorded). Both give the same
            numbers (1e-12).
        progress: callback receiving the fraction done (numpy engine; the compiled engine
            reports 0 and 1).

    Returns:
        :class:`BatchResult`.

    Raises:
        ConfigError: a bad duration, step, backend, or ``backend="numba"`` with
            ``record_every`` or without numba.
    """
    _, h, n_steps = step_count(duration, dt)
    tol = v.positive_float(settle_tol, "settle_tol")
    every = max(1, round(v.positive_time(metric_dt, "metric_dt") / h))
    if backend not in BACKENDS:
        choices = ", ".join(map(repr, BACKENDS))
        raise ConfigError(f"backend: expected one of {choices}, got {backend!r}")
    if backend == "numba" and record_every is not None:
        raise ConfigError("backend='numba' does not record μ: use record_every=None")
    if backend == "numba" and not HAVE_NUMBA:
        raise ConfigError("backend='numba' needs numba (pip install numba)")
    compiled = backend == "numba" or (backend == "auto" and HAVE_NUMBA and record_every is None)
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
    phi = eng.angle()
    peak = phi.copy()
    # settling band: settle_tol x the larger of the initial error and the program turn
    band = tol * np.maximum(np.maximum(phi, np.abs(programs.angle)), 1e-12)
    last = np.where(phi > band, 0.0, -1.0)  # time (from t0) of the last exceedance
    over = np.zeros(n)
    vn = np.where(eng.v0n > 0.0, eng.v0n, 1.0)
    rec_t: list[float] = []
    rec_mu: list[FloatArray] = []
    if compiled:
        if progress is not None:
            progress(0.0)
        kb.run(
            eng.y, eng.PR, eng.k, eng.l, eng.SEN, eng.sensor, eng.t, h, n_steps, every, band,
            np.ascontiguousarray(eng.v0), vn, peak, last, over, eng.peak_eps2, phi,
        )  # fmt: skip
        t = eng.t
        for _ in range(n_steps):  # the times the kernel stepped through
            t = t + h
        eng.t = t
    else:
        a = np.empty(n)
        if record_every is not None:
            rec_t.append(eng.t)
            rec_mu.append(eng.error())
        report = max(1, n_steps // 100)
        for i in range(1, n_steps + 1):
            eng.step(h)
            if i % every == 0 or i == n_steps:
                m = _error(tuple(eng.y), eng._pa)
                phi = np.asarray(m[4])
                np.maximum(peak, phi, out=peak)
                np.copyto(last, eng.t - t_start, where=phi > band)
                np.multiply(m[1], eng.v0[0], out=a)
                a += m[2] * eng.v0[1]
                a += m[3] * eng.v0[2]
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
    return BatchResult(
        t_end=eng.t,
        lam=y[0:4] / np.sqrt((y[0:4] * y[0:4]).sum(axis=0)),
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
