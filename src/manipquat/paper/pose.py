"""The pose law in pure numpy: errors, laws, and the closed form of 2M'' + K M' + L(M − 1) = 0.

The paper's orientation results carry over to the full pose by the transference principle: the
orientation quaternion λ becomes the dual quaternion Λ = λ + s ½ r∘λ, the angular velocity the
screw W = ω + s v, and the scalar states |λ|, ω0 the dual tensor T = t + s t_s and W0 = ω0 + s v0.
Here (docs/equations.md, pose law):

* :func:`pose_error` and :func:`initial_error`: M = Λ∘Λ̄° and 2M' = Λ∘δW_X∘Λ̄° (body law), or
  M* = Λ̄°∘Λ and 2M*' = Λ̄°∘ΔW_ξ∘Λ (inertial law), with Λ = T∘Λ⁺;
* :func:`body_law`, :func:`inertial_law`: the explicit laws with dual-number gains (the dual
  (3.1)–(3.3) and (3.12)); :func:`general_law`: the general form for any :class:`PoseGains`
  (dual-number, split, dual-quaternion gains); all pure functions of the full state;
* :func:`pose_error_response` (dual-number gains), :func:`pose_error_response_split` and
  :func:`pose_error_response_dq` (16-state matrix exponential): the closed form;
* :func:`position_error` (the position error from M or M*) and
  :func:`dual_tensor_and_w0_from_error` (T and W0 along the closed-form motion).

Storage: dual numbers (2,), dual quaternions (8,) = [real wxyz, dual wxyz], screws (6,) =
[angular, linear] (:mod:`manipquat.dualquat`). The measured screw is Pinocchio's LOCAL velocity
(ω_vX, v_vX) on tool axes; the command (ε_vX, a_vX) has a_vX = d/dt v_vX (LOCAL *spatial*).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .. import _validate as v
from .. import dualquat as dq
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidGainError, ShapeError
from ..programs.pose import PoseState
from .response import _expm, _mul_matrix, _scalar_basis, _times, validate_gains

__all__ = [
    "PoseErrorResponse",
    "PoseGains",
    "PoseLawOutput",
    "body_law",
    "dual_basis",
    "dual_tensor_and_w0_from_error",
    "general_law",
    "inertial_law",
    "initial_error",
    "pose_error",
    "pose_error_response",
    "pose_error_response_dq",
    "pose_error_response_split",
    "position_error",
    "program_screws",
    "response_for",
]

_ONE8 = dq.identity()
_T1 = np.array([1.0, 0.0])
_W00 = np.array([0.0, 0.0])


class PoseLawOutput(NamedTuple):
    """What a pose law returns.

    Attributes:
        cmd: (ε_vX, a_vX) (6,) [rad/s², m/s²] on tool axes: the commanded angular
            acceleration and the derivative of the tool-axis components of the origin velocity.
        w0_rate: W0' = (ω0', v0') (2,).
        tensor_rate: T' = ½ W0 T (2,).
    """

    cmd: FloatArray
    w0_rate: FloatArray
    tensor_rate: FloatArray


# ---------------------------------------------------------------------------
# Gains
# ---------------------------------------------------------------------------


def _pair(x: Any, name: str) -> FloatArray:
    a = v._to_float_array(x, name)
    if a.shape == ():
        a = np.array([float(a), 0.0])
    if a.shape != (2,):
        raise ShapeError(name, "a dual number (real, dual) or a real number", a.shape)
    if not np.isfinite(a).all():
        raise InvalidGainError(f"{name}: expected finite gains, got {a.tolist()}")
    return a.copy()


@dataclass(frozen=True)
class PoseGains:
    """The gain operator Y of the pose law, X = M − 1 (docs/equations.md, pose law).

    ``kind``:

    * ``"dual"``: dual numbers K = k + s k', L = l + s l': Y = K M' + L X;
    * ``"split"``: Y = (k_rot μ' + l_rot (μ − 1)) + s (k_pos μ_s' + l_pos μ_s);
    * ``"dq"``: dual quaternions K, L (8,): Y = K∘M' + L∘X (body, left) or M*'∘K + X∘L
      (inertial, right).

    Use the constructors :meth:`dual`, :meth:`split`, :meth:`dual_quaternion`; they validate.
    ``c`` holds (k_r, l_r, k_p, l_p, k', l') for the first two kinds (the kernel's parameters),
    ``K``, ``L`` the dual quaternions of the third (or of the first two, as dual scalars).
    """

    kind: str
    c: tuple[float, float, float, float, float, float]
    K: FloatArray
    L: FloatArray

    @classmethod
    def dual(cls, K: Any, L: Any) -> PoseGains:
        """Dual-number gains K = (k, k'), L = (l, l') (a real number means a zero dual part)."""
        k, ll = _pair(K, "K"), _pair(L, "L")
        validate_gains(float(k[0]), float(ll[0]))
        c = (float(k[0]), float(ll[0]), float(k[0]), float(ll[0]), float(k[1]), float(ll[1]))
        return cls("dual", c, _dual_scalar8(k), _dual_scalar8(ll))

    @classmethod
    def split(cls, k_rot: Any, l_rot: Any, k_pos: Any, l_pos: Any) -> PoseGains:
        """Split gains: independent real (rotation) and dual (translation) dynamics."""
        kr, lr = validate_gains(k_rot, l_rot)
        kp, lp = validate_gains(k_pos, l_pos)
        if not all(isinstance(g, float) for g in (kr, lr, kp, lp)):
            raise InvalidGainError("split gains: k_rot, l_rot, k_pos, l_pos must be real numbers")
        c = (float(kr), float(lr), float(kp), float(lp), 0.0, 0.0)
        return cls("split", c, np.zeros(8), np.zeros(8))

    @classmethod
    def dual_quaternion(cls, K: Any, L: Any, side: str = "left") -> PoseGains:
        """Dual-quaternion gains K, L (8,); stable iff their real parts are ((2.2)/(2.3) side)."""
        kq = v.finite_array(K, "K", (8,))
        lq = v.finite_array(L, "L", (8,))
        if kq.shape != (8,) or lq.shape != (8,):
            raise ShapeError("K, L", "dual quaternions of shape (8,)", f"{kq.shape}, {lq.shape}")
        # the 16-state matrix is block-triangular: its eigenvalues are the real part's (twice)
        validate_gains(kq[:4].copy(), lq[:4].copy(), side)
        return cls("dq", (0.0,) * 6, kq.copy(), lq.copy())

    def apply(self, X: FloatArray, Xd: FloatArray, side: str) -> FloatArray:
        """Y of X = M − 1 and X' = M' (8,) each; ``side`` "left" (body) or "right" (inertial)."""
        if self.kind == "dq":
            if side == "left":
                return dq._mul8(self.K, Xd) + dq._mul8(self.L, X)
            return dq._mul8(Xd, self.K) + dq._mul8(X, self.L)
        kr, lr, kp, lp, kd, ld = self.c
        return np.concatenate((kr * Xd[:4] + lr * X[:4],
                               kp * Xd[4:] + kd * Xd[:4] + lp * X[4:] + ld * X[:4]))  # fmt: skip

    @property
    def rotation(self) -> tuple[Any, Any]:
        """The real-part gains (k, l) (floats, or quaternions for dual-quaternion gains)."""
        if self.kind == "dq":
            return self.K[:4].copy(), self.L[:4].copy()
        return self.c[0], self.c[1]


def _dual_scalar8(d: FloatArray) -> FloatArray:
    out = np.zeros(8)
    out[0], out[4] = d
    return out


# ---------------------------------------------------------------------------
# Program screws and errors
# ---------------------------------------------------------------------------


def _check_pose_state(ps: Any) -> PoseState:
    if not isinstance(ps, PoseState):
        raise TypeError(f"program_state: expected a manipquat.PoseState, got {type(ps).__name__}")
    return ps


def program_screws(ps: PoseState) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                           FloatArray]:  # fmt: skip
    """(Λ°, W°_Z, E°_Z, W°_ξ, E°_ξ): the program pose and its screws on program and base axes.

    W°_ξ = Λ°∘W°_Z∘Λ̄° and E°_ξ = Λ°∘E°_Z∘Λ̄° = dW°_ξ/dt (the WORLD velocity and spatial
    acceleration of the program frame).
    """
    lo = dq._from_pose(ps.lam, ps.pos)
    wz, ez = ps.screw, ps.screw_rate
    return lo, wz, ez, dq._sandwich8(lo, wz), dq._sandwich8(lo, ez)


def _dual_screw(d: FloatArray, w: FloatArray) -> FloatArray:
    """(a + s b)(x + s y) = a x + s (a y + b x) for a dual number and a screw."""
    return np.concatenate((d[0] * w[:3], d[0] * w[3:] + d[1] * w[:3]))


def _dual_dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.array([a[:3] @ b[:3], a[:3] @ b[3:] + a[3:] @ b[:3]])


def _cross6(a: FloatArray, b: FloatArray) -> FloatArray:
    c = quat._cross1
    return np.concatenate((c(a[:3], b[:3]), c(a[:3], b[3:]) + c(a[3:], b[:3])))


def _with_scalar(w0: FloatArray, w: FloatArray) -> FloatArray:
    """The dual quaternion W0 + W of a dual scalar and a screw."""
    return np.array([w0[0], *w[:3], w0[1], *w[3:]])


def _measured(lam: Any, pos: Any, omega_body: Any, v_body: Any) -> tuple[FloatArray, FloatArray]:
    la = v.quat_exact(lam, "lam")
    lp = dq._from_pose(la / math.sqrt(float(la @ la)), v.vec3_exact(pos, "pos"))
    w = np.concatenate((v.vec3_exact(omega_body, "omega_body"), v.vec3_exact(v_body, "v_body")))
    return lp, w


def _states(tensor: Any, w0: Any) -> tuple[FloatArray, FloatArray]:
    T = _pair(tensor, "tensor")
    if not T[0] > 0.0:
        raise ConfigError(f"tensor: the real part of T must be > 0, got {T.tolist()}")
    return T, _pair(w0, "w0")


def pose_error(frame: str, ps: PoseState, lam: Any, pos: Any, omega_body: Any, v_body: Any,
               tensor: Any = _T1, w0: Any = _W00) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """(M, M') of the law's error from the full state: M = Λ∘Λ̄° (body) or M* = Λ̄°∘Λ (inertial).

    Λ = T∘Λ⁺ with the measured unit pose Λ⁺ (λ⁺ as given, sign included), and
    2M' = Λ∘(W0 + W_vX − W°_Z)∘Λ̄°, 2M*' = Λ̄°∘(W0 + W_vξ − W°_ξ)∘Λ.

    Args:
        frame: ``"body"`` or ``"inertial"``.
        ps: the program state (sign applied).
        lam: the tool orientation (wxyz, normalized here).
        pos: the tool origin on base axes [m].
        omega_body: the LOCAL angular velocity [rad/s].
        v_body: the LOCAL linear velocity (the origin's, on tool axes) [m/s].
        tensor: T = (t, t_s).
        w0: W0 = (ω0, v0).
    """
    ps = _check_pose_state(ps)
    lp, w = _measured(lam, pos, omega_body, v_body)
    T, W0 = _states(tensor, w0)
    lo, wz, _, wxi, _ = program_screws(ps)
    lam_full = dq._scale8(T, lp)
    if frame == "body":
        d = _with_scalar(W0, w - wz)
        m = dq._mul8(lam_full, dq._conj8(lo))
        dm = 0.5 * dq._mul8(dq._mul8(lam_full, d), dq._conj8(lo))
    elif frame == "inertial":
        d = _with_scalar(W0, dq._sandwich8(lp, w) - wxi)
        m = dq._mul8(dq._conj8(lo), lam_full)
        dm = 0.5 * dq._mul8(dq._mul8(dq._conj8(lo), d), lam_full)
    else:
        raise ConfigError(f"frame: expected 'body' or 'inertial', got {frame!r}")
    return m, dm


def initial_error(frame: str, ps: PoseState, lam: Any, pos: Any, omega_body: Any,
                  v_body: Any) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """(M0, M0') at a reset (T = 1, W0 = 0): :func:`pose_error` with the reset states."""
    return pose_error(frame, ps, lam, pos, omega_body, v_body)


# ---------------------------------------------------------------------------
# Laws
# ---------------------------------------------------------------------------


def _tensor_rate(T: FloatArray, W0: FloatArray) -> FloatArray:
    return 0.5 * dq._dual_mul(W0, T)


def body_law(ps: PoseState, lam: Any, pos: Any, omega_body: Any, v_body: Any, tensor: Any,
             w0: Any, K: Any, L: Any) -> PoseLawOutput:  # fmt: skip
    """The body law with dual-number gains (the dual (3.2)/(3.3)), explicit form.

    With δW = W_vX − W°_Z, P = Λ̄⁺∘Λ° and L⁺ = L/T:

        W0'  = ½ (δW·δW − W0² − K W0) − L + L⁺ scal(P)
        E_vX = E°_Z − W_vX × δW − (W0 + K/2) δW + L⁺ vect(P)
    """
    ps = _check_pose_state(ps)
    lp, w = _measured(lam, pos, omega_body, v_body)
    T, W0 = _states(tensor, w0)
    k, ll = _pair(K, "K"), _pair(L, "L")
    lo, wz, ez, _, _ = program_screws(ps)
    d = w - wz
    p = dq._mul8(dq._conj8(lp), lo)
    lt = dq._dual_mul(ll, dq._dual_inv(T))
    rate = (0.5 * (_dual_dot(d, d) - dq._dual_mul(W0, W0) - dq._dual_mul(k, W0)) - ll
            + dq._dual_mul(lt, p[[0, 4]]))  # fmt: skip
    cmd = (ez - _cross6(w, d) - _dual_screw(W0 + 0.5 * k, d)
           + _dual_screw(lt, dq._vect8(p)))  # fmt: skip
    return PoseLawOutput(cmd, rate, _tensor_rate(T, W0))


def inertial_law(ps: PoseState, lam: Any, pos: Any, omega_body: Any, v_body: Any, tensor: Any,
                 w0: Any, K: Any, L: Any) -> PoseLawOutput:  # fmt: skip
    """The inertial law with dual-number gains (the dual (3.12)), commands on tool axes.

    With W_vξ = Λ⁺∘W_vX∘Λ̄⁺ (the WORLD velocity), ΔW = W_vξ − W°_ξ, P = Λ°∘Λ̄⁺:

        W0'   = ½ (ΔW·ΔW − W0² − K W0) − L + L⁺ scal(P)
        E_vξ  = E°_ξ − ΔW × W°_ξ − (W0 + K/2) ΔW + L⁺ vect(P),    E_vX = Λ̄⁺∘E_vξ∘Λ⁺
    """
    ps = _check_pose_state(ps)
    lp, w = _measured(lam, pos, omega_body, v_body)
    T, W0 = _states(tensor, w0)
    k, ll = _pair(K, "K"), _pair(L, "L")
    lo, _, _, wxi, exi = program_screws(ps)
    d = dq._sandwich8(lp, w) - wxi
    p = dq._mul8(lo, dq._conj8(lp))
    lt = dq._dual_mul(ll, dq._dual_inv(T))
    rate = (0.5 * (_dual_dot(d, d) - dq._dual_mul(W0, W0) - dq._dual_mul(k, W0)) - ll
            + dq._dual_mul(lt, p[[0, 4]]))  # fmt: skip
    e_xi = (exi - _cross6(d, wxi) - _dual_screw(W0 + 0.5 * k, d)
            + _dual_screw(lt, dq._vect8(p)))  # fmt: skip
    return PoseLawOutput(dq._sandwich8(dq._conj8(lp), e_xi), rate, _tensor_rate(T, W0))


def general_law(frame: str, ps: PoseState, lam: Any, pos: Any, omega_body: Any, v_body: Any,
                tensor: Any, w0: Any, gains: PoseGains) -> PoseLawOutput:  # fmt: skip
    """The general form of the law (dual (2.4)/(2.5)) for any gain operator Y.

    body:      Q = ½(δW·δW − W0²) − W0 δW − W_vX × δW − Λ⁻¹∘Y∘Λ°,   E_vX = E°_Z + vect Q
    inertial:  Q = ½(ΔW·ΔW − W0²) − W0 ΔW − ΔW × W°_ξ − Λ°∘Y*∘Λ⁻¹,  E_vξ = E°_ξ + vect Q

    and W0' = scal Q in both; Y = gains.apply(M − 1, M'). Then 2M'' + Y = 0 exactly.
    """
    if not isinstance(gains, PoseGains):
        raise TypeError(f"gains: expected a PoseGains, got {type(gains).__name__}")
    ps = _check_pose_state(ps)
    lp, w = _measured(lam, pos, omega_body, v_body)
    T, W0 = _states(tensor, w0)
    m, dm = pose_error(frame, ps, lam, pos, omega_body, v_body, T, W0)
    lo, wz, ez, wxi, exi = program_screws(ps)
    y = gains.apply(m - _ONE8, dm, "left" if frame == "body" else "right")
    tinv = dq._dual_inv(T)
    if frame == "body":
        d = w - wz
        cross = _cross6(w, d)
        z = dq._scale8(tinv, dq._mul8(dq._mul8(dq._conj8(lp), y), lo))
    else:
        d = dq._sandwich8(lp, w) - wxi
        cross = _cross6(d, wxi)
        z = dq._scale8(tinv, dq._mul8(dq._mul8(lo, y), dq._conj8(lp)))
    rate = 0.5 * (_dual_dot(d, d) - dq._dual_mul(W0, W0)) - z[[0, 4]]
    qv = -_dual_screw(W0, d) - cross - dq._vect8(z)
    if frame == "body":
        cmd = ez + qv
    else:
        cmd = dq._sandwich8(dq._conj8(lp), exi + qv)
    return PoseLawOutput(cmd, rate, _tensor_rate(T, W0))


# ---------------------------------------------------------------------------
# Closed form
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class PoseErrorResponse:
    """The closed-form error motion sampled at ``t`` (times since the initial instant).

    Attributes:
        t: (N,) [s]; M: (N, 8) the error M(t) (or M*(t)); dM: (N, 8) its derivative.
    """

    t: FloatArray
    M: FloatArray
    dM: FloatArray


#: |c t²| below which the power series of S'(z) is used (truncation < 1e-20 relative)
_SERIES_SP = 0.1


def dual_basis(t: Any, K: Any, L: Any) -> tuple[FloatArray, ...]:
    """(f, f_s, g, g_s, f', f_s', g', g_s') of 2X'' + K X' + L X = 0 over the dual numbers.

    F = f + s f_s and G = g + s g_s with F(0) = 1, F'(0) = 0, G(0) = 0, G'(0) = 1. The real
    parts are the orientation law's (:func:`~manipquat.paper.response.error_response`). With
    a = k/4, a' = k'/4, c = l/2 − a², c' = l'/2 − 2 a a' and h = e^{−at} t³ S'(c t²),
    S(z) = sin √z/√z:

        g_s = c' h − a' t g,              f_s = a' g − c' t g/2 + a c' h − a' t f
        g_s' = −a' g − c' t g/2 − a c' h − a' t g',     f_s' = −(l/2) g_s − (l'/2) g

    valid in every damping regime (h from a power series where |c t²| < 0.1).
    """
    tt = np.asarray(t, dtype=np.float64).reshape(-1)
    k, kd = _pair(K, "K")
    l, ld = _pair(L, "L")
    f, df, g, dg = _scalar_basis(tt, k, l)
    a, ad = 0.25 * k, 0.25 * kd
    c = 0.5 * l - a * a
    cd = 0.5 * ld - 2.0 * a * ad
    y = c * tt * tt
    small = np.abs(y) < _SERIES_SP
    ys = np.where(small, y, 0.0)
    sp = -1.0 / 6 + ys * (2.0 / 120 + ys * (-3.0 / 5040 + ys * (4.0 / 362880 + ys * (
        -5.0 / 39916800 + ys * (6.0 / 6227020800 - ys * 7.0 / 1307674368000)))))  # fmt: skip
    with np.errstate(divide="ignore", invalid="ignore"):
        h_big = (tt * 0.5 * (f + dg) - g) / (2.0 * c)
    h = np.where(small, np.exp(-a * tt) * tt**3 * sp, h_big)
    gs = cd * h - ad * tt * g
    fs = ad * g - 0.5 * cd * tt * g + a * cd * h - ad * tt * f
    dgs = -ad * g - 0.5 * cd * tt * g - a * cd * h - ad * tt * dg
    dfs = -0.5 * l * gs - 0.5 * ld * g
    return f, fs, g, gs, df, dfs, dg, dgs


def _m0(M0: Any, M0dot: Any) -> tuple[FloatArray, FloatArray]:
    m0 = v.finite_array(M0, "M0", (8,))
    d0 = v.finite_array(M0dot, "M0dot", (8,))
    if m0.shape != (8,) or d0.shape != (8,):
        raise ShapeError("M0, M0dot", "dual quaternions of shape (8,)", f"{m0.shape}, {d0.shape}")
    return m0 - _ONE8, d0


def pose_error_response(M0: Any, M0dot: Any, K: Any, L: Any, t: Any) -> PoseErrorResponse:
    """M(t) = 1 + F(t)(M0 − 1) + G(t) M0' for dual-number gains K = (k, k'), L = (l, l').

    The solution of 2M'' + K M' + L(M − 1) = 0 (body law M, inertial law M*), in dual
    arithmetic: mu(t) = 1 + f(mu0 − 1) + g mu0', mu_s(t) = f mu_s0 + g mu_s0' + f_s(mu0 − 1)
    + g_s mu0'.
    """
    x0, d0 = _m0(M0, M0dot)
    tt = _times(t).reshape(-1)
    validate_gains(float(_pair(K, "K")[0]), float(_pair(L, "L")[0]))
    f, fs, g, gs, df, dfs, dg, dgs = (b[:, None] for b in dual_basis(tt, K, L))
    xr = f * x0[:4] + g * d0[:4]
    xd = f * x0[4:] + g * d0[4:] + fs * x0[:4] + gs * d0[:4]
    vr = df * x0[:4] + dg * d0[:4]
    vd = df * x0[4:] + dg * d0[4:] + dfs * x0[:4] + dgs * d0[:4]
    return PoseErrorResponse(tt, _ONE8 + np.concatenate((xr, xd), -1),
                             np.concatenate((vr, vd), -1))  # fmt: skip


def pose_error_response_split(M0: Any, M0dot: Any, k_rot: float, l_rot: float, k_pos: float,
                              l_pos: float, t: Any) -> PoseErrorResponse:  # fmt: skip
    """The closed form with split gains: each part solves its own 2x'' + k x' + l x = 0."""
    x0, d0 = _m0(M0, M0dot)
    tt = _times(t).reshape(-1)
    g = PoseGains.split(k_rot, l_rot, k_pos, l_pos)
    fr, dfr, gr, dgr = (b[:, None] for b in _scalar_basis(tt, g.c[0], g.c[1]))
    fp, dfp, gp, dgp = (b[:, None] for b in _scalar_basis(tt, g.c[2], g.c[3]))
    m = np.concatenate((fr * x0[:4] + gr * d0[:4], fp * x0[4:] + gp * d0[4:]), -1)
    dm = np.concatenate((dfr * x0[:4] + dgr * d0[:4], dfp * x0[4:] + dgp * d0[4:]), -1)
    return PoseErrorResponse(tt, _ONE8 + m, dm)


def _mul8_matrix(q: FloatArray, side: str) -> FloatArray:
    """The 8×8 matrix of X ↦ Q∘X (left) or X∘Q (right)."""
    r, d = _mul_matrix(q[:4], side), _mul_matrix(q[4:], side)
    z = np.zeros((4, 4))
    return np.block([[r, z], [d, r]])


def pose_error_response_dq(M0: Any, M0dot: Any, K: Any, L: Any, t: Any,
                           side: str = "left") -> PoseErrorResponse:  # fmt: skip
    """The closed form with dual-quaternion gains: [X; X'](t) = expm(A t) [X0; X0'].

    A = [[0, I], [−½ L(L), −½ L(K)]] (16×16) with the left (body law) or right (inertial law)
    multiplication matrices of the dual quaternions K, L.
    """
    x0, d0 = _m0(M0, M0dot)
    tt = _times(t).reshape(-1)
    g = PoseGains.dual_quaternion(K, L, side)
    a = np.zeros((16, 16))
    a[:8, 8:] = np.eye(8)
    a[8:, :8] = -0.5 * _mul8_matrix(g.L, side)
    a[8:, 8:] = -0.5 * _mul8_matrix(g.K, side)
    z = _expm(tt.reshape(-1, 1, 1) * a) @ np.concatenate((x0, d0))
    return PoseErrorResponse(tt, _ONE8 + z[:, :8], z[:, 8:].copy())


def response_for(gains: PoseGains, M0: Any, M0dot: Any, t: Any, side: str) -> PoseErrorResponse:
    """The closed form for any :class:`PoseGains` (``side`` matters for dual quaternions only)."""
    if gains.kind == "dq":
        return pose_error_response_dq(M0, M0dot, gains.K, gains.L, t, side)
    if gains.kind == "split":
        return pose_error_response_split(M0, M0dot, *gains.c[:4], t)
    c = gains.c
    return pose_error_response(M0, M0dot, (c[0], c[4]), (c[1], c[5]), t)


# ---------------------------------------------------------------------------
# What the error means
# ---------------------------------------------------------------------------


def position_error(M: Any, frame: str, pos_prog: Any = None) -> FloatArray:
    """The position error Δr = r − r° from the error M (any dual tensor), (..., 3) [m].

    body law (M = Λ∘Λ̄°): Δr_ξ = 2 vect(μ_s∘μ⁻¹) + (R(μ) − I) r° on BASE axes (needs the
    program origin ``pos_prog``, (..., 3)); inertial law (M* = Λ̄°∘Λ): Δr_X = 2 vect(μ*⁻¹∘μ*_s)
    on the TOOL's axes (no program term).
    """
    m = dq._dq(M, "M")
    dq._invertible(m, "M")
    if frame == "inertial":
        return dq._position_body(m)
    if frame != "body":
        raise ConfigError(f"frame: expected 'body' or 'inertial', got {frame!r}")
    if pos_prog is None:
        raise ConfigError("position_error: the body law's error needs the program origin pos_prog")
    r0 = v.vec3(pos_prog, "pos_prog")
    rot = quat._to_matrix(m[..., :4])
    return dq._position(m) + np.einsum("...ij,...j->...i", rot, r0) - r0


def dual_tensor_and_w0_from_error(M: Any, dM: Any) -> tuple[FloatArray, FloatArray]:
    """(T, W0) along an error motion: T = |M| (dual tensor), W0 = N'/N with N = M∘M̄.

    ω0 = 2 μ·μ'/|μ|² and v0 = 2(μ'·μ_s + μ·μ_s')/|μ|² − 4 (μ·μ')(μ·μ_s)/|μ|⁴. Shapes (..., 2).
    """
    m = dq._dq(M, "M")
    d = dq._dq(dM, "dM")
    dq._invertible(m, "M")
    n = dq._norm8(m)
    e = np.einsum
    dn = 2.0 * np.stack((e("...i,...i->...", m[..., :4], d[..., :4]),
                         e("...i,...i->...", m[..., :4], d[..., 4:])
                         + e("...i,...i->...", m[..., 4:], d[..., :4])), -1)  # fmt: skip
    return dq._dual_sqrt(n), dq._dual_mul(dn, dq._dual_inv(n))
