"""The controller as a module inside your own 1 kHz control loop.

No simulator: the loop below is what runs on a robot. Each tick it reads the
joint state, asks the manipulator for the end-link orientation and rates, asks
the controller for the angular acceleration ε, and turns ε into joint
accelerations q̈ (J q̈ = ε − J̇ q̇). Here the "robot" is a double integrator
(q̇ += q̈ dt, q += q̇ dt), standing in for a joint-acceleration interface.

Run: ``python examples/control_loop_1khz.py [--duration S]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import manipquat as mq
from manipquat import quaternion as quat


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="loop time [s]")
    args = ap.parse_args()

    manip = mq.Manipulator.wrist()  # the paper's wrist, packaged URDF (no network)
    dt = 1e-3  # control period [s] (1 kHz)
    q = np.array([0.2, -0.3, 0.4])  # joint angles (α, β, γ) [rad]
    dq = np.zeros(3)  # joint rates [rad/s]
    s = manip.end_link(q, dq)
    # program: hold an orientation 30° away from the start (pure stabilization)
    target = quat.mul(quat.from_axis_angle([0.2, 1.0, 0.3], math.radians(30.0)), s.lam)
    ctrl = mq.OrientationController(mq.ConstantOrientation(target), 4.0, 8.0, frame="body")
    # No ctrl.reset() needed: the first update resets the controller at its own t and
    # measurement, as in the README loop. Call ctrl.reset(t, lam, omega) only to restart
    # the law after a pause in the loop.

    n = round(args.duration / dt)
    worst = 0.0
    t_start = time.perf_counter()
    for i in range(n):
        t = i * dt
        s = manip.end_link(q, dq)  # λ, ω_X, J, J̇q̇ from Pinocchio
        eps = ctrl.update(t, s.lam, s.omega_body, dt)  # ε_X [rad/s²], body-frame law (2.14)/(3.3)
        ddq = manip.joint_accelerations(q, dq, eps)  # q̈ [rad/s²]
        dq = dq + ddq * dt  # the "robot": semi-implicit Euler
        q = q + dq * dt
        worst = max(worst, float(np.max(np.abs(ddq))))
    wall = time.perf_counter() - t_start
    err = math.degrees(float(quat.angle(quat.mul(manip.end_link(q, dq).lam, quat.conj(target)))))
    print(f"{n} ticks at {1 / dt:.0f} Hz: {1e6 * wall / n:.1f} µs per tick (budget 1000 µs)")
    print(f"orientation error after {args.duration:g} s: {err:.4f} deg (started at 30 deg)")
    print(f"peak |q̈| = {worst:.3f} rad/s²")


if __name__ == "__main__":
    main()
