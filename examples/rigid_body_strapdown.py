"""A free rigid body under the strapdown algorithm (3.1)-(3.3) of the paper.

Only the body angular rate ω_X is measured (a gyro); the orientation λ⁺ is
integrated by (3.1) inside the controller, and the body-frame law (2.14)/(3.3)
commands the angular acceleration ε_X. The run is sampled at 1 kHz
(zero-order hold), like a real flight computer.

Run: ``python examples/rigid_body_strapdown.py [--duration S]``.
"""

from __future__ import annotations

import argparse

import numpy as np

import manipquat as mq
from manipquat import quaternion as quat


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=8.0, help="simulated time [s]")
    args = ap.parse_args()

    lam0 = quat.from_axis_angle([0.3, -0.2, 1.0], 0.7)  # start orientation λ⁺(0)
    omega0 = np.array([0.2, -0.1, 0.3])  # start body rate ω_X(0) [rad/s]
    # program: a spin about the body z axis that precesses about the base z axis
    program = mq.precessing_spin(0.6, 0.3, 0.25, lam_const=quat.from_axis_angle([1, 0, 0], 0.4))
    k, l = mq.gains_from_settling_time(3.0, zeta=1.0)  # settle in 3 s (2 %), critically damped
    ctrl = mq.OrientationController(program, k, l, frame="body", mode="strapdown")
    run = mq.simulate(
        mq.RigidBody(),
        ctrl,
        lam0,
        omega0,
        duration=args.duration,
        dt=1e-3,
        mode="sampled",
        control_dt=1e-3,
        sensor="gyro",
    )
    ang = np.rad2deg(run.error_angle)
    print(f"gains k = {k:.3f} 1/s, l = {l:.3f} 1/s² (settling time {mq.settling_time(k, l):.2f} s)")
    print(f"{'t [s]':>6} {'error [deg]':>12} {'|λ|':>8} {'ω0 [1/s]':>9}")
    for t in np.arange(0.0, args.duration + 1e-9, max(args.duration / 8, 0.001)):
        i = round(t / 1e-3)
        print(f"{run.t[i]:6.2f} {ang[i]:12.4f} {run.tensor[i]:8.4f} {run.omega0[i]:9.4f}")
    print(f"max |μ − closed form| (sampled at 1 kHz, strapdown): {run.deviation():.2e}")
    print(f"final error {ang[-1]:.2e} deg after {args.duration:g} s")


if __name__ == "__main__":
    main()
