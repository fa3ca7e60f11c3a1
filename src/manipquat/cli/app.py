"""The ``manipquat`` command: demo, simulate, check, plot.

Errors (bad options, unknown robots, bad config files, outputs that cannot or may not be
written) are printed as one line ``manipquat <command>: error: ...`` on stderr with exit
status 2, warnings as one line ``manipquat <command>: warning: ...``; outputs are checked
before any simulation runs (:mod:`manipquat.cli._files`). ``manipquat check`` exits with 1
when Pinocchio and the analytic wrist disagree.

Nothing is written into the current folder unasked: ``manipquat demo`` without outputs (and
without a display) writes into a fresh folder whose path it prints, as does ``manipquat
simulate`` for a config without an ``[output]`` table.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..exceptions import ConfigError
from ._args import Parser, guarded, number, phase, positive
from ._files import check_output, fresh_folder, in_fresh, read_config

__all__ = ["main"]

DEMO_FOLDER_PREFIX = "manipquat-demo-"
"""Prefix of the fresh folder a demo writes into when no output is named."""

MAX_STEPS = 2_000_000
"""The most integration steps (duration / dt) of one run of the command line (about 1 GB
of records on a 7-joint arm); the Python API takes longer runs."""

_EXAMPLES = """\
examples:
  manipquat demo                                 the wrist; viewer if a display is available,
                                                 otherwise HTML replay + plot in a fresh folder
  manipquat demo --robot ur5 --frame inertial --duration 6
  manipquat demo --robot panda --no-browser --html panda.html --plot panda.png --out panda.npz
  manipquat simulate run.toml                    a run described in a TOML or JSON file
  manipquat check                                Pinocchio vs the analytic wrist (3.7)-(3.11)
  manipquat plot panda.npz -o panda.png
  manipquat compare --quick                      Chelnokov vs the laws people use instead
  manipquat study --help                         gain studies (local or --scheduler ADDRESS)
  manipquat bench --quick                        speed benchmarks (run inside the checkout)
"""

#: Sub-commands implemented by a library module's own ``main(argv) -> int``:
#: name -> (module, one-line help).
_DELEGATED: dict[str, tuple[str, str]] = {
    "compare": ("manipquat.cli.compare", "benchmark Chelnokov's law against the usual laws"),
    "study": (
        "manipquat.cli.study",
        "gain study over (k, l), errors and seeds (batch engine, Dask)",
    ),
    "bench": ("benchmarks.run", "run the speed benchmarks (from a source checkout)"),
}

_CONFIG_HELP = """\
config file (TOML, or JSON with the same keys); every key is optional:

  robot = "wrist"            # wrist | ur5 | ur5-wrist | panda | rigid-body
  program = "turn"           # turn | spin | hold
  frame = "body"             # body | inertial
  k = 4.0                    # gain k [1/s]
  l = 8.0                    # gain l [1/s²]
  error_deg = 35.0           # initial orientation error [deg]
  duration = 10.0            # [s]
  dt = 0.001                 # integration step [s]
  mode = "continuous"        # continuous | sampled
  control_dt = 0.001         # controller period in sampled mode [s]
  sensor = "state"           # state | gyro

  [output]                   # relative paths stay inside the config file's folder
  npz = "run.npz"            # (an absolute path writes elsewhere); without [output]
  html = "run.html"          # the run and its plot go to a fresh folder, printed
  plot = "run.png"

