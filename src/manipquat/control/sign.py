"""The program sign the controller keeps, and the error it starts from.

λ° and −λ° are the same attitude, but the error μ0 = λ⁺∘λ̄° and −μ0 lead to different motions
of |λ| (docs/equations.md §5). At a reset the controller picks the sign s once and keeps it.
Rule ``"predicted"`` (default) evaluates min_t |μ(t)| of the closed-form error response for both
signs and takes the larger (it reduces to scal μ0 >= 0 with zero initial rate error); rule
``"scal"`` takes scal(μ0) >= 0.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ManipQuatError
from ..paper.laws import Gain
from ..paper.response import error_response
from ..programs.motions import ProgramState

__all__ = ["choose_sign", "initial_error"]

Frame = Literal["body", "inertial"]


def initial_error(
    frame: Frame,
    lam: FloatArray,
    omega: FloatArray,
    ps: ProgramState,
    tensor: float = 1.0,
    omega0: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """The law's error quaternion and its rate from the state (λ⁺, ω, |λ|, ω0).

    With λ = |λ|λ⁺ and the whole rate quaternion ω0 + δω_v:
    body law μ = λ∘λ̄°, μ' = ½ λ∘(ω0 + ω_vX − ω°_Z)∘λ̄° (1.13);
    inertial law μ* = λ̄°∘λ, μ*' = ½ λ̄°∘(ω0 + ω_vξ − ω°_ξ)∘λ (1.15).
    At reset |λ| = 1 and ω0 = 0.

    Args:
        frame: ``"body"`` or ``"inertial"`` (the law's frame).
        lam: unit λ⁺ (4,), wxyz.
        omega: ω in the law's frame [rad/s], (3,).
        ps: the program state, with the program sign applied.
        tensor: |λ|.
        omega0: ω0 [1/s].

    Returns:
        (μ, μ') (each (4,), μ' in [1/s]); μ* and μ*' for the inertial law.
    """
    lam_f = tensor * lam
    if frame == "body":
        d = quat._pure(omega - ps.omega_body)
        d[0] = omega0
        mu0 = quat._mul(lam_f, quat._conj(ps.lam))
        dmu0 = 0.5 * quat._mul(quat._mul(lam_f, d), quat._conj(ps.lam))
    else:
        if ps.omega_inertial is None:  # pragma: no cover - ProgramState fills it
            raise ManipQuatError("program state without omega_inertial")
        d = quat._pure(omega - ps.omega_inertial)
        d[0] = omega0
        mu0 = quat._mul(quat._conj(ps.lam), lam_f)
        dmu0 = 0.5 * quat._mul(quat._mul(quat._conj(ps.lam), d), lam_f)
    return mu0, dmu0


def choose_sign(
    frame: Frame,
    lam: FloatArray,
    omega: FloatArray | None,
    ps: ProgramState,
    k: Gain,
    l: Gain,
    rule: str = "predicted",
) -> int:
    """Sign s in {+1, −1} for the program quaternion (docs/equations.md §5); see module docs.

    Args:
        frame: ``"body"`` or ``"inertial"``.
        lam: unit λ⁺ (4,) at the start.
        omega: ω in the law's frame at the start [rad/s], or ``None`` (taken as zero rate error).
        ps: the program state at the start (unsigned).
        k: damping gain (a scalar or a quaternion).
        l: stiffness gain (a scalar or a quaternion).
        rule: ``"predicted"`` or ``"scal"``.
    """
    d = float(lam @ ps.lam)
    if rule == "scal" or omega is None:
        return 1 if d >= 0.0 else -1
    mu0, dmu0 = initial_error(frame, lam, omega, ps)
    # Horizon: several slow time constants of x'' + (k/2)x' + (l/2)x = 0.
    ks = float(np.asarray(k).ravel()[0])
    ls = float(np.asarray(l).ravel()[0])
    wn = math.sqrt(max(ls, 1e-12) / 2.0)
    horizon = 10.0 / min(wn, max(ks / 4.0, 1e-6)) if ks > 0 else 10.0 / wn
    tt = np.linspace(0.0, min(horizon, 1e3), 801)
    side = "left" if frame == "body" else "right"
    best = (-1.0, 1)
    for s in (1, -1):
        r = error_response(s * mu0, s * dmu0, k, l, tt, side=side)
        m = float(np.min(r.tensor))
        if m > best[0] + 1e-12 or (abs(m - best[0]) <= 1e-12 and s * d >= 0.0):
            best = (m, s)
    return best[1]
