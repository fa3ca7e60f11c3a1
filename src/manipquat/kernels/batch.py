"""Compiled kernel of :func:`manipquat.batch.simulate_batch` (optional, needs numba).

The same RK4 of law (3.2)/(3.3) and the same online metrics as the numpy
engine, written as one loop per body (all of a body's steps stay in
registers), bodies in parallel (``numba.prange``). Imported lazily by
:mod:`manipquat.batch`; tests keep both backends equal to 1e-12.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

_JIT: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}


@numba.njit(inline="always", **_JIT)
def _program(t, st, sn, ax, ang, dur, t0, ce, se):  # type: ignore[no-untyped-def]
    tau = (t - t0) / dur
    if tau <= 0.0:  # at rest before the turn
        return (st[0], st[1], st[2], st[3], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if tau >= 1.0:  # at rest after it: cos, sin of Θ/2 precomputed
        return (
            st[0] * ce + sn[0] * se,
            st[1] * ce + sn[1] * se,
            st[2] * ce + sn[2] * se,
            st[3] * ce + sn[3] * se,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        )  # fmt: skip
    t2 = tau * tau
    th = (t2 * 6.0 + tau * -15.0 + 10.0) * t2 * tau * ang
    dth = (tau * -2.0 + t2 + 1.0) * t2 * 30.0 * ang / dur
    ddth = (t2 * 2.0 + tau * -3.0 + 1.0) * tau * 60.0 * ang / dur / dur
    c = math.cos(th * 0.5)
    s = math.sin(th * 0.5)
    return (
        st[0] * c + sn[0] * s,
        st[1] * c + sn[1] * s,
        st[2] * c + sn[2] * s,
        st[3] * c + sn[3] * s,
        ax[0] * dth,
        ax[1] * dth,
        ax[2] * dth,
        ax[0] * ddth,
        ax[1] * ddth,
        ax[2] * ddth,
    )


@numba.njit(inline="always", **_JIT)
def _rhs(y, p, k, l, hk, bias, mis, sensor):  # type: ignore[no-untyped-def]
    Q0, Q1, Q2, Q3, W0, W1, W2, ten, om0 = y
    if sensor:
        m0, m1, m2, m3 = mis[0], mis[1], mis[2], mis[3]
        q0 = Q0 * m0 - Q1 * m1 - Q2 * m2 - Q3 * m3
        q1 = Q0 * m1 + Q1 * m0 + Q2 * m3 - Q3 * m2
        q2 = Q0 * m2 - Q1 * m3 + Q2 * m0 + Q3 * m1
        q3 = Q0 * m3 + Q1 * m2 - Q2 * m1 + Q3 * m0
        w0, w1, w2 = W0 + bias[0], W1 + bias[1], W2 + bias[2]
    else:
        q0, q1, q2, q3 = Q0, Q1, Q2, Q3
        w0, w1, w2 = W0, W1, W2
    L0, L1, L2, L3, wz0, wz1, wz2, ez0, ez1, ez2 = p
    inv = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    s0 = q0 * L0 + q1 * L1 + q2 * L2 + q3 * L3
    lt = l / ten * inv
    d0, d1, d2 = w0 - wz0, w1 - wz1, w2 - wz2
    r = 0.5 * (d0 * d0 + d1 * d1 + d2 * d2 - (om0 + k) * om0) + lt * s0 - l
    g = om0 + hk
    # vect(λ̄∘λ°) = q0 Lv − L0 qv − qv × Lv
    v0 = q0 * L1 - q1 * L0 - (q2 * L3 - q3 * L2)
    v1 = q0 * L2 - q2 * L0 - (q3 * L1 - q1 * L3)
    v2 = q0 * L3 - q3 * L0 - (q1 * L2 - q2 * L1)
    e0 = ez0 - (wz1 * w2 - wz2 * w1) - d0 * g + v0 * lt
    e1 = ez1 - (wz2 * w0 - wz0 * w2) - d1 * g + v1 * lt
    e2 = ez2 - (wz0 * w1 - wz1 * w0) - d2 * g + v2 * lt
    dq0 = -0.5 * (Q1 * W0 + Q2 * W1 + Q3 * W2)
    dq1 = 0.5 * (W0 * Q0 + Q2 * W2 - Q3 * W1)
    dq2 = 0.5 * (W1 * Q0 + Q3 * W0 - Q1 * W2)
    dq3 = 0.5 * (W2 * Q0 + Q1 * W1 - Q2 * W0)
    return (dq0, dq1, dq2, dq3, e0, e1, e2, om0 * ten * 0.5, r)


@numba.njit(parallel=True, **_JIT)
def run(  # type: ignore[no-untyped-def]
    y,
    start,
    sn,
    axis,
    angle,
    duration,
    t0p,
    k,
    l,
    sign,
    bias,
    mis,
    sensor,
    t_start,
    h,
    n_steps,
    every,
    band,
    v0,
    v0n,
    out_peak,
    out_last,
    out_over,
    out_peps,
    out_phi,
):
    """Integrate every body (column) of y (9, N) in place; metrics into the out_ arrays."""
    n = y.shape[1]
    for i in numba.prange(n):
        st = (start[0, i] * sign[i], start[1, i] * sign[i], start[2, i] * sign[i],
              start[3, i] * sign[i])  # fmt: skip
        sni = (sn[0, i] * sign[i], sn[1, i] * sign[i], sn[2, i] * sign[i], sn[3, i] * sign[i])
        ax = (axis[0, i], axis[1, i], axis[2, i])
        ang, dur, tp = angle[i], duration[i], t0p[i]
        ce, se = math.cos(ang * 0.5), math.sin(ang * 0.5)
        ki, li = k[i], l[i]
        hk = 0.5 * ki
        bi = (bias[0, i], bias[1, i], bias[2, i])
        mi = (mis[0, i], mis[1, i], mis[2, i], mis[3, i])
        yy = (y[0, i], y[1, i], y[2, i], y[3, i], y[4, i], y[5, i], y[6, i], y[7, i], y[8, i])
        peak, last, over, peps = out_peak[i], out_last[i], out_over[i], out_peps[i]
        phi = out_phi[i]
        vv = (v0[0, i], v0[1, i], v0[2, i])
        vn = v0n[i] if v0n[i] > 0.0 else 1.0
        t = t_start
        pa = _program(t, st, sni, ax, ang, dur, tp, ce, se)
        for j in range(1, n_steps + 1):
            pm = _program(t + 0.5 * h, st, sni, ax, ang, dur, tp, ce, se)
            pe = _program(t + h, st, sni, ax, ang, dur, tp, ce, se)
            k1 = _rhs(yy, pa, ki, li, hk, bi, mi, sensor)
            en = k1[4] * k1[4] + k1[5] * k1[5] + k1[6] * k1[6]
            if en > peps:
                peps = en
            c = 0.5 * h
            y2 = (yy[0] + k1[0] * c, yy[1] + k1[1] * c, yy[2] + k1[2] * c, yy[3] + k1[3] * c,
                  yy[4] + k1[4] * c, yy[5] + k1[5] * c, yy[6] + k1[6] * c, yy[7] + k1[7] * c,
                  yy[8] + k1[8] * c)  # fmt: skip
            k2 = _rhs(y2, pm, ki, li, hk, bi, mi, sensor)
            y3 = (yy[0] + k2[0] * c, yy[1] + k2[1] * c, yy[2] + k2[2] * c, yy[3] + k2[3] * c,
                  yy[4] + k2[4] * c, yy[5] + k2[5] * c, yy[6] + k2[6] * c, yy[7] + k2[7] * c,
                  yy[8] + k2[8] * c)  # fmt: skip
            k3 = _rhs(y3, pm, ki, li, hk, bi, mi, sensor)
            y4 = (yy[0] + k3[0] * h, yy[1] + k3[1] * h, yy[2] + k3[2] * h, yy[3] + k3[3] * h,
                  yy[4] + k3[4] * h, yy[5] + k3[5] * h, yy[6] + k3[6] * h, yy[7] + k3[7] * h,
                  yy[8] + k3[8] * h)  # fmt: skip
            k4 = _rhs(y4, pe, ki, li, hk, bi, mi, sensor)
            h6 = h / 6.0
            yy = (
                yy[0] + ((k2[0] + k3[0]) * 2.0 + k1[0] + k4[0]) * h6,
                yy[1] + ((k2[1] + k3[1]) * 2.0 + k1[1] + k4[1]) * h6,
                yy[2] + ((k2[2] + k3[2]) * 2.0 + k1[2] + k4[2]) * h6,
                yy[3] + ((k2[3] + k3[3]) * 2.0 + k1[3] + k4[3]) * h6,
                yy[4] + ((k2[4] + k3[4]) * 2.0 + k1[4] + k4[4]) * h6,
                yy[5] + ((k2[5] + k3[5]) * 2.0 + k1[5] + k4[5]) * h6,
                yy[6] + ((k2[6] + k3[6]) * 2.0 + k1[6] + k4[6]) * h6,
                yy[7] + ((k2[7] + k3[7]) * 2.0 + k1[7] + k4[7]) * h6,
                yy[8] + ((k2[8] + k3[8]) * 2.0 + k1[8] + k4[8]) * h6,
            )
            t = t + h
            pa = pe
            if j % every == 0 or j == n_steps:
                a = yy[7] / math.sqrt(yy[0] * yy[0] + yy[1] * yy[1] + yy[2] * yy[2]
                                      + yy[3] * yy[3])  # fmt: skip
                x0, x1, x2, x3 = yy[0] * a, yy[1] * a, yy[2] * a, yy[3] * a
                p0, p1, p2, p3 = pa[0], -pa[1], -pa[2], -pa[3]
                m0 = x0 * p0 - x1 * p1 - x2 * p2 - x3 * p3
                m1 = x0 * p1 + x1 * p0 + x2 * p3 - x3 * p2
                m2 = x0 * p2 - x1 * p3 + x2 * p0 + x3 * p1
                m3 = x0 * p3 + x1 * p2 - x2 * p1 + x3 * p0
                phi = 2.0 * math.atan2(math.sqrt(m1 * m1 + m2 * m2 + m3 * m3), abs(m0))
                if phi > peak:
                    peak = phi
                if phi > band[i]:
                    last = t - t_start
                ov = -(m1 * vv[0] + m2 * vv[1] + m3 * vv[2]) / vn
                if ov > over:
                    over = ov
        for c9 in range(9):
            y[c9, i] = yy[c9]
        out_peak[i], out_last[i], out_over[i], out_peps[i], out_phi[i] = (
            peak,
            last,
            over,
            peps,
            phi,
        )
    return np.float64(t_start + n_steps * h)