mode = "sampled" with sensor = "state" runs on the fused engine (one kernel call per step).
An existing file that manipquat did not write is not replaced unless --force is given.
"""


class _Progress:
    """A tiny progress bar on stderr, shown only when a run lasts longer than ~1 s."""

    def __init__(self, label: str, stream: Any = None, delay: float = 1.0) -> None:
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.delay = delay
        self.t0 = time.monotonic()
        self.shown = False
        self.last = -1

    def __call__(self, frac: float) -> None:
        el = time.monotonic() - self.t0
        if el < self.delay and frac < 1.0:
            return
        if not self.shown and frac >= 1.0:
            return  # finished before the bar was ever needed
        pct = int(100 * min(max(frac, 0.0), 1.0))
        if pct == self.last:
            return
        self.last = pct
        self.shown = True
        if not getattr(self.stream, "isatty", lambda: False)():
            if frac >= 1.0:  # no terminal: one line at the end, no carriage returns
                self.stream.write(f"{self.label}: done in {el:.1f} s\n")
                self.stream.flush()
            return
        width = 30
        fill = int(width * pct / 100)
        eta = el * (1 - frac) / frac if frac > 0 else math.nan
        tail = f"{el:5.1f} s" if frac >= 1.0 else f"eta {eta:4.1f} s"
        self.stream.write(f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {pct:3d}% {tail}")
        if frac >= 1.0:
            self.stream.write("\n")
        self.stream.flush()


def _output(path: Any, option: str, force: bool, base: Path | None = None) -> Path | None:
    """``check_output`` of an optional output (None stays None)."""
    if path is None:
        return None
    return check_output(path, option=option, force=force, base=base)


def _check_steps(duration: float, dt: float) -> None:
    """A run of the command line takes at most MAX_STEPS steps (checked before the work)."""
    steps = duration / dt
    if not math.isfinite(steps) or steps > MAX_STEPS:
        raise ConfigError(
            f"duration {duration:g} s at dt = {dt:g} s is "
            f"{f'{steps:.3g}' if math.isfinite(steps) else 'too many'} steps; the command line "
            f"runs at most {MAX_STEPS:.0e} steps: shorten the duration or take a larger dt "
            "(longer runs: manipquat.simulate in Python)"
        )


# ---------------------------------------------------------------------------
# Sub-commands
# ---------------------------------------------------------------------------


def _run_and_report(
    opts: dict[str, Any], outputs: dict[str, Path | None], *, live: bool, title: str
) -> int:
    """Run a scenario with progress on every long phase, print its table, write its outputs."""
    from . import demos

    robot = opts["robot"]
    dt = opts.get("dt", 1e-3)
    _check_steps(opts["duration"], dt)
    kw = {
        "frame": opts.get("frame", "body"),
        "k": opts.get("k"),
        "l": opts.get("l"),
        "dt": dt,
        "error_deg": opts.get("error_deg", 35.0),
        "mode": opts.get("mode", "continuous"),
        "control_dt": opts.get("control_dt"),
        "sensor": opts.get("sensor", "state"),
        "dynamics": opts.get("dynamics", "kinematic"),
    }
    program = opts.get("program", "turn")
    # the robot's first end_link and two steps of the same run load or compile the kernels
    with (
        phase(f"loading {robot} and compiling the kernels (first run only)"),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore")  # the run itself shows its warnings
        plant = demos.build_scenario(
            robot, program, frame=kw["frame"], error_deg=kw["error_deg"], sensor=kw["sensor"]
        )[0]
        warm = 2 * max(dt, kw["control_dt"] or dt)
        demos.run_demo(robot, program, duration=warm, plant=plant, **kw)
    bar = _Progress(f"simulating {robot} {opts['duration']:g} s")
    run, summary, plant = demos.run_demo(
        robot, program, duration=opts["duration"], progress=bar, plant=plant, **kw
    )
    print(demos.format_summary(robot, run, summary, title=title))
    print()
    written: list[tuple[str, Path]] = []
    if outputs.get("npz") is not None:
        with phase("writing the run"):
            written.append(("run", run.save(outputs["npz"])))  # type: ignore[arg-type]
    if outputs.get("html") is not None:
        from .. import viz

        with phase("writing the HTML replay"):
            written.append(("HTML replay", viz.export_html(run, plant, outputs["html"])))  # type: ignore[arg-type]
    if outputs.get("plot") is not None:
        from ..viz import plots

        with phase("drawing the plot"):
            written.append(("plot", plots.plot_run(run, outputs["plot"])))  # type: ignore[arg-type]
    for what, p in written:
        print(f"wrote {what}: {p.resolve()}")
    if live:
        _live(run, plant)
    return 0


def _live(run: Any, plant: Any) -> None:
    from .. import viz

    with viz.MeshcatServer() as srv:
        scene = viz.Scene(srv.visualizer(), plant)
        opened = srv.open_browser()
        scene.play(run)
        print(f"meshcat viewer: {srv.web_url}" + ("" if opened else " (open it in a browser)"))
        print("the replay plays at real time; reload the page to see it again")
        if sys.stdin is not None and sys.stdin.isatty():
            try:
                input("press Enter (or Ctrl-C) to stop the viewer ")
            except (KeyboardInterrupt, EOFError):
                print()
        else:
            # no terminal to ask: keep the server for one replay (plus page load), then exit
            time.sleep(min(float(run.t[-1] - run.t[0]) + 5.0, 60.0))


def _cmd_demo(a: argparse.Namespace) -> int:
    from .. import viz

    if a.task == "pose":  # the full pose of UR5 or Panda (cli/pose_demo.py)
        from . import pose_demo

        return pose_demo.command(
            a, output=_output, progress=_Progress, live=_live, folder_prefix=DEMO_FOLDER_PREFIX,
            check_steps=_check_steps,
        )  # fmt: skip
    for given, option in ((a.k_pos, "--k-pos"), (a.l_pos, "--l-pos"), (a.error_mm, "--error-mm")):
        if given is not None:
            raise ConfigError(f"{option} is an option of the pose task: add --task pose")
    a.robot = a.robot or "wrist"
    a.program = a.program or "turn"
    a.mode = a.mode or "sampled"
    a.error_deg = 35.0 if a.error_deg is None else a.error_deg
    want_live = not a.no_browser and viz.display_available()
    f = a.force
    outputs = {
        "npz": _output(a.out, "--out", f),
        "html": _output(a.html, "--html", f),
        "plot": _output(a.plot, "--plot", f),
    }
    base = None
    if not want_live and all(v is None for v in outputs.values()):
        base = fresh_folder(DEMO_FOLDER_PREFIX)
        stem = f"{a.robot}-{a.program}-{a.frame}"
        outputs["html"] = base / f"{stem}.html"
        outputs["plot"] = base / f"{stem}.png" if _has_matplotlib() else None
        if outputs["plot"] is None:
            print("(matplotlib is not installed: no plot; pip install 'manipquat[plot]')")
    opts = {
        "robot": a.robot,
        "program": a.program,
        "frame": a.frame,
        "k": a.k,
        "l": a.l,
        "duration": a.duration,
        "dt": a.dt,
        "error_deg": a.error_deg,
        "mode": a.mode,
        "dynamics": a.dynamics,
    }
    return in_fresh(
        base, lambda: _run_and_report(opts, outputs, live=want_live, title="manipquat demo")
    )


def _has_matplotlib() -> bool:
    import importlib.util

    return importlib.util.find_spec("matplotlib") is not None


_CONFIG_KEYS = {
    "robot": str,
    "program": str,
    "frame": str,
    "k": float,
    "l": float,
    "error_deg": float,
    "duration": float,
    "dt": float,
    "mode": str,
    "control_dt": float,
    "sensor": str,
    "dynamics": str,
}
_OUTPUT_KEYS = ("npz", "html", "plot")
_OUTPUT_SUFFIX = {"npz": ".npz", "html": ".html", "plot": ".png"}


def _check_config(
    data: dict[str, Any], path: Path, force: bool = False
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The options and the checked outputs of a config file's table."""
    from . import demos

    opts: dict[str, Any] = {}
    for key, value in data.items():
        if key == "output":
            continue
        if key not in _CONFIG_KEYS:
            raise ConfigError(
                f"{path.name}: unknown key {key!r}; valid keys: "
                f"{', '.join(sorted(_CONFIG_KEYS))}, [output]"
            )
        typ = _CONFIG_KEYS[key]
        if typ is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{path.name}: {key} must be a number, got {_short(value)}")
            try:
                value = float(value)
            except OverflowError:
                raise ConfigError(
                    f"{path.name}: {key} = {_short(value)} is too large for a number"
                ) from None
            if not math.isfinite(value) or (key != "error_deg" and value <= 0):
                raise ConfigError(f"{path.name}: {key} must be a finite number > 0, got {value!r}")
        elif not isinstance(value, str):
            raise ConfigError(f"{path.name}: {key} must be a string, got {_short(value)}")
        opts[key] = value
    choices = {
        "robot": list(demos.ROBOTS),
        "program": list(demos.PROGRAMS),
        "frame": ["body", "inertial"],
        "mode": ["continuous", "sampled"],
        "sensor": ["state", "gyro"],
        "dynamics": ["kinematic", "pinocchio", "mujoco"],
    }
    for key, valid in choices.items():
        if key in opts and opts[key] not in valid:
            raise ConfigError(
                f"{path.name}: {key} = {_short(opts[key])} is not valid; "
                f"choose one of: {', '.join(valid)}"
            )
    opts.setdefault("robot", "wrist")
    opts.setdefault("duration", 10.0)
    out = data.get("output", {})
    if not isinstance(out, dict):
        raise ConfigError(f"{path.name}: [output] must be a table with keys npz, html, plot")
    outputs: dict[str, Any] = {}
    for key, value in out.items():
        if key not in _OUTPUT_KEYS:
            raise ConfigError(
                f"{path.name}: unknown output {key!r}; valid: {', '.join(_OUTPUT_KEYS)}"
            )
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{path.name}: output {key} must be a file name, got {_short(value)}")
        outputs[key] = check_output(
            value, option=f"[output] {key}", force=force, base=path.resolve().parent
        )
    return opts, outputs


