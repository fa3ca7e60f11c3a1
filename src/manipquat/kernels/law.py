"""Law (3.2)/(3.3) or (3.12) and the RK4 hold of (|λ|, ω0): OrientationController.update.

One control update is the law at the sample t, then one classical Runge–Kutta step of the
controller's states (|λ|, ω0) over the hold [t, t + h], with the body predicted to move under
the held ε. :func:`law` and :func:`rk4_hold` are that step, written once, and both entries run
them: :func:`controller_update` (programs the kernel evaluates itself, :func:`program_at`) and
:func:`controller_update_given` (any other program, evaluated by the caller at t, t + h/2 and
t + h). The fused loops call :func:`controller_update` on the controller's own arrays.

The controller's packed state ``S`` is the only copy of an
:class:`~manipquat.control.OrientationController`'s state, and ``P`` its settings: both
layouts are in :mod:`.controller_layout`.
"""

from __future__ import annotations

import math

from ._jit import kernel
from .controller_layout import (
    EPS,
    HOLD,
    LAM,
    LAM_T,
    MIN_TEN,
    MU,
    NO_OMEGA,
    OM,
    P_ACTIVE,
    P_BODY,
    P_DT_MAX,
    P_EPS_RUNAWAY,
    P_K,
    P_L,
    P_OMEGA_MAX,
    P_RECOVERY,
    P_TEN_LIMIT,
    P_TEN_MAX,
    P_TIME_GAP,
    P_W0_LIMIT,
    PEND_TEN,
    PEND_W0,
    PENDING,
    PENDING_NONE,
    PENDING_RUNAWAY,
    PRED_OK,
    RATE,
    REANCHOR,
    RECOVERED,
    REJECTED,
    SATURATED,
    SIGN,
    T_LAST,
    T_STATE,
    TEN,
    TEN_T,
    W0,
    W0_T,
)
from .layout import BAD_INPUT, NONFINITE_STATE, OK, RECOVERY_DUE
from .profile import program_at

__all__ = [
    "controller_update",
    "controller_update_given",
    "law",
    "omega0_rate",
    "rk4_hold",
]


@kernel(inline=True)
def omega0_rate(dw2, s0, ten, w0, k, l):  # type: ignore[no-untyped-def]
    """ω0' = ½(|δω|² − ω0² − k ω0) + (l/|λ|) scal(s) − l: the scalar part of (3.2) and (3.12).

    ``dw2`` = |δω_vX|² (body) or |Δω_vξ|² (inertial), ``s0`` = scal(λ̄⁺∘λ°) (body) or
    scal(λ°∘λ̄⁺) (inertial), for a unit λ⁺.
    """
    return 0.5 * (dw2 - w0 * w0 - k * w0) + (l / ten) * s0 - l


@kernel(inline=True)
def law(a0, a1, a2, a3, w0c, w1c, w2c, ps, ten, w0, k, l, body):  # type: ignore[no-untyped-def]
    """(ε_v (3), ω0') of the law (3.2)/(3.3) (``body``) or (3.12), scalar gains k, l.

    λ⁺ = (a0, a1, a2, a3) unit and sign-continuous, ω = (w0c, w1c, w2c) in the law's frame,
    ``ps`` the signed program (16 floats: λ°, ω°_Z, ε°_Z, ω°_ξ, ε°_ξ), |λ| = ``ten``, ω0 = ``w0``:

        body:     ε_vX = ε°_Z − ω_vX × δω_vX − (ω0 + k/2) δω_vX + (l/|λ|) vect(λ̄⁺∘λ°)     (3.3)
        inertial: ε_vξ = ε°_ξ − Δω_vξ × ω°_ξ − (ω0 + k/2) Δω_vξ + (l/|λ|) vect(λ°∘λ̄⁺)   (3.12)

    and ω0' from :func:`omega0_rate`.
    """
    L0, L1, L2, L3 = ps[0], ps[1], ps[2], ps[3]
    if body:
        d0, d1, d2 = w0c - ps[4], w1c - ps[5], w2c - ps[6]
        s0 = a0 * L0 + a1 * L1 + a2 * L2 + a3 * L3
        s1 = a0 * L1 - a1 * L0 - a2 * L3 + a3 * L2
        s2 = a0 * L2 + a1 * L3 - a2 * L0 - a3 * L1
        s3 = a0 * L3 - a1 * L2 + a2 * L1 - a3 * L0
        c0 = w1c * d2 - w2c * d1  # ω_vX × δω_vX
        c1 = w2c * d0 - w0c * d2
        c2 = w0c * d1 - w1c * d0
        e0b, e1b, e2b = ps[7], ps[8], ps[9]
    else:
        x0, x1, x2 = ps[10], ps[11], ps[12]
        d0, d1, d2 = w0c - x0, w1c - x1, w2c - x2
        s0 = L0 * a0 + L1 * a1 + L2 * a2 + L3 * a3
        s1 = -L0 * a1 + L1 * a0 - L2 * a3 + L3 * a2
        s2 = -L0 * a2 + L1 * a3 + L2 * a0 - L3 * a1
        s3 = -L0 * a3 - L1 * a2 + L2 * a1 + L3 * a0
        c0 = d1 * x2 - d2 * x1  # Δω_vξ × ω°_ξ
        c1 = d2 * x0 - d0 * x2
        c2 = d0 * x1 - d1 * x0
        e0b, e1b, e2b = ps[13], ps[14], ps[15]
    r = omega0_rate(d0 * d0 + d1 * d1 + d2 * d2, s0, ten, w0, k, l)
    lt = l / ten
    g = w0 + 0.5 * k
    return (
        e0b - c0 - g * d0 + lt * s1,
        e1b - c1 - g * d1 + lt * s2,
        e2b - c2 - g * d2 + lt * s3,
        r,
    )


