"""SimResult: the recorded closed loop, its error quaternions, and its .npz file format."""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import tempfile
import time
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import ConfigError, ResultFileError
from ..paper.response import error_response

__all__ = ["MAX_RECORD_BYTES", "SimResult", "check_step_cap", "record_bytes_per_step"]


# ---------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SimResult:
    """Time series of one closed-loop run (arrays indexed by sample along axis 0).

    Attributes:
        t: sample times [s], (N,).
        q, dq, ddq: plant coordinates, rates and accelerations (for a rigid body:
            λ⁺ (N,4), ω_X (N,3), ω_X' (N,3); for a manipulator: joints (N,n)).
            ``ddq`` is the value in effect over [t_k, t_k+1].
        lam: true unit orientation λ⁺ of the controlled body (N,4), sign-continuous: what
            a perfect sensor measures (in gyro mode the law uses its strapdown estimate).
        lam_prog: program orientation s·λ° with the controller's sign (N,4).
        mu: μ = λ∘λ̄° with λ = |λ|λ⁺ (N,4) — linear for the body law (2.2).
        mu_body: μ* = λ̄°∘λ (N,4) — linear for the inertial law (2.3).
        omega: measured angular velocity in the law's frame [rad/s] (N,3).
        eps: commanded angular acceleration in the law's frame [rad/s²] (N,3).
        tensor: |λ| (N,); omega0: ω0 [1/s] (N,). For a controller without these states
            (the alternative laws) ``tensor`` is 1 (λ is unit) and ``omega0`` NaN, unless it
            provides ``tensor_omega0(states) -> (|λ|, ω0)``.
        singularity: the plant's singularity measure (N,) (NaN for a rigid body).
        limit_flags: (N,3) booleans: position, velocity, acceleration limit bound.
        meta: run description (frame, gains, dt, mode, sensor, plant, initial error μ0, μ0',
            sensor/actuator/disturbance models, counts, health anchors).
        saturated: (N,) the command was scaled down at this step (the controller's
            ``eps_limit`` or the plant's acceleration limit); count: :attr:`n_saturated`.
        linear: (N,) the designed linear error dynamics held over this step (no
            saturation, no limit, no rejected sample, no recovery, no stuck joint, no
            damped least-squares solve).
        damped: (N,) the map ε → q̈ used damped least squares at this step (near a
            singularity J q̈ ≠ ε − J̇ q̇); count: :attr:`n_damped`.
        rejected: (N,) the sample of this control tick was rejected by the gate.
        recovered: (N,) the controller re-initialized (runaway recovery) at this step.
        health: (N,) |error − closed form| from the last anchor (t0, a recovery, or the
            end of an off-design stretch; ``meta["anchors"]``): ≈ 0 while the paper's
            exactness holds, the figure to alarm on.
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    lam: FloatArray
    lam_prog: FloatArray
    mu: FloatArray
    mu_body: FloatArray
    omega: FloatArray
    eps: FloatArray
    tensor: FloatArray
    omega0: FloatArray
    singularity: FloatArray
    limit_flags: NDArray[np.bool_]
    meta: dict[str, Any] = field(default_factory=dict)
    saturated: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    linear: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    rejected: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    recovered: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    health: FloatArray = field(default_factory=lambda: np.zeros(0))
    damped: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))

    #: what :meth:`load` checks of a subclass's own arrays: their trailing shapes, the ones
    #: that may hold NaN, and the (q, q̇) column counts of its rigid body
    _TRAILING_EXTRA: ClassVar[dict[str, tuple[int | None, ...]]] = {}
    _NAN_EXTRA: ClassVar[frozenset[str]] = frozenset()
    _FREE_BODY_COLUMNS: ClassVar[tuple[int, int]] = (4, 3)

    @property
    def n_damped(self) -> int:
        """Number of steps whose ε → q̈ map was damped (near a singularity)."""
        return int(np.count_nonzero(self.damped))

    @property
    def n_saturated(self) -> int:
        """Number of steps whose command was scaled down."""
        return int(np.count_nonzero(self.saturated))

    @property
    def n_rejected(self) -> int:
        """Number of rejected samples (control ticks)."""
        return int(np.count_nonzero(self.rejected))

    @property
    def n_recoveries(self) -> int:
        """Number of runaway recoveries."""
        return int(np.count_nonzero(self.recovered))

    @property
    def k_eff(self) -> FloatArray:
        """Effective damping gain ω0 + k/2 [1/s] (Remark 7; scalar part of k), (N,)."""
        return self.omega0 + 0.5 * float(np.asarray(self.meta["k"]).ravel()[0])

    @property
    def l_eff(self) -> FloatArray:
        """Effective stiffness gain l/|λ| [1/s²] (Remark 7; scalar part of l), (N,)."""
        return float(np.asarray(self.meta["l"]).ravel()[0]) / self.tensor

    @property
    def error(self) -> FloatArray:
        """The error quaternion the law makes linear: μ (body law) or μ* (inertial law)."""
        return self.mu if self.meta.get("frame", "body") == "body" else self.mu_body

    @property
    def error_angle(self) -> FloatArray:
        """Attitude error angle [rad] in [0, π] (from μ, sign-independent)."""
        return quat.angle(self.mu)

    def predicted_error(self) -> FloatArray:
        """Closed-form μ(t) (body) or μ*(t) (inertial) from the initial error in ``meta``."""
        m = self.meta
        missing = [key for key in ("k", "l", "mu0", "dmu0") if key not in m]
        if missing:
            raise ConfigError(
                f"predicted_error: meta has no {missing} (needed for the closed form of "
                f"(2.2)/(2.3)); this run is not of the Chelnokov law "
                f"(law = {m.get('law', 'unknown')!r})"
            )
        k = np.asarray(m["k"], dtype=float)
        l = np.asarray(m["l"], dtype=float)
        kk: Any = float(k) if k.ndim == 0 else k
        ll: Any = float(l) if l.ndim == 0 else l
        side = "left" if m.get("frame", "body") == "body" else "right"
        return error_response(
            np.asarray(m["mu0"]), np.asarray(m["dmu0"]), kk, ll, self.t - self.t[0], side=side
        ).mu

    def deviation(self) -> float:
        """max_t |error(t) − closed form| (the paper's exactness claim as one number)."""
        return float(np.max(np.abs(self.error - self.predicted_error())))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the run to a ``.npz`` file (``meta`` as JSON); returns the path.

        Atomic: everything is encoded first, written to a temporary file in the target's
        folder, flushed to disk and then renamed over the target, so an existing file is
        either replaced whole or left as it was (also when the process is killed mid-save).
        The hidden ``.<name>.*.part`` file a killed save leaves behind is removed by the next
        save of the same target (only such files of this user, older than a minute).

        Raises:
            ResultFileError: ``meta`` is not JSON-encodable (e.g. a numpy scalar: convert it
                with ``float()``/``int()`` or ``.tolist()``), or the file cannot be written;
                the target is untouched.
        """
        p = Path(path)
        try:
            meta_json = json.dumps(self.meta)
        except (TypeError, ValueError, RecursionError) as exc:
            raise ResultFileError(
                str(p), f"meta cannot be written as JSON ({exc}); store plain Python values "
                "(float(), int(), .tolist()); nothing was written"
            ) from None
        arrays: dict[str, Any] = {f.name: np.asarray(getattr(self, f.name)) for f in fields(self)
                                  if f.name != "meta"}  # fmt: skip
        for name, a in arrays.items():
            if a.dtype.kind not in "fb":
                raise ResultFileError(str(p), f"array {name!r} has dtype {a.dtype}, expected "
                                      "float or bool; nothing was written")  # fmt: skip
        folder = p.parent
        _remove_stale_parts(p)
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(prefix="." + p.name + ".", suffix=".part", dir=folder)
            with os.fdopen(fd, "wb") as fh:
                np.savez_compressed(fh, meta=np.array(meta_json), **arrays)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, _new_file_mode(p))
            os.replace(tmp, p)
            tmp = None
            _fsync_folder(folder)
        except OSError as exc:
            raise ResultFileError(str(p), f"cannot write: {exc.strerror or exc}") from None
        finally:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
        return p

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, max_bytes: int | None = None) -> SimResult:
        """Read a run written by :meth:`save`, trusting nothing in the file.

        Before anything is decompressed the zip directory is checked: only the member names
        of a SimResult, each array's header (dtype, shape) matching its stored size, and a
        total size within ``max_bytes``, and (from the headers alone) every array of
        N = len(t) rows with its trailing shape, ``dq`` and ``ddq`` alike. Then the values:
        float arrays finite (``omega0``, ``singularity`` and ``health`` may be NaN), ``t``
        strictly increasing, and the metadata a JSON object nested at most 64 deep.

        Args:
            path: the ``.npz`` file.
            max_bytes: the largest decompressed size accepted [bytes]; default
                :data:`MAX_RECORD_BYTES` (what ``simulate`` records under its default step
                cap); raise it to read a larger run.

        Raises:
            ResultFileError: the file is missing, empty, not a zip, damaged, too large, or
                not a SimResult; the message names the file and what is wrong.
        """
        p = Path(path)
        limit = MAX_RECORD_BYTES if max_bytes is None else _limit(max_bytes)
        names = [f.name for f in fields(cls)]
        required = {n for n in names if n not in _OPTIONAL_FIELDS and n != "meta"}

        def check_headers(shapes: dict[str, tuple[int, ...]]) -> None:
            missing = [n for n in names if n in required and n not in shapes]
            if missing:
                raise ResultFileError(str(p), f"not a manipquat SimResult (missing {missing})")
            trailing = {**_TRAILING, **cls._TRAILING_EXTRA}
            _check_shapes(p, shapes, trailing, cls._FREE_BODY_COLUMNS)

        data, meta_text = _read_npz(p, limit, set(names), check_headers)
        meta = _parse_meta(p, meta_text)
        _check_values(p, data, _NAN_FIELDS | cls._NAN_EXTRA)
        return cls(meta=meta, **data)

    def equals(self, other: SimResult) -> bool:
        """Whether every array and the metadata are identical."""
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if f.name == "meta":
                if json.dumps(a, sort_keys=True) != json.dumps(b, sort_keys=True):
                    return False
            elif not np.array_equal(a, b, equal_nan=True):
                return False
        return True


# ---------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------


#: Trailing shape of each SimResult array (``None``: the plant's coordinate count).
_TRAILING: dict[str, tuple[int | None, ...]] = {
    "t": (),
    "q": (None,),
    "dq": (None,),
    "ddq": (None,),
    "lam": (4,),
    "lam_prog": (4,),
    "mu": (4,),
    "mu_body": (4,),
    "omega": (3,),
    "eps": (3,),
    "tensor": (),
    "omega0": (),
    "singularity": (),
    "limit_flags": (3,),
    "saturated": (),
    "linear": (),
    "rejected": (),
    "recovered": (),
    "health": (),
    "damped": (),
}


def _check_shapes(
    p: Path,
    shapes: dict[str, tuple[int, ...]],
    trailing: dict[str, tuple[int | None, ...]],
    free_body: tuple[int, int],
) -> None:
    """Raise ResultFileError (naming the file) unless the arrays share N and their trailing shapes.

    ``shapes`` are the members' shapes as their .npy headers state them (checked before any
    array is decompressed). Optional fields may be empty (files written before they existed).
    ``dq`` and ``ddq`` have one shape; ``q`` has theirs (a manipulator) or is λ⁺ (N, 4) with
    rates (N, 3) (a rigid body).
    """
    t = shapes["t"]
    if len(t) != 1 or t[0] == 0:
        raise ResultFileError(str(p), f"'t' must be a non-empty 1-D array, got shape {t}")
    n = t[0]
    for name, shape in shapes.items():
        if name in _OPTIONAL_FIELDS and 0 in shape:
            continue
        want = trailing.get(name)
        if want is None:
            continue
        ok = len(shape) == 1 + len(want) and shape[0] == n
        ok = ok and all(w is None or w == g for w, g in zip(want, shape[1:], strict=False))
        if not ok:
            expected = ", ".join(["N"] + ["n" if w is None else str(w) for w in want])
            raise ResultFileError(
                str(p), f"array {name!r} has shape {shape}, expected ({expected},) "
                f"with N = {n} (the length of 't'); the file is truncated or not a SimResult"
            )
    q, dq, ddq = shapes["q"][1], shapes["dq"][1], shapes["ddq"][1]
    if dq != ddq or not (q == dq or (q, dq) == free_body):
        fq, fv = free_body
        raise ResultFileError(
            str(p), f"arrays 'q', 'dq', 'ddq' have {q}, {dq}, {ddq} columns: expected one "
            f"count n for all three (a manipulator) or {fq}, {fv}, {fv} (a rigid body)"
        )


#: SimResult fields added after the first file format (files without them still load).
_OPTIONAL_FIELDS = ("saturated", "linear", "rejected", "recovered", "health", "damped")
#: the boolean fields; every other array is float64
_BOOL_FIELDS = frozenset({"limit_flags", "saturated", "linear", "rejected", "recovered", "damped"})
#: float fields that may hold NaN (a rigid body has no singularity measure, an alternative law
#: no ω0, and health is NaN before the first update after a reset); all others must be finite
_NAN_FIELDS = frozenset({"omega0", "singularity", "health"})

#: The record size simulate() accepts by default and SimResult.load reads by default [bytes].
MAX_RECORD_BYTES = 2**29
#: the largest metadata member accepted [bytes] and its deepest nesting of arrays and objects
_MAX_META_BYTES = 16 * 2**20
_MAX_META_DEPTH = 64


def record_bytes_per_step(
    nq: int, nv: int, extra: dict[str, tuple[int | None, ...]] | None = None
) -> int:
    """Bytes one recorded sample takes in a SimResult of a plant with nq coordinates, nv rates.

    The sum over the arrays of ``_TRAILING`` and ``extra`` (a subclass's own arrays; float64
    8 bytes, bool 1 byte per entry).
    """
    total = 0
    for name, tail in {**_TRAILING, **(extra or {})}.items():
        width = 1
        for w in tail:
            width *= (nq if name == "q" else nv) if w is None else w
        total += width * (1 if name in _BOOL_FIELDS else 8)
    return total


def step_count(duration: Any, dt: Any) -> tuple[float, float, int]:
    """(duration, dt, the number of steps) of a run, each checked.

    Raises:
        InvalidTimeError: a duration or step that is not a positive finite time.
        ConfigError: a duration shorter than one step.
    """
    T = v.positive_time(duration, "duration")
    h = v.positive_time(dt, "dt")
    n_steps = round(T / h)
    if n_steps < 1:
        raise ConfigError(f"duration {T} s is shorter than one step dt = {h} s")
    return T, h, n_steps


def check_step_cap(
    n_steps: int,
    nq: int,
    nv: int,
    max_steps: Any,
    where: str,
    extra: dict[str, tuple[int | None, ...]] | None = None,
) -> None:
    """Refuse a run whose record would exceed the step cap, before anything is allocated.

    The default cap is :data:`MAX_RECORD_BYTES` / :func:`record_bytes_per_step` (about 1.8
    million steps for a rigid body or the wrist: minutes on the reference engine, seconds on
    the fast one; docs/robustness.md). ``max_steps`` (an integer >= 1) replaces it.

    Raises:
        ConfigError: the run has more steps than the cap (the message says how to raise it),
            or ``max_steps`` is not an integer >= 1.
    """
    per_step = record_bytes_per_step(nq, nv, extra)
    if max_steps is None:
        cap = MAX_RECORD_BYTES // per_step
    elif isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or (
        max_steps < 1
    ):
        raise ConfigError(f"max_steps: expected an integer >= 1, got {max_steps!r}")
    else:
        cap = int(max_steps)
    if n_steps > cap:
        gib = (n_steps + 1) * per_step / 2**30
        raise ConfigError(
            f"{where}: {n_steps} steps is more than the cap of {cap} (the record alone would "
            f"take {gib:.3g} GiB at {per_step} bytes a step); increase dt, shorten the "
            f"duration, or pass max_steps={n_steps} to allow it"
        )


def _limit(max_bytes: Any) -> int:
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, (int, np.integer)) or max_bytes < 1:
        raise ConfigError(f"max_bytes: expected an integer >= 1 [bytes], got {max_bytes!r}")
    return int(max_bytes)


def _new_file_mode(p: Path) -> int:
    """The permission bits the saved file gets: the replaced file's, else 0o666 minus umask."""
    try:
        return stat.S_IMODE(os.stat(p).st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


#: a save's temporary file is left behind by a killed save; older than this it is stale [s]
_STALE_PART_AGE = 60.0


def _remove_stale_parts(p: Path) -> None:
    """Delete the temporary files killed saves of ``p`` left (exact mkstemp pattern, ours, old)."""
    pattern = re.compile(re.escape("." + p.name + ".") + r"[A-Za-z0-9_]{8}\.part")
    uid = os.getuid() if hasattr(os, "getuid") else None
    try:
        entries = list(os.scandir(p.parent))
    except OSError:
        return
    now = time.time()
    for entry in entries:
        if not pattern.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if not stat.S_ISREG(st.st_mode) or (uid is not None and st.st_uid != uid):
                continue
            if now - st.st_mtime > _STALE_PART_AGE:
                os.unlink(entry.path)
        except OSError:
            continue


def _fsync_folder(folder: Path) -> None:
    """Make the rename durable (POSIX; a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _member_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> tuple[tuple[int, ...], Any, int]:
    """(shape, dtype, header length) of one .npy member, read without decompressing its data."""
    with zf.open(info) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
        else:
            shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
        return tuple(shape), dtype, fh.tell()


def _read_npz(
    p: Path,
    limit: int,
    allowed: set[str],
    check_headers: Callable[[dict[str, tuple[int, ...]]], None],
) -> tuple[dict[str, Any], str]:
    """The arrays and the metadata text of a result file.

    Every member's header is read and checked (dtype, stored size) and ``check_headers`` is
    given all array shapes before any member's data is decompressed.
    """
    where = str(p)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise ResultFileError(where, f"cannot read: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ResultFileError(where, "not a regular file (a SimResult is a .npz file)")
    if st.st_size == 0:
        raise ResultFileError(where, "the file is empty (not a SimResult)")
    try:
        with zipfile.ZipFile(p) as zf:
            infos = zf.infolist()
            names = [i.filename for i in infos]
            keys = [n[:-4] if n.endswith(".npy") else n for n in names]
            unknown = sorted({k for k, n in zip(keys, names, strict=True)
                              if k not in allowed or not n.endswith(".npy")})  # fmt: skip
            if unknown:
                raise ResultFileError(where, f"not a SimResult: unknown members {unknown[:5]}")
            if len(set(keys)) != len(keys):
                raise ResultFileError(where, "not a SimResult: a member is stored twice")
            if "meta" not in keys:
                raise ResultFileError(where, "not a manipquat SimResult (missing ['meta'])")
            total = sum(i.file_size for i in infos)
            if total > limit:
                raise ResultFileError(
                    where, f"holds {total} bytes uncompressed, more than max_bytes = {limit}; "
                    "pass SimResult.load(path, max_bytes=...) to read a larger run"
                )
            shapes: dict[str, tuple[int, ...]] = {}
            for info, key in zip(infos, keys, strict=True):
                shape, dtype, head = _member_header(zf, info)
                _check_member(where, key, shape, dtype, head, info.file_size)
                if key != "meta":
                    shapes[key] = shape
            check_headers(shapes)
            data: dict[str, Any] = {}
            meta_text = ""
            for info, key in zip(infos, keys, strict=True):
                with zf.open(info) as fh:
                    a = np.lib.format.read_array(fh, allow_pickle=False)
                if key == "meta":
                    meta_text = str(a)
                else:
                    data[key] = a.astype(np.float64) if a.dtype.kind == "f" else a
            return data, meta_text
    except ResultFileError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError,
            NotImplementedError, RuntimeError) as exc:  # fmt: skip
        raise ResultFileError(
            where, f"damaged or not a .npz result file ({type(exc).__name__}: {exc})"
        ) from None


def _check_member(where: str, key: str, shape: tuple[int, ...], dtype: Any, head: int,
                  size: int) -> None:  # fmt: skip
    """A member's dtype is the field's, and its stored size is exactly what its header says."""
    if key == "meta":
        if dtype.kind != "U" or shape != ():
            raise ResultFileError(where, f"'meta' is {dtype} {shape}, expected a JSON text")
        if size > _MAX_META_BYTES:
            raise ResultFileError(where, f"'meta' holds {size} bytes, more than "
                                  f"{_MAX_META_BYTES}")  # fmt: skip
    elif key in _BOOL_FIELDS:
        if dtype.kind != "b":
            raise ResultFileError(where, f"array {key!r} has dtype {dtype}, expected bool")
    elif dtype.kind != "f" or dtype.itemsize > 16:
        raise ResultFileError(where, f"array {key!r} has dtype {dtype}, expected float64")
    count = 1
    for d in shape:
        count *= d
    if size != head + count * dtype.itemsize:
        raise ResultFileError(
            where, f"member {key!r} stores {size} bytes, but its header ({dtype} {shape}) "
            f"says {head + count * dtype.itemsize}: the file is damaged"
        )


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def _parse_meta(p: Path, text: str) -> dict[str, Any]:
    """The metadata object, its nesting bounded before the parser recurses into it."""
    bare = np.frombuffer(_JSON_STRING.sub("", text).encode("utf-8", "replace"), dtype=np.uint8)
    step = (np.isin(bare, (ord("["), ord("{"))).astype(np.int64)
            - np.isin(bare, (ord("]"), ord("}"))).astype(np.int64))  # fmt: skip
    if step.size and int(np.cumsum(step).max()) > _MAX_META_DEPTH:
        raise ResultFileError(str(p), f"metadata is nested more than {_MAX_META_DEPTH} deep")
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise ResultFileError(str(p), f"metadata is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ResultFileError(str(p), "metadata is not a JSON object")
    return meta


def _check_values(p: Path, data: dict[str, Any], nan_fields: frozenset[str]) -> None:
    """Finite floats (NaN allowed only where a run writes it) and a strictly increasing t."""
    for name, a in data.items():
        if a.dtype.kind != "f":
            continue
        bad = np.isinf(a) if name in nan_fields else ~np.isfinite(a)
        if bad.any():
            raise ResultFileError(str(p), f"array {name!r} holds non-finite values")
    t = data["t"]
    if t.size > 1 and not bool(np.all(np.diff(t) > 0.0)):
        raise ResultFileError(str(p), "'t' is not strictly increasing")
