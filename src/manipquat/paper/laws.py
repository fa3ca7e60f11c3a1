"""Correction (stabilization) laws of Chelnokov (1994), as pure functions of the full state.

Both laws take the measured unit orientation λ⁺ (wxyz), the measured angular
velocity in the law's frame, the controller's two scalar states |λ| (the
*tensor*) and ω0, and the program state; they return the commanded angular
acceleration ε (vector part, in the law's frame) and ω0' (its scalar part,
ε0 = ω0'). The tensor obeys d|λ|/dt = ½ ω0 |λ| (3.2). With these rates
integrated, the orientation error obeys exactly

* body law :func:`body_frame`: 2μ'' + k∘μ' + l∘(μ − 1) = 0 (2.2), μ = λ∘λ̄°;
* inertial law :func:`inertial_frame`: 2μ*'' + μ*'∘k + (μ* − 1)∘l = 0 (2.3), μ* = λ̄°∘λ,

whatever the program motion, where λ = |λ| λ⁺ is the non-normalized orientation.

Scalar k, l use the algorithmic forms (3.2)/(3.3) and (3.12); quaternion k, l
(4-arrays, wxyz) use the general laws (2.6) and (2.7). For scalar gains the two
evaluations agree to rounding (tested).

Frames (Remark 1): in the body law δω_vX = ω_vX − ω°_Z subtracts the program
rate's projections on the program frame Z from the body projections of the
actual rate; this is intended and is what makes the error equation exact.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import InvalidQuaternionError, InvalidValueError
from ..programs.motions import ProgramState
from .response import validate_gains

__all__ = ["Gain", "LawOutput", "body_frame", "inertial_frame"]

Gain = float | FloatArray


class LawOutput(NamedTuple):
    """What a correction law returns.

    Attributes:
        eps: commanded angular acceleration ε_v [rad/s²], (3,), in the law's frame.
        omega0_rate: ω0' = ε0 [1/s²], the scalar part of the commanded ε.
        tensor_rate: d|λ|/dt = ½ ω0 |λ| [1/s].
    """

    eps: FloatArray
    omega0_rate: float
    tensor_rate: float


_cross = quat._cross1


def _check_state(
    lam: Any, omega: Any, tensor: Any, omega0: Any
) -> tuple[FloatArray, FloatArray, float, float]:
    lam_a = v.quat_exact(lam, "lam")
    n = math.sqrt(float(lam_a @ lam_a))
    lam_a = lam_a / n
    om = v.vec3_exact(omega, "omega")
    ten = v.finite_float(tensor, "tensor")
    if not ten > 0.0:
        raise InvalidValueError(f"tensor: |λ| must be > 0, got {ten}")
    w0 = v.finite_float(omega0, "omega0")
    return lam_a, om, ten, w0


def _check_program(program_state: Any) -> ProgramState:
    if not isinstance(program_state, ProgramState):
        raise TypeError(
            f"program_state: expected a manipquat.ProgramState, got {type(program_state).__name__}"
        )
    return program_state


def body_frame(
    *,
    program_state: ProgramState,
    lam: Any,
    omega: Any,
    tensor: Any,
    omega0: Any,
    k: Any,
    l: Any,
) -> LawOutput:
    """Correction law in the body frame X: (3.2)/(3.3) for scalar k, l; (2.6) for quaternion k, l.

    Scalar gains, with δω_vX = ω_vX − ω°_Z, dw = |δω_vX|, s = λ̄⁺ ∘ λ°:

        ω0'   = ½(dw² − ω0² − k ω0) + (l/|λ|) scal(s) − l                        (3.2)
        ε_vX  = ε°_Z − ω_vX × δω_vX − (ω0 + k/2) δω_vX + (l/|λ|) vect(s)          (3.3)

    Quaternion gains (λ = |λ|λ⁺, δω_X = ω0 + δω_vX):

        δε_kX = ½(dw² − ω0²) − ω0 δω_vX − ω_vX × δω_vX
                − λ⁻¹ ∘ (½ k ∘ λ ∘ δω_X + l ∘ (λ − λ°))                          (2.6)

    Args:
        program_state: λ°, ω°_Z, ε°_Z at the current time.
        lam: measured orientation λ⁺ (wxyz; normalized here).
        omega: measured body angular velocity ω_vX [rad/s], (3,).
        tensor: |λ| > 0, controller state.
        omega0: ω0 [1/s], controller state.
        k: damping gain k, a positive scalar or a quaternion (4,) (stable (2.2)).
        l: stiffness gain l, a positive scalar or a quaternion (4,) (stable (2.2)).

    Returns:
        LawOutput with ε_vX [rad/s²] in the body frame.

    Raises:
        InvalidValueError: non-finite inputs, |λ| <= 0, or a state so large that the
            output overflows.
    """
    ps = _check_program(program_state)
    lam_u, om, ten, w0 = _check_state(lam, omega, tensor, omega0)
    kk, ll = validate_gains(k, l, side="left")
    with np.errstate(over="ignore", invalid="ignore"):
        out = _body_frame(ps, lam_u, om, ten, w0, kk, ll)
    return _check_output(out, om, ten, w0)


def _body_frame(
    ps: ProgramState, lam_u: FloatArray, om: FloatArray, ten: float, w0: float, k: Gain, l: Gain
) -> LawOutput:
    dw = om - ps.omega_body
    dw2 = float(dw @ dw)
    if isinstance(k, float) and isinstance(l, float):
        s = quat._mul1(quat._conj(lam_u), ps.lam)  # λ̄⁺ ∘ λ°  (= |λ| (μ*)⁻¹)
        lt = l / ten
        w0_rate = 0.5 * (dw2 - w0 * w0 - k * w0) + lt * s[0] - l
        eps = ps.eps_body - _cross(om, dw) - (w0 + 0.5 * k) * dw + lt * s[1:]
        return LawOutput(eps, float(w0_rate), 0.5 * w0 * ten)
    kq = _as_quat_gain(k)
    lq = _as_quat_gain(l)
    lam_full = ten * lam_u
    dwq = np.empty(4)
    dwq[0] = w0
    dwq[1:] = dw
    inner = 0.5 * quat._mul(kq, quat._mul(lam_full, dwq)) + quat._mul(lq, lam_full - ps.lam)
    corr = quat._mul(quat._inv(lam_full), inner)
    w0_rate = 0.5 * (dw2 - w0 * w0) - corr[0]
    eps = ps.eps_body - w0 * dw - _cross(om, dw) - corr[1:]
    return LawOutput(eps, float(w0_rate), 0.5 * w0 * ten)


def inertial_frame(
    *,
    program_state: ProgramState,
    lam: Any,
    omega: Any,
    tensor: Any,
    omega0: Any,
    k: Any,
    l: Any,
) -> LawOutput:
    """Correction law in the inertial frame ξ: (3.12) for scalar k, l; (2.7) for quaternion k*, l*.

    Scalar gains, with Δω_vξ = ω_vξ − ω°_ξ, Dw = |Δω_vξ|, s = λ° ∘ λ̄⁺:

        ω0'   = ½(Dw² − ω0² − k ω0) + (l/|λ|) scal(s) − l                        (3.12)
        ε_vξ  = ε°_ξ − Δω_vξ × ω°_ξ − (ω0 + k/2) Δω_vξ + (l/|λ|) vect(s)          (3.12)

    Quaternion gains k*, l* (multiplying from the right in (2.3)):

        Δε_kξ = ½(Dw² − ω0²) − ω0 Δω_vξ − Δω_vξ × ω°_ξ
                − (½ Δω_ξ ∘ λ ∘ k* + (λ − λ°) ∘ l*) ∘ λ⁻¹                        (2.7)

    Args:
        program_state: λ°, ω°_ξ, ε°_ξ at the current time.
        lam: measured orientation λ⁺ (wxyz; normalized here).
        omega: measured inertial angular velocity ω_vξ [rad/s], (3,).
        tensor: |λ| > 0, controller state.
        omega0: ω0 [1/s], controller state.
        k: gain k* of (2.3), a positive scalar or a quaternion (4,).
        l: gain l* of (2.3), a positive scalar or a quaternion (4,).

    Returns:
        LawOutput with ε_vξ [rad/s²] in the inertial frame.

    Raises:
        InvalidValueError: non-finite inputs, |λ| <= 0, or a state so large that the
            output overflows.
    """
    ps = _check_program(program_state)
    lam_u, om, ten, w0 = _check_state(lam, omega, tensor, omega0)
    kk, ll = validate_gains(k, l, side="right")
    with np.errstate(over="ignore", invalid="ignore"):
        out = _inertial_frame(ps, lam_u, om, ten, w0, kk, ll)
    return _check_output(out, om, ten, w0)


def _inertial_frame(
    ps: ProgramState, lam_u: FloatArray, om: FloatArray, ten: float, w0: float, k: Gain, l: Gain
) -> LawOutput:
    assert ps.omega_inertial is not None and ps.eps_inertial is not None
    dw = om - ps.omega_inertial
    dw2 = float(dw @ dw)
    if isinstance(k, float) and isinstance(l, float):
        s = quat._mul1(ps.lam, quat._conj(lam_u))  # λ° ∘ λ̄⁺  (= |λ| μ⁻¹)
        lt = l / ten
        w0_rate = 0.5 * (dw2 - w0 * w0 - k * w0) + lt * s[0] - l
        eps = ps.eps_inertial - _cross(dw, ps.omega_inertial) - (w0 + 0.5 * k) * dw + lt * s[1:]
        return LawOutput(eps, float(w0_rate), 0.5 * w0 * ten)
    kq = _as_quat_gain(k)
    lq = _as_quat_gain(l)
    lam_full = ten * lam_u
    dwq = np.empty(4)
    dwq[0] = w0
    dwq[1:] = dw
    inner = 0.5 * quat._mul(quat._mul(dwq, lam_full), kq) + quat._mul(lam_full - ps.lam, lq)
    corr = quat._mul(inner, quat._inv(lam_full))
    w0_rate = 0.5 * (dw2 - w0 * w0) - corr[0]
    eps = ps.eps_inertial - w0 * dw - _cross(dw, ps.omega_inertial) - corr[1:]
    return LawOutput(eps, float(w0_rate), 0.5 * w0 * ten)


def _check_output(out: LawOutput, om: FloatArray, ten: float, w0: float) -> LawOutput:
    if not (np.isfinite(out.eps).all() and math.isfinite(out.omega0_rate)):
        raise InvalidValueError(
            f"law output is not finite: the state is outside the representable range "
            f"(|omega| = {float(np.max(np.abs(om))):.3g} rad/s, tensor = {ten:.3g}, "
            f"omega0 = {w0:.3g} 1/s); expected magnitudes well below 1e150"
        )
    return out


def _as_quat_gain(g: Gain) -> FloatArray:
    if isinstance(g, float):
        out = np.zeros(4)
        out[0] = g
        return out
    a = np.asarray(g, dtype=np.float64)
    if a.shape != (4,):  # pragma: no cover - validate_gains guarantees this
        raise InvalidQuaternionError(f"gain: expected a scalar or a quaternion (4,), got {a.shape}")
    return a
