"""What a user would write instead: a straightforward numpy step, and pink's solve_ik.

Neither is part of manipquat; they exist to be timed side by side with it.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pinocchio as pin


def bare_calls(m: Any, data: Any, nxt: Any, *, classical: bool = False,
               rnea_at: Any = None) -> Any:  # fmt: skip
    """The timed function of the bare Pinocchio calls a hand-written loop makes.

    The ratios' denominator, written once: at ``nxt()`` = (q, q̇), FK with q̈ = 0, frame
    placement, joint Jacobians, the LOCAL frame Jacobian, its velocity and acceleration
    (spatial; the classical one for the pose loop, ``classical=True``), and ``pin.rnea`` at
    q̈ = ``rnea_at`` on a Data of its own for the torque step. The variants are built here so
    that none branches per call.
    """
    md, d, fid = m.model, data, m.frame_id
    z = np.zeros(m.nq)
    loc = pin.ReferenceFrame.LOCAL
    fk, place, jacs = pin.forwardKinematics, pin.updateFramePlacement, pin.computeJointJacobians
    jac, vel = pin.getFrameJacobian, pin.getFrameVelocity
    acc = pin.getFrameClassicalAcceleration if classical else pin.getFrameAcceleration

    if rnea_at is None:

        def bare() -> None:
            q, dq = nxt()
            fk(md, d, q, dq, z)
            place(md, d, fid)
            jacs(md, d)
            jac(md, d, fid, loc)
            vel(md, d, fid, loc)
            acc(md, d, fid, loc)

        return bare
    d2, ddq, rnea = md.createData(), rnea_at, pin.rnea

    def bare_rnea() -> None:
        q, dq = nxt()
        fk(md, d, q, dq, z)
        place(md, d, fid)
        jacs(md, d)
        jac(md, d, fid, loc)
        vel(md, d, fid, loc)
        acc(md, d, fid, loc)
        rnea(md, d2, q, dq, ddq)

    return bare_rnea


def qmul(p: Any, q: Any) -> Any:
    """Hamilton product of two wxyz quaternions, written the obvious numpy way."""
    return np.array(
        [
            p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
            p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
            p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
            p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0],
        ]
    )


def qconj(q: Any) -> Any:
    """Conjugate (w, -x, -y, -z)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def numpy_law(ps: Any, lam: Any, omega: Any, ten: float, w0: float, k: float, l: float) -> Any:
    """Law (3.2)/(3.3) with np.cross and np.array quaternion products."""
    dw = omega - ps.omega_body
    s = qmul(qconj(lam), ps.lam)
    eps = ps.eps_body - np.cross(omega, dw) - (w0 + k / 2) * dw + (l / ten) * s[1:]
    w0_rate = 0.5 * (dw @ dw - w0**2 - k * w0) + (l / ten) * s[0] - l
    return eps, w0_rate


class NumpyStep:
    """One control step as a user would write it: Pinocchio + numpy law + np.linalg.pinv."""

    def __init__(
        self, model: Any, frame_id: int, program: Any, k: float, l: float, q0: Any, dq0: Any
    ) -> None:
        self.model, self.data, self.fid = model, model.createData(), frame_id
        self.program, self.k, self.l = program, k, l
        self.ten, self.w0, self.t = 1.0, 0.0, 0.0
        self.prev = np.array([1.0, 0.0, 0.0, 0.0])

    def step(self, q: Any, dq: Any, dt: float) -> Any:
        """Measure, run the law, integrate (|λ|, ω0) by Euler, map ε to q̈ with pinv."""
        m, d, f = self.model, self.data, self.fid
        pin.forwardKinematics(m, d, q, dq, np.zeros(m.nv))
        pin.updateFramePlacements(m, d)
        pin.computeJointJacobians(m, d)
        rot = d.oMf[f].rotation
        qq = pin.Quaternion(rot)
        lam = np.array([qq.w, qq.x, qq.y, qq.z])
        if lam @ self.prev < 0:
            lam = -lam
        self.prev = lam
        jac = pin.getFrameJacobian(m, d, f, pin.ReferenceFrame.LOCAL)[3:]
        omega = pin.getFrameVelocity(m, d, f, pin.ReferenceFrame.LOCAL).angular
        drift = pin.getFrameClassicalAcceleration(m, d, f, pin.ReferenceFrame.LOCAL).angular
        ps = self.program.at(self.t)
        eps, w0_rate = numpy_law(ps, lam, omega, self.ten, self.w0, self.k, self.l)
        self.ten += dt * 0.5 * self.w0 * self.ten
        self.w0 += dt * w0_rate
        self.t += dt
        return np.linalg.pinv(jac) @ (eps - drift)


class PinkStep:
    """pink's differential IK with an orientation-only FrameTask (one solve_ik per step)."""

    def __init__(self, model: Any, frame: str, q0: Any, lam_target: Any) -> None:
        import pink
        from pink.tasks import FrameTask

        self.pink = pink
        self.conf = pink.Configuration(model, model.createData(), np.array(q0))
        self.task = FrameTask(frame, position_cost=0.0, orientation_cost=1.0)
        target = self.conf.get_transform_frame_to_world(frame).copy()
        w, x, y, z = np.asarray(lam_target, dtype=float)
        rot = pin.Quaternion(w, x, y, z).toRotationMatrix()
        target.rotation = rot @ pin.exp3(np.array([0.0, 0.0, 0.3]))
        self.task.set_target(target)
        solvers = __import__("qpsolvers").available_solvers
        self.solver = "quadprog" if "quadprog" in solvers else solvers[0]

    def step(self, q: Any, dt: float) -> Any:
        """Update the configuration at q and solve one IK step; returns the joint velocity."""
        self.conf.update(q)
        return self.pink.solve_ik(self.conf, [self.task], dt, solver=self.solver)


def numpy_batch_step_us(programs: Any, engine: Any, n: int) -> float:
    """µs per body-step of a per-body Python loop: one RK4 step with :func:`numpy_law`."""
    h = 1e-3
    bodies = [engine.programs.program(i) for i in range(n)]
    k, l = engine.k[:n], engine.l[:n]
    ys = [np.concatenate((engine.y[0:4, i], engine.y[4:7, i], [1.0, 0.0])) for i in range(n)]
    t = engine.t

    def f(i: int, tt: float, y: Any) -> Any:
        ps = bodies[i].at(tt)
        lam = y[:4] / np.linalg.norm(y[:4])
        eps, r = numpy_law(ps, lam, y[4:7], y[7], y[8], k[i], l[i])
        dlam = 0.5 * qmul(y[:4], np.concatenate(([0.0], y[4:7])))
        return np.concatenate((dlam, eps, [0.5 * y[8] * y[7], r]))

    t0 = time.perf_counter()
    for i in range(n):
        y = ys[i]
        k1 = f(i, t, y)
        k2 = f(i, t + h / 2, y + h / 2 * k1)
        k3 = f(i, t + h / 2, y + h / 2 * k2)
        k4 = f(i, t + h, y + h * k3)
        ys[i] = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return (time.perf_counter() - t0) / n * 1e6
