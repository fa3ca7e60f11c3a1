"""``manipquat study``: a gain study over (k, l), errors and seeds, locally or on Dask.

The study itself is :mod:`manipquat.sim.study`. This module is its command line: every
option is checked as it is parsed, the outputs (``--out``, ``--plot``) before the study
runs, and a scheduler address is probed with a short timeout (``--connect-timeout``).
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..exceptions import ConfigError
from ..sim.study import CONNECT_TIMEOUT, MAX_STEPS, WORKER_TIMEOUT, StudySpec, run_study
from ._args import Parser, count, guarded, number, numbers, seeds
from ._files import check_output

__all__ = ["add_arguments", "main", "run_from_args"]

PROG = "manipquat study"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``manipquat study`` options to an argparse parser."""
    d = StudySpec()
    pos, nonneg = numbers(0.0), numbers(0.0, strict=False)
    add = parser.add_argument
    add("--k", type=pos, default=d.k, metavar="K,...", help="k grid, comma separated [1/s]")
    add("--l", type=pos, default=d.l, metavar="L,...", help="l grid, comma separated [1/s²]")
    add("--errors", type=nonneg, default=d.error_angles, metavar="RAD,...",
        help="initial error angles [rad]")  # fmt: skip
    add("--seeds", type=seeds, default=d.seeds, help="seeds, e.g. 0:8 or 1,2,3")
    add("--duration", type=number(0.0), default=d.duration, metavar="S", help="[s]")
    add("--dt", type=number(0.0), default=d.dt, metavar="S", help="RK4 step [s]")
    add("--turn-angle", type=number(), default=d.turn_angle, metavar="RAD", help="[rad]")
    add("--turn-duration", type=number(0.0), default=d.turn_duration, metavar="S", help="[s]")
    add("--gyro-bias", type=number(0.0, strict=False), default=0.002, metavar="RAD/S",
        help="standard deviation of the gyro bias [rad/s]")  # fmt: skip
    add("--misalignment", type=number(0.0, strict=False), default=0.001, metavar="RAD",
        help="standard deviation of the attitude misalignment [rad]")  # fmt: skip
    add("--chunk-size", type=count(1), default=d.chunk_size, metavar="N")
    add("--scheduler", default=None, metavar="ADDRESS",
        help="Dask scheduler, tcp://HOST:PORT (default: run in this process)")  # fmt: skip
    add("--connect-timeout", type=number(0.0), default=CONNECT_TIMEOUT, metavar="S",
        help=f"time to reach the scheduler [s] (default {CONNECT_TIMEOUT:g})")  # fmt: skip
    add("--worker-timeout", type=number(0.0), default=WORKER_TIMEOUT, metavar="S",
        help=f"time for a first worker to join [s] (default {WORKER_TIMEOUT:g})")  # fmt: skip
    add("--out", default=None, metavar="FILE",
        help="results table, .csv or .parquet (default: a fresh folder, printed)")  # fmt: skip
    add("--plot", default=None, metavar="FILE.png", help="heat map of the median settling time")
    add("--force", action="store_true", help="replace existing files not written by manipquat")
    add("--no-progress", action="store_true", help="no progress bar")


def _outputs(ns: Any) -> tuple[Path, Path | None]:
    if ns.out is None:
        out = Path(tempfile.mkdtemp(prefix="manipquat-study-")) / "study.csv"
    else:
        out = Path(ns.out)
        if out.suffix.lower() not in (".csv", ".parquet"):
            raise ConfigError(f"--out {ns.out!r}: expected a .csv or .parquet file name")
        if out.suffix.lower() == ".parquet":
            import importlib.util

            if importlib.util.find_spec("pyarrow") is None:
                raise ConfigError(
                    "--out *.parquet needs pyarrow (pip install pyarrow); or use .csv"
                )
        out = check_output(out, option="--out", force=ns.force)
    plot = None
    if ns.plot is not None:
        plot = Path(ns.plot)
        if plot.suffix.lower() != ".png":
            raise ConfigError(f"--plot {ns.plot!r}: expected a .png file name")
        import importlib.util

        if importlib.util.find_spec("matplotlib") is None:
            raise ConfigError("--plot needs matplotlib: pip install 'manipquat[plot]'")
        plot = check_output(plot, option="--plot", force=ns.force)
    return out, plot


def _check_steps(duration: float, dt: float) -> None:
    """``--duration`` and ``--dt`` give each case at most MAX_STEPS RK4 steps (in their terms)."""
    if dt > duration:
        raise ConfigError(f"--dt {dt:g} s is longer than --duration {duration:g} s")
    steps = duration / dt
    if steps > MAX_STEPS:
        raise ConfigError(
            f"--duration {duration:g} s at --dt {dt:g} s is {steps:.3g} RK4 steps per case; a "
            f"case takes at most {MAX_STEPS:.0e}: shorten --duration or take a larger --dt"
        )


def run_from_args(ns: Any) -> int:
    """Run ``manipquat study`` from parsed arguments; returns the exit code."""
    _check_steps(ns.duration, ns.dt)
    spec = StudySpec(
        k=ns.k,
        l=ns.l,
        error_angles=ns.errors,
        seeds=ns.seeds,
        duration=ns.duration,
        dt=ns.dt,
        turn_angle=ns.turn_angle,
        turn_duration=ns.turn_duration,
        gyro_bias=ns.gyro_bias,
        misalignment=ns.misalignment,
        chunk_size=ns.chunk_size,
    )
    out, plot = _outputs(ns)
    res = run_study(  # a scheduler address is probed before any chunk is sent
        spec,
        scheduler=ns.scheduler,
        progress=not ns.no_progress,
        connect_timeout=ns.connect_timeout,
        worker_timeout=ns.worker_timeout,
    )
    if out.suffix.lower() == ".parquet":
        res.to_parquet(out)
    else:
        res.to_csv(out)
    print(f"{res.n_rows} cases in {res.elapsed:.2f} s on {res.engine}")
    print(f"wrote the table: {out.resolve()}")
    if plot is not None:
        print(f"wrote the plot: {res.plot(plot).resolve()}")
    grid = res.summary()
    print("median settling time [s] (rows k, columns l):")
    print("k\\l " + " ".join(f"{x:>7g}" for x in spec.l))
    for kv, row in zip(spec.k, grid, strict=True):
        print(f"{kv:<4g}" + " ".join(f"{x:7.3f}" for x in row))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``manipquat study``; returns the exit status."""
    p = Parser(
        prog=PROG,
        description="Gain study on the batch engine: settling time, overshoot and peak ε over "
        "a grid of gains (k, l), initial errors and sensor seeds, in this process or on a Dask "
        "cluster.",
    )
    add_arguments(p)

    def run() -> int:
        return run_from_args(p.parse_args(argv))

    return guarded(PROG, run)
