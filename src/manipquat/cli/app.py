"""The ``manipquat`` command: demo, simulate, check, plot.

Errors (bad options, unknown robots, bad config files, unwritable outputs) are
printed as one line ``manipquat: error: ...`` on stderr with exit status 2.
``manipquat check`` exits with 1 when Pinocchio and the analytic wrist disagree.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from ..exceptions import ConfigError, ManipQuatError

__all__ = ["main"]

DEFAULT_OUT_DIR = "manipquat-demo"

_EXAMPLES = """\
examples:
  manipquat demo                                 the wrist; viewer if a display is available,
                                                 otherwise HTML replay + plot in ./manipquat-demo/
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
        "manipquat.sim.study",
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

  [output]                   # paths relative to the config file's directory
  npz = "run.npz"
  html = "run.html"
  plot = "run.png"
"""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (try '{self.prog} --help')\n")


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


def _positive(name: str) -> Callable[[str], float]:
    def conv(s: str) -> float:
        try:
            x = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected a number, got {s!r}") from None
        if not (math.isfinite(x) and x > 0):
            raise argparse.ArgumentTypeError(f"{name}: expected a number > 0, got {s!r}")
        return x

    return conv


def _output(path: str | os.PathLike[str] | None) -> Path | None:
    """Check that ``path`` can be written (creating its directory); raise ConfigError."""
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"cannot write {str(p)!r}: it is a directory")
    for anc in p.parents:
        if anc.exists() and not anc.is_dir():
            raise ConfigError(f"cannot write {str(p)!r}: {str(anc)!r} is a file, not a directory")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(
            f"cannot write {str(p)!r}: cannot create directory {str(p.parent)!r} "
            f"({exc.strerror or exc})"
        ) from None
    if not os.access(p.parent, os.W_OK):
        raise ConfigError(f"cannot write {str(p)!r}: directory {str(p.parent)!r} is not writable")
    return p


# ---------------------------------------------------------------------------
# Sub-commands
# ---------------------------------------------------------------------------


def _run_and_report(
    opts: dict[str, Any], outputs: dict[str, Path | None], *, live: bool, quiet: bool = False
) -> int:
    from . import demos

    robot = opts["robot"]
    bar = _Progress(f"simulating {robot} {opts['duration']:g} s")
    run, summary, plant = demos.run_demo(
        robot,
        opts.get("program", "turn"),
        frame=opts.get("frame", "body"),
        k=opts.get("k"),
        l=opts.get("l"),
        duration=opts["duration"],
        dt=opts.get("dt", 1e-3),
        error_deg=opts.get("error_deg", 35.0),
        mode=opts.get("mode", "continuous"),
        control_dt=opts.get("control_dt"),
        sensor=opts.get("sensor", "state"),
        progress=bar,
    )
    print(demos.format_summary(robot, run, summary))
    print()
    written: list[tuple[str, Path]] = []
    if outputs.get("npz") is not None:
        written.append(("run", run.save(outputs["npz"])))  # type: ignore[arg-type]
    if outputs.get("html") is not None:
        from .. import viz

        written.append(("HTML replay", viz.export_html(run, plant, outputs["html"])))  # type: ignore[arg-type]
    if outputs.get("plot") is not None:
        from ..viz import plots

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

    want_live = not a.no_browser and viz.display_available()
    outputs = {"npz": _output(a.out), "html": _output(a.html), "plot": _output(a.plot)}
    if not want_live and all(v is None for v in outputs.values()):
        base = Path(DEFAULT_OUT_DIR)
        stem = f"{a.robot}-{a.program}-{a.frame}"
        outputs["html"] = _output(base / f"{stem}.html")
        outputs["plot"] = _output(base / f"{stem}.png") if _has_matplotlib() else None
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
    }
    return _run_and_report(opts, outputs, live=want_live)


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
}
_OUTPUT_KEYS = ("npz", "html", "plot")


def _load_config(path: Path) -> dict[str, Any]:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read config file {str(path)!r}: {exc.strerror or exc}") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(raw.decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{str(path)!r} is not valid JSON: {exc}") from None
    else:
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            try:
                import tomli as tomllib  # type: ignore[no-redef,import-not-found,unused-ignore]
            except ModuleNotFoundError:
                raise ConfigError(
                    "reading TOML needs Python >= 3.11 or 'pip install tomli'; "
                    "or write the config as .json"
                ) from None
        try:
            data = tomllib.loads(raw.decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{str(path)!r} is not valid TOML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{str(path)!r}: expected a table of settings at the top level")
    return data


def _check_config(data: dict[str, Any], path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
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
                raise ConfigError(f"{path.name}: {key} must be a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value) or (key != "error_deg" and value <= 0):
                raise ConfigError(f"{path.name}: {key} must be a finite number > 0, got {value!r}")
        elif not isinstance(value, str):
            raise ConfigError(f"{path.name}: {key} must be a string, got {value!r}")
        opts[key] = value
    choices = {
        "robot": list(demos.ROBOTS),
        "program": list(demos.PROGRAMS),
        "frame": ["body", "inertial"],
        "mode": ["continuous", "sampled"],
        "sensor": ["state", "gyro"],
    }
    for key, valid in choices.items():
        if key in opts and opts[key] not in valid:
            raise ConfigError(
                f"{path.name}: {key} = {opts[key]!r} is not valid; "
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
            raise ConfigError(f"{path.name}: output {key} must be a file name, got {value!r}")
        outputs[key] = _output(path.parent / value)
    return opts, outputs


def _cmd_simulate(a: argparse.Namespace) -> int:
    path = Path(a.config)
    opts, outputs = _check_config(_load_config(path), path)
    if a.duration is not None:
        opts["duration"] = a.duration
    return _run_and_report(opts, outputs, live=False)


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
    run = SimResult.load(src)
    dst = _output(a.output if a.output else src.with_suffix(".png"))
    p = plots.plot_run(run, dst)  # type: ignore[arg-type]
    print(f"wrote plot: {p.resolve()}")
    return 0


# ---------------------------------------------------------------------------
# Parser and main
# ---------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    from . import demos

    fmt = argparse.RawDescriptionHelpFormatter
    p = _Parser(
        prog="manipquat",
        description="Quaternion orientation control of manipulators (Chelnokov 1994).",
        epilog=_EXAMPLES,
        formatter_class=fmt,
    )
    from .._version import __version__

    p.add_argument("--version", action="version", version=f"manipquat {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    d = sub.add_parser(
        "demo",
        help="run a demo and show it (viewer, HTML replay, plot)",
        description="Run a closed-loop demo, print settling times and deviations from the "
        "closed form, and show it: a live meshcat viewer when a display is available "
        f"(DISPLAY/WAYLAND_DISPLAY, macOS, Windows), otherwise an HTML replay and a plot in "
        f"./{DEFAULT_OUT_DIR}/.",
        epilog=_EXAMPLES,
        formatter_class=fmt,
    )
    d.add_argument("--robot", default="wrist", choices=list(demos.ROBOTS), help="default: wrist")
    d.add_argument(
        "--frame", default="body", choices=["body", "inertial"], help="law (2.6) or (2.7)"
    )
    d.add_argument("--program", default="turn", choices=list(demos.PROGRAMS), help="default: turn")
    d.add_argument("--k", type=_positive("--k"), default=None, help="gain k [1/s] (default 4)")
    d.add_argument("--l", type=_positive("--l"), default=None, help="gain l [1/s²] (default 8)")
    d.add_argument(
        "--duration", type=_positive("--duration"), default=10.0, metavar="S", help="[s]"
    )
    d.add_argument("--dt", type=_positive("--dt"), default=1e-3, metavar="S", help="step [s]")
    d.add_argument("--error-deg", type=float, default=35.0, metavar="DEG", help="initial error")
    d.add_argument("--html", metavar="FILE", help="write a standalone HTML replay")
    d.add_argument("--plot", metavar="FILE", help="write a PNG plot")
    d.add_argument("--out", metavar="FILE.npz", help="save the run (SimResult.load reads it)")
    d.add_argument("--no-browser", action="store_true", help="never start the live viewer")
    d.set_defaults(func=_cmd_demo)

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
        type=_positive("--duration"),
        default=None,
        metavar="S",
        help="override the file's duration [s]",
    )
    s.set_defaults(func=_cmd_simulate)

    c = sub.add_parser(
        "check",
        help="compare Pinocchio with the analytic wrist formulas",
        description="Pinocchio vs the paper's analytic wrist formulas (3.7)-(3.11) at random "
        "states; exit status 1 if any deviation exceeds the tolerance.",
    )
    c.add_argument("--samples", type=int, default=200, help="random states (default 200)")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--tol", type=_positive("--tol"), default=1e-9, help="absolute tolerance")
    c.set_defaults(func=_cmd_check)

    pl = sub.add_parser("plot", help="plot a saved run", description="Plot a run saved with --out.")
    pl.add_argument("run", metavar="RUN.npz")
    pl.add_argument("-o", "--output", metavar="FILE.png", help="default: RUN.png")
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
    return _guarded(lambda: a.func(a))


def _guarded(run: Any) -> int:
    """The CLI's error contract: our errors as one line with status 2, Ctrl-C as 130."""
    try:
        return int(run())
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except ManipQuatError as exc:
        print(f"manipquat: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("manipquat: interrupted", file=sys.stderr)
        return 130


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

    return _guarded(run)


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


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
