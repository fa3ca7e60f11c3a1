"""The programs' ``at(t)`` (µs per call), optionally against an earlier revision side by side.

Rows, interleaved round-robin in one run (``benchmarks.run.interleaved``):

* ``PoseWaypoints.at``: three waypoints (20° and 10 cm apart, speed and acceleration limits),
  t stepping through the whole motion (all segments);
* ``PoseLine.at``: the line move, for scale;
* ``RotationChain.at``: ``precessing_spin()`` (three factors);
* ``PoseController.update (waypoints)``: the pose controller on the waypoint program (three
  ``program.at`` per update) and ``PoseController.update (line)`` (the line move is evaluated
  in the compiled kernel).

Each row per call (other rows run in between: cold caches) and ``[steady]`` (the mean of blocks
of 50 consecutive calls).

``benchmarks/pose.py`` adds the first two rows to the UR5 pose table (``pose: ...``). Alone::

    python -m benchmarks.programs                 # the rows of the checkout
    python -m benchmarks.programs --before HEAD   # and the same rows of git revision HEAD

With ``--before REV`` the programs of that revision (``git show
REV:src/manipquat/programs/{motions,pose}.py``) are written to a temporary directory and loaded
from there as extra modules of the installed package (the checkout is not written; the states
they return are made of the package's ``ProgramState`` and ``PoseState``); their rows
are named ``... [REV]`` and timed in the same round-robin, and the ratios are printed.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:
    sys.path.insert(0, str(HERE.parent))


def _load_revision(rev: str) -> tuple[ModuleType, ModuleType]:
    """(motions, pose) of git revision ``rev``, loaded from a temporary directory."""
    root = HERE.parent
    mods = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("motions", "pose"):
            src = subprocess.run(
                ["git", "show", f"{rev}:src/manipquat/programs/{name}.py"],
                cwd=root, check=True, capture_output=True, text=True,
            ).stdout  # fmt: skip
            src = src.replace("from .motions import", "from ._before_motions import")
            path = Path(tmp) / f"_before_{name}.py"
            path.write_text(src)
            full = f"manipquat.programs._before_{name}"
            spec = importlib.util.spec_from_file_location(full, path)
            assert spec is not None and spec.loader is not None
            mod = importlib.util.module_from_spec(spec)
            sys.modules[full] = mod
            spec.loader.exec_module(mod)
            mods.append(mod)
    # the states they return are the package's classes (the controller checks the type)
    from manipquat.programs import motions, pose

    mods[0].ProgramState, mods[1].PoseState = motions.ProgramState, pose.PoseState
    return mods[0], mods[1]


def program_fns(lam: Any, pos: Any, prefix: str = "", suffix: str = "",
                modules: tuple[ModuleType, ModuleType] | None = None,
                controller: bool = False) -> dict[str, Callable[[], Any]]:  # fmt: skip
    """The timed callables, named ``prefix + row + suffix``, for programs starting at (lam, pos).

    ``modules``: (motions, pose) to take the programs from (default: the installed package).
    """
    from manipquat import quaternion as quat
    from manipquat.control.pose import PoseController

    if modules is None:
        from manipquat.programs import motions, pose
    else:
        motions, pose = modules
    turn = quat.from_axis_angle
    lam0 = np.asarray(lam, dtype=float)
    pos0 = np.asarray(pos, dtype=float)
    mid = quat.mul(turn([1.0, 0.0, 0.0], 0.2), lam0)
    goal = quat.mul(turn([0.0, 0.0, 1.0], 0.35), lam0)
    pm, p1 = pos0 + [0.05, 0.05, 0.03], pos0 + [0.1, 0.04, -0.02]
    wp = pose.PoseWaypoints([(lam0, pos0), (mid, pm), (goal, p1)], max_speed=0.3,
                            max_accel=2.0, max_rate=1.0, max_ang_accel=4.0)  # fmt: skip
    line = pose.PoseLine(lam0, pos0, goal, p1, 1.0)
    chain = motions.precessing_spin()
    ts = np.linspace(wp.t0, wp.t_end, 1001)[1:-1].tolist()  # inside the motion
    st = {"i": 0}

    def nxt() -> float:
        i = st["i"] = (st["i"] + 1) % len(ts)
        return ts[i]

    fns: dict[str, Callable[[], Any]] = {
        "PoseWaypoints.at": lambda: wp.at(nxt()),
        "PoseLine.at": lambda: line.at(nxt() / wp.t_end),
        "RotationChain.at": lambda: chain.at(nxt()),
    }
    if controller:
        dt = 1e-3
        # (the line move of an earlier revision is not the package's: not evaluated in the kernel)
        for name, prog in (("waypoints", wp), ("line", line))[: 2 if modules is None else 1]:
            c = PoseController(prog, 8.0, 16.0, 10.0, 25.0)
            c.reset(0.0, lam0, pos0, np.zeros(3), np.zeros(3))
            clock = {"t": 0.0}

            def update(c: Any = c, clock: dict[str, float] = clock) -> None:
                clock["t"] = t = (clock["t"] + dt) % 2.0
                if t < dt:
                    c.reset(0.0, lam0, pos0, np.zeros(3), np.zeros(3))
                c.update(t, lam0, pos0, np.zeros(3), np.zeros(3), dt)

            fns[f"PoseController.update ({name})"] = update
    return {f"{prefix}{k}{suffix}": f for k, f in fns.items()}


def main(argv: list[str] | None = None) -> int:
    """Print the rows (and, with --before, those of an earlier revision and the ratios)."""
    from benchmarks.run import interleaved

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", metavar="REV", help="git revision to time side by side")
    ap.add_argument("-n", type=int, default=20000, help="samples per row")
    args = ap.parse_args(argv)
    lam = (0.9, 0.1, -0.3, 0.2)
    lam0 = np.array(lam) / np.linalg.norm(lam)
    pos0 = np.array([0.4, 0.1, 0.3])
    fns = program_fns(lam0, pos0, controller=True)
    rows = list(fns)
    if args.before:
        fns.update(program_fns(lam0, pos0, suffix=f" [{args.before}]",
                               modules=_load_revision(args.before), controller=True))  # fmt: skip
    res = interleaved(fns, args.n)
    res.update({f"{k} [steady]": val for k, val in interleaved(fns, args.n, block=50).items()})
    print(f"{'row':56} {'median µs':>10} {'p99 µs':>9}")
    for k, val in res.items():
        print(f"{k:56} {val['median_us']:10.2f} {val['p99_us']:9.2f}")
    if args.before:
        for k in rows:
            for tail in ("", " [steady]"):
                before = res.get(f"{k} [{args.before}]{tail}")
                if before is not None:
                    ratio = before["median_us"] / res[k + tail]["median_us"]
                    print(f"{k + tail + ': ' + args.before + ' / now':56} {ratio:10.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