def _short(value: Any, n: int = 60) -> str:
    """``repr(value)``, cut to ``n`` characters (a 400-digit number stays readable)."""
    try:
        text = repr(value)
    except ValueError:  # an int too long to print
        return "a number too large to print"
    return text if len(text) <= n else f"{text[: n - 5]}… ({len(text)} characters)"


def _cmd_simulate(a: argparse.Namespace) -> int:
    path = Path(a.config)
    opts, outputs = _check_config(read_config(path), path, a.force)
    if a.duration is not None:
        opts["duration"] = a.duration
    _check_steps(opts["duration"], opts.get("dt", 1e-3))  # before a folder is announced
    base = None
    if not outputs:
        base = fresh_folder("manipquat-simulate-")
        print(f"({path.name} has no [output] table: the run and its plot go to {base})")
        outputs = {"npz": base / f"{path.stem}.npz"}
        if _has_matplotlib():
            outputs["plot"] = base / f"{path.stem}.png"
    return in_fresh(
        base, lambda: _run_and_report(opts, outputs, live=False, title="manipquat simulate")
    )


def _cmd_check(a: argparse.Namespace) -> int:
    from . import demos

    rows = demos.check_wrist(a.samples, a.seed, a.tol)
    print(demos.format_check(rows, a.samples))
    return 0 if all(r.ok for r in rows) else 1


