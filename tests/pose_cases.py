"""Reference cases and the free-body loop shared by the pose tests.

The free body: the measured pose Λ⁺ and its LOCAL screw W = (ω_X, v_X) obey 2Λ⁺' = Λ⁺∘W and
W' = the commanded (ε_X, a_X); the controller states (t, t_s, ω0, v0) are integrated with them.
The error M = T∘Λ⁺∘Λ̄° (body law) or M* = Λ̄°∘T∘Λ⁺ (inertial law) is then compared with the
closed form. Integrated by scipy's DOP853 at rtol = atol = 1e-12 (the independent reference).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from manipquat import dualquat as dq
from manipquat import quaternion as Q
from manipquat.programs.pose import PoseLine, PoseSamples

#: the start pose: 63° about a tilted axis, 0.45 m from the program's start, with rate errors
LAM0 = Q.from_axis_angle(np.array([1.0, -1.0, 0.5]), np.deg2rad(63.0))
POS0 = np.array([0.55, -0.1, 0.45])
OMEGA0 = np.array([0.3, -0.5, 0.2])
V0 = np.array([0.1, 0.05, -0.2])

#: split gains: rotation ω_n = 2, ζ = 0.5; translation ω_n = 3, ζ ≈ 0.58
SPLIT = (4.0, 8.0, 7.0, 18.0)
#: dual-number gains K = 4 + 1.2 s, L = 8 − 2 s
K_DUAL, L_DUAL = (4.0, 1.2), (8.0, -2.0)
#: stable dual-quaternion gains (real parts as the orientation tests' quaternion gains)
K_DQ = np.array([4.0, 0.5, -0.3, 0.2, 0.3, -0.1, 0.2, 0.1])
L_DQ = np.array([8.0, 1.0, 0.5, -0.5, -0.5, 0.2, 0.1, 0.3])


def line() -> PoseLine:
    """A line move with a turn by 1.2 rad, 0.7 m in 2 s, starting at t = 0.2 s."""
    return PoseLine((1.0, 0.0, 0.0, 0.0), (0.1, 0.2, 0.3),
                    Q.from_axis_angle(np.array([0.3, 1.0, 0.2]), 1.2), (0.6, -0.2, 0.5), 2.0,
                    t0=0.2)  # fmt: skip


def samples() -> PoseSamples:
    """A program through 6 sampled poses (a different motion from :func:`line`)."""
    t = np.linspace(0.0, 3.0, 6)
    rv = np.stack((0.4 * np.sin(t), 0.3 * t, -0.2 * np.cos(1.3 * t)), -1)
    pos = np.stack((0.3 * np.cos(t), 0.2 * np.sin(2 * t), 0.1 * t), -1)
    return PoseSamples(t, Q.from_rotvec(rv), pos, bc="natural")


Law = Callable[[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
               tuple[np.ndarray, np.ndarray]]  # fmt: skip


def free_body_loop(law: Law, program: object, frame: str, lam0: np.ndarray, pos0: np.ndarray,
                   omega0: np.ndarray, v0: np.ndarray, t_end: float,
                   n: int = 21) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(t (n,), M (n, 8)) of the closed loop; ``law(t, states, lam, pos, ω, v) -> (cmd, rates)``.

    λ⁺ is read from the integrated (not renormalized) Λ⁺ by its unit part, so it stays
    sign-continuous; the states start at T = 1, W0 = 0.
    """

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        unit = dq._decompose(y[:8])[1]
        cmd, rates = law(t, y[14:18], unit[:4], dq._position(unit), y[8:11], y[11:14])
        return np.concatenate((0.5 * dq._mul8(y[:8], dq._screw8(y[8:14])), cmd, rates))

    y0 = np.concatenate((dq.from_pose(lam0, pos0), omega0, v0, [1.0, 0.0, 0.0, 0.0]))
    ts = np.linspace(0.0, t_end, n)
    sol = solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=ts)
    assert sol.success
    m = np.empty((n, 8))
    for i, t in enumerate(ts):
        y = sol.y[:, i]
        lam_full = dq._scale8(y[14:16], y[:8])
        lo = program.at(t).dual_quaternion  # type: ignore[attr-defined]
        m[i] = (dq._mul8(lam_full, dq._conj8(lo)) if frame == "body"
                else dq._mul8(dq._conj8(lo), lam_full))  # fmt: skip
    return ts, m


def state_with_error(program: object, frame: str, m0: np.ndarray, dm0: np.ndarray,
                     t0: float = 0.0) -> tuple[np.ndarray, ...]:  # fmt: skip
    """(λ⁺, r, ω_X, v_X) whose initial error (T = 1, W0 = 0) is the admissible (M0, M0')."""
    ps = program.at(t0)  # type: ignore[attr-defined]
    lo = ps.dual_quaternion
    if frame == "body":  # M = Λ∘Λ̄°, 2M' = Λ∘δW∘Λ̄°
        lam = dq._mul8(m0, lo)
        dw = dq._vect8(2.0 * dq._mul8(dq._mul8(dq._conj8(lam), dm0), lo))
        w = ps.screw + dw
    else:  # M* = Λ̄°∘Λ, 2M*' = Λ̄°∘ΔW∘Λ
        lam = dq._mul8(lo, m0)
        dw_xi = dq._vect8(2.0 * dq._mul8(dq._mul8(lo, dm0), dq._conj8(lam)))
        w = dq._sandwich8(dq._conj8(lam), dq._sandwich8(lo, ps.screw) + dw_xi)
    lam_u, pos = dq.to_pose(lam)
    return lam_u, pos, w[:3], w[3:]
