"""The paper's three-revolute wrist converging onto a program motion, in meshcat.

With a display (DISPLAY/WAYLAND_DISPLAY, macOS, Windows) and without
``--no-browser``, a local meshcat viewer (http://127.0.0.1:7000/static/) opens
and replays the run at real time; press Enter to stop it. Otherwise, or in
addition with ``--out-dir``, a standalone HTML replay is written (open it in any
browser, no server needed).

Run: ``python examples/wrist_meshcat.py [--duration S] [--no-browser] [--out-dir DIR]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from manipquat import viz
from manipquat.cli import demos

HERE = Path(__file__).parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    ap.add_argument("--no-browser", action="store_true", help="only write the HTML replay")
    ap.add_argument("--out-dir", type=Path, default=HERE / "output", help="where the HTML goes")
    args = ap.parse_args()

    # body-frame law (2.6), k = 4 1/s, l = 8 1/s², 35° initial error, 90° program turn at t = 1 s
    run, summary, plant = demos.run_demo("wrist", "turn", duration=args.duration)
    print(demos.format_summary("wrist", run, summary))

    live = not args.no_browser and viz.display_available()
    if not live:
        args.out_dir.mkdir(parents=True, exist_ok=True)
        path = viz.export_html(run, plant, args.out_dir / "wrist.html")
        print(f"wrote the HTML replay: {path.resolve()}")
        return
    with viz.MeshcatServer() as server:  # stopped on exit, Ctrl-C and SIGTERM
        scene = viz.Scene(server.visualizer(), plant)
        server.open_browser()
        scene.play(run)  # a meshcat animation at real time
        print(f"viewer: {server.web_url}")
        if sys.stdin.isatty():
            input("press Enter to stop the viewer ")


if __name__ == "__main__":
    main()