@kernel(inline=True)
def rk4_hold(  # type: ignore[no-untyped-def]
    h, a0, a1, a2, a3, w0c, w1c, w2c, e0, e1, e2, r1, ten, w0, pm, pe, k, l, body
):
    """(|λ|, ω0) at t + h: one RK4 step of the loop the controller predicts over the hold.

    The prediction: the program at the stage times (``pm`` at t + h/2, ``pe`` at t + h, signed,
    16 floats each), the body under the held ε = (e0, e1, e2): 2λ⁺' = λ⁺∘ω_X (body) or ω_ξ∘λ⁺,
    ω' = ε, from λ⁺ = (a0..a3), ω = (w0c..w2c) at t; and the states by d|λ|/dt = ½ ω0 |λ| and
    ω0' of :func:`omega0_rate`, whose value at t is ``r1``. λ⁺ is not kept (the next sample
    measures it), so only ω0' is re-evaluated at the stages; stages 2 and 3 share t + h/2 and
    ω + (h/2) ε.
    """
    cc = 0.5 * h
    oi = 4 if body else 10
    if body:  # ½ λ⁺ ∘ (0, ω)
        q0 = 0.5 * (-a1 * w0c - a2 * w1c - a3 * w2c)
        q1 = 0.5 * (a0 * w0c + a2 * w2c - a3 * w1c)
        q2 = 0.5 * (a0 * w1c - a1 * w2c + a3 * w0c)
        q3 = 0.5 * (a0 * w2c + a1 * w1c - a2 * w0c)
    else:  # ½ (0, ω) ∘ λ⁺
        q0 = 0.5 * (-w0c * a1 - w1c * a2 - w2c * a3)
        q1 = 0.5 * (w0c * a0 + w1c * a3 - w2c * a2)
        q2 = 0.5 * (-w0c * a3 + w1c * a0 + w2c * a1)
        q3 = 0.5 * (w0c * a2 - w1c * a1 + w2c * a0)
    kt1 = 0.5 * w0 * ten
    v0, v1, v2 = w0c + cc * e0, w1c + cc * e1, w2c + cc * e2
    u0, u1, u2 = v0 - pm[oi], v1 - pm[oi + 1], v2 - pm[oi + 2]
    um = u0 * u0 + u1 * u1 + u2 * u2
    M0, M1, M2, M3 = pm[0], pm[1], pm[2], pm[3]
    kw2 = 0.0
    kt2 = 0.0
    kw3 = 0.0
    kt3 = 0.0
    for stage in range(2):  # stages 2 and 3, both at t + h/2
        x0, x1, x2, x3 = a0 + cc * q0, a1 + cc * q1, a2 + cc * q2, a3 + cc * q3
        if stage == 0:
            tn, wn = ten + cc * kt1, w0 + cc * r1
        else:
            tn, wn = ten + cc * kt2, w0 + cc * kw2
        sc = (x0 * M0 + x1 * M1 + x2 * M2 + x3 * M3) / math.sqrt(
            x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
        )
        kw = omega0_rate(um, sc, tn, wn, k, l)
        kt = 0.5 * wn * tn
        if body:
            q0, q1, q2, q3 = (
                0.5 * (-x1 * v0 - x2 * v1 - x3 * v2),
                0.5 * (x0 * v0 + x2 * v2 - x3 * v1),
                0.5 * (x0 * v1 - x1 * v2 + x3 * v0),
                0.5 * (x0 * v2 + x1 * v1 - x2 * v0),
            )
        else:
            q0, q1, q2, q3 = (
                0.5 * (-v0 * x1 - v1 * x2 - v2 * x3),
                0.5 * (v0 * x0 + v1 * x3 - v2 * x2),
                0.5 * (-v0 * x3 + v1 * x0 + v2 * x1),
                0.5 * (v0 * x2 - v1 * x1 + v2 * x0),
            )
        if stage == 0:
            kw2, kt2 = kw, kt
        else:
            kw3, kt3 = kw, kt
    x0, x1, x2, x3 = a0 + h * q0, a1 + h * q1, a2 + h * q2, a3 + h * q3  # stage 4, t + h
    tn, wn = ten + h * kt3, w0 + h * kw3
    u0 = w0c + h * e0 - pe[oi]
    u1 = w1c + h * e1 - pe[oi + 1]
    u2 = w2c + h * e2 - pe[oi + 2]
    sc = (x0 * pe[0] + x1 * pe[1] + x2 * pe[2] + x3 * pe[3]) / math.sqrt(
        x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
    )
    kw4 = omega0_rate(u0 * u0 + u1 * u1 + u2 * u2, sc, tn, wn, k, l)
    kt4 = 0.5 * wn * tn
    h6 = h / 6.0
    return (
        ten + h6 * (kt1 + 2.0 * kt2 + 2.0 * kt3 + kt4),
        w0 + h6 * (r1 + 2.0 * kw2 + 2.0 * kw3 + kw4),
    )