def _cmd_plot(a: argparse.Namespace) -> int:
    from ..sim.simulate import SimResult
    from ..viz import plots

    src = Path(a.run)
    if not src.is_file():
        raise ConfigError(f"no such run file: {str(src)!r}")
    if src.suffix.lower() != ".npz":
        raise ConfigError(
            f"{str(src)!r} is not a saved run: plot reads the .npz that demo --out or "
            "[output] npz writes"
        )
    dst = _output(a.output if a.output else src.with_suffix(".png"), "-o", a.force)
    run = SimResult.load(src)
    with phase("drawing the plot"):
        p = plots.plot_run(run, dst)  # type: ignore[arg-type]
    print(f"wrote plot: {p.resolve()}")
    return 0


# ---------------------------------------------------------------------------
# Parser and main
# ---------------------------------------------------------------------------


def _demo_parser(sub: Any, fmt: Any) -> argparse.ArgumentParser:
    from . import demos

    d = sub.add_parser(
        "demo",
        help="run a demo and show it (viewer, HTML replay, plot)",
        description="Run a closed-loop demo, print settling times and deviations from the "
        "closed form, and show it: a live meshcat viewer when a display is available "
        "(DISPLAY/WAYLAND_DISPLAY, macOS, Windows), otherwise an HTML replay and a plot in a "
        "fresh folder whose path is printed (or where --html, --plot, --out say).",
        epilog=_EXAMPLES,
        formatter_class=fmt,
    )
    add = d.add_argument
    add(
        "--task",
        default="orientation",
        choices=["orientation", "pose"],
        help="orientation (default), or pose: the full pose of UR5 or Panda (biquaternion law)",
    )
    add(
        "--robot",
        default=None,
        choices=list(demos.ROBOTS),
        help="default: wrist (ur5 with --task pose)",
    )
    add("--frame", default="body", choices=["body", "inertial"],
        help="body law (2.14)/(3.3) or inertial law (2.15)/(3.12)")
    add(
        "--program",
        default=None,
        choices=list(demos.PROGRAMS),
        help="default: turn; with --task pose: turn (a 60° turn while the origin moves 0.2 m) "
        "or hold",
    )
    add(
        "--k",
        type=positive(),
        default=None,
        help="gain k [1/s] (default 4); with --task pose the rotation gain k_rot (default 8)",
    )
    add(
        "--l",
        type=positive(),
        default=None,
        help="gain l [1/s²] (default 8); with --task pose the rotation gain l_rot (default 8)",
    )
    add("--k-pos", type=positive(), default=None, help="--task pose: translation gain k_pos "
        "[1/s] (default 10)")  # fmt: skip
    add("--l-pos", type=positive(), default=None, help="--task pose: translation gain l_pos "
        "[1/s²] (default 18)")  # fmt: skip
    add("--duration", type=positive(), default=10.0, metavar="S", help="[s] (default 10)")
    add("--dt", type=positive(), default=1e-3, metavar="S", help="step [s] (default 0.001)")
    add("--error-deg", type=number(), default=None, metavar="DEG",
        help="initial orientation error [deg] (default 35; 20 with --task pose)")  # fmt: skip
    add("--error-mm", type=number(), default=None, metavar="MM",
        help="--task pose: initial position error [mm] (default 80)")  # fmt: skip
    add(
        "--mode",
        default=None,
        choices=["sampled", "continuous"],
        help="sampled: the controller every dt, its command held, on the fused engine "
        "(default); continuous: the law inside every RK4 stage, the loop the paper analyses "
        "(slower; follows the closed form to ~1e-14); the same for --task pose",
    )
    add(
        "--dynamics",
        default="kinematic",
        choices=["kinematic", "pinocchio", "mujoco"],
        help="kinematic: q̈ realized exactly (default); pinocchio: joint torques (the computed "
        "torque) into Pinocchio's dynamics; mujoco: the torques into MuJoCo "
        "(pip install 'manipquat[mujoco]')",
    )
    add("--html", metavar="FILE", help="write a standalone HTML replay")
    add("--plot", metavar="FILE", help="write a PNG plot (with --task pose: the error angle "
        "and |Δr| against their closed form)")  # fmt: skip
    add("--out", metavar="FILE.npz", help="save the run (SimResult.load reads it)")
    add("--force", action="store_true", help="replace existing files not written by manipquat")
    add("--no-browser", action="store_true", help="never start the live viewer")
    d.set_defaults(func=_cmd_demo)
    return d


