"""Pinocchio against the paper's analytic wrist formulas (3.7)-(3.11).

At random joint states of the packaged wrist (away from the gimbal lock
cos β = 0) the end-link orientation λ (3.7), the angular velocities (3.8)/(3.9)
and the joint accelerations for a commanded ε ((3.10) body frame, (3.11)
inertial frame) are computed twice: by :class:`manipquat.Manipulator` through
Pinocchio, and by the closed forms in :mod:`manipquat.wrist`. The largest
differences are printed; they are at rounding level.

Run: ``python examples/compare_pinocchio_analytic.py [--samples N] [--seed S]``.
"""

from __future__ import annotations

import argparse

import numpy as np

import manipquat as mq
from manipquat import wrist


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=500, help="random states")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    rng = np.random.default_rng(args.seed)
    manip = mq.Manipulator.wrist()
    worst = {"λ (3.7)": 0.0, "ω_X (3.8)": 0.0, "ω_ξ (3.9)": 0.0, "q̈ (3.10)": 0.0, "q̈ (3.11)": 0.0}
    for _ in range(args.samples):
        q = np.array(
            [rng.uniform(-np.pi, np.pi), rng.uniform(-1.2, 1.2), rng.uniform(-np.pi, np.pi)]
        )
        dq = rng.uniform(-2.0, 2.0, 3)  # [rad/s]
        eps = rng.uniform(-2.0, 2.0, 3)  # [rad/s²]
        manip.reset_sign()  # compare λ up to the double-cover sign
        s = manip.end_link(q, dq)
        lam = wrist.orientation(q)
        lam = lam if float(lam @ s.lam) >= 0 else -lam
        pairs = {
            "λ (3.7)": (s.lam, lam),
            "ω_X (3.8)": (s.omega_body, wrist.omega_body(q, dq)),
            "ω_ξ (3.9)": (s.omega_inertial, wrist.omega_inertial(q, dq)),
            "q̈ (3.10)": (
                manip.joint_accelerations(q, dq, eps, frame="body"),
                wrist.ddq_from_eps_body(q, dq, eps),
            ),
            "q̈ (3.11)": (
                manip.joint_accelerations(q, dq, eps, frame="inertial"),
                wrist.ddq_from_eps_inertial(q, dq, eps),
            ),
        }
        for key, (a, b) in pairs.items():
            worst[key] = max(worst[key], float(np.max(np.abs(np.asarray(a) - b))))
    print(f"max |Pinocchio − analytic| over {args.samples} random states:")
    for key, d in worst.items():
        print(f"  {key:<12} {d:.2e}")
    if max(worst.values()) > 1e-9:
        raise SystemExit("Pinocchio and the analytic formulas disagree")


if __name__ == "__main__":
    main()