@kernel(inline=True)
def _law_hold(h, a0, a1, a2, a3, w0c, w1c, w2c, ps, pm, pe, S, P):  # type: ignore[no-untyped-def]
    """The law at t (program ``ps``), then :func:`rk4_hold` (``pm``, ``pe``): (code, ε, ω0' at t).

    Advances S[TEN], S[W0] and touches nothing else of S. Codes: OK, BAD_INPUT (the law's
    output is not finite, or |ε| is above the runaway bound P[P_EPS_RUNAWAY]: the reference path
    recovers or raises), NONFINITE_STATE (the step is not finite or gives |λ| <= 0); S is
    untouched unless the code is OK.
    """
    k, l, body = P[P_K], P[P_L], P[P_BODY] > 0.5
    ten, w0 = S[TEN], S[W0]
    e0, e1, e2, r1 = law(a0, a1, a2, a3, w0c, w1c, w2c, ps, ten, w0, k, l, body)
    if not math.isfinite(e0 + e1 + e2 + r1):
        return BAD_INPUT, 0.0, 0.0, 0.0, 0.0
    if not e0 * e0 + e1 * e1 + e2 * e2 <= P[P_EPS_RUNAWAY] * P[P_EPS_RUNAWAY]:
        return BAD_INPUT, 0.0, 0.0, 0.0, 0.0
    ten_n, w0_n = rk4_hold(h, a0, a1, a2, a3, w0c, w1c, w2c, e0, e1, e2, r1, ten, w0, pm, pe,
                           k, l, body)  # fmt: skip
    if not (math.isfinite(ten_n + w0_n) and ten_n > 0.0):
        return NONFINITE_STATE, 0.0, 0.0, 0.0, 0.0
    S[TEN], S[W0] = ten_n, w0_n
    return OK, e0, e1, e2, r1


@kernel(inline=True)
def _accepts(t, h, lam, om, S, P):  # type: ignore[no-untyped-def]
    """Whether the kernel runs this update: inputs it takes, a controller in the linear regime.

    Otherwise (settings the kernel does not implement, not reset yet, a recovery or a
    re-anchoring due, a reset without ω still to complete, or an input that update() must
    reject: a clock step t − t_last above P[P_TIME_GAP] after an update among them) the
    reference path takes the call.
    """
    w0c, w1c, w2c = om[0], om[1], om[2]
    n2 = lam[0] * lam[0] + lam[1] * lam[1] + lam[2] * lam[2] + lam[3] * lam[3]
    tl = S[T_LAST]
    om_max = P[P_OMEGA_MAX]
    return (
        P[P_ACTIVE] > 0.5
        and S[SIGN] != 0.0
        and S[PENDING] == PENDING_NONE
        and S[REANCHOR] == 0.0
        and S[NO_OMEGA] == 0.0
        and math.isfinite(t + h + w0c + w1c + w2c)
        and n2 > 1e-290
        and n2 < 1e290
        and h > 0.0
        and h <= P[P_DT_MAX]
        and w0c * w0c + w1c * w1c + w2c * w2c <= om_max * om_max
        and t >= tl - 1e-9 * max(1.0, abs(tl))
        and (t - tl <= P[P_TIME_GAP] or S[HOLD] == 0.0)
    )


