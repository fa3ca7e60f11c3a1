"""Plain-float and compiled engines of OrientationController.update (one step: law + hold).

:class:`FastController` runs the update of
:class:`~manipquat.control.OrientationController` (law (3.2)/(3.3) or (3.12), then
one RK4 step of the predicted loop for |λ|, ω0) in plain floats;
:class:`CompiledController` runs the same step through the compiled kernel
``manipquat.kernels.fast.controller_update``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import quaternion as quat
from ..exceptions import ConfigError, ManipQuatError
from ..programs.motions import ConstantOrientation, PlaneEulerTurn

__all__ = ["DT_MAX", "OMEGA_MAX", "CompiledController", "FastController"]

#: Largest accepted |ω| of a measurement [rad/s] (far above any manipulator or
#: spacecraft; larger values are sensor faults and would overflow the law).
OMEGA_MAX = 1e4
#: Largest accepted update step dt [s] (a controller period above 1 s is a unit error).
DT_MAX = 1.0

_F64 = np.dtype(np.float64)

# (λ°0..3, ω°_Z 0..2, ε°_Z 0..2, ω°_ξ 0..2, ε°_ξ 0..2): 16 floats
ProgramFloats = tuple[float, ...]


def _program_floats(program: Any, sign: int) -> Callable[[float], ProgramFloats]:
    """A function t -> the program state as 16 plain floats, with the sign s applied to λ°."""
    sg = float(sign)
    if type(program) is PlaneEulerTurn:
        p = program
        st = [sg * x for x in p.start.tolist()]
        # λ° = λ_s ∘ (cos θ/2, n sin θ/2) = cos(θ/2) λ_s + sin(θ/2) (λ_s ∘ n)
        sn = [sg * x for x in quat._mul1(p.start, quat._pure(p.axis)).tolist()]
        n0, n1, n2 = p.axis.tolist()
        m0, m1, m2 = p.axis_inertial.tolist()
        profile = p.profile  # the quintic profile, one definition (plain floats already)

        def at(t: float) -> ProgramFloats:
            th, dth, ddth = profile(t)
            c, s = math.cos(0.5 * th), math.sin(0.5 * th)
            return (
                c * st[0] + s * sn[0],
                c * st[1] + s * sn[1],
                c * st[2] + s * sn[2],
                c * st[3] + s * sn[3],
                n0 * dth,
                n1 * dth,
                n2 * dth,
                n0 * ddth,
                n1 * ddth,
                n2 * ddth,
                m0 * dth,
                m1 * dth,
                m2 * dth,
                m0 * ddth,
                m1 * ddth,
                m2 * ddth,
            )

        return at
    if type(program) is ConstantOrientation:
        ps = program.at(0.0)
        const = tuple(sg * x for x in ps.lam.tolist()) + (0.0,) * 12
        return lambda t: const

    def generic(t: float) -> ProgramFloats:
        ps = program.at(t)
        assert ps.omega_inertial is not None and ps.eps_inertial is not None
        lam = ps.lam.tolist()
        return (
            sg * lam[0],
            sg * lam[1],
            sg * lam[2],
            sg * lam[3],
            *ps.omega_body.tolist(),
            *ps.eps_body.tolist(),
            *ps.omega_inertial.tolist(),
            *ps.eps_inertial.tolist(),
        )

    return generic


class FastController:
    """Plain-float twin of a reset :class:`~manipquat.controller.OrientationController`.

    Same law, same RK4 prediction of (|λ|, ω0) over the hold, same program sign;
    no argument checks (the inputs are trusted floats). Build it with
    :meth:`from_controller` after ``controller.reset(...)``.

    Per :meth:`update` the program is evaluated at t, t + dt/2 (once for the two
    middle stages) and t + dt; the last is reused when the next update comes at
    exactly that time.
    """

    compiled = False

    def __init__(self, controller: Any) -> None:
        c = controller
        if not hasattr(c, "reset") or not hasattr(c, "state"):
            raise ConfigError(
                f"FastController: expected an OrientationController, got {type(c).__name__}"
            )
        if not (isinstance(c.k, float) and isinstance(c.l, float)):
            raise ConfigError("FastController: scalar gains only (quaternion k, l: use simulate)")
        if c.mode != "measured" or c.state_form != "tensor":
            raise ConfigError(
                "FastController: mode='measured', state='tensor' only "
                f"(got mode={c.mode!r}, state={c.state_form!r}): use simulate"
            )
        st = c.state
        self.controller = c
        self.body = c.frame == "body"
        self.k, self.l = float(c.k), float(c.l)
        self.program_at = _program_floats(c.program, st.sign)
        self.t = st.t
        self.tensor = st.tensor
        self.omega0 = st.omega0
        self.lam: tuple[float, ...] = tuple(st.lam.tolist())
        self._cache_t = math.nan
        self._cache: ProgramFloats = ()
        self.last_program: ProgramFloats = ()
        self.last_omega0_rate = math.nan
        self.last_omega0 = math.nan

    @classmethod
    def from_controller(cls, controller: Any) -> FastController:
        """The float twin of ``controller`` (which must have been reset)."""
        return cls(controller)

    def program(self, t: float) -> ProgramFloats:
        """The signed program state at t as 16 floats (cached for the last end time)."""
        ct = self._cache_t
        if abs(t - ct) <= 1e-13 * (1.0 + abs(ct)):
            return self._cache
        return self.program_at(t)

    def sync(self) -> None:
        """Write the states back into the wrapped OrientationController."""
        c = self.controller
        c.set_states(self.t, np.array((self.tensor, self.omega0)), np.array(self.lam))

    def update(
        self,
        t: float,
        lam: tuple[float, ...] | list[float],
        om: tuple[float, ...] | list[float],
        dt: float,
    ) -> tuple[float, float, float]:
        """ε at t from the measured λ⁺ (4 floats) and ω (3 floats, law's frame); advance to t+dt."""
        a0, a1, a2, a3 = lam
        nrm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
        a0, a1, a2, a3 = a0 / nrm, a1 / nrm, a2 / nrm, a3 / nrm
        p0, p1, p2, p3 = self.lam
        if a0 * p0 + a1 * p1 + a2 * p2 + a3 * p3 < 0.0:
            a0, a1, a2, a3 = -a0, -a1, -a2, -a3
        w0c, w1c, w2c = om
        ps = self.program(t)
        k, l, ten, w0 = self.k, self.l, self.tensor, self.omega0
        L0, L1, L2, L3 = ps[0], ps[1], ps[2], ps[3]
        lt = l / ten
        body = self.body
        if body:
            # law (3.2)/(3.3): s = λ̄⁺ ∘ λ°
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
            # law (3.12): s = λ° ∘ λ̄⁺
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
        dw2 = d0 * d0 + d1 * d1 + d2 * d2
        r1 = 0.5 * (dw2 - w0 * w0 - k * w0) + lt * s0 - l
        self.last_omega0_rate, self.last_omega0 = r1, w0
        g = w0 + 0.5 * k
        e0 = e0b - c0 - g * d0 + lt * s1
        e1 = e1b - c1 - g * d1 + lt * s2
        e2 = e2b - c2 - g * d2 + lt * s3
        if not math.isfinite(e0 + e1 + e2 + r1):
            raise ManipQuatError(f"law gave a non-finite command at t = {t}")

        # One RK4 step of y = (λ, ω, |λ|, ω0) with ε held, as
        # OrientationController._step does it. Stages 2 and 3 share t + h/2 and
        # ω + (h/2) ε; λ is not kept (measured mode), so k4 needs no λ rate.
        h = dt
        c = 0.5 * h
        pm = self.program_at(t + c)
        te = t + h
        pe = self.program_at(te)
        self._cache_t, self._cache = te, pe
        self.last_program = ps
        oi = 4 if body else 10
        if body:  # k1: ½ λ⁺ ∘ (0, ω)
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
        # stage 2 (t + h/2)
        v0, v1, v2 = w0c + c * e0, w1c + c * e1, w2c + c * e2
        u0, u1, u2 = v0 - pm[oi], v1 - pm[oi + 1], v2 - pm[oi + 2]
        um = u0 * u0 + u1 * u1 + u2 * u2
        M0, M1, M2, M3 = pm[0], pm[1], pm[2], pm[3]
        x0, x1, x2, x3 = a0 + c * q0, a1 + c * q1, a2 + c * q2, a3 + c * q3
        tn, wn = ten + c * kt1, w0 + c * r1
        sc = (x0 * M0 + x1 * M1 + x2 * M2 + x3 * M3) / math.sqrt(
            x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
        )
        kw2 = 0.5 * (um - wn * wn - k * wn) + (l / tn) * sc - l
        kt2 = 0.5 * wn * tn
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
        # stage 3 (t + h/2)
        x0, x1, x2, x3 = a0 + c * q0, a1 + c * q1, a2 + c * q2, a3 + c * q3
        tn, wn = ten + c * kt2, w0 + c * kw2
        sc = (x0 * M0 + x1 * M1 + x2 * M2 + x3 * M3) / math.sqrt(
            x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
        )
        kw3 = 0.5 * (um - wn * wn - k * wn) + (l / tn) * sc - l
        kt3 = 0.5 * wn * tn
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
        # stage 4 (t + h)
        x0, x1, x2, x3 = a0 + h * q0, a1 + h * q1, a2 + h * q2, a3 + h * q3
        tn, wn = ten + h * kt3, w0 + h * kw3
        u0 = w0c + h * e0 - pe[oi]
        u1 = w1c + h * e1 - pe[oi + 1]
        u2 = w2c + h * e2 - pe[oi + 2]
        sc = (x0 * pe[0] + x1 * pe[1] + x2 * pe[2] + x3 * pe[3]) / math.sqrt(
            x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
        )
        kw4 = 0.5 * (u0 * u0 + u1 * u1 + u2 * u2 - wn * wn - k * wn) + (l / tn) * sc - l
        kt4 = 0.5 * wn * tn
        h6 = h / 6.0
        ten_n = ten + h6 * (kt1 + 2.0 * kt2 + 2.0 * kt3 + kt4)
        w0_n = w0 + h6 * (r1 + 2.0 * kw2 + 2.0 * kw3 + kw4)
        if not (math.isfinite(ten_n + w0_n) and ten_n > 0.0):
            raise ManipQuatError(f"controller state became non-finite or |λ| <= 0 at t = {t}")
        self.t, self.tensor, self.omega0 = te, ten_n, w0_n
        self.lam = (a0, a1, a2, a3)
        return e0, e1, e2


class CompiledController:
    """The compiled twin of a reset OrientationController (``_fast_numba.controller_update``).

    Holds the kernel's state vector ``S`` and parameters ``P``; the attributes
    ``t``, ``tensor``, ``omega0``, ``lam`` read ``S``, as those of
    :class:`FastController`. Used by :meth:`OrientationController.update` when
    numba is installed and the program is a PlaneEulerTurn or a
    ConstantOrientation (``native``).
    """

    compiled = True

    def __init__(self, controller: Any, kernel: Any) -> None:
        c = controller
        st = c.state
        self.controller = c
        self.update_dispatch = kernel.controller_update  # any array layout
        self.body = c.frame == "body"
        self.k, self.l = float(c.k), float(c.l)
        S = np.zeros(kernel.S_LEN)
        S[0:4] = st.lam
        S[4], S[5], S[11] = st.tensor, st.omega0, st.t
        S[6], S[7] = -math.inf, 1.0  # t of the last update and min |λ|: pushed before use
        self.S = S
        head = [self.k, self.l, 1.0 if self.body else 0.0, c.omega0_limit, c.tensor_min,
                1.0 if c.recovery == "reset" else 0.0, OMEGA_MAX, DT_MAX]  # fmt: skip
        self.P = np.array(head + _program_params(c.program, st.sign))
        v3 = np.zeros(3)
        #: the kernel for C-contiguous float64 λ, ω (see _fast_numba.entry_point)
        self.update_kernel = kernel.entry_point(
            kernel.controller_update, 0.0, 0.0, np.zeros(4), v3, S, self.P, v3
        )

    @staticmethod
    def native(program: Any) -> bool:
        """Whether the kernel evaluates ``program`` itself."""
        return type(program) in (PlaneEulerTurn, ConstantOrientation)

    @property
    def t(self) -> float:
        """Time the states refer to (t + dt of the last update) [s]."""
        return float(self.S[11])

    @property
    def tensor(self) -> float:
        """|λ| now."""
        return float(self.S[4])

    @property
    def omega0(self) -> float:
        """ω0 now [1/s]."""
        return float(self.S[5])

    @property
    def lam(self) -> tuple[float, ...]:
        """The last measured λ⁺ (normalized, sign-continuous)."""
        return tuple(self.S[0:4].tolist())


def _program_params(program: Any, sign: int) -> list[float]:
    """The 17 program floats of the compiled kernels (see _fast_numba), sign applied."""
    sg = float(sign)
    if type(program) is PlaneEulerTurn:
        st = program.start
        sn = quat._mul1(program.start, quat._pure(program.axis))
        pr = [*(sg * st), *(sg * sn), *program.axis, *program.axis_inertial, program.t0,
              program.duration, program.angle]  # fmt: skip
    else:  # ConstantOrientation: a turn by 0
        lam = program.at(0.0).lam
        pr = [*(sg * lam), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    return [float(x) for x in pr]


