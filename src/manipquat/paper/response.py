"""Closed-form response of the standard error equations (2.2), (2.3), and gain helpers.

With the correction laws of §2 the orientation error obeys one of the linear
standard forms (docs/equations.md §1)::

    (2.2)  2 μ''  + k ∘ μ'   + l ∘ (μ − 1)   = 0    body law, error μ = λ∘λ̄°
    (2.3)  2 μ*'' + μ*' ∘ k* + (μ* − 1) ∘ l* = 0    inertial law, error μ* = λ̄°∘λ

For scalar gains both reduce to ``x'' + (k/2) x' + (l/2) x = 0`` for every
component of x = μ − 1 (or μ* − 1): characteristic polynomial
``s² + (k/2) s + l/2``, natural frequency ω_n = √(l/2) and damping ratio
ζ = k / (2√(2l)). :func:`error_response` evaluates the closed form
``μ(t) = 1 + (μ0 − 1) f(t) + μ0' g(t)`` (f(0) = 1, f'(0) = 0, g(0) = 0,
g'(0) = 1) in the under-, critically and over-damped cases. Quaternion gains
k, l (4-arrays, wxyz) multiply from the left in (2.2) and from the right in
(2.3); the 8-state system ``z = (μ − 1, μ')`` is then solved exactly with a
matrix exponential (scaling and squaring, Padé degree 13).

Gains are validated by :func:`validate_gains`, which the laws and the
controller call as well. The 8-state matrices of (2.2) and (2.3) with the same
k, l have the same eigenvalues (the determinants of the left- and of the
right-multiplication matrix of a complexified quaternion q are both (q·q)²), so
stability does not depend on the side; the trajectories do.

Pure numpy; scipy is used only by the tests, as the independent reference.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, TypeAlias

import numpy as np

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import InvalidGainError, InvalidTimeError, InvalidValueError, ShapeError
from ..quaternion import _check_unit, _mul, _norm2
from . import tracking

__all__ = [
    "ErrorResponse",
    "error_response",
    "gains_from_frequency",
    "gains_from_settling_time",
    "initial_error",
    "natural_frequency_damping",
    "settling_time",
    "state_matrix",
    "validate_gains",
]

Gain: TypeAlias = float | FloatArray
"""A gain: a positive float, or a quaternion (4,) wxyz."""

_SIDES = ("left", "right")
_FRAMES = ("body", "inertial")
_ONE = np.array([1.0, 0.0, 0.0, 0.0])

# |ω_d² t²| below which f, g are evaluated from their power series in ω_d² t².
# Truncation after the 4th power: error < y⁵/10! < 3e-17 for |y| < 1e-2.
_SERIES_Y = 1e-2


# ---------------------------------------------------------------------------
# Result type
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ErrorResponse:
    """Solution of (2.2) or (2.3) sampled at times ``t``.

    For side="right" (the inertial law) ``mu`` holds μ* and ``dmu`` (μ*)'.
    Shapes follow ``t``: a scalar t gives ``mu`` (4,) and scalar ``tensor``; a
    1-D t of length N gives ``mu`` (N, 4) and ``tensor`` (N,).

    Attributes:
        t: times since the initial instant [s], shape () or (N,).
        mu: error quaternion μ(t) (or μ*(t)), shape t.shape + (4,).
        dmu: its derivative μ'(t) [1/s], shape t.shape + (4,).
        tensor: |μ(t)| = |λ(t)|, the paper's tensor, shape t.shape.
        omega0: ω0(t) = 2 μ·μ'/|μ|² = 2 d/dt ln|μ| [rad/s], shape t.shape
            (non-finite where μ = 0).
    """

    t: FloatArray
    mu: FloatArray
    dmu: FloatArray
    tensor: FloatArray
    omega0: FloatArray

    def __post_init__(self) -> None:
        shape = np.shape(self.t)
        for name in ("mu", "dmu"):
            if np.shape(getattr(self, name)) != (*shape, 4):
                raise ShapeError(name, f"shape {(*shape, 4)}", np.shape(getattr(self, name)))
        for name in ("tensor", "omega0"):
            if np.shape(getattr(self, name)) != shape:
                raise ShapeError(name, f"shape {shape}", np.shape(getattr(self, name)))


# ---------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------


def _check_choice(x: Any, name: str, choices: tuple[str, ...]) -> str:
    if not isinstance(x, str) or x not in choices:
        raise InvalidValueError(
            f"{name}: expected one of {', '.join(map(repr, choices))}, got {x!r}"
        )
    return x


def _gain(x: Any, name: str) -> Gain:
    """A finite scalar (float) or a finite quaternion gain (4,)."""
    if isinstance(x, (bool, np.bool_)):
        raise TypeError(f"{name}: expected a real number or a quaternion (4,), got bool")
    if isinstance(x, (float, int)):  # fast path: the laws validate on every call
        try:
            g = float(x)
        except OverflowError:  # an int beyond the float range
            raise InvalidGainError(f"{name}: expected a finite gain, got a value beyond the "
                                   "float range") from None  # fmt: skip
        if not math.isfinite(g):
            raise InvalidGainError(f"{name}: expected a finite gain, got {g}")
        return g
    a = v._to_float_array(x, name)
    if a.shape not in ((), (4,)):
        raise ShapeError(
            name, "a scalar gain or a quaternion gain of shape (4,) (w, x, y, z)", a.shape
        )
    if not np.isfinite(a).all():
        raise InvalidGainError(f"{name}: expected a finite gain, got {a.tolist()}")
    return float(a) if a.ndim == 0 else a.copy()


def _as_quat(g: Gain) -> FloatArray:
    if isinstance(g, float):
        return g * _ONE
    return g


def state_matrix(k: Any, l: Any, side: str = "left") -> FloatArray:
    """The 8×8 matrix A of z' = A z, z = (μ − 1, μ'), for (2.2) or (2.3).

    side="left" (2.2): μ'' = −½ (L(k) μ' + L(l)(μ − 1)) with L(q) p = q∘p.
    side="right" (2.3): μ*'' = −½ (R(k) μ*' + R(l)(μ* − 1)) with R(q) p = p∘q.
    Scalar gains act as the real quaternions (k, 0, 0, 0), (l, 0, 0, 0). No
    stability check is made here (see :func:`validate_gains`).

    Args:
        k: damping gain [1/s], scalar or quaternion (4,).
        l: stiffness gain [1/s²], scalar or quaternion (4,).
        side: "left" for (2.2), "right" for (2.3).

    Returns:
        A, shape (8, 8), with blocks [[0, I], [−½ M(l), −½ M(k)]].
    """
    side = _check_choice(side, "side", _SIDES)
    kq = _as_quat(_gain(k, "k"))
    lq = _as_quat(_gain(l, "l"))
    return _state_matrix(kq, lq, side)


def _mul_matrix(q: FloatArray, side: str) -> FloatArray:
    eye = np.eye(4)
    # Row j of the product with the basis is q∘e_j (left) or e_j∘q (right): the j-th column.
    rows = _mul(q[None, :], eye) if side == "left" else _mul(eye, q[None, :])
    return np.ascontiguousarray(rows.T)


def _state_matrix(kq: FloatArray, lq: FloatArray, side: str) -> FloatArray:
    a = np.zeros((8, 8))
    a[:4, 4:] = np.eye(4)
    a[4:, :4] = -0.5 * _mul_matrix(lq, side)
    a[4:, 4:] = -0.5 * _mul_matrix(kq, side)
    return a


@functools.lru_cache(maxsize=128)
def _least_stable_eigenvalue(
    kq: tuple[float, ...], lq: tuple[float, ...], side: str
) -> tuple[complex, float]:
    """Eigenvalue of largest real part of the 8-state matrix, and the margin tol (cached)."""
    a = _state_matrix(np.array(kq), np.array(lq), side)
    eig = np.linalg.eigvals(a)
    return complex(eig[int(np.argmax(eig.real))]), 1e-12 * (1.0 + float(np.abs(a).max()))


def validate_gains(k: Any, l: Any, side: str = "left") -> tuple[Gain, Gain]:
    """Check gains k, l of (2.2) (side="left") or (2.3) (side="right").

    Scalar gains must be finite and positive: k > 0 and l > 0 is necessary and
    sufficient for x'' + (k/2) x' + (l/2) x = 0 to be asymptotically stable.
    If either gain is a quaternion (4,), the other may be a scalar (taken as
    the real quaternion), and the 8-state system of :func:`state_matrix` must be
    asymptotically stable: every eigenvalue s must have Re s < −tol with
    tol = 1e-12 (1 + max |A_ij|) (a margin for the rounding of the eigenvalues).
    The eigenvalue check is cached per (k, l, side), so calling this on every
    control step costs a few µs (under 1 µs for Python floats).

    Args:
        k: damping gain k (or k*) [1/s], float or (4,) quaternion wxyz.
        l: stiffness gain l (or l*) [1/s²], float or (4,) quaternion wxyz.
        side: "left" (2.2, body law) or "right" (2.3, inertial law).

    Returns:
        (k, l), each a float or a float64 (4,) array as it was given.

    Raises:
        InvalidGainError: non-finite, non-positive or unstable gains; the message
            names the value and the condition (and the offending eigenvalue).
        ShapeError: a gain that is neither a scalar nor of shape (4,).
        InvalidValueError: side not "left" or "right".
    """
    side = _check_choice(side, "side", _SIDES)
    kk = _gain(k, "k")
    ll = _gain(l, "l")
    if isinstance(kk, float) and isinstance(ll, float):
        for name, val in (("k", kk), ("l", ll)):
            if not val > 0.0:
                raise InvalidGainError(
                    f"{name}: expected {name} > 0 (scalar gains give a stable error equation "
                    f"iff k > 0 and l > 0), got {name} = {val}"
                )
        return kk, ll
    kq, lq = _as_quat(kk), _as_quat(ll)
    worst, tol = _least_stable_eigenvalue(tuple(kq.tolist()), tuple(lq.tolist()), side)
    if not worst.real < -tol:
        eq = (
            "(2.2) 2μ'' + k∘μ' + l∘(μ−1) = 0"
            if side == "left"
            else ("(2.3) 2μ*'' + μ*'∘k* + (μ*−1)∘l* = 0")
        )
        raise InvalidGainError(
            f"gains k = {np.asarray(kk).tolist()}, l = {np.asarray(ll).tolist()} (side={side!r}) "
            f"do not make {eq} asymptotically stable: every eigenvalue of its 8-state matrix "
            f"needs Re s < 0, but s = {worst:.6g} has Re s = {worst.real:.3g}"
        )
    return kk, ll


def _times(t: Any) -> FloatArray:
    a = v._to_float_array(t, "t")
    if a.ndim > 1:
        raise ShapeError("t", "a scalar or a 1-D array of times [s]", a.shape)
    if not np.isfinite(a).all():
        raise InvalidTimeError(
            f"t: expected finite times [s], got {np.array2string(a, threshold=8)}"
        )
    if np.any(a < 0.0):
        raise InvalidTimeError(
            f"t: expected times >= 0 [s] since the initial instant, got min t = {a.min()}"
        )
    return a.copy()


def _quat4(x: Any, name: str) -> FloatArray:
    a = v.quat(x, name, nonzero=False)
    if a.shape != (4,):
        raise ShapeError(name, "shape (4,) (w, x, y, z)", a.shape)
    return a


# ---------------------------------------------------------------------------
# Scalar closed form and matrix exponential (internal)
# ---------------------------------------------------------------------------


def _scalar_basis(
    t: FloatArray, k: float, l: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """f, f', g, g' of x'' + (k/2) x' + (l/2) x = 0 (closed form of (2.2), scalar k, l).

    With a = k/4, ω_n² = l/2, ω_d² = ω_n² − a² = (ω_n − a)(ω_n + a):
    f = e^{−at}(C + aS), g = e^{−at} S, g' = e^{−at}(C − aS), f' = −ω_n² g, where
    C = cos ω_d t, S = sin(ω_d t)/ω_d (under-damped); C = cosh r t, S = sinh(r t)/r,
    r² = −ω_d² (over-damped). C and S are entire functions of y = ω_d² t²; for
    |y| < 1e-2 (which includes critical damping and its neighbourhood) their
    power series are used. The over-damped branch is written with the two real
    roots s1 = −ω_n²/(a + r), s2 = −(a + r) so that nothing overflows or cancels.
    If (ω_n − a)(ω_n + a) overflows (gains above ~1e154), ω_d or r is computed
    as max(ω_n, a)·√((1 − ρ)(1 + ρ)), ρ = min/max, which does not.
    """
    tt = np.asarray(t, dtype=np.float64).reshape(-1)
    a = 0.25 * k
    wn2 = 0.5 * l
    wn = math.sqrt(wn2)
    d = (wn - a) * (wn + a)
    if math.isfinite(d):
        y = d * tt * tt
    else:
        hi_, lo_ = max(wn, a), min(wn, a)
        rho = lo_ / hi_
        wd_abs = hi_ * math.sqrt((1.0 - rho) * (1.0 + rho))
        d = math.copysign(math.inf, wn - a)
        with np.errstate(over="ignore"):
            y = math.copysign(1.0, wn - a) * np.square(wd_abs * tt)
    small = np.abs(y) < _SERIES_Y
    ys = np.where(small, y, 0.0)
    e = np.exp(-a * tt)
    c = 1.0 + ys * (-1.0 / 2 + ys * (1.0 / 24 + ys * (-1.0 / 720 + ys / 40320)))
    s = tt * (1.0 + ys * (-1.0 / 6 + ys * (1.0 / 120 + ys * (-1.0 / 5040 + ys / 362880))))
    f = e * (c + a * s)
    g = e * s
    dg = e * (c - a * s)
    big = ~small
    if np.any(big):
        tb = tt[big]
        if d > 0.0:
            wd = math.sqrt(d) if math.isfinite(d) else wd_abs
            eb = e[big]
            cb = np.cos(wd * tb)
            sb = np.sin(wd * tb) / wd
            f[big] = eb * (cb + a * sb)
            g[big] = eb * sb
            dg[big] = eb * (cb - a * sb)
        else:
            r = math.sqrt(-d) if math.isfinite(d) else wd_abs
            s2 = -(a + r)
            s1 = -wn2 / (a + r)
            e1 = np.exp(s1 * tb)
            e2 = np.exp(s2 * tb)
            g[big] = e1 * (-np.expm1(-2.0 * r * tb)) / (2.0 * r)
            f[big] = (-s2 * e1 + s1 * e2) / (2.0 * r)
            dg[big] = (s1 * e1 - s2 * e2) / (2.0 * r)
    df = -wn2 * g
    shape = np.shape(t)
    return f.reshape(shape), df.reshape(shape), g.reshape(shape), dg.reshape(shape)


# Padé(13) coefficients and the 1-norm bound θ13 of Higham (2005), "The scaling and squaring
# method for the matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26(4), Table 2.1.
_PADE13 = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)
_THETA13 = 5.371920351148152


def _expm(m: FloatArray) -> FloatArray:
    """Matrix exponential of a stack (..., n, n): scaling and squaring with Padé degree 13.

    Each matrix is scaled by 2^-s so that its 1-norm is at most θ13, the
    [13/13] Padé approximant is evaluated (Higham 2005, Algorithm 2.3) and
    squared back s times. Matrices of one stack may need different s.
    """
    a = np.asarray(m, dtype=np.float64)
    n = a.shape[-1]
    lead = a.shape[:-2]
    a = a.reshape((-1, n, n))
    norm1 = np.abs(a).sum(axis=-2).max(axis=-1)
    with np.errstate(divide="ignore"):
        s = np.ceil(np.log2(norm1 / _THETA13))
    s = np.where(np.isfinite(s), np.maximum(s, 0.0), 0.0).astype(np.int64)
    a = a / np.ldexp(1.0, s)[:, None, None]
    b = _PADE13
    ident = np.broadcast_to(np.eye(n), a.shape)
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2
    u = a @ (
        a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2)
        + b[7] * a6
        + b[5] * a4
        + b[3] * a2
        + b[1] * ident
    )
    w = (
        a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2)
        + b[6] * a6
        + b[4] * a4
        + b[2] * a2
        + b[0] * ident
    )
    r = np.linalg.solve(w - u, w + u)
    for j in range(int(s.max(initial=0))):
        sel = s > j
        r[sel] = r[sel] @ r[sel]
    return r.reshape((*lead, n, n))


# ---------------------------------------------------------------------------
# Public: response and initial error
# ---------------------------------------------------------------------------


def error_response(
    mu0: Any, dmu0: Any, k: Any, l: Any, t: Any, *, side: str = "left"
) -> ErrorResponse:
    """Exact solution of the standard error equation (2.2) or (2.3).

    Scalar k, l: closed form μ(t) = 1 + (μ0 − 1) f(t) + μ0' g(t) (docs/equations.md §1),
    accurate to ~1e-15 (absolute, for |μ0 − 1|, |μ0'| of order 1) in every damping
    regime, including exactly and nearly critical damping (power series of f, g
    in ω_d² t² there).
    Quaternion k and/or l: z(t) = exp(A t) z(0) with A = :func:`state_matrix`
    and z = (μ − 1, μ'), for side="left" (2.2), 2μ'' + k∘μ' + l∘(μ − 1) = 0
    (body law, error μ), or side="right" (2.3), 2μ*'' + μ*'∘k* + (μ* − 1)∘l* = 0
    (inertial law, error μ*). For scalar gains the two sides coincide.

    Args:
        mu0: μ(0) (or μ*(0)), shape (4,) wxyz; see :func:`initial_error`.
        dmu0: μ'(0) (or (μ*)'(0)) [1/s], shape (4,).
        k: damping gain [1/s], float > 0 or quaternion (4,).
        l: stiffness gain [1/s²], float > 0 or quaternion (4,).
        t: time(s) since the initial instant [s], >= 0, scalar or 1-D in any order.
        side: "left" for (2.2), "right" for (2.3).

    Returns:
        ErrorResponse with t, mu, dmu, tensor = |μ| and omega0 = 2 μ·μ'/|μ|².

    Raises:
        InvalidGainError: gains that are not finite, positive or stable
            (see :func:`validate_gains`).
        InvalidTimeError: negative or non-finite times.
        ShapeError, InvalidQuaternionError: wrong shapes or non-finite μ0, μ0'.
    """
    kk, ll = validate_gains(k, l, side)
    if isinstance(mu0, (np.ndarray, list, tuple)) and len(mu0) == 8:  # a pose error M0
        raise ShapeError(
            "mu0", "shape (4,) (w, x, y, z)", (8,),
            "a pose error M0: use manipquat.paper.pose.pose_error_response, or "
            "PoseController.predicted_error",
        )  # fmt: skip
    m0 = _quat4(mu0, "mu0")
    d0 = _quat4(dmu0, "dmu0")
    tt = _times(t)
    x0 = m0 - _ONE
    if isinstance(kk, float) and isinstance(ll, float):
        with np.errstate(over="ignore", invalid="ignore"):  # huge gains: checked below
            f, df, g, dg = _scalar_basis(tt, kk, ll)
        mu = _ONE + x0 * f[..., None] + d0 * g[..., None]
        dmu = x0 * df[..., None] + d0 * dg[..., None]
    else:
        a = _state_matrix(_as_quat(kk), _as_quat(ll), side)
        z = _expm(tt.reshape(-1, 1, 1) * a) @ np.concatenate((x0, d0))
        z = z.reshape((*tt.shape, 8))
        mu = _ONE + z[..., :4]
        dmu = z[..., 4:].copy()
    if not (np.isfinite(mu).all() and np.isfinite(dmu).all()):
        raise InvalidValueError(
            f"error_response: the solution overflows float64 for k = {np.asarray(kk).tolist()}, "
            f"l = {np.asarray(ll).tolist()}, max t = {float(tt.max(initial=0.0)):.3g} s; "
            "use gains and times of moderate size"
        )
    n2 = _norm2(mu)
    with np.errstate(divide="ignore", invalid="ignore"):
        omega0 = 2.0 * np.einsum("...i,...i->...", mu, dmu) / n2
    return ErrorResponse(t=tt, mu=mu, dmu=dmu, tensor=np.sqrt(n2), omega0=np.asarray(omega0))


def initial_error(
    lam: Any, omega: Any, lam_prog: Any, omega_prog_body: Any, *, frame: str = "body"
) -> tuple[FloatArray, FloatArray]:
    """Initial data (μ0, μ0') of the closed form at the controller start t0.

    The controller starts with |λ|(t0) = 1 and ω0(t0) = 0, i.e. λ(t0) = λ+(t0)
    (docs/equations.md §1, "closed form", and §6 item 4), so ``lam`` is normalized here.

    frame="body" (law (2.14), equation (2.2), use side="left"):
        μ0 = λ+(0)∘λ̄°(0) (1.3),  μ0' = ½ λ+(0)∘(ω_vX(0) − ω°_Z(0))∘λ̄°(0) (1.13).
    frame="inertial" (law (2.15), equation (2.3), use side="right"):
        μ*0 = λ̄°(0)∘λ+(0) (1.4),  μ*0' = ½ λ̄°(0)∘(ω_vξ(0) − ω°_ξ(0))∘λ+(0) (1.15),
        with ω°_ξ = λ°∘ω°_Z∘λ̄°.

    The result satisfies |μ0| = 1 and μ0·μ0' = 0.

    Args:
        lam: measured orientation λ(t0), (4,) wxyz, any non-zero length.
        omega: measured angular velocity ω_v(t0) [rad/s], (3,): body projections
            ω_vX for frame="body", inertial projections ω_vξ for frame="inertial".
        lam_prog: program orientation λ°(t0), (4,), unit (within 1e-6).
        omega_prog_body: program angular velocity ω°_Z(t0) projected on the program
            frame Z [rad/s], (3,), for both frames.
        frame: "body" or "inertial".

    Returns:
        (mu0, dmu0), each (4,): (μ(0), μ'(0)) or (μ*(0), (μ*)'(0)).
    """
    frame = _check_choice(frame, "frame", _FRAMES)
    lam_plus = v.quat_exact(lam, "lam")
    lam_plus = lam_plus / math.sqrt(float(_norm2(lam_plus)))
    lp = v.quat_exact(lam_prog, "lam_prog")
    _check_unit(lp, "lam_prog")
    w = v.vec3_exact(omega, "omega")
    wp = v.vec3_exact(omega_prog_body, "omega_prog_body")
    if frame == "body":
        m0 = tracking.mu(lam_plus, lp)
        dm0 = tracking.mu_dot(lam_plus, lp, tracking.delta_omega_body(w, wp))
    else:
        m0 = tracking.mu_body(lam_plus, lp)
        wp_inertial = tracking.body_to_inertial(lp, wp)
        dm0 = tracking.mu_body_dot(lam_plus, lp, tracking.delta_omega_inertial_cap(w, wp_inertial))
    return m0, dm0


# ---------------------------------------------------------------------------
# Gain helpers (scalar k, l)
# ---------------------------------------------------------------------------


def gains_from_frequency(omega_n: float, zeta: float) -> tuple[float, float]:
    """Scalar gains with natural frequency ω_n and damping ratio ζ.

    The characteristic polynomial of (2.2) is s² + (k/2) s + l/2, so
    l = 2 ω_n² and k = 4 ζ ω_n.

    Args:
        omega_n: natural frequency ω_n [rad/s], > 0.
        zeta: damping ratio ζ [-], > 0 (1 = critical damping).

    Returns:
        (k [1/s], l [1/s²]).
    """
    wn = v.positive_float(omega_n, "omega_n")
    z = v.positive_float(zeta, "zeta")
    k, l = 4.0 * z * wn, 2.0 * wn * wn
    if not (math.isfinite(k) and math.isfinite(l) and k > 0.0 and l > 0.0):
        raise InvalidGainError(
            f"omega_n = {wn}, zeta = {z} give gains k = {k}, l = {l} outside float64 "
            "(need finite k > 0, l > 0; roughly 1e-150 < omega_n < 1e150)"
        )
    return k, l


def natural_frequency_damping(k: float, l: float) -> tuple[float, float]:
    """Natural frequency ω_n = √(l/2) [rad/s] and damping ratio ζ = k/(2√(2l)) of (2.2).

    Args:
        k: scalar damping gain [1/s], > 0.
        l: scalar stiffness gain [1/s²], > 0.

    Returns:
        (omega_n [rad/s], zeta [-]).
    """
    kk = v.positive_float(k, "k")
    ll = v.positive_float(l, "l")
    return math.sqrt(0.5 * ll), kk / (2.0 * math.sqrt(2.0) * math.sqrt(ll))


def _tolerance(tol: Any) -> float:
    x = v.finite_float(tol, "tol")
    if not 0.0 < x < 1.0:
        raise InvalidValueError(
            f"tol: expected 0 < tol < 1 (a fraction of the initial error), got {x}"
        )
    return x


_ZETA_MIN = 1e-9
_ZETA_MAX = 1e9


def _settling_zeta(zeta: float) -> float:
    """ζ within [1e-9, 1e9], where :func:`_settling_dimensionless` is accurate and fast."""
    if not _ZETA_MIN <= zeta <= _ZETA_MAX:
        raise InvalidGainError(
            f"zeta: the settling time is computed for damping ratios "
            f"{_ZETA_MIN:g} <= zeta <= {_ZETA_MAX:g}, got zeta = {zeta:.6g}"
        )
    return zeta


def _settling_dimensionless(zeta: float, tol: float) -> float:
    """ω_n t_s: last τ with |f(τ)| = tol for ω_n = 1 (f of :func:`_scalar_basis`).

    Under-damped: the extrema of f are at τ_n = nπ/ω_d with |f(τ_n)| = e^{−ζ n π/ω_d},
    and ±f is monotone between them; the crossing lies after the last extremum
    that is still >= tol. Otherwise f decreases monotonically from 1 to 0.
    """
    kk = 4.0 * zeta  # l = 2 so that ω_n = 1

    def fval(tau: float) -> float:
        return float(_scalar_basis(np.array(tau), kk, 2.0)[0])

    wd2 = (1.0 - zeta) * (1.0 + zeta)
    if wd2 > 0.0:
        half = math.pi / math.sqrt(wd2)
        decay = zeta * half  # ln of the ratio of successive extrema of |f|
        n = int(-math.log(tol) / decay)  # not log(1/tol): 1/tol overflows for subnormal tol
        for _ in range(4):  # rounding of the closed form; one step is enough
            if math.exp(-(n + 1) * decay) >= tol:
                n += 1
            elif n > 0 and math.exp(-n * decay) < tol:
                n -= 1
            else:
                break
        lo, hi, sign = n * half, (n + 1) * half, (-1.0) ** n
    else:
        lo, hi, sign = 0.0, 1.0, 1.0
        for _ in range(1100):  # f(τ) <= e^{−τ/(4ζ)}-ish: ~40 doublings for ζ <= 1e9
            if not fval(hi) > tol:
                break
            lo, hi = hi, 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break
        if sign * fval(mid) >= tol:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def settling_time(k: float, l: float, tol: float = 0.02) -> float:
    """Settling time of the scalar error equation (2.2) with gains k, l.

    Definition used: for an initial error with zero rate error (μ0' = 0),
    μ(t) − 1 = (μ0 − 1) f(t) exactly, and t_s is the time after which
    |μ(t) − 1| ≤ tol |μ0 − 1| for good, i.e. the last instant with |f(t)| = tol.
    It is computed to machine precision (bisection on the interval between two
    extrema of f, where f is monotone), not from an envelope estimate. For
    ζ < 1 it jumps where an overshoot peak e^{−ζnπ/√(1−ζ²)} equals tol; it is
    continuous for ζ ≥ 1. It scales exactly as 1/ω_n at fixed ζ.

    Args:
        k: scalar damping gain [1/s], > 0.
        l: scalar stiffness gain [1/s²], > 0.
        tol: fraction of the initial error, 0 < tol < 1 (0.02 = 2 %).

    Returns:
        t_s [s].

    Raises:
        InvalidGainError: k, l not finite and positive, or a damping ratio
            ζ = k/(2√(2l)) outside [1e-9, 1e9].
        InvalidValueError: tol outside (0, 1), or t_s overflows float64.
    """
    wn, zeta = natural_frequency_damping(k, l)
    ts = _settling_dimensionless(_settling_zeta(zeta), _tolerance(tol)) / wn
    if not math.isfinite(ts):
        raise InvalidValueError(
            f"settling_time: t_s overflows float64 for k = {k}, l = {l} (omega_n = {wn:.3g})"
        )
    return ts


def gains_from_settling_time(
    ts: float, zeta: float = 1.0, tol: float = 0.02
) -> tuple[float, float]:
    """Scalar gains (k, l) with damping ratio ζ whose :func:`settling_time` is ``ts``.

    The exact inverse of :func:`settling_time` at fixed ζ: ω_n = (ω_n t_s)(ζ) / ts,
    then :func:`gains_from_frequency`. The default ζ = 1 (critical damping) gives
    the fastest error motion without overshoot: μ moves monotonically from μ0
    towards 1 on a straight line when μ0' = 0.

    Args:
        ts: settling time [s], > 0.
        zeta: damping ratio ζ [-], 1e-9 <= ζ <= 1e9.
        tol: fraction of the initial error, 0 < tol < 1.

    Returns:
        (k [1/s], l [1/s²]).

    Raises:
        InvalidGainError: ζ outside [1e-9, 1e9], or gains that overflow float64.
        InvalidTimeError: ts not finite and positive.
        InvalidValueError: tol outside (0, 1).
    """
    t = v.positive_time(ts, "ts")
    z = _settling_zeta(v.positive_float(zeta, "zeta"))
    wn = _settling_dimensionless(z, _tolerance(tol)) / t
    return gains_from_frequency(wn, z)