def _parser() -> argparse.ArgumentParser:
    fmt = argparse.RawDescriptionHelpFormatter
    p = Parser(
        prog="manipquat",
        description="Quaternion orientation control of manipulators (Chelnokov 1994).",
        epilog=_EXAMPLES,
        formatter_class=fmt,
    )
    from .._version import __version__

    p.add_argument("--version", action="version", version=f"manipquat {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    _demo_parser(sub, fmt)

    s = sub.add_parser(
        "simulate",
        help="run a simulation described in a TOML/JSON file",
        description="Run a simulation described in a config file.",
        epilog=_CONFIG_HELP,
        formatter_class=fmt,
    )
    s.add_argument("config", metavar="CONFIG", help="a .toml or .json file")
    s.add_argument(
        "--duration",
        type=positive(),
        default=None,
        metavar="S",
        help="override the file's duration [s]",
    )
    s.add_argument("--force", action="store_true", help="replace files not written by manipquat")
    s.set_defaults(func=_cmd_simulate)

    c = sub.add_parser(
        "check",
        help="compare Pinocchio with the analytic wrist formulas",
        description="Pinocchio vs the paper's analytic wrist formulas (3.7)-(3.11) at random "
        "states; exit status 1 if any deviation exceeds the tolerance.",
    )
    c.add_argument("--samples", type=int, default=200, help="random states (default 200)")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--tol", type=positive(), default=1e-9, help="absolute tolerance")
    c.set_defaults(func=_cmd_check)

    pl = sub.add_parser("plot", help="plot a saved run", description="Plot a run saved with --out.")
    pl.add_argument("run", metavar="RUN.npz")
    pl.add_argument("-o", "--output", metavar="FILE.png", help="default: RUN.png")
    pl.add_argument("--force", action="store_true", help="replace a file not written by manipquat")
    pl.set_defaults(func=_cmd_plot)

    for name, (_mod, help_text) in _DELEGATED.items():
        sub.add_parser(name, help=help_text, add_help=False)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``manipquat`` command; returns the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in _DELEGATED:
        return _delegate(args[0], args[1:])
    parser = _parser()
    try:
        a = parser.parse_args(args)
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    if a.command is None:
        parser.print_help()
        return 2
    return guarded(f"manipquat {a.command}", lambda: a.func(a))


def _delegate(name: str, args: list[str]) -> int:
    """Run a sub-command whose parser lives in its own module (same error contract)."""
    import importlib

    modname = _DELEGATED[name][0]

    def run() -> int:
        if modname.startswith("benchmarks."):
            mod = _import_from_checkout(modname)
        else:
            mod = importlib.import_module(modname)
        return int(mod.main(args))

    return guarded(f"manipquat {name}", run)


def _import_from_checkout(modname: str) -> Any:
    """Import ``benchmarks.*`` from the source checkout containing the current directory."""
    import importlib
    from pathlib import Path

    here = Path.cwd().resolve()
    for d in (here, *here.parents):
        if (d / "benchmarks" / "run.py").is_file() and (d / "pyproject.toml").is_file():
            if str(d) not in sys.path:
                sys.path.insert(0, str(d))
            return importlib.import_module(modname)
    raise ConfigError(
        "manipquat bench runs from a source checkout (benchmarks/ is not installed): "
        "cd into the manipquat checkout and run it again"
    )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
