"""The update engine of an OrientationController: one law + hold kernel, one backend.

The backend is chosen once, when the engine is built: ``"numba"`` runs the compiled kernels of
:mod:`manipquat.kernels.law`, ``"python"`` runs the very same functions interpreted
(:func:`~manipquat.kernels._jit.interpreted`, with :func:`~manipquat.kernels._jit.guarded`
turning Python's arithmetic exceptions into the kernel's non-finite status). The kernel works
on the controller's own packed arrays ``S`` (state) and ``P`` (settings), whose layout is in
:mod:`manipquat.kernels.controller_layout`; nothing is copied back.

A program the kernel evaluates itself (:class:`~manipquat.programs.PlaneEulerTurn`,
:class:`~manipquat.programs.ConstantOrientation`: ``native``) runs fully in the kernel
(:func:`~manipquat.kernels.law.controller_update`). Any other program is evaluated here at t,
t + h/2 and t + h and handed to :func:`~manipquat.kernels.law.controller_update_given`; the
value at t + h is kept for the next update when it comes at that time.

Building an engine loads numba (``import manipquat`` does not).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import quaternion as quat
from ..kernels import controller_layout as lay
from ..programs.motions import ConstantOrientation, PlaneEulerTurn, ProgramState

__all__ = ["DT_MAX", "OMEGA_MAX", "Engine", "build_params", "is_native"]

#: Largest accepted |ω| of a measurement [rad/s] (far above any manipulator or
#: spacecraft; larger values are sensor faults and would overflow the law).
OMEGA_MAX = 1e4
#: Largest accepted update step dt [s] (a controller period above 1 s is a unit error).
DT_MAX = 1.0

#: (t, h, λ, ω, ε out) -> status code of kernels.layout
Runner = Callable[[Any, Any, Any, Any, Any], int]


def is_native(program: Any) -> bool:
    """Whether the kernels evaluate ``program`` themselves (P's program floats describe it)."""
    return type(program) in (PlaneEulerTurn, ConstantOrientation)


def _program_params(program: Any, sign: int) -> list[float]:
    """The 17 program floats of the kernels (kernels.layout) for a native program, sign applied.

    [λ_s (4), λ_s∘n (4), n_Z (3), n_ξ (3), t0, T, Θ]; a ConstantOrientation is a turn by 0.
    """
    sg = float(sign)
    if type(program) is PlaneEulerTurn:
        st = program.start
        sn = quat._mul1(program.start, quat._pure(program.axis))
        pr = [*(sg * st), *(sg * sn), *program.axis, *program.axis_inertial, program.t0,
              program.duration, program.angle]  # fmt: skip
    else:  # ConstantOrientation
        lam = program.at(0.0).lam
        pr = [*(sg * lam), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    return [float(x) for x in pr]


def build_params(
    P: Any,
    *,
    k: float,
    l: float,
    body: bool,
    omega0_limit: float,
    tensor_min: float,
    recovery: bool,
    program: Any,
    sign: int,
    active: bool,
    tensor_max: float = math.inf,
    max_time_gap: float = math.inf,
    eps_runaway: float = math.inf,
) -> None:
    """Fill the parameter array ``P`` (kernels.controller_layout) in place.

    ``k``, ``l`` are the scalar gains (the scalar parts of quaternion gains, for which
    ``active`` is False). The program floats describe a native program with the sign applied;
    for any other program they are a placeholder the kernels do not read.
    """
    prog = _program_params(program, sign if sign else 1) if is_native(program) else (
        [0.0] * 15 + [1.0, 0.0])  # fmt: skip
    P[:] = [k, l, 1.0 if body else 0.0, omega0_limit, tensor_min, 1.0 if recovery else 0.0,
            OMEGA_MAX, DT_MAX, *prog, 1.0 if active else 0.0, tensor_max, max_time_gap,
            eps_runaway]  # fmt: skip


def _fill(G: Any, o: int, ps: ProgramState, sign: float) -> None:
    """G[o:o+16] = the signed program state (λ°, ω°_Z, ε°_Z, ω°_ξ, ε°_ξ)."""
    G[o : o + 4] = ps.lam
    if sign < 0.0:
        G[o : o + 4] *= -1.0
    G[o + 4 : o + 7] = ps.omega_body
    G[o + 7 : o + 10] = ps.eps_body
    G[o + 10 : o + 13] = ps.omega_inertial
    G[o + 13 : o + 16] = ps.eps_inertial


def _on_lists(kern: Any, S: Any, P: Any) -> Any:
    """The interpreted kernel run on Python lists of S, P and the inputs, S written back.

    Numpy scalars are several times slower than Python floats in interpreted code; the lists
    are the kernel's working copy for one call, and S (the state) is written back from it only
    when the call succeeds (a failing call leaves S untouched, as the compiled kernel does).
    """

    def run(t: Any, h: Any, lam: Any, om: Any, S_: Any, P_: Any, out: Any, *G: Any) -> int:
        s = S.tolist()
        e = [0.0, 0.0, 0.0]
        code: int = kern(t, h, lam.tolist(), om.tolist(), s, P.tolist(), e,
                         *(g.tolist() for g in G))  # fmt: skip
        if code < 0:
            S[:] = s
            out[0], out[1], out[2] = e
        return code

    return run


class Engine:
    """The update kernel of one controller on one backend, bound to its arrays S and P.

    Attributes:
        S: the controller's packed state (the live array, not a copy).
        P: the controller's packed settings (rebuilt in place when a setting changes).
        backend: ``"numba"`` or ``"python"``.
        native: the kernel evaluates the program itself (:func:`is_native`).
        kernel: the kernel function ``run`` calls: the compiled entry point (numba), or the
            interpreted kernel run on lists of S and P (python).
        run: ``run(t, h, lam, omega, out) -> code``: one update into ``out`` (ε), with λ⁺ (4,)
            and ω (3,) float64 arrays (any strides) and t, h numbers; the status codes of
            :func:`~manipquat.kernels.law.controller_update`.
    """

    def __init__(self, S: Any, P: Any, backend: str, program: Any) -> None:
        from ..kernels import _jit, law
        from ..kernels.layout import NONFINITE_STATE

        self.S, self.P, self.backend = S, P, backend
        self.native = is_native(program)
        fn = law.controller_update if self.native else law.controller_update_given
        if backend == "numba":
            v4, v3 = np.zeros(8)[::2], np.zeros(6)[::2]  # λ, ω: any strides
            samples: tuple[Any, ...] = (0.0, 0.0, v4, v3, S, P, np.zeros(3))
            if not self.native:
                samples += (np.zeros(lay.G_LEN),)
            kern = _jit.entry_point(fn, *samples)
        else:
            kern = _on_lists(_jit.guarded(_jit.interpreted(fn), NONFINITE_STATE), S, P)
        self.kernel = kern
        if self.native:

            def run(t: Any, h: Any, lam: Any, om: Any, out: Any) -> int:
                code: int = kern(t, h, lam, om, S, P, out)
                return code

            self.run: Runner = run
        else:
            self.run = self._given_runner(kern, program)

    def _given_runner(self, kern: Any, program: Any) -> Runner:
        """``run`` for a program the kernel does not evaluate: program.at at t, t + h/2, t + h."""
        from ..kernels.layout import BAD_INPUT

        S, P = self.S, self.P
        G = np.zeros(lay.G_LEN)

        def run(t: Any, h: Any, lam: Any, om: Any, out: Any) -> int:
            # program.at at all three times, every update: a program may depend on more than t
            # (a setpoint changed between ticks), so an earlier t + h value is not reused
            sign = S[lay.SIGN]
            try:
                for o, ti in ((0, t), (16, t + 0.5 * h), (32, t + h)):
                    ps = program.at(ti)
                    if not isinstance(ps, ProgramState):
                        return BAD_INPUT  # the reference path raises the TypeError
                    _fill(G, o, ps, sign)
            except Exception:  # the reference path raises it again, for this call
                return BAD_INPUT
            code: int = kern(t, h, lam, om, S, P, out, G)
            return code

        return run
