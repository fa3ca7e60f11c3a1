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
``dask[distributed]``; the address is probed first, so a wrong one fails within
``connect_timeout``). The results are keyed by chunk id, and each chunk is
taken exactly once, whatever retries the scheduler makes; local and
distributed runs give identical tables. The command ``manipquat study`` is
:mod:`manipquat.cli.study`.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import logging
import math
import socket
import struct
import sys
import time
from collections.abc import Callable, Iterable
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
    "parse_scheduler_address",
    "probe_scheduler",
    "run_chunk",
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

MAX_STEPS = 10_000_000
"""The most RK4 steps (duration / dt) a study case may take."""

CONNECT_TIMEOUT = 5.0
"""Default time [s] to reach a Dask scheduler and get its greeting."""

WORKER_TIMEOUT = 30.0
"""Default time [s] to wait, once connected, for a first worker to join the scheduler."""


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
        for name in ("k", "l"):
            vals = getattr(self, name)
            if not all(math.isfinite(x) and x > 0 for x in vals):
                raise ConfigError(f"StudySpec.{name}: gains must be finite and > 0, got {vals}")
        if not all(math.isfinite(a) and a >= 0 for a in self.error_angles):
            raise ConfigError(
                f"StudySpec.error_angles: expected values >= 0, got {self.error_angles}"
            )
        if self.chunk_size < 1:
            raise ConfigError(f"StudySpec.chunk_size: expected >= 1, got {self.chunk_size}")
        if not (
            math.isfinite(self.dt) and math.isfinite(self.duration) and 0 < self.dt <= self.duration
        ):
            raise ConfigError(f"StudySpec: need 0 < dt <= duration, got {self.dt}, {self.duration}")
        if self.duration / self.dt > MAX_STEPS:
            raise ConfigError(
                f"StudySpec: duration / dt = {self.duration / self.dt:.3g} steps, more than "
                f"{MAX_STEPS:.0e}: shorten the duration or take a larger dt"
            )
        if not (math.isfinite(self.turn_duration) and self.turn_duration > 0):
            raise ConfigError(f"StudySpec.turn_duration: expected > 0, got {self.turn_duration}")
        if not math.isfinite(self.turn_angle):
            raise ConfigError(
                f"StudySpec.turn_angle: expected a finite angle, got {self.turn_angle}"
            )
        for name in ("gyro_bias", "misalignment", "settle_tol"):
            x = getattr(self, name)
            if not (math.isfinite(x) and x >= 0):
                raise ConfigError(f"StudySpec.{name}: expected a finite value >= 0, got {x}")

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
        fig.savefig(p, dpi=120, metadata={"Software": "manipquat"})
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
        if not sys.stderr.isatty():  # no terminal: one line at the end, no carriage returns
            if self.done >= self.total:
                sys.stderr.write(f"{self.label}: {self.total} chunks in {el:.1f} s\n")
            return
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


def _chunk_key(spec_d: dict[str, Any], cid: int) -> str:
    """The Dask key of a chunk: from the study's content, the same in every client."""
    digest = hashlib.sha256(json.dumps(spec_d, sort_keys=True).encode()).hexdigest()[:20]
    return f"manipquat-chunk-{digest}-{cid}"


def parse_scheduler_address(address: str) -> tuple[str, str, int]:
    """``(address, host, port)`` of a Dask scheduler address ``tcp://host:port``.

    ``host:port`` means ``tcp://host:port``; an IPv6 host is written in brackets.

    Raises:
        ConfigError: a malformed address, or another protocol than ``tcp://`` (a ``tls://``
            scheduler needs its certificates: pass a ``distributed.Client`` built with them).
    """
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme == "tls":
        raise ConfigError(
            f"scheduler {text!r}: a tls:// scheduler needs certificates, which an address "
            "alone cannot carry; connect a distributed.Client with its Security and pass the "
            "client to run_study, or use a tcp:// address"
        )
    if scheme != "tcp":
        raise ConfigError(f"scheduler {text!r}: expected tcp://HOST:PORT, got protocol {scheme!r}")
    host, colon, port_s = rest.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not colon or not host or "/" in rest or not port_s.isdigit() or not 0 < int(port_s) < 65536:
        raise ConfigError(f"scheduler {text!r}: expected tcp://HOST:PORT (port 1-65535)")
    return f"tcp://{rest}", host, int(port_s)


