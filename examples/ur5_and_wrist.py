"""The same orientation task on a UR5 with all six joints, and on its wrist alone.

* ``ur5``: six joints for a three-dimensional task; the null space holds the
  posture (``Manipulator`` docs), and J q̈ = ε − J̇ q̇ is met exactly.
* ``ur5-wrist``: the first three joints locked (``controlled_joints=``): a real
  wrist whose axes are not the paper's x, y, z, so (3.10)/(3.11) do not apply,
  but the Pinocchio solve of J q̈ = ε − J̇ q̇ does.

Both start 35° off a program that turns 90° between t = 1 s and 5 s, run the
1 kHz sampled loop, and follow the same closed-form error response of (2.2): the
table compares each run with it, and the last line gives the verdict.
Optional: ``--html-dir DIR`` writes an HTML replay of each run.

Run: ``python examples/ur5_and_wrist.py [--duration S] [--html-dir DIR]``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import manipquat as mq
from manipquat import quaternion as quat

UR5_START = [0.0, -1.2, 1.5, -1.6, -1.4, 0.3]  # joint angles [rad], away from singularities
WRIST_JOINTS = ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def robot(name: str) -> tuple[mq.Manipulator, np.ndarray]:
    """The manipulator and its start configuration [rad]."""
    if name == "ur5":
        return mq.Manipulator.from_example_robot_data("ur5"), np.array(UR5_START)
    # the other three joints stay locked at UR5_START
    arm = mq.Manipulator.from_example_robot_data(
        "ur5", controlled_joints=WRIST_JOINTS, reference_q=UR5_START
    )
    return arm, np.array(UR5_START[3:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    ap.add_argument("--html-dir", type=Path, default=None, help="write HTML replays here")
    args = ap.parse_args()

    print(
        f"{'robot':<10} {'joints':>6} {'max|μ − closed form|':>21} {'final error [deg]':>18} "
        f"{'closed form [deg]':>18}"
    )
    finals, devs, preds = [], [], []
    for name in ("ur5", "ur5-wrist"):
        arm, q0 = robot(name)
        dq0 = np.zeros(arm.nq)
        lam_start = arm.end_link(q0, dq0).lam
        # the program starts 35° away from the arm's orientation, then turns 90° in 4 s
        start = quat.mul(quat.from_axis_angle([0.6, -0.3, 0.5], math.radians(35.0)), lam_start)
        program = mq.PlaneEulerTurn.about_axis(
            [0.3, 0.5, 1.0], math.radians(90.0), 4.0, start=start, t0=1.0
        )
        ctrl = mq.OrientationController(program, k=4.0, l=8.0)  # body-frame law (2.14)/(3.3)
        run = mq.simulate(
            arm, ctrl, q0, dq0, duration=args.duration, dt=1e-3, mode="sampled", engine="fast"
        )
        final = math.degrees(float(quat.angle(run.error[-1])))
        pred = math.degrees(float(quat.angle(run.predicted_error()[-1])))
        finals.append(final)
        devs.append(run.deviation())
        preds.append(pred)
        print(f"{name:<10} {arm.nq:>6} {devs[-1]:>21.2e} {final:>18.2e} {pred:>18.2e}")
        if args.html_dir is not None:
            from manipquat import viz

            args.html_dir.mkdir(parents=True, exist_ok=True)
            p = viz.export_html(run, arm, args.html_dir / f"{name}.html")
            print(f"{'':<10} wrote {p.resolve()}")

    t_end = args.duration
    follows = max(devs) < 1e-3  # the 1 kHz hold departs from the continuous closed form by O(dt)
    verdict = "both follow the closed form" if follows else "a run departs from the closed form"
    print(f"\n{verdict} of (2.2): {max(devs):.1e} at most (1 kHz sampled loop);")
    if max(finals) < 0.01:
        print(f"both converged: {max(finals):.1e} deg off after {t_end:g} s, where the closed "
              f"form predicts {max(preds):.1e} deg")  # fmt: skip
    else:
        print(f"still converging after {t_end:g} s: {max(finals):.2f} deg off, as the closed "
              f"form predicts ({max(preds):.2f} deg); run longer (default 10 s)")  # fmt: skip


if __name__ == "__main__":
    main()
