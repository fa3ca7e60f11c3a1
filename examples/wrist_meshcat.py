"""The paper's three-revolute wrist converging onto a program motion, in meshcat.

With a display (DISPLAY/WAYLAND_DISPLAY, macOS, Windows) and without
``--no-browser``, a local meshcat viewer (http://127.0.0.1:7000/static/) opens
and replays the run at real time; press Enter to stop it. Otherwise a
standalone HTML replay is written (open it in any browser, no server needed)
into ``--out-dir``, by default a fresh folder whose path is printed.

Run: ``python examples/wrist_meshcat.py [--duration S] [--no-browser] [--out-dir DIR]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

import manipquat as mq
from manipquat import quaternion as quat
from manipquat import viz


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    ap.add_argument("--no-browser", action="store_true", help="only write the HTML replay")
    ap.add_argument("--out-dir", type=Path, default=None, help="where the HTML goes")
    args = ap.parse_args()

    wrist = mq.Manipulator.wrist()  # the paper's wrist, packaged URDF
    q0, dq0 = np.array([0.2, -0.3, 0.4]), np.zeros(3)  # joint angles α, β, γ [rad], rates
    lam_start = wrist.end_link(q0, dq0).lam
    # the program starts 35° off the wrist's orientation and turns 90° between t = 1 s and 5 s
    start = quat.mul(quat.from_axis_angle([0.6, -0.3, 0.5], math.radians(35.0)), lam_start)
    program = mq.PlaneEulerTurn.about_axis(
        [0.3, 0.5, 1.0], math.radians(90.0), 4.0, start=start, t0=1.0
    )
    ctrl = mq.OrientationController(program, k=4.0, l=8.0)  # body-frame law (2.14)/(3.3)
    run = mq.simulate(wrist, ctrl, q0, dq0, duration=args.duration, dt=1e-3, mode="sampled",
                      engine="fast")  # fmt: skip
    final = math.degrees(float(quat.angle(run.error[-1])))
    print(f"wrist, {args.duration:g} s at 1 kHz: final error {final:.2e} deg, "
          f"max |μ − closed form of (2.2)| = {run.deviation():.1e}")  # fmt: skip

    live = not args.no_browser and viz.display_available()
    if not live:
        out = args.out_dir or Path(tempfile.mkdtemp(prefix="manipquat-example-"))
        out.mkdir(parents=True, exist_ok=True)
        path = viz.export_html(run, wrist, out / "wrist.html")
        print(f"wrote the HTML replay: {path.resolve()}")
        return
    with viz.MeshcatServer() as server:  # stopped on exit, Ctrl-C and SIGTERM
        scene = viz.Scene(server.visualizer(), wrist)
        server.open_browser()
        scene.play(run)  # a meshcat animation at real time
        print(f"viewer: {server.web_url}")
        if sys.stdin.isatty():
            input("press Enter to stop the viewer ")


if __name__ == "__main__":
    main()