def probe_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> str:
    """Check that a Dask scheduler answers at ``address`` within ``timeout`` [s].

    A Dask scheduler greets every new connection with a handshake message (an 8-byte
    length, then the message). The probe connects, waits at most ``timeout`` for those
    8 bytes without sending anything, and checks that the length is that of a handshake.
    So a refused port, a service that accepts and never answers, and a service of another
    kind (an HTTP server waits for a request, or answers it in text) each give a clear error
    in about ``timeout``, where dask's own client may wait for minutes or, reading text as a
    length, try to allocate exabytes.

    Returns:
        The address in ``tcp://host:port`` form.

    Raises:
        ConfigError: the address is malformed, or no Dask scheduler answers there in time.
    """
    addr, host, port = parse_scheduler_address(address)
    if not (math.isfinite(timeout) and timeout > 0):
        raise ConfigError(f"connect timeout: expected a time > 0 [s], got {timeout}")
    where = f"no Dask scheduler at {addr}"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        raise ConfigError(f"{where}: no connection within {timeout:g} s") from None
    except OSError as exc:
        raise ConfigError(f"{where}: {exc.strerror or exc}") from None
    try:
        sock.settimeout(timeout)
        head = b""
        deadline = time.monotonic() + timeout
        while len(head) < 8:
            sock.settimeout(max(deadline - time.monotonic(), 1e-3))
            part = sock.recv(8 - len(head))
            if not part:
                raise ConfigError(f"{where}: the service there closed the connection")
            head += part
    except TimeoutError:
        raise ConfigError(
            f"{where}: the service there accepts connections but sent no Dask greeting "
            f"within {timeout:g} s"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{where}: {exc.strerror or exc}") from None
    finally:
        sock.close()
    (size,) = struct.unpack("<Q", head)
    if not 0 < size < _MAX_GREETING:
        raise ConfigError(
            f"{where}: the service there does not speak Dask's protocol (it sent {head!r})"
        )
    return addr


_MAX_GREETING = 1 << 20  # [bytes]: a handshake message is a few hundred bytes


def _run_distributed(
    spec: StudySpec,
    ids: list[int],
    scheduler: Any,
    take: Callable[[dict[str, Any]], None],
    connect_timeout: float,
    worker_timeout: float = WORKER_TIMEOUT,
) -> str:
    """Run the chunks ``ids`` on a Dask cluster; returns the scheduler's address."""
    try:
        import dask
        from distributed import Client, KilledWorker, as_completed
    except ImportError as exc:
        raise ConfigError(
            "a distributed study needs dask: pip install 'dask[distributed]'"
        ) from exc
    own = not isinstance(scheduler, Client)
    if own:
        addr = probe_scheduler(scheduler, connect_timeout)
        timeouts = {"distributed.comm.timeouts.connect": f"{connect_timeout}s"}
        try:
            with dask.config.set(timeouts):
                client: Any = Client(addr, timeout=connect_timeout)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot connect to the Dask scheduler at {addr}: {exc}") from None
    else:
        client = scheduler
    engine = str(getattr(client.scheduler, "address", "dask"))
    try:
        try:
            client.wait_for_workers(1, timeout=worker_timeout)
        except TimeoutError:
            raise ConfigError(
                f"study: no worker joined the Dask scheduler at {engine} within "
                f"{worker_timeout:g} s; start one ('dask worker {engine}') or wait longer "
                "(worker_timeout, --worker-timeout)"
            ) from None
        spec_d = spec.to_dict()
        futs = [
            client.submit(
                run_chunk, spec_d, cid, key=_chunk_key(spec_d, cid), retries=3, pure=False
            )
            for cid in ids
        ]
        for fut in as_completed(futs):
            try:
                res = fut.result()
            except KilledWorker as exc:
                raise ConfigError(
                    f"study: a chunk was lost with every worker that ran it ({exc}); the "
                    "workers may lack memory, or be stopped from outside: check their logs"
                ) from None
            take(res)
    finally:
        if own:
            client.close()
    return engine


def run_study(
    spec: StudySpec,
    *,
    scheduler: str | Any = None,
    progress: bool | Callable[[int, int], None] = False,
    chunks: Iterable[int] | None = None,
    connect_timeout: float = CONNECT_TIMEOUT,
    worker_timeout: float = WORKER_TIMEOUT,
) -> StudyResult:
    """Run a study locally, or on a Dask cluster.

    Args:
        spec: the study.
        scheduler: None (this process), a scheduler address ``"tcp://host:port"``,
            or a ``distributed.Client``.
        progress: True for a text bar on stderr, or a callback (done, total).
        chunks: run only these chunk ids (default all).
        connect_timeout: time [s] to reach the scheduler at an address and receive its
            greeting (see :func:`probe_scheduler`).
        worker_timeout: time [s] to wait, once connected, for a first worker to join.

    Returns:
        :class:`StudyResult` (ordered by case).

    Raises:
        ConfigError: dask is needed but not installed, the address is malformed or no Dask
            scheduler answers there in time, no worker joined in ``worker_timeout``, a chunk
            was lost with the workers that ran it
            (dask's ``KilledWorker``), or a chunk did not come back.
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
        engine = _run_distributed(spec, ids, scheduler, take, connect_timeout, worker_timeout)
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
