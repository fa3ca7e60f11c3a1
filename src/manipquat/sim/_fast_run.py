"""The runs of :func:`manipquat.sim.fast.simulate_fast`, for a manipulator and a rigid body.

A run holds the record array, steps the fused kernel, and takes a step through the
controller's own ``update`` in Python where the kernel hands it over.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.controller import OrientationController
from ..kernels import loop as kl
from ..kernels import rigid as kr
from ..kernels._jit import entry_point, guarded, select
from ..kernels.layout import BAD_INPUT, NONFINITE_JOINTS, NONFINITE_STATE, OK, RECOVERY_DUE
from ..kernels.status import status_error
from .plants import ManipulatorPlant

__all__ = ["ArmRun", "RigidRun", "Run"]

#: codes with which the controller's kernel left the step to update() (S untouched)
_TO_CONTROLLER = (BAD_INPUT, NONFINITE_STATE)


class Run:
    """One simulate_fast run: the record R, the kernel step and the three-call step.

    A record row is q (nq), q̇ (nv), q̈ (nv), then from c = nq + 2 nv the columns of
    :mod:`manipquat.kernels.loop` (λ⁺, λ°, ω, ε, |λ|, ω0, flags [, J_X]).
    """

    def __init__(
        self, controller: OrientationController, h: float, n_steps: int, nq: int, nv: int,
        width: int, work: int, kernel: Any,
    ) -> None:  # fmt: skip
        self.ctrl = controller
        self.h = h
        self.n_steps = n_steps
        self.body = controller.frame == "body"
        self.nq, self.nv, self.c = nq, nv, nq + 2 * nv
        self.R = np.zeros((n_steps + 1, width))
        self.work = np.zeros(work)
        self.recovered = np.zeros(n_steps + 1, dtype=bool)
        self.kernel = kernel
        self._ep: Any = None  # its entry point (built at the first step)
        self.t0 = 0.0

    # --- the plant's part (subclasses)

    def measure(self, i: int) -> int:
        """The measurement kernel at sample i (fills the measured columns of R[i])."""
        raise NotImplementedError

    def measured(self) -> tuple[Any, Any]:
        """(λ⁺, ω in the law's frame) of the last measurement, as new arrays."""
        raise NotImplementedError

    def finish(self, i: int) -> int:
        """The plant's hold kernel after ε was written to work[3:6]."""
        raise NotImplementedError

    def records(self) -> dict[str, Any]:
        """The SimResult fields from R."""
        R, c, nq, nv = self.R, self.c, self.nq, self.nv
        return {
            "t": self.t0 + self.h * np.arange(self.n_steps + 1),
            "q": R[:, :nq].copy(),
            "dq": R[:, nq : nq + nv].copy(),
            "ddq": R[:, nq + nv : c].copy(),
            "lam": R[:, c : c + 4].copy(),
            "lam_prog": R[:, c + 4 : c + 8].copy(),
            "omega": R[:, c + 8 : c + 11].copy(),
            "eps": R[:, c + 11 : c + 14].copy(),
            "tensor": R[:, c + 14].copy(),
            "omega0": R[:, c + 15].copy(),
            "limit_flags": R[:, c + 16 : c + 19] > 0.5,
            "recovered": self.recovered,
        }

    # --- the loop

    def kernel_steps(
        self, i: int, t0f: float, progress: Callable[[float], None] | None, every: int
    ) -> tuple[int, int]:
        """Kernel steps from sample i on.

        Returns (the sample, its code) of the first step whose code is not OK, or (n_steps, OK).
        """
        raise NotImplementedError

    def go(self, t0f: float, native: bool, progress: Callable[[float], None] | None) -> None:
        """Run every step, then record the last sample."""
        self.t0 = t0f
        ctrl, h, n = self.ctrl, self.h, self.n_steps
        every = max(1, n // 100)
        i = 0
        while i < n:
            if not native:
                self.python_step(i, t0f + i * h)
                if progress is not None and i % every == 0:
                    progress(i / n)
                i += 1
                continue
            i, code = self.kernel_steps(i, t0f, progress, every)
            if i == n:
                ctrl._kernel_done(OK)
                break
            t = t0f + i * h
            if code == RECOVERY_DUE:  # step i is done; the next update recovers
                ctrl._kernel_done(RECOVERY_DUE)
            elif code in _TO_CONTROLLER:  # S untouched: update() recovers or raises
                ctrl._kernel_done(OK)
                self.python_step(i, t)
            else:  # the controller advanced, the solve or the plant failed
                ctrl._kernel_done(OK)
                raise self.error(int(code), t)
            if progress is not None and i % every == 0:
                progress(i / n)
            i += 1
        self.last(t0f + n * h)
        if progress is not None:
            progress(1.0)

    def python_step(self, i: int, t: float) -> None:
        """Sample i with controller.update in Python (it recovers or raises as documented)."""
        ctrl, R, c = self.ctrl, self.R, self.c
        code = self.measure(i)
        if code != OK:
            raise self.error(code, t)
        lam, om = self.measured()
        ten, w0 = ctrl.tensor, ctrl.omega0
        eps = ctrl.update(t, lam, om, self.h)
        if ctrl.last_recovered:  # the states as re-initialized (as simulate records them)
            ten, w0 = ctrl.current_states().tolist()
            self.recovered[i] = True
        R[i, c + 4 : c + 8] = ctrl.program_state(t).lam
        R[i, c + 14], R[i, c + 15] = ten, w0
        self.work[3:6] = eps
        code = self.finish(i)
        if code != OK:
            raise self.error(code, t)

    def last(self, t: float) -> None:
        """The last sample: measured, the controller's state at t, the held q̈, ε and flags."""
        R, c, i = self.R, self.c, self.n_steps
        self.measure(i)
        ctrl = self.ctrl
        R[i, c + 4 : c + 8] = ctrl.program_state(t).lam
        R[i, c + 14], R[i, c + 15] = ctrl.tensor, ctrl.omega0
        a = self.nq + self.nv
        R[i, a:c] = R[i - 1, a:c]
        R[i, c + 11 : c + 14] = R[i - 1, c + 11 : c + 14]
        R[i, c + 16 : c + 19] = R[i - 1, c + 16 : c + 19]

    def error(self, code: int, t: float) -> Exception:
        """The exception of an error status at t."""
        return status_error(code, f"simulate_fast at t = {t:.6g} s")


class ArmRun(Run):
    """simulate_fast of a manipulator (kernels of :mod:`manipquat.kernels.loop`)."""

    def __init__(
        self, controller: OrientationController, h: float, n_steps: int, backend: str,
        plant: ManipulatorPlant, q: Any, dq: Any,
    ) -> None:  # fmt: skip
        m = plant.m
        n = m.nq
        super().__init__(controller, h, n_steps, n, n, 6 * n + 19, 6 + n,
                         guarded(select(kl.step, backend), NONFINITE_STATE))  # fmt: skip
        self.m, self.L = m, plant._L
        self.q, self.dq = np.array(q, dtype=np.float64), np.array(dq, dtype=np.float64)
        self.buf = np.empty(m._buf_len)
        self._sample = guarded(select(kl.sample, backend), NONFINITE_JOINTS)
        self._finish = guarded(select(kl.finish, backend), NONFINITE_JOINTS)

    def kernel_steps(
        self, i: int, t0f: float, progress: Callable[[float], None] | None, every: int
    ) -> tuple[int, int]:
        m, h, n, body = self.m, self.h, self.n_steps, self.body
        raw, W, M, L, buf, q, dq, R, work = (m._pinocchio_pass, m._W, m._M, self.L, self.buf,
                                             self.q, self.dq, self.R, self.work)  # fmt: skip
        e = self.ctrl._engine
        S, P = e.S, e.P
        ep = self._ep
        while i < n:
            t = t0f + i * h
            _, ri, jw, djw, _ = raw(q, dq)
            if ep is None:
                ep = self._ep = entry_point(self.kernel, i, t, h, body, ri, jw, djw, W, buf, q,
                                            dq, S, P, M, L, R, work)  # fmt: skip
            code = ep(i, t, h, body, ri, jw, djw, W, buf, q, dq, S, P, M, L, R, work)
            if code != OK:
                return i, code
            if progress is not None and i % every == 0:
                progress(i / n)
            i += 1
        return i, OK

    def measure(self, i: int) -> int:
        m = self.m
        _, ri, jw, djw, _ = m._pinocchio_pass(self.q, self.dq)
        return int(self._sample(i, self.body, ri, jw, djw, m._W, self.buf, self.q, self.dq,
                                self.R, self.work))  # fmt: skip

    def measured(self) -> tuple[Any, Any]:
        return self.buf[0:4].copy(), self.work[0:3].copy()

    def finish(self, i: int) -> int:
        return int(self._finish(i, self.h, self.body, self.buf, self.q, self.dq, self.m._M,
                                self.L, self.R, self.work))  # fmt: skip

    def error(self, code: int, t: float) -> Exception:
        return status_error(code, f"simulate_fast at t = {t:.6g} s", threshold=self.m._M[0])

    def records(self) -> dict[str, Any]:
        rec = super().records()
        n, c = self.nq, self.c
        jac = self.R[:, c + 19 :].reshape(-1, 3, n)
        # σ_min(J) of every sample in one batched SVD (cheaper than per step)
        rec["singularity"] = np.linalg.svd(jac, compute_uv=False).min(axis=-1)
        return rec


class RigidRun(Run):
    """simulate_fast of a free rigid body (kernels of :mod:`manipquat.kernels.rigid`)."""

    def __init__(
        self, controller: OrientationController, h: float, n_steps: int, backend: str,
        lam0: Any, om0: Any,
    ) -> None:  # fmt: skip
        super().__init__(controller, h, n_steps, 4, 3, kr.RECORD_WIDTH, kr.WORK_LEN,
                         guarded(select(kr.rigid_step, backend), NONFINITE_STATE))  # fmt: skip
        self.x = np.concatenate((lam0, om0)).astype(np.float64)
        self.ref = np.array(lam0, dtype=np.float64)
        self._sample = guarded(select(kr.rigid_sample, backend), NONFINITE_JOINTS)
        self._finish = guarded(select(kr.rigid_finish, backend), NONFINITE_JOINTS)

    def kernel_steps(
        self, i: int, t0f: float, progress: Callable[[float], None] | None, every: int
    ) -> tuple[int, int]:
        h, n, body, x, ref, R, work = self.h, self.n_steps, self.body, self.x, self.ref, self.R, \
            self.work  # fmt: skip
        e = self.ctrl._engine
        S, P = e.S, e.P
        ep = self._ep
        while i < n:
            t = t0f + i * h
            if ep is None:
                ep = self._ep = entry_point(self.kernel, i, t, h, body, x, ref, S, P, R, work)
            code = ep(i, t, h, body, x, ref, S, P, R, work)
            if code != OK:
                return i, code
            if progress is not None and i % every == 0:
                progress(i / n)
            i += 1
        return i, OK

    def measure(self, i: int) -> int:
        return int(self._sample(i, self.body, self.x, self.ref, self.R, self.work))

    def measured(self) -> tuple[Any, Any]:
        return self.ref.copy(), self.work[0:3].copy()

    def finish(self, i: int) -> int:
        return int(self._finish(i, self.h, self.body, self.x, self.R, self.work))

    def records(self) -> dict[str, Any]:
        rec = super().records()
        rec["singularity"] = np.full(self.n_steps + 1, np.nan)
        return rec
