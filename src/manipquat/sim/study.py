"""Gain study on the batch engine: settling time, overshoot and peak ε over a grid.

A study is the product grid of gains (k, l), initial error angles and sensor
seeds, one rigid body per case, all integrated by
:func:`manipquat.sim.batch.simulate_batch` (law (3.2)/(3.3), RK4). Every case
follows the same program (a :class:`~manipquat.programs.PlaneEulerTurn` about
a fixed axis) from an initial orientation off the program by its error angle,
about an axis drawn from its seed; its sensor has a constant gyro bias and an
attitude misalignment, also drawn from the seed (the case's own generator, so
a case's numbers do not depend on how the study is split).

The study is cut into chunks of ``chunk_size`` cases. :func:`run_chunk` is a
plain function of (spec, chunk id) -> results, with no global state, so the
chunks can run anywhere: in this process (:func:`run_study`), or on an
existing Dask cluster (``scheduler="tcp://host:8786"``, needs the optional
``dask[distributed]``). The results are keyed by chunk id, and each chunk is
taken exactly once, whatever retries the scheduler makes; local and
distributed runs give identical tables.
"""

from __future__ import annotations

import csv
import itertools
import logging
import math
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ConfigError
from .batch import PlaneEulerTurnBatch, simulate_batch

__all__ = [
    "COLUMNS",
    "StudyResult",
    "StudySpec",
    "add_arguments",
    "main",
    "run_chunk",
    "run_from_args",
    "run_study",
]

logger = logging.getLogger(__name__)

COLUMNS = (
    "case",
    "chunk",
    "k",
    "l",
    "error_angle",
    "seed",
    "settling_time",
    "overshoot",
    "peak_error",
    "peak_eps",
    "final_error",
)
"""Columns of the results table (one row per case)."""


@dataclass(frozen=True)
class StudySpec:
    """What to study (all plain values, so a spec travels to workers as is).

    Attributes:
        k, l: gain grids (> 0).
        error_angles: initial attitude errors [rad] (angle of λ⁺(0) relative to λ°(0)).
        seeds: sensor seeds; seed s gives the case's error axis, gyro bias and
            misalignment (``numpy.random.default_rng([s, case-independent tag])``).
        turn_angle, turn_duration: the program, a rest-to-rest turn [rad], [s]
            about ``turn_axis`` (inertial).
        duration, dt: simulated time and RK4 step [s].
        gyro_bias: standard deviation of the constant gyro bias [rad/s].
        misalignment: standard deviation of the attitude misalignment [rad].
        settle_tol: settling band as a fraction of max(initial error, turn angle).
        chunk_size: cases per chunk.
        backend: batch engine backend (``"auto"``, ``"numpy"``, ``"numba"``); all
            give the same numbers.
    """

    k: tuple[float, ...] = (2.0, 4.0, 6.0, 8.0)
    l: tuple[float, ...] = (4.0, 8.0, 16.0, 32.0)
    error_angles: tuple[float, ...] = (0.1, 0.5, 1.0)
    seeds: tuple[int, ...] = (0, 1)
    turn_angle: float = 1.0
    turn_duration: float = 2.0
    turn_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    duration: float = 10.0
    dt: float = 1e-3
    gyro_bias: float = 0.0
    misalignment: float = 0.0
    settle_tol: float = 0.02
    chunk_size: int = 256
    backend: str = "auto"

    def __post_init__(self) -> None:
        for name in ("k", "l", "error_angles", "seeds"):
            vals = tuple(getattr(self, name))
            if not vals:
                raise ConfigError(f"StudySpec.{name}: expected at least one value")
            object.__setattr__(self, name, vals)
        if min(self.k) <= 0 or min(self.l) <= 0:
            raise ConfigError(f"StudySpec: gains must be > 0, got k={self.k}, l={self.l}")
        if not all(math.isfinite(a) and a >= 0 for a in self.error_angles):
            raise ConfigError(
                f"StudySpec.error_angles: expected values >= 0, got {self.error_angles}"
            )
        if self.chunk_size < 1:
            raise ConfigError(f"StudySpec.chunk_size: expected >= 1, got {self.chunk_size}")
        if not (self.dt > 0 and self.duration >= self.dt):
            raise ConfigError(f"StudySpec: need 0 < dt <= duration, got {self.dt}, {self.duration}")
        if self.turn_duration <= 0:
            raise ConfigError(f"StudySpec.turn_duration: expected > 0, got {self.turn_duration}")
        if self.gyro_bias < 0 or self.misalignment < 0:
            raise ConfigError("StudySpec: gyro_bias and misalignment must be >= 0")

    @property
    def n_cases(self) -> int:
        """Number of cases (the grid size)."""
        return len(self.k) * len(self.l) * len(self.error_angles) * len(self.seeds)

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.n_cases // self.chunk_size)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-able)."""
        return asdict(self)