@kernel(inline=True)
def _update(t, h, lam, om, S, P, out, ps, pm, pe):  # type: ignore[no-untyped-def]
    """The update after :func:`_accepts`, with the signed program at t, t + h/2, t + h."""
    a0, a1, a2, a3 = lam[0], lam[1], lam[2], lam[3]
    w0c, w1c, w2c = om[0], om[1], om[2]
    nrm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    a0, a1, a2, a3 = a0 / nrm, a1 / nrm, a2 / nrm, a3 / nrm
    if a0 * S[LAM] + a1 * S[LAM + 1] + a2 * S[LAM + 2] + a3 * S[LAM + 3] < 0.0:
        a0, a1, a2, a3 = -a0, -a1, -a2, -a3  # sign-continuous
    ten, w0 = S[TEN], S[W0]
    code, e0, e1, e2, r1 = _law_hold(h, a0, a1, a2, a3, w0c, w1c, w2c, ps, pm, pe, S, P)
    if code != OK:
        return NONFINITE_STATE
    # the error at t: μ = λ∘λ̄° (body law) or μ* = λ̄°∘λ (inertial law), λ = |λ| λ⁺
    L0, L1, L2, L3 = ps[0], ps[1], ps[2], ps[3]
    m0 = a0 * L0 + a1 * L1 + a2 * L2 + a3 * L3
    if P[P_BODY] > 0.5:
        m1 = L0 * a1 - a0 * L1 - (a2 * L3 - a3 * L2)
        m2 = L0 * a2 - a0 * L2 - (a3 * L1 - a1 * L3)
        m3 = L0 * a3 - a0 * L3 - (a1 * L2 - a2 * L1)
    else:
        m1 = L0 * a1 - a0 * L1 - (L2 * a3 - L3 * a2)
        m2 = L0 * a2 - a0 * L2 - (L3 * a1 - L1 * a3)
        m3 = L0 * a3 - a0 * L3 - (L1 * a2 - L2 * a1)
    S[LAM], S[LAM + 1], S[LAM + 2], S[LAM + 3] = a0, a1, a2, a3
    S[LAM_T], S[LAM_T + 1], S[LAM_T + 2], S[LAM_T + 3] = a0, a1, a2, a3
    S[MU], S[MU + 1], S[MU + 2], S[MU + 3] = ten * m0, ten * m1, ten * m2, ten * m3
    S[EPS], S[EPS + 1], S[EPS + 2] = e0, e1, e2
    S[OM], S[OM + 1], S[OM + 2] = w0c, w1c, w2c
    S[TEN_T], S[W0_T], S[RATE] = ten, w0, r1
    S[T_LAST] = t
    S[T_STATE] = t + h
    S[HOLD] = h
    S[PRED_OK] = 0.0  # the gate's prediction is derived from these inputs when needed
    S[MIN_TEN] = min(S[MIN_TEN], ten)
    S[SATURATED] = 0.0
    S[REJECTED] = 0.0
    S[RECOVERED] = 0.0
    out[0], out[1], out[2] = e0, e1, e2
    if P[P_RECOVERY] > 0.5 and (
        S[W0] < -P[P_W0_LIMIT] or S[TEN] < P[P_TEN_LIMIT] or S[TEN] > P[P_TEN_MAX]
    ):
        S[PENDING] = PENDING_RUNAWAY
        S[PEND_W0], S[PEND_TEN] = S[W0], S[TEN]
        return RECOVERY_DUE
    return OK


@kernel
def controller_update(t, h, lam, om, S, P, out):  # type: ignore[no-untyped-def]
    """One OrientationController.update for a program P describes (:func:`program_at`).

    Reads the measured λ⁺ (4, any length and sign) and ω (3, the law's frame) at t, writes ε
    to ``out`` and advances the packed state S over the hold h (module docs). Returns
    :data:`~.layout.OK`; :data:`~.layout.RECOVERY_DUE` when ω0 < −limit or |λ| is outside
    its limits after the step (S[PENDING] is set: the next update recovers);
    :data:`~.layout.BAD_INPUT` for a
    call the kernel leaves to the reference path (see :func:`_accepts`) and
    :data:`~.layout.NONFINITE_STATE` for a non-finite command or state. S is untouched in the
    last two cases.
    """
    if not _accepts(t, h, lam, om, S, P):
        return BAD_INPUT
    ps = program_at(P, t)
    pm = program_at(P, t + 0.5 * h)
    pe = program_at(P, t + h)
    return _update(t, h, lam, om, S, P, out, ps, pm, pe)


@kernel
def controller_update_given(t, h, lam, om, S, P, out, G):  # type: ignore[no-untyped-def]
    """:func:`controller_update` for any program: G = its signed state at t, t + h/2, t + h.

    G holds 3 x 16 floats (λ°, ω°_Z, ε°_Z, ω°_ξ, ε°_ξ at each time) that the caller evaluated;
    the program part of P is not read. Same codes as :func:`controller_update`.
    """
    if not _accepts(t, h, lam, om, S, P):
        return BAD_INPUT
    return _update(t, h, lam, om, S, P, out, G[0:16], G[16:32], G[32:48])
