"""The sampled loop of :func:`~manipquat.simulate` with MuJoCo as the plant, one tick per step.

``simulate(manipulator, controller, ..., plant="mujoco")`` in its default set-up (sampled mode,
``control_dt = dt``, the state sensor, no sensor, actuator or disturbance model, no torque
channel or faster torque loop, gravity in the computed torque, an OrientationController) runs
this loop instead of the general one. It gives the same numbers (tests: 1e-12) with about a
tenth of the Python work per step. The general loop measures through
:meth:`~manipquat.sim.mujoco.MujocoPlant.measure` (MuJoCo's kinematics, the Jacobian and its
σ_min at every step), runs one more ``mj_forward`` for the realized q̈ before ``mj_step`` runs it
again, and sets MuJoCo's state from its own copy every step. Here MuJoCo's data is the state:
per step

1. the measurement: ``mj_kinematics``, ``mj_comPos``, ``mj_comVel``, ``mj_objectVelocity`` in
   the law's axes; λ is ``xquat`` of the end body, made sign-continuous;
2. ``controller.update``, ``joint_accelerations``, and the plant's ``command`` (the acceleration
   limit, the computed torque, the effort limits);
3. ``qfrc_applied`` = τ, ``mj_forward`` (its q̈ is the realized one, recorded, with the position
   and velocity limits flagged), then MuJoCo's integrator (what ``mj_step`` runs after its own
   ``mj_forward``).

σ_min of the record comes from the kinematics ``joint_accelerations`` already computed (the
library's, at the same joint state; equal to MuJoCo's Jacobian to 1e-12).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.controller import OrientationController
from ..exceptions import ManipQuatError
from ..kernels._jit import entry_point, select
from ..kernels.profile import program_at

__all__ = ["fused_loop"]

_OWN = (
    "measure", "accelerations", "apply_limits", "advance", "forward", "command", "_torque",
    "hold_command", "read", "step", "kinematics",
)  # fmt: skip


def fused_loop(
    plant: Any,
    base: type,
    calls: tuple[Any, ...],
    controller: Any,
    mode: str,
    ratio: int,
    sensor: str,
    models: tuple[Any, ...],
) -> Callable[..., None] | None:
    """The loop for this run, or None where the general loop must run (module docs).

    ``base`` is :class:`~manipquat.sim.mujoco.MujocoPlant` (a subclass that overrides one of
    its steps runs the general loop), ``calls`` MuJoCo's functions the loop makes (MuJoCo is
    imported by :mod:`.mujoco` only).
    """
    if not (
        plant.fused
        and mode == "sampled"
        and ratio == 1
        and sensor == "state"
        and all(x is None for x in models)
        and plant.torque is None
        and plant.torque_dt is None
        and plant.gravity
        and plant._views is not None
        and type(controller) is OrientationController
        and all(getattr(type(plant), k) is getattr(base, k) for k in _OWN)
    ):
        return None

    def run(*args: Any) -> None:  # (rec, om_true, recovered, damped, t0, h, n, lam_ref, progress)
        _run(plant, controller, calls, *args)

    return run


def _run(
    pl: Any,
    ctrl: OrientationController,
    calls: tuple[Any, ...],
    rec: dict[str, Any],
    om_true: Any,
    recovered: Any,
    damped: Any,
    t0: float,
    h: float,
    n_steps: int,
    lam_ref: Any,
    progress: Callable[[float], None] | None,
) -> None:
    pl.check_timestep(h)
    md, d, b, m = pl.model, pl.data, pl.body_id, pl.m
    qv, vv, xq, om3, frc, acc = pl._views
    v6 = pl._v6
    kin, com, vel, objv, fwd, integrate, body_kind = calls
    local = 1 if ctrl.frame == "body" else 0
    limits, L_qv = pl._limits, pl._L_qv
    pos, vel_bit, _ = pl._bits
    # the rows, gathered in lists and written into rec once at the end (cheaper per step)
    names = ("q", "dq", "ddq", "lam", "omega", "eps", "lam_prog", "states", "singularity",
             "limit_flags")  # fmt: skip
    rows: dict[str, list[Any]] = {k: [] for k in names}
    Rq, Rdq, Rddq, Rlam, Rom, Reps, Rlp, Rst, Rsig, Rflags = (rows[k].append for k in names)
    update, current, program = ctrl.update, ctrl.current_states, ctrl.program_state
    ja, command = m.joint_accelerations, pl.command
    z = np.zeros(pl.nv)
    limits = entry_point(limits, z, z, z.copy(), L_qv)
    # λ° of the record: the kernel the controller's own update evaluates (PlaneEulerTurn,
    # ConstantOrientation: its packed program, sign applied), else the program in Python
    prog_k = entry_point(select(program_at, m.backend), ctrl._engine.P, 0.0)
    every = max(1, n_steps // 100)
    eps = np.zeros(3)
    tau = np.zeros(pl.nv)
    ref = np.array(lam_ref, dtype=np.float64)
    hold_damped = False
    for i in range(n_steps + 1):
        t = t0 + i * h
        q, dq = qv.copy(), vv.copy()
        kin(md, d)
        com(md, d)
        vel(md, d)
        lam = xq.copy()
        if float(lam @ ref) < 0.0:
            lam = -lam
        ref = lam
        objv(md, d, body_kind, b, v6, local)
        om = om3.copy()
        last = i == n_steps
        if not last:
            states = current()
            eps = update(t, lam, om, h)  # tagged with the controller's frame
            if ctrl.last_recovered:
                recovered[i] = True
                states = current()
            tau = command(q, dq, ja(q, dq, eps))
            hold_damped = bool(m.last_damped)
            sigma = m.last_singularity
        else:
            states = current()
            sigma = m.end_link(q, dq).singularity
        damped[i] = hold_damped
        frc[:] = tau
        fwd(md, d)
        ddq = acc.copy()  # the realized q̈ under τ, then the position and velocity limits
        bits = limits(q, dq, ddq, L_qv)
        Rq(q)
        Rdq(dq)
        Rddq(ddq)
        Rlam(lam)
        Rom(om)
        Reps(eps)
        e = ctrl._engine  # (the controller may rebuild it)
        Rlp(prog_k(e.P, t)[:4] if e.native else program(t).lam)
        Rst(states)
        Rsig(sigma)
        Rflags((bits & pos, bits & vel_bit, pl._limited))
        if last:
            break
        integrate(md, d)
        if not math.isfinite(sum(qv.tolist()) + sum(vv.tolist())):
            raise ManipQuatError(f"simulation state became non-finite at t = {t + h:.6g} s")
        if progress is not None and i % every == 0:
            progress(i / n_steps)
    for k in names[:7]:
        rec[k][:] = rows[k]
    st = np.array(rows["states"])
    rec["tensor"][:], rec["omega0"][:] = st[:, 0], st[:, 1]
    rec["singularity"][:] = rows["singularity"]
    rec["limit_flags"][:] = np.array(rows["limit_flags"], dtype=float) > 0.5
    om_true[:] = rec["omega"]
