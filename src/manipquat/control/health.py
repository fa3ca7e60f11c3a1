"""What the controller knows about its own health, read from its packed state in a few µs.

:class:`ControllerHealth` is a snapshot. Its ``deviation`` compares the measured error at the
last update with the closed form of the designed error dynamics (2.2)/(2.3) from the last
anchor (reset, recovery, or the first clean update after a saturated or held stretch). For
scalar gains :class:`ClosedForm` keeps what that closed form needs (the damping regime and its
roots, computed once from k and l) and the packed state keeps the anchor, so a read is a
handful of float operations, fit for a 1 kHz loop. Quaternion gains take the general path
(:func:`~manipquat.paper.response.error_response`, a matrix exponential per read).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..kernels import controller_layout as lay
from ..paper.response import error_response

__all__ = ["STIFFNESS_DRIFT", "ClosedForm", "ControllerHealth", "read_health"]

#: |ω_d² τ²| below which f, g come from their power series (as error_response)
_SERIES_Y = 1e-2
#: the relative change of the stiffness l/|λ| against the designed one beyond which
#: ``health.linear`` is False (20 %: the error then settles visibly slower or faster)
STIFFNESS_DRIFT = 0.2


@dataclass(frozen=True)
class ControllerHealth:
    """What the controller knows about its own health (see ``docs/robustness.md``).

    Attributes:
        t: time of the last update [s].
        deviation: |μ(t) − μ_pred(t)|, the measured error quaternion (μ for the
            body law, μ* for the inertial law, with λ = |λ|λ⁺) against the closed
            form of (2.2)/(2.3) from the last anchor (reset, recovery, or the end of
            a saturated or held stretch). ≈ 0 while the designed linear error
            dynamics hold; alarm on it. NaN when there was no update since the last
            reset or recovery.
        tensor: |λ| now; min_tensor: its minimum since reset (docs/equations.md §4.2).
        omega0: ω0 [1/s].
        k_eff: effective damping gain ω0 + k/2 [1/s] (Remark 7; scalar part of k).
        l_eff: effective stiffness gain l/|λ| [1/s²] (Remark 7; scalar part of l).
        saturated: the last command was scaled down to ``eps_limit``.
        rejected: the last measurement was rejected (tolerant mode).
        n_saturated, n_rejected, n_recoveries: counts since reset.
        consecutive_rejected: rejections in a row now.
        linear: the designed linear error dynamics held over the last step (no
            saturation, no rejected sample, no recovery) and the stiffness in force is the
            designed one to within :data:`STIFFNESS_DRIFT` (``stiffness_ratio``).
        stiffness_ratio: |μ_pred(t)| / |λ(t)|: the stiffness in force, l/|λ|, over the one
            the designed dynamics has at this instant, l/|μ_pred| (|λ| = |μ| on the designed
            dynamics). 1 while they hold; below 1 when |λ| has grown (gyro rate noise with
            mean |δω|² near 2l, docs/robustness.md §4), above 1 when it has shrunk. NaN when
            there was no update since the last reset or recovery.
    """

    t: float
    deviation: float
    tensor: float
    min_tensor: float
    omega0: float
    k_eff: float
    l_eff: float
    saturated: bool
    rejected: bool
    n_saturated: int
    n_rejected: int
    n_recoveries: int
    consecutive_rejected: int
    linear: bool
    stiffness_ratio: float = math.nan


class ClosedForm:
    """μ_pred(τ) = 1 + (μ_a − 1) f(τ) + μ_a' g(τ): the closed form of (2.2)/(2.3) from an anchor.

    For scalar gains f and g solve x'' + (k/2) x' + (l/2) x = 0 with f(0) = 1, f'(0) = 0,
    g(0) = 0, g'(0) = 1. With a = k/4, ω_n² = l/2 and ω_d² = ω_n² − a², for y = ω_d² τ²:
    |y| < 1e-2 (critical damping and its neighbourhood): the power series of cos and sin(·)/·
    in y; ω_d² > 0: f = e^{−aτ}(cos ω_dτ + a sin(ω_dτ)/ω_d), g = e^{−aτ} sin(ω_dτ)/ω_d;
    ω_d² < 0 (r² = −ω_d²): the two real roots s1 = −ω_n²/(a + r), s2 = −(a + r). These are the
    branches of :func:`manipquat.paper.response.error_response`, which tests compare with.
    Gains whose ω_d² overflows, and quaternion gains, use error_response itself.

    Args:
        k, l: the controller's gains (floats, or quaternions (4,)).
        side: ``"left"`` (body law, (2.2)) or ``"right"`` (inertial law, (2.3)).
    """

    def __init__(self, k: Any, l: Any, side: str) -> None:
        self.k, self.l, self.side = k, l, side
        self.ks = float(k) if isinstance(k, float) else float(np.asarray(k).ravel()[0])
        self.ls = float(l) if isinstance(l, float) else float(np.asarray(l).ravel()[0])
        self.scalar = isinstance(k, float) and isinstance(l, float)
        a = 0.25 * self.ks
        wn2 = 0.5 * self.ls
        d = (math.sqrt(wn2) - a) * (math.sqrt(wn2) + a)
        self.scalar = self.scalar and math.isfinite(d)
        self.a, self.wn2, self.d = a, wn2, d
        self.wd = math.sqrt(d) if d > 0.0 and self.scalar else 0.0
        r = math.sqrt(-d) if d < 0.0 and self.scalar else 0.0
        self.r, self.s1, self.s2 = r, (-wn2 / (a + r) if r > 0.0 else 0.0), -(a + r)

    def basis(self, tau: float) -> tuple[float, float]:
        """(f(τ), g(τ)) for scalar gains (τ [s] since the anchor)."""
        a = self.a
        y = self.d * tau * tau
        if abs(y) < _SERIES_Y:
            e = math.exp(-a * tau)
            c = 1.0 + y * (-1.0 / 2 + y * (1.0 / 24 + y * (-1.0 / 720 + y / 40320)))
            s = tau * (1.0 + y * (-1.0 / 6 + y * (1.0 / 120 + y * (-1.0 / 5040 + y / 362880))))
            return e * (c + a * s), e * s
        if self.d > 0.0:
            wd = self.wd
            e = math.exp(-a * tau)
            sb = math.sin(wd * tau) / wd
            return e * (math.cos(wd * tau) + a * sb), e * sb
        r, s1, s2 = self.r, self.s1, self.s2
        e1 = math.exp(s1 * tau)
        e2 = math.exp(s2 * tau)
        return (-s2 * e1 + s1 * e2) / (2.0 * r), e1 * (-math.expm1(-2.0 * r * tau)) / (2.0 * r)

    def predicted(self, tau: float, mua: list[float], dmua: list[float]) -> list[float]:
        """μ_pred(τ) (4 floats), τ [s] after the anchor (μ_a, μ_a')."""
        if not self.scalar:
            pred = error_response(np.array(mua), np.array(dmua), self.k, self.l,
                                  np.array([max(tau, 0.0)]), side=self.side).mu[0]  # fmt: skip
            return [float(x) for x in pred]
        f, g = self.basis(tau)
        return [1.0 + (mua[0] - 1.0) * f + dmua[0] * g, mua[1] * f + dmua[1] * g,
                mua[2] * f + dmua[2] * g, mua[3] * f + dmua[3] * g]  # fmt: skip

    def deviation(self, mu: list[float], tau: float, mua: list[float], dmua: list[float]) -> float:
        """|μ − μ_pred(τ)|: the measured error μ (4 floats) τ [s] after the anchor (μ_a, μ_a')."""
        p = self.predicted(tau, mua, dmua)
        return math.sqrt(sum((a - b) * (a - b) for a, b in zip(mu, p, strict=True)))


def read_health(S: Any, cf: ClosedForm, counts: tuple[int, int, int, int]) -> ControllerHealth:
    """The health snapshot from the packed state S (kernels.controller_layout).

    Args:
        S: the controller's packed state.
        cf: the closed form of the controller's gains.
        counts: (n_saturated, n_rejected, n_recoveries, consecutive_rejected).
    """
    s = S.tolist()
    ten, w0 = s[lay.TEN], s[lay.W0]
    if s[lay.HOLD] > 0.0:
        mu, mua, dmua = s[lay.MU : lay.MU + 4], s[lay.MUA : lay.MUA + 4], s[lay.DMUA : lay.DMUA + 4]
        pred = cf.predicted(s[lay.T_LAST] - s[lay.TA], mua, dmua)
        dev = math.sqrt(sum((a - b) * (a - b) for a, b in zip(mu, pred, strict=True)))
        # |μ| = |λ| at the update (S[MU] is the full error)
        ratio = math.sqrt(sum(b * b for b in pred)) / math.sqrt(sum(a * a for a in mu))
    else:
        dev = ratio = math.nan
    sat, rej = s[lay.SATURATED] != 0.0, s[lay.REJECTED] != 0.0
    return ControllerHealth(
        t=s[lay.T_LAST],
        deviation=dev,
        tensor=ten,
        min_tensor=min(s[lay.MIN_TEN], ten),
        omega0=w0,
        k_eff=w0 + 0.5 * cf.ks,
        l_eff=cf.ls / ten,
        saturated=sat,
        rejected=rej,
        n_saturated=counts[0],
        n_rejected=counts[1],
        n_recoveries=counts[2],
        consecutive_rejected=counts[3],
        linear=not (sat or rej or s[lay.RECOVERED] != 0.0 or abs(ratio - 1.0) > STIFFNESS_DRIFT),
        stiffness_ratio=ratio,
    )
