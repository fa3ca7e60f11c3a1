"""A fused, plain-float closed loop: the real-time controller step and a fast simulator.

:func:`simulate_fast` gives the numbers of :func:`manipquat.simulate` with
``mode="sampled"``, ``control_dt=dt``, ``sensor="state"`` (tests compare them
to 1e-12 away from joint limits), 20–50 times faster. Per step it runs

1. the measurement: :meth:`Manipulator.end_link` (its lean Pinocchio pass) or the
   rigid body's λ⁺, ω;
2. :class:`FastController`: the update of
   :class:`~manipquat.controller.OrientationController` (law (3.2)/(3.3) or
   (3.12), then one RK4 step of the predicted loop for |λ|, ω0) in plain floats,
   with the program evaluated in floats (:class:`PlaneEulerTurn` and
   :class:`ConstantOrientation` natively, any other program through ``at(t)``);
3. the map ε → q̈ (:meth:`Manipulator.joint_accelerations`' float kernel, reusing
   the kinematics of 1);
4. the plant step with q̈ held over [t, t + dt] (zero-order hold): for joints the
   exact double-integrator update q += q̇ h + q̈ h²/2, q̇ += q̈ h (what the
   reference's RK4 gives for a constant q̈, up to rounding); for a rigid body the
   same RK4 of 2λ⁺' = λ⁺∘ω_X as the reference.

Joint limits are applied once per step at its start (the reference re-applies
them at every RK4 stage), so runs that touch a limit differ from the reference
by O(dt) at the limit events. Supported: scalar gains, measured mode, tensor
state (the defaults of OrientationController). Other set-ups raise ConfigError:
use :func:`manipquat.simulate`.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _validate as v
from .. import quaternion as quat
from ..control.controller import OrientationController
from ..control.engine import FastController, _program_params
from ..exceptions import ConfigError, ManipQuatError
from ..programs.motions import ConstantOrientation, PlaneEulerTurn
from .plants import RigidBody
from .result import SimResult

__all__ = ["FastLoop", "simulate_fast"]

_F64 = np.dtype(np.float64)


class FastLoop:
    """The fused real-time control step of a manipulator: q, q̇ -> q̈.

    One :meth:`step` = the lean Pinocchio pass of :meth:`Manipulator.end_link`,
    the controller update (:class:`FastController`: law + RK4 of |λ|, ω0) and
    the map ε → q̈ of :meth:`Manipulator.joint_accelerations` (same numbers as
    that documented loop; no joint limits applied). With numba installed and a
    PlaneEulerTurn or ConstantOrientation program, everything but the Pinocchio
    calls runs compiled (``backend="numba"``); otherwise in plain floats.

    Args:
        manipulator: the :class:`~manipquat.manipulator.Manipulator`.
        controller: an OrientationController (scalar gains, measured mode),
            already reset (e.g. ``controller.reset(t0, s.lam, s.omega_body)``).
        backend: ``"auto"``, ``"numba"`` or ``"python"``.

    Example:
        >>> loop = FastLoop(m, ctrl)
        >>> ddq = loop.step(t, q, dq, dt)
    """

    def __init__(self, manipulator: Any, controller: OrientationController, backend: str = "auto"):
        self.m = manipulator
        self.fc = FastController(controller)
        self.kernel: Any = None
        native = type(controller.program) in (PlaneEulerTurn, ConstantOrientation)
        if backend not in ("auto", "python", "numba"):
            raise ConfigError(f"backend: expected 'auto', 'python' or 'numba', got {backend!r}")
        if backend != "python" and native:
            try:
                self.kernel = importlib.import_module("manipquat.kernels.api")
            except ImportError:
                if backend == "numba":
                    raise ConfigError("backend='numba' needs numba (pip install numba)") from None
        elif backend == "numba":
            raise ConfigError(
                "backend='numba' needs a PlaneEulerTurn or ConstantOrientation program"
            )
        self.backend = "numba" if self.kernel is not None else "python"
        n = manipulator.nq
        self._P = _params(manipulator, self.fc)
        self._S = np.array([*self.fc.lam, self.fc.tensor, self.fc.omega0])
        self._out = np.empty(3 + n)
        self._buf = np.empty(manipulator._buf_len)
        self._shape = (n,)

    def step(self, t: float, q: Any, dq: Any, dt: float) -> Any:
        """Q̈ [rad/s²] at (t, q, q̇) for the hold [t, t + dt]; the controller advances to t + dt."""
        m = self.m
        sh = self._shape
        qa = q if type(q) is np.ndarray and q.dtype is _F64 and q.shape == sh else None
        dqa = dq if type(dq) is np.ndarray and dq.dtype is _F64 and dq.shape == sh else None
        if qa is None:
            qa = m._joint_vector(q, "q")
        if dqa is None:
            dqa = m._joint_vector(dq, "dq")
        if self.kernel is None:
            s = m.end_link(qa, dqa)
            om = s.omega_body if self.fc.body else s.omega_inertial
            e = self.fc.update(t, s.lam.tolist(), om.tolist(), dt)
            return m.joint_accelerations(qa, dqa, np.array(e), frame=controller_frame(self.fc))
        ri, jw, djw = m._pinocchio_pass(qa, dqa)
        code = self.kernel.control_step(
            t, dt, ri, jw, djw, m._W, self._buf, qa, dqa, self._S, self._P, self._out
        )
        if code >= 0:
            raise ManipQuatError(f"FastLoop.step failed at t = {t} (code {int(code)})")
        return self._out[3:].copy()

    @property
    def eps(self) -> Any:
        """The last commanded ε (law's frame) [rad/s²]."""
        return self._out[:3].copy()

    def sync(self) -> None:
        """Write |λ|, ω0 back into the wrapped OrientationController."""
        if self.kernel is not None:
            self.fc.tensor, self.fc.omega0 = float(self._S[4]), float(self._S[5])
        self.fc.sync()


def controller_frame(fc: FastController) -> str:
    """``"body"`` or ``"inertial"``: the frame of ``fc``'s ε."""
    return "body" if fc.body else "inertial"


def simulate_fast(
    plant: Any,
    controller: OrientationController,
    q0: Any,
    dq0: Any = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    *,
    t0: float = 0.0,
    progress: Callable[[float], None] | None = None,
    backend: str = "auto",
) -> SimResult:
    """Sampled closed loop at the controller rate 1/dt, in plain floats (module docs).

    Same arguments and result as :func:`manipquat.simulate` with
    ``mode="sampled"``, ``control_dt=dt``, ``sensor="state"``.

    Args:
        plant: a :class:`~manipquat.manipulator.Manipulator` (or a
            ManipulatorPlant) or a :class:`~manipquat.simulate.RigidBody`.
        controller: an OrientationController with scalar gains (reset here at t0).
        q0: initial joint positions (rigid body: λ⁺) [rad or m].
        dq0: initial joint velocities (rigid body: ω_X); None: at rest.
        duration: simulated time [s].
        dt: controller and integration step [s].
        t0: start time [s].
        progress: optional callback receiving the fraction done in [0, 1].
        backend: ``"python"`` (plain floats), ``"numba"`` (everything but the
            Pinocchio calls compiled; manipulators with a PlaneEulerTurn or
            ConstantOrientation program) or ``"auto"`` (numba when installed and
            applicable). Same numbers (tests: 1e-12).

    Returns:
        SimResult (``meta["engine"] = "fast"``, ``meta["backend"]``).

    Raises:
        ConfigError: unsupported plant or controller set-up.
    """
    T = v.positive_time(duration, "duration")
    h = v.positive_time(dt, "dt")
    t0f = v.time(t0, "t0")
    n_steps = round(T / h)
    if n_steps < 1:
        raise ConfigError(f"duration {T} s is shorter than one step dt = {h} s")
    m = getattr(plant, "m", plant)
    rigid = isinstance(plant, RigidBody)
    if rigid:
        if plant.max_accel is not None:
            raise ConfigError("simulate_fast: RigidBody(max_accel=...) is not supported")
        lam0, om0 = plant.initial_state(q0, dq0)
        lam_meas = lam0
        om_meas = om0
        omi = quat._matrix1(lam0) @ om0
    elif hasattr(m, "end_link") and hasattr(m, "_solve"):
        from .plants import ManipulatorPlant

        mp = ManipulatorPlant(m)
        qa, dqa = mp.initial_state(q0, dq0)
        m.reset_sign()
        s = m.end_link(qa, dqa)
        lam_meas, om_meas, omi = s.lam, s.omega_body, s.omega_inertial
    else:
        raise ConfigError(
            f"simulate_fast: expected a Manipulator or a RigidBody, got {type(plant).__name__}"
        )
    body = controller.frame == "body"
    controller.reset(t0f, lam_meas, om_meas if body else omi)
    fc = FastController(controller)
    prog = fc.program_at
    if backend not in ("auto", "python", "numba"):
        raise ConfigError(f"backend: expected 'auto', 'python' or 'numba', got {backend!r}")
    kernel: Any = None
    native = type(controller.program) in (PlaneEulerTurn, ConstantOrientation)
    if backend != "python" and not rigid and native:
        try:
            kernel = importlib.import_module("manipquat.kernels.api")
        except ImportError:
            if backend == "numba":
                raise ConfigError("backend='numba' needs numba (pip install numba)") from None
    elif backend == "numba":
        raise ConfigError(
            "backend='numba' supports manipulators with a PlaneEulerTurn or "
            "ConstantOrientation program"
        )
    if kernel is not None:
        return _run_numba(kernel, m, controller, fc, qa, dqa, n_steps, h, t0f, T, plant, progress)

    ts: list[float] = []
    Q: list[float] = []
    DQ: list[float] = []
    DDQ: list[float] = []
    LAM: list[float] = []
    LP: list[float] = []
    OM: list[float] = []
    EPS: list[float] = []
    TEN: list[float] = []
    W0: list[float] = []
    SING: list[float] = []
    FL: list[bool] = []
    JB: list[Any] = []
    report_every = max(1, n_steps // 100)
    lref = lam_meas.tolist()
    eps: tuple[float, float, float] = (0.0, 0.0, 0.0)

    if rigid:
        x = lam0.tolist() + om0.tolist()
        for i in range(n_steps + 1):
            t = t0f + i * h
            q0_, q1_, q2_, q3_, v0, v1, v2 = x
            nr = math.sqrt(q0_ * q0_ + q1_ * q1_ + q2_ * q2_ + q3_ * q3_)
            lm = [q0_ / nr, q1_ / nr, q2_ / nr, q3_ / nr]
            if lm[0] * lref[0] + lm[1] * lref[1] + lm[2] * lref[2] + lm[3] * lref[3] < 0.0:
                lm = [-lm[0], -lm[1], -lm[2], -lm[3]]
            lref = lm
            if body:
                om = (v0, v1, v2)
            else:
                r = quat._matrix1(np.array(lm)).tolist()
                om = tuple(r[j][0] * v0 + r[j][1] * v1 + r[j][2] * v2 for j in range(3))
            ten_rec, w0_rec = fc.tensor, fc.omega0
            if i < n_steps:
                eps = fc.update(t, lm, om, h)
                if body:
                    a = eps
                else:
                    r = quat._matrix1(np.array(lm)).tolist()
                    a = tuple(
                        r[0][j] * eps[0] + r[1][j] * eps[1] + r[2][j] * eps[2] for j in range(3)
                    )
            else:
                ten_rec, w0_rec = fc.tensor, fc.omega0
            ts.append(t)
            Q.extend(x[:4])
            DQ.extend(x[4:])
            DDQ.extend(a)
            LAM.extend(lm)
            LP.extend(fc.last_program[:4] if i < n_steps else prog(t)[:4])
            OM.extend(om)
            EPS.extend(eps)
            TEN.append(ten_rec)
            W0.append(w0_rec)
            SING.append(math.nan)
            FL.extend((False, False, False))
            if i == n_steps:
                break
            x = _rk4_rigid(x, a, h)
            if not math.isfinite(sum(x)):
                raise ManipQuatError(f"simulation state became non-finite at t = {t + h:.6g} s")
            if progress is not None and i % report_every == 0:
                progress(i / n_steps)
        nq = 4
    else:
        n = m.nq
        amax = m.accel_limit.tolist()
        vmax = m.velocity_limit.tolist()
        lo = m.lower.tolist()
        hi = m.upper.tolist()
        qv, dv = qa.copy(), dqa.copy()
        h2 = 0.5 * h * h
        ddq: list[float] = [0.0] * n
        flags = (False, False, False)
        rng = range(n)
        compute = m._compute
        for i in range(n_steps + 1):
            t = t0f + i * h
            # the lean pass of end_link (inputs are this loop's own finite arrays);
            # its λ is already sign-continuous with the previous step
            s = compute(qv, dv, b"", b"")
            lm = m._lam_ref
            om = s.omega_body.tolist() if body else s.omega_inertial.tolist()
            ten_rec, w0_rec = fc.tensor, fc.omega0
            ql, dl = qv.tolist(), dv.tolist()
            if i < n_steps:
                eps = fc.update(t, lm, om, h)
                e0, e1, e2 = eps
                if not body:
                    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = s.rotation.tolist()
                    e0, e1, e2 = (
                        r00 * e0 + r10 * e1 + r20 * e2,
                        r01 * e0 + r11 * e1 + r21 * e2,
                        r02 * e0 + r12 * e1 + r22 * e2,
                    )
                ddq, flags = _limits(m._solve(s, qv, dv, e0, e1, e2), ql, dl, amax, vmax, lo, hi)
            ts.append(t)
            Q.extend(ql)
            DQ.extend(dl)
            DDQ.extend(ddq)
            LAM.extend(lm)
            LP.extend(fc.last_program[:4] if i < n_steps else prog(t)[:4])
            OM.extend(om)
            EPS.extend(eps)
            TEN.append(ten_rec)
            W0.append(w0_rec)
            JB.append(s.jac_body)
            FL.extend(flags)
            if i == n_steps:
                break
            qn = [a + h * b + h2 * c for a, b, c in zip(ql, dl, ddq, strict=True)]
            dn = [b + h * c for b, c in zip(dl, ddq, strict=True)]
            if not math.isfinite(sum(qn) + sum(dn)):
                raise ManipQuatError(f"simulation state became non-finite at t = {t + h:.6g} s")
            if flags[0]:  # a joint at a position limit does not move outwards
                qn = [
                    min(max(qn[j], lo[j]), hi[j]) if (ql[j] >= hi[j] or ql[j] <= lo[j]) else qn[j]
                    for j in rng
                ]
            qv = np.array(qn)
            dv = np.array(dn)
            if progress is not None and i % report_every == 0:
                progress(i / n_steps)
        nq = n
    if progress is not None:
        progress(1.0)
    fc.sync()
    N = n_steps + 1
    rec: dict[str, Any] = {
        "t": t0f + h * np.arange(N),
        "q": np.array(Q).reshape(N, nq),
        "dq": np.array(DQ).reshape(N, -1),
        "ddq": np.array(DDQ).reshape(N, -1),
        "lam": np.array(LAM).reshape(N, 4),
        "lam_prog": np.array(LP).reshape(N, 4),
        "omega": np.array(OM).reshape(N, 3),
        "eps": np.array(EPS).reshape(N, 3),
        "tensor": np.array(TEN),
        "omega0": np.array(W0),
        "singularity": np.array(SING),
        "limit_flags": np.array(FL, dtype=bool).reshape(N, 3),
    }
    if not rigid:
        # σ_min(J) of every sample in one batched SVD (cheaper than per step)
        rec["singularity"] = np.linalg.svd(np.array(JB), compute_uv=False).min(axis=-1)
    return _result(rec, controller, h, T, plant, "python")


def _params(m: Any, fc: FastController) -> Any:
    """The packed parameter vector P of the compiled kernel (see _fast_numba)."""
    c = fc.controller
    head = [fc.k, fc.l, 1.0 if fc.body else 0.0, m.singularity_threshold, m.damping,
            m.posture_kp, m.posture_kd, float(m.nq)]  # fmt: skip
    return np.array(
        head + _program_params(c.program, c.state.sign)
        + [*m.accel_limit, *m.velocity_limit, *m.lower, *m.upper, *m.posture]
    )  # fmt: skip


def _run_numba(
    kernel: Any,
    m: Any,
    controller: OrientationController,
    fc: FastController,
    qa: Any,
    dqa: Any,
    n_steps: int,
    h: float,
    t0f: float,
    T: float,
    plant: Any,
    progress: Callable[[float], None] | None,
) -> SimResult:
    """The manipulator loop with the compiled per-step kernel (Pinocchio stays in Python)."""
    n = m.nq
    P = _params(m, fc)
    S = np.array([*fc.lam, fc.tensor, fc.omega0])
    N = n_steps + 1
    R = np.empty((N, 6 * n + 19))
    qv, dv = qa.copy(), dqa.copy()
    raw = m._pinocchio_pass
    W = m._W
    buf = np.empty(m._buf_len)
    step = kernel.step
    report_every = max(1, n_steps // 100)
    errors = {
        1: "law gave a non-finite command",
        2: "controller state became non-finite or |λ| <= 0",
        3: "joint_accelerations: singular J with damping off",
        4: "simulation state became non-finite",
        5: "joint_accelerations: J Jᵀ + ρ² I is singular (damping 0)",
    }
    for i in range(N):
        t = t0f + i * h
        ri, jw, djw = raw(qv, dv)
        code = step(i, t, h, i == n_steps, ri, jw, djw, W, buf, qv, dv, S, P, R)
        if code >= 0:
            raise ManipQuatError(f"{errors[int(code)]} at t = {t:.6g} s")
        if progress is not None and i % report_every == 0:
            progress(i / n_steps)
    if progress is not None:
        progress(1.0)
    m._lam_ref = (float(S[0]), float(S[1]), float(S[2]), float(S[3]))
    fc.tensor, fc.omega0, fc.t = float(S[4]), float(S[5]), t0f + n_steps * h
    fc.lam = tuple(R[-1, 3 * n : 3 * n + 4].tolist())
    fc.sync()
    c = 3 * n
    rec: dict[str, Any] = {
        "t": t0f + h * np.arange(N),
        "q": R[:, 0:n].copy(),
        "dq": R[:, n : 2 * n].copy(),
        "ddq": R[:, 2 * n : 3 * n].copy(),
        "lam": R[:, c : c + 4].copy(),
        "lam_prog": R[:, c + 4 : c + 8].copy(),
        "omega": R[:, c + 8 : c + 11].copy(),
        "eps": R[:, c + 11 : c + 14].copy(),
        "tensor": R[:, c + 14].copy(),
        "omega0": R[:, c + 15].copy(),
        "limit_flags": R[:, c + 16 : c + 19] > 0.5,
    }
    jac = R[:, c + 19 :].reshape(N, 3, n)
    rec["singularity"] = np.linalg.svd(jac, compute_uv=False).min(axis=-1)
    return _result(rec, controller, h, T, plant, "numba")


def _result(
    rec: dict[str, Any], controller: OrientationController, h: float, T: float, plant: Any,
    backend: str,
) -> SimResult:  # fmt: skip
    lam_full = rec["tensor"][:, None] * rec["lam"]
    lp = rec["lam_prog"]
    meta: dict[str, Any] = {
        "frame": controller.frame,
        "dt": h,
        "duration": T,
        "mode": "sampled",
        "control_dt": h,
        "sensor": "state",
        "plant": getattr(plant, "name", type(plant).__name__),
        "engine": "fast",
        "backend": backend,
    }
    meta.update(controller.describe())
    return SimResult(
        mu=quat._mul(lam_full, quat._conj(lp)),
        mu_body=quat._mul(quat._conj(lp), lam_full),
        meta=meta,
        **rec,
    )


def _limits(
    ddq: list[float],
    q: list[float],
    dq: list[float],
    amax: list[float],
    vmax: list[float],
    lo: list[float],
    hi: list[float],
) -> tuple[list[float], tuple[bool, bool, bool]]:
    """ManipulatorPlant.apply_limits in plain floats (acceleration, velocity, position)."""
    fa = fv = fp = False
    ratio = max([abs(a) / m if m > 0.0 else 0.0 for a, m in zip(ddq, amax, strict=True)])
    if ratio > 1.0:
        ddq = [a / ratio for a in ddq]
        fa = True
    for j, a in enumerate(ddq):
        if (dq[j] >= vmax[j] and a > 0.0) or (dq[j] <= -vmax[j] and a < 0.0):
            ddq[j] = 0.0
            fv = True
        if (q[j] >= hi[j] and ddq[j] > 0.0) or (q[j] <= lo[j] and ddq[j] < 0.0):
            ddq[j] = 0.0
            fp = True
    return ddq, (fp, fv, fa)


def _rk4_rigid(x: list[float], a: tuple[float, ...], h: float) -> list[float]:
    """One RK4 step of 2λ' = λ∘ω, ω' = a (a held), as simulate's sampled loop does it."""

    def f(y: list[float]) -> list[float]:
        q0, q1, q2, q3, v0, v1, v2 = y
        return [
            0.5 * (-q1 * v0 - q2 * v1 - q3 * v2),
            0.5 * (q0 * v0 + q2 * v2 - q3 * v1),
            0.5 * (q0 * v1 - q1 * v2 + q3 * v0),
            0.5 * (q0 * v2 + q1 * v1 - q2 * v0),
            a[0],
            a[1],
            a[2],
        ]

    k1 = f(x)
    k2 = f([xi + 0.5 * h * ki for xi, ki in zip(x, k1, strict=True)])
    k3 = f([xi + 0.5 * h * ki for xi, ki in zip(x, k2, strict=True)])
    k4 = f([xi + h * ki for xi, ki in zip(x, k3, strict=True)])
    h6 = h / 6.0
    return [
        xi + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        for xi, a1, a2, a3, a4 in zip(x, k1, k2, k3, k4, strict=True)
    ]
