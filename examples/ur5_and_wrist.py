"""The same orientation task on a UR5 with all six joints, and on its wrist alone.

* ``ur5``: six joints for a three-dimensional task; the null space holds the
  posture (``Manipulator`` docs), and J q̈ = ε − J̇ q̇ is met exactly.
* ``ur5-wrist``: the first three joints locked (``controlled_joints=``): a real
  wrist whose axes are not the paper's x, y, z, so (3.10)/(3.11) do not apply,
  but the Pinocchio solve of J q̈ = ε − J̇ q̇ does.

Both follow the same closed-form error response of (2.2): the table shows it.
Optional: ``--html-dir DIR`` writes an HTML replay of each run.

Run: ``python examples/ur5_and_wrist.py [--duration S] [--html-dir DIR]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from manipquat.cli import demos

HERE = Path(__file__).parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=4.0, help="simulated time [s]")
    ap.add_argument("--html-dir", type=Path, default=None, help="write HTML replays here")
    args = ap.parse_args()

    print(
        f"{'robot':<10} {'joints':>6} {'max|μ − closed form|':>22} {'peak|q̈| [rad/s²]':>18} "
        f"{'final error [deg]':>18} {'min σ(J)':>9}"
    )
    for robot in ("ur5", "ur5-wrist"):
        run, s, plant = demos.run_demo(robot, "turn", duration=args.duration)
        print(
            f"{robot:<10} {plant.nq:>6} {s.max_deviation:>22.2e} {s.peak_ddq:>18.3f} "
            f"{s.final_error_deg:>18.3f} {s.min_singularity:>9.3f}"
        )
        if args.html_dir is not None:
            from manipquat import viz

            args.html_dir.mkdir(parents=True, exist_ok=True)
            p = viz.export_html(run, plant, args.html_dir / f"{robot}.html")
            print(f"{'':<10} wrote {p.resolve()}")


if __name__ == "__main__":
    main()