def _grid(spec: StudySpec) -> list[tuple[float, float, float, int]]:
    return list(itertools.product(spec.k, spec.l, spec.error_angles, spec.seeds))


def _case_inputs(
    spec: StudySpec, error_angle: float, seed: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(λ⁺(0), gyro bias, misalignment quaternion) of one case, from its own seed."""
    rng = np.random.default_rng([int(seed), 0x6D71])
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    bias = spec.gyro_bias * rng.normal(size=3)
    mis = quat.from_rotvec(spec.misalignment * rng.normal(size=3))
    lam0 = quat.from_axis_angle(axis, error_angle)  # program starts at identity
    return lam0, bias, mis


def run_chunk(spec: StudySpec | dict[str, Any], chunk: int) -> dict[str, Any]:
    """Run one chunk of a study: a plain function of its inputs (safe to retry anywhere).

    Args:
        spec: the :class:`StudySpec` (or its dict).
        chunk: chunk id in [0, spec.n_chunks).

    Returns:
        ``{"chunk": id, column: list of values...}`` for the chunk's cases.
    """
    sp = spec if isinstance(spec, StudySpec) else StudySpec(**spec)
    if not 0 <= chunk < sp.n_chunks:
        raise ConfigError(f"chunk {chunk} out of range [0, {sp.n_chunks})")
    grid = _grid(sp)
    lo = chunk * sp.chunk_size
    hi = min(lo + sp.chunk_size, len(grid))
    rows = grid[lo:hi]
    n = len(rows)
    ins = [_case_inputs(sp, e, s) for (_, _, e, s) in rows]
    lam0 = np.array([x[0] for x in ins])
    bias = np.array([x[1] for x in ins])
    mis = np.array([x[2] for x in ins])
    ax = np.asarray(sp.turn_axis, dtype=float)
    programs = PlaneEulerTurnBatch(
        np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), np.tile(ax, (n, 1)), sp.turn_angle, sp.turn_duration
    )
    res = simulate_batch(
        programs,
        np.array([r[0] for r in rows]),
        np.array([r[1] for r in rows]),
        lam0,
        None,
        sp.duration,
        sp.dt,
        sign=np.ones(n),
        settle_tol=sp.settle_tol,
        gyro_bias=bias if sp.gyro_bias > 0 else None,
        misalignment=mis if sp.misalignment > 0 else None,
        backend=sp.backend,
    )
    return {
        "chunk": chunk,
        "case": list(range(lo, hi)),
        "k": [r[0] for r in rows],
        "l": [r[1] for r in rows],
        "error_angle": [r[2] for r in rows],
        "seed": [r[3] for r in rows],
        "settling_time": res.settling_time.tolist(),
        "overshoot": res.overshoot.tolist(),
        "peak_error": res.peak_error.tolist(),
        "peak_eps": res.peak_eps.tolist(),
        "final_error": res.final_error.tolist(),
    }


@dataclass
class StudyResult:
    """The results table of a study (one row per case, ordered by case id).

    Attributes:
        spec: the study.
        columns: column name -> values (see :data:`COLUMNS`).
        chunks: chunk id -> how many times its result was taken (always 1).
        elapsed: wall time [s]; engine: ``"local"`` or the scheduler address.
    """

    spec: StudySpec
    columns: dict[str, list[Any]]
    chunks: dict[int, int] = field(default_factory=dict)
    elapsed: float = math.nan
    engine: str = "local"

    @property
    def n_rows(self) -> int:
        """Number of cases."""
        return len(self.columns["case"])

    def array(self, name: str) -> FloatArray:
        """A column as a float array."""
        return np.asarray(self.columns[name], dtype=float)

    def same_numbers(self, other: StudyResult) -> bool:
        """Whether both tables hold identical values (bit for bit)."""
        return all(
            np.array_equal(np.asarray(self.columns[c]), np.asarray(other.columns[c]))
            for c in COLUMNS
        )

    def to_csv(self, path: str | Path) -> Path:
        """Write the table as CSV (full float precision)."""
        p = Path(path)
        with open(p, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(COLUMNS)
            for row in zip(*(self.columns[c] for c in COLUMNS), strict=True):
                w.writerow([repr(x) if isinstance(x, float) else x for x in row])
        return p

    def to_parquet(self, path: str | Path) -> Path:
        """Write the table as Parquet (needs pyarrow)."""
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError as exc:
            raise ConfigError("Parquet output needs pyarrow (pip install pyarrow)") from exc
        p = Path(path)
        pq.write_table(pa.table({c: self.columns[c] for c in COLUMNS}), str(p))
        return p

    def summary(self) -> FloatArray:
        """Median settling time over errors and seeds, as a (len(k), len(l)) array [s]."""
        sp = self.spec
        ks, ls = self.array("k"), self.array("l")
        st = self.array("settling_time")
        out = np.empty((len(sp.k), len(sp.l)))
        for i, kv in enumerate(sp.k):
            for j, lv in enumerate(sp.l):
                out[i, j] = np.median(st[(ks == kv) & (ls == lv)])
        return out

    def plot(self, path: str | Path) -> Path:
        """Heat map of the median settling time over (k, l) (needs matplotlib)."""
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError as exc:
            raise ConfigError("plots need matplotlib (pip install matplotlib)") from exc
        sp = self.spec
        grid = self.summary()
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        im = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(sp.l)), [f"{x:g}" for x in sp.l])
        ax.set_yticks(range(len(sp.k)), [f"{x:g}" for x in sp.k])
        ax.set_xlabel("l [1/s²]")
        ax.set_ylabel("k [1/s]")
        ax.set_title("median settling time [s]")
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                ax.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center", color="w", fontsize=8)
        fig.colorbar(im, ax=ax)
        fig.tight_layout()
        p = Path(path)
        fig.savefig(p, dpi=120)
        plt.close(fig)
        return p


class _Bar:
    """A minimal text progress bar on stderr (no dependency)."""

    def __init__(self, total: int, enabled: bool, label: str = "study") -> None:
        self.total, self.enabled, self.label = total, enabled, label
        self.done = 0
        self.t0 = time.perf_counter()

    def update(self, n: int = 1) -> None:
        self.done += n
        if not self.enabled:
            return
        f = self.done / max(self.total, 1)
        bar = "#" * int(30 * f)
        el = time.perf_counter() - self.t0
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {self.done}/{self.total} chunks {el:6.1f} s")
        if self.done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _assemble(spec: StudySpec, parts: dict[int, dict[str, Any]]) -> dict[str, list[Any]]:
    cols: dict[str, list[Any]] = {c: [] for c in COLUMNS}
    for cid in range(spec.n_chunks):
        part = parts[cid]
        n = len(part["case"])
        for c in COLUMNS:
            cols[c].extend([cid] * n if c == "chunk" else part[c])
    return cols


def run_study(
    spec: StudySpec,
    *,
    scheduler: str | Any = None,
    progress: bool | Callable[[int, int], None] = False,
    chunks: Iterable[int] | None = None,
) -> StudyResult:
    """Run a study locally, or on a Dask cluster.

    Args:
        spec: the study.
        scheduler: None (this process), a scheduler address ``"tcp://host:port"``,
            or a ``distributed.Client``.
        progress: True for a text bar on stderr, or a callback (done, total).
        chunks: run only these chunk ids (default all).

    Returns:
        :class:`StudyResult` (ordered by case).

    Raises:
        ConfigError: dask is needed but not installed, or a chunk did not come back.
    """
    ids = list(range(spec.n_chunks)) if chunks is None else sorted(set(chunks))
    cb = progress if callable(progress) else None
    bar = _Bar(len(ids), progress is True)
    parts: dict[int, dict[str, Any]] = {}
    taken: dict[int, int] = {}
    t0 = time.perf_counter()

    def take(res: dict[str, Any]) -> None:
        cid = int(res["chunk"])
        if cid in parts:  # a duplicate delivery (retry): keep the first, count nothing
            return
        parts[cid] = res
        taken[cid] = taken.get(cid, 0) + 1
        bar.update()
        if cb is not None:
            cb(len(parts), len(ids))

    engine = "local"
    if scheduler is None:
        for cid in ids:
            take(run_chunk(spec, cid))
    else:
        try:
            from distributed import Client, as_completed
        except ImportError as exc:
            raise ConfigError(
                "a distributed study needs dask: pip install 'dask[distributed]'"
            ) from exc
        own = not isinstance(scheduler, Client)
        client: Any = Client(scheduler) if own else scheduler
        engine = str(getattr(client.scheduler, "address", "dask"))
        try:
            spec_d = spec.to_dict()
            futs = [
                client.submit(
                    run_chunk,
                    spec_d,
                    cid,
                    key=f"manipquat-chunk-{cid}-{id(spec)}",
                    retries=3,
                    pure=False,
                )
                for cid in ids
            ]
            for fut in as_completed(futs):
                take(fut.result())
        finally:
            if own:
                client.close()
    missing = [c for c in ids if c not in parts]
    if missing:
        raise ConfigError(f"study: chunks {missing} did not return")
    sub = StudySpec(**spec.to_dict()) if chunks is None else spec
    if chunks is None:
        cols = _assemble(sub, parts)
    else:
        cols = {c: [] for c in COLUMNS}
        for cid in ids:
            n = len(parts[cid]["case"])
            for c in COLUMNS:
                cols[c].extend([cid] * n if c == "chunk" else parts[cid][c])
    return StudyResult(spec, cols, taken, time.perf_counter() - t0, engine)


# ---------------------------------------------------------------------------
# Command line (wired as ``manipquat study`` by manipquat.cli)
# ---------------------------------------------------------------------------


def _floats(s: str) -> tuple[float, ...]:
    return tuple(float(x) for x in s.split(",") if x.strip())


def _ints(s: str) -> tuple[int, ...]:
    out: list[int] = []
    for part in s.split(","):
        part = part.strip()
        if ":" in part:
            a, b = part.split(":")
            out.extend(range(int(a), int(b)))
        elif part:
            out.append(int(part))
    return tuple(out)


def add_arguments(parser: Any) -> None:
    """Add the ``manipquat study`` options to an argparse parser."""
    d = StudySpec()
    parser.add_argument("--k", type=_floats, default=d.k, help="k grid, comma separated [1/s]")
    parser.add_argument("--l", type=_floats, default=d.l, help="l grid, comma separated [1/s²]")
    parser.add_argument(
        "--errors", type=_floats, default=d.error_angles, help="initial error angles [rad]"
    )
    parser.add_argument("--seeds", type=_ints, default=d.seeds, help="seeds, e.g. 0:8 or 1,2,3")
    parser.add_argument("--duration", type=float, default=d.duration, help="[s]")
    parser.add_argument("--dt", type=float, default=d.dt, help="RK4 step [s]")
    parser.add_argument("--turn-angle", type=float, default=d.turn_angle, help="[rad]")
    parser.add_argument("--turn-duration", type=float, default=d.turn_duration, help="[s]")
    parser.add_argument("--gyro-bias", type=float, default=0.002, help="bias std [rad/s]")
    parser.add_argument("--misalignment", type=float, default=0.001, help="std [rad]")
    parser.add_argument("--chunk-size", type=int, default=d.chunk_size)
    parser.add_argument("--scheduler", default=None, help="Dask scheduler ADDRESS")
    parser.add_argument("--out", default="study.csv", help="results table (.csv or .parquet)")
    parser.add_argument("--plot", default=None, help="heat map image (e.g. study.png)")
    parser.add_argument("--no-progress", action="store_true")


def run_from_args(ns: Any) -> int:
    """Run ``manipquat study`` from parsed arguments; returns the exit code."""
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
    res = run_study(spec, scheduler=ns.scheduler, progress=not ns.no_progress)
    out = Path(ns.out)
    if out.suffix == ".parquet":
        res.to_parquet(out)
    else:
        res.to_csv(out)
    print(f"{res.n_rows} cases in {res.elapsed:.2f} s on {res.engine}: {out}")
    if ns.plot:
        print(f"plot: {res.plot(ns.plot)}")
    grid = res.summary()
    print("median settling time [s] (rows k, columns l):")
    print("k\\l " + " ".join(f"{x:>7g}" for x in spec.l))
    for kv, row in zip(spec.k, grid, strict=True):
        print(f"{kv:<4g}" + " ".join(f"{x:7.3f}" for x in row))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point: ``python -m manipquat.study [options]``."""
    import argparse

    p = argparse.ArgumentParser(prog="manipquat study", description=__doc__.splitlines()[0])
    add_arguments(p)
    try:
        return run_from_args(p.parse_args(argv))
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
