"""The batch engine's step, written once: N rigid bodies under law (3.2)/(3.3), classical RK4.

Each function here is plain arithmetic and numpy ufuncs, so the same source serves two engines
(:mod:`manipquat.sim.batch`):

* compiled (numba): :func:`run` loops over the bodies in parallel (``prange``), each body's steps
  in registers, calling :func:`rk4` on floats;
* numpy: the interpreted :func:`rk4` is called once per step on arrays of shape (N,), so every
  operation acts on all bodies at once (a branch is a clamp or a flag that is the same for all).

Per body the state is the 9-tuple y = (λ (4, not normalized), ω_X (3), |λ|, ω0) and

    2λ' = λ∘ω_X,   ω_X' = ε_X (3.3),   |λ|' = ½ ω0 |λ|,   ω0' (3.2),

with the law evaluated in every stage (:func:`manipquat.kernels.law.law`). The program is a
plane Euler turn with per-body parameters, the 16-tuple ``pr`` = (s λ_s (4), s λ_s∘n (4),
n (3), t0, 1/T, Θ, cos Θ/2, sin Θ/2) (s the program sign); the law may see the body through a
sensor with a constant gyro bias b and an attitude misalignment δ (``sen`` = (b (3), δ (4)): it
measures λ∘δ and ω + b).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._jit import kernel
from .law import law
from .profile import quintic
from .rigid import qdot

prange: Any
try:
    from numba import prange
except ImportError:  # pragma: no cover - numba is a runtime dependency
    prange = range

__all__ = ["error", "rhs", "rk4", "run", "run_body", "turn"]


@kernel(inline=True)
def turn(t, pr, scalar):  # type: ignore[no-untyped-def]
    """The signed program at t as the law's 16 floats (λ°, ω°_Z, ε°_Z, then six unused zeros).

    λ°(t) = cos(θ/2) s λ_s + sin(θ/2) s λ_s∘n, ω°_Z = θ' n, ε°_Z = θ'' n, θ = Θ q(τ) with the
    quintic q of :func:`.profile.quintic` at τ = (t − t0)/T, clamped to [0, 1] there (at rest
    outside the turn). ``scalar``: the arguments are floats (the compiled loop), and a body at
    rest returns at once: λ_s before the turn, the precomputed end of the turn after it (the
    same numbers: q(0) = 0 and q(1) = 1 exactly, q' = q'' = 0 there).
    """
    tau = (t - pr[11]) * pr[12]
    if scalar and tau >= 1.0:
        c, sn = pr[14], pr[15]
        return (c * pr[0] + sn * pr[4], c * pr[1] + sn * pr[5], c * pr[2] + sn * pr[6],
                c * pr[3] + sn * pr[7], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                0.0)  # fmt: skip
    if scalar and tau <= 0.0:
        return (pr[0], pr[1], pr[2], pr[3], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                0.0, 0.0)  # fmt: skip
    s, ds, dds = quintic(tau)
    ang = pr[13]
    th = ang * s
    dth = ang * pr[12] * ds
    ddth = ang * pr[12] * pr[12] * dds
    c = np.cos(0.5 * th)
    sn = np.sin(0.5 * th)
    n0, n1, n2 = pr[8], pr[9], pr[10]
    return (
        c * pr[0] + sn * pr[4],
        c * pr[1] + sn * pr[5],
        c * pr[2] + sn * pr[6],
        c * pr[3] + sn * pr[7],
        n0 * dth,
        n1 * dth,
        n2 * dth,
        n0 * ddth,
        n1 * ddth,
        n2 * ddth,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    )


@kernel(inline=True)
def rhs(y, p, k, l, sen, sensor):  # type: ignore[no-untyped-def]
    """Dy/dt (9-tuple) of one body (module docs) at the program state ``p`` (:func:`turn`)."""
    Q0, Q1, Q2, Q3, W0, W1, W2, ten, om0 = y
    if sensor:  # what the law sees: λ∘δ and ω + b
        m0, m1, m2, m3 = sen[3], sen[4], sen[5], sen[6]
        q0 = Q0 * m0 - Q1 * m1 - Q2 * m2 - Q3 * m3
        q1 = Q0 * m1 + Q1 * m0 + Q2 * m3 - Q3 * m2
        q2 = Q0 * m2 - Q1 * m3 + Q2 * m0 + Q3 * m1
        q3 = Q0 * m3 + Q1 * m2 - Q2 * m1 + Q3 * m0
        w0, w1, w2 = W0 + sen[0], W1 + sen[1], W2 + sen[2]
    else:
        q0, q1, q2, q3 = Q0, Q1, Q2, Q3
        w0, w1, w2 = W0, W1, W2
    # the law sees λ⁺ and |λ| only through (l/|λ|) λ⁺, so the state's q = |q| λ⁺ with |λ| |q|
    # in place of |λ| gives its command without normalizing q
    nq = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    e0, e1, e2, r = law(q0, q1, q2, q3, w0, w1, w2, p, ten * nq, om0, k, l, True)
    d0, d1, d2, d3 = qdot(Q0, Q1, Q2, Q3, W0, W1, W2)  # with the true λ, ω
    return (
        d0,
        d1,
        d2,
        d3,
        e0,
        e1,
        e2,
        0.5 * om0 * ten,
        r,
    )


@kernel(inline=True)
def _axpy(y, c, d):  # type: ignore[no-untyped-def]
    return (
        y[0] + c * d[0],
        y[1] + c * d[1],
        y[2] + c * d[2],
        y[3] + c * d[3],
        y[4] + c * d[4],
        y[5] + c * d[5],
        y[6] + c * d[6],
        y[7] + c * d[7],
        y[8] + c * d[8],
    )


@kernel(inline=True)
def rk4(t, h, y, pa, pr, k, l, sen, sensor, scalar):  # type: ignore[no-untyped-def]
    """One RK4 step of length h from t: returns (y(t + h), |ε_X(t)|², program at t + h).

    ``pa`` is the program at t (the previous step's last one, :func:`turn`); ``scalar`` as
    there.
    """
    pm = turn(t + 0.5 * h, pr, scalar)
    pe = turn(t + h, pr, scalar)
    k1 = rhs(y, pa, k, l, sen, sensor)
    c = 0.5 * h
    k2 = rhs(_axpy(y, c, k1), pm, k, l, sen, sensor)
    k3 = rhs(_axpy(y, c, k2), pm, k, l, sen, sensor)
    k4 = rhs(_axpy(y, h, k3), pe, k, l, sen, sensor)
    h6 = h / 6.0
    yn = (
        y[0] + ((k2[0] + k3[0]) * 2.0 + k1[0] + k4[0]) * h6,
        y[1] + ((k2[1] + k3[1]) * 2.0 + k1[1] + k4[1]) * h6,
        y[2] + ((k2[2] + k3[2]) * 2.0 + k1[2] + k4[2]) * h6,
        y[3] + ((k2[3] + k3[3]) * 2.0 + k1[3] + k4[3]) * h6,
        y[4] + ((k2[4] + k3[4]) * 2.0 + k1[4] + k4[4]) * h6,
        y[5] + ((k2[5] + k3[5]) * 2.0 + k1[5] + k4[5]) * h6,
        y[6] + ((k2[6] + k3[6]) * 2.0 + k1[6] + k4[6]) * h6,
        y[7] + ((k2[7] + k3[7]) * 2.0 + k1[7] + k4[7]) * h6,
        y[8] + ((k2[8] + k3[8]) * 2.0 + k1[8] + k4[8]) * h6,
    )
    return yn, k1[4] * k1[4] + k1[5] * k1[5] + k1[6] * k1[6], pe


@kernel(inline=True)
def error(y, p):  # type: ignore[no-untyped-def]
    """The error μ = λ∘λ̄° (λ = |λ| λ⁺) and its angle φ = 2 atan2(|vect μ|, |scal μ|) [rad]."""
    a = y[7] / np.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3])
    x0, x1, x2, x3 = y[0] * a, y[1] * a, y[2] * a, y[3] * a
    p0, p1, p2, p3 = p[0], -p[1], -p[2], -p[3]
    m0 = x0 * p0 - x1 * p1 - x2 * p2 - x3 * p3
    m1 = x0 * p1 + x1 * p0 + x2 * p3 - x3 * p2
    m2 = x0 * p2 - x1 * p3 + x2 * p0 + x3 * p1
    m3 = x0 * p3 + x1 * p2 - x2 * p1 + x3 * p0
    phi = 2.0 * np.arctan2(np.sqrt(m1 * m1 + m2 * m2 + m3 * m3), np.abs(m0))
    return m0, m1, m2, m3, phi


@kernel
def run_body(  # type: ignore[no-untyped-def]
    i, Y, PR, K, L, SEN, sensor, t_start, h, n_steps, every, band, V0, vn, peak, last, over, peps,
    phi,
):  # fmt: skip
    """Body i of :func:`run` (its own function: numba's parallel analysis stays out of it)."""
    pr = (PR[0, i], PR[1, i], PR[2, i], PR[3, i], PR[4, i], PR[5, i], PR[6, i], PR[7, i],
          PR[8, i], PR[9, i], PR[10, i], PR[11, i], PR[12, i], PR[13, i], PR[14, i],
          PR[15, i])  # fmt: skip
    sen = (SEN[0, i], SEN[1, i], SEN[2, i], SEN[3, i], SEN[4, i], SEN[5, i], SEN[6, i])
    y = (Y[0, i], Y[1, i], Y[2, i], Y[3, i], Y[4, i], Y[5, i], Y[6, i], Y[7, i], Y[8, i])
    k, l, bd = K[i], L[i], band[i]
    pk, la, ov, pe2, ph = peak[i], last[i], over[i], peps[i], phi[i]
    v0, v1, v2, vni = V0[0, i], V0[1, i], V0[2, i], vn[i]
    t = t_start
    pa = turn(t, pr, True)
    for j in range(1, n_steps + 1):
        y, en, pa = rk4(t, h, y, pa, pr, k, l, sen, sensor, True)
        if en > pe2:
            pe2 = en
        t = t + h
        if j % every == 0 or j == n_steps:
            _, m1, m2, m3, ph = error(y, pa)
            if ph > pk:
                pk = ph
            if ph > bd:
                la = t - t_start
            o = -(m1 * v0 + m2 * v1 + m3 * v2) / vni
            if o > ov:
                ov = o
    for c in range(9):
        Y[c, i] = y[c]
    peak[i], last[i], over[i], peps[i], phi[i] = pk, la, ov, pe2, ph


@kernel(parallel=True)
def run(  # type: ignore[no-untyped-def]
    Y, PR, K, L, SEN, sensor, t_start, h, n_steps, every, band, V0, vn, peak, last, over, peps, phi
):
    """Integrate every body (column) of Y (9, N) over n_steps in place; metrics in place.

    ``PR`` (16, N), ``SEN`` (7, N): the per-body ``pr`` and ``sen`` tuples (module docs) as
    columns; ``K``, ``L``: gains (N,). Every ``every`` steps and at the end: φ into ``phi``, its
    running max into ``peak``, the time since t_start of the last φ > ``band`` into ``last``,
    the overshoot −vect μ·V0/vn into ``over`` (running max); ``peps``: running max of |ε_X|².
    """
    for i in prange(Y.shape[1]):
        run_body(
            i, Y, PR, K, L, SEN, sensor, t_start, h, n_steps, every, band, V0, vn, peak, last,
            over, peps, phi,
        )  # fmt: skip
