"""Reliability: result files, step caps and the edges of the input contract.

Each test shows a behaviour that failed before it was fixed (docs/robustness.md, section 6).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import time
import tracemalloc
import warnings
import zipfile

import numpy as np
import pytest

from manipquat import OrientationController, RigidBody, SimResult, simulate
from manipquat import quaternion as quat
from manipquat.exceptions import (
    ConfigError,
    ManipQuatError,
    ResultFileError,
    SingularityWarning,
)
from manipquat.programs import ConstantOrientation
from manipquat.sim.result import MAX_RECORD_BYTES, record_bytes_per_step

IDENTITY = ConstantOrientation([1.0, 0.0, 0.0, 0.0])
LAM0 = [0.9, 0.1, 0.2, 0.3]


@pytest.fixture(scope="module")
def run() -> SimResult:
    ctrl = OrientationController(IDENTITY, 4.0, 8.0)
    return simulate(RigidBody(), ctrl, LAM0, None, duration=0.1, dt=1e-2)


def _members(path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


# ---------------------------------------------------------------------------- save (atomic)


def test_save_refuses_unencodable_meta_and_leaves_the_target(run, tmp_path):
    """A meta value JSON cannot encode (np.int64) raises ResultFileError before anything is
    written: the good file keeps its bytes (before: truncated to 0 bytes), no temporary stays."""
    p = run.save(tmp_path / "run.npz")
    before = p.read_bytes()
    bad = dataclasses.replace(run, meta={**run.meta, "n": np.int64(3)})
    with pytest.raises(ResultFileError, match=r"run\.npz.*JSON"):
        bad.save(p)
    assert p.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["run.npz"]
    assert SimResult.load(p).equals(run)


def test_a_save_killed_midway_leaves_the_old_file_whole(run, tmp_path):
    """SIGKILL in the middle of save: the target is still the old, complete file (before: a
    430-byte partial file replaced it). The child writes part of the archive, then kills itself."""
    p = run.save(tmp_path / "run.npz")
    before = p.read_bytes()
    child = f"""
import os, signal, numpy as np
from manipquat import SimResult
r = SimResult.load({str(p)!r})
def dying(fh, **arrays):
    fh.write(b"PK" + b"x" * 400)
    fh.flush()
    os.kill(os.getpid(), signal.SIGKILL)
np.savez_compressed = dying
r.save({str(p)!r})
"""
    proc = subprocess.run([sys.executable, "-c", child], capture_output=True, timeout=60)
    assert proc.returncode == -9, proc.stderr.decode()
    assert p.read_bytes() == before
    assert SimResult.load(p).equals(run)


def test_a_later_save_removes_the_parts_killed_saves_left(run, tmp_path):
    """A killed save leaves ``.run.npz.XXXXXXXX.part``; the next save of run.npz removes such
    files older than a minute (before: they stayed forever) and nothing else: not a fresh one
    (a save under way), not another target's, not a name off the pattern."""
    old = time.time() - 120.0
    names = {
        "stale": ".run.npz.ab_3xk9q.part",
        "fresh": ".run.npz.zz0000zz.part",
        "other": ".other.npz.ab_3xk9q.part",
        "off": ".run.npz.abc.part",
    }
    for key, name in names.items():
        f = tmp_path / name
        f.write_bytes(b"PK partial")
        if key != "fresh":
            os.utime(f, (old, old))
    run.save(tmp_path / "run.npz")
    left = set(os.listdir(tmp_path))
    assert names["stale"] not in left
    assert left == {"run.npz", names["fresh"], names["other"], names["off"]}


# ------------------------------------------------------------------------ load (trusts nothing)


def _write(path, members: dict[str, np.ndarray]) -> None:
    np.savez(path, **members)


def test_load_refuses_damaged_files_with_our_error(run, tmp_path):
    """Empty, truncated and bit-flipped files raise ResultFileError naming the file (before:
    EOFError, BadZipFile); a directory or a missing path too."""
    good = run.save(tmp_path / "good.npz").read_bytes()
    cases = {"empty.npz": b"", "truncated.npz": good[: len(good) // 2]}
    flipped = bytearray(good)
    flipped[len(good) // 3] ^= 0xFF
    cases["flipped.npz"] = bytes(flipped)
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ResultFileError, match=name.replace(".", r"\.")):
            SimResult.load(tmp_path / name)
    for p in (tmp_path, tmp_path / "missing.npz"):
        with pytest.raises(ResultFileError):
            SimResult.load(p)


def test_load_checks_names_and_sizes_before_decompressing(run, tmp_path):
    """An unknown member is refused before any member is read (before: every member was
    decompressed, so a 2 MB file of zeros took 2 GB); so is a total above max_bytes, and a
    member whose stored size disagrees with its own header."""
    data = _members(run.save(tmp_path / "good.npz"))
    p = tmp_path / "extra.npz"
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as zf:
        for k, a in data.items():
            with zf.open(k + ".npy", "w") as fh:
                np.lib.format.write_array(fh, a)
        with zf.open("junk.npy", "w") as fh:
            np.lib.format.write_array(fh, np.zeros(4_000_000))  # 32 MB, compresses to ~30 kB
    tracemalloc.start()
    with pytest.raises(ResultFileError, match="junk"):
        SimResult.load(p)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 4_000_000
    with pytest.raises(ResultFileError, match="max_bytes"):
        SimResult.load(tmp_path / "good.npz", max_bytes=1000)
    assert SimResult.load(tmp_path / "good.npz", max_bytes=10**7).equals(run)
    lied = tmp_path / "lied.npz"
    with zipfile.ZipFile(lied, "w") as zf:
        for k, a in data.items():
            raw = np.lib.format.header_data_from_array_1_0(a)
            if k == "eps":  # the header claims more rows than the member holds
                raw["shape"] = (a.shape[0] * 1000, 3)
                buf = _header_bytes(raw) + a.tobytes()
                zf.writestr(k + ".npy", buf)
            else:
                with zf.open(k + ".npy", "w") as fh:
                    np.lib.format.write_array(fh, a)
    with pytest.raises(ResultFileError, match=r"'eps'.*damaged"):
        SimResult.load(lied)


def test_load_checks_every_shape_from_the_headers_before_reading(run, tmp_path, monkeypatch):
    """A small file whose 'q' holds far more rows than 't' (zeros compress ~1000:1, under
    max_bytes) is refused from the .npy headers before any array is decompressed (before: all
    members were read, 22e6 rows took 1039 MB, then the shape check failed)."""
    data = _members(run.save(tmp_path / "good.npz"))
    data["q"] = np.zeros((data["t"].size * 20_000, 4))  # 7 MB decompressed
    p = tmp_path / "long.npz"
    np.savez_compressed(p, **data)
    assert p.stat().st_size < 100_000
    reads = []
    real = np.lib.format.read_array
    monkeypatch.setattr(
        np.lib.format, "read_array", lambda *a, **k: reads.append(1) or real(*a, **k)
    )
    tracemalloc.start()
    with pytest.raises(ResultFileError, match=r"long\.npz.*'q' has shape \(220000, 4\)"):
        SimResult.load(p)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert reads == []
    assert peak < 1_000_000
    data["q"] = np.zeros((data["t"].size, 4, 1))  # right rows, wrong trailing shape
    np.savez_compressed(p, **data)
    with pytest.raises(ResultFileError, match="'q' has shape"):
        SimResult.load(p)
    assert reads == []


def _header_bytes(d) -> bytes:
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, d)
    return buf.getvalue()


@pytest.mark.parametrize(
    "name, value, match",
    [
        ("t", lambda d: d["t"].astype(str), "'t' has dtype"),
        ("t", lambda d: d["t"].astype(complex), "'t' has dtype"),
        ("t", lambda d: np.where(np.arange(d["t"].size) == 3, np.nan, d["t"]), "non-finite"),
        ("t", lambda d: d["t"][::-1].copy(), "increasing"),
        ("eps", lambda d: d["eps"].astype(str), "'eps' has dtype"),
        ("dq", lambda d: np.zeros((d["t"].size, 4)), "columns"),
        ("saturated", lambda d: d["saturated"].astype(float), "expected bool"),
        ("meta", lambda d: np.array("[" * 5000 + "]" * 5000), "nested"),
        ("meta", lambda d: np.array(3.0), "JSON text"),
    ],
)
def test_load_refuses_wrong_dtypes_shapes_and_values(run, tmp_path, name, value, match):
    """String, complex, NaN or decreasing t, string eps, dq of another shape, float flags,
    deeply nested meta: ResultFileError naming the file (before: all loaded, or
    RecursionError)."""
    data = _members(run.save(tmp_path / "good.npz"))
    data[name] = value(data)
    p = tmp_path / "bad.npz"
    _write(p, data)
    with pytest.raises(ResultFileError, match=rf"bad\.npz.*{match}"):
        SimResult.load(p)


def test_load_still_reads_first_format_files(run, tmp_path):
    """A file without the optional fields (the first format), written by np.savez, loads."""
    data = _members(run.save(tmp_path / "good.npz"))
    for k in ("saturated", "linear", "rejected", "recovered", "health", "damped"):
        del data[k]
    data["meta"] = np.array(json.dumps({"frame": "body"}))
    _write(tmp_path / "old.npz", data)
    old = SimResult.load(tmp_path / "old.npz")
    assert np.array_equal(old.eps, run.eps) and old.saturated.size == 0


# ------------------------------------------------------------------------------- step caps


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_step_caps_refuse_before_allocating_and_say_how_to_raise_them(engine):
    """A run above the cap is refused at once, naming max_steps (before: the fast engine had
    no cap and grew memory at 25 MB/s until killed, the reference engine allowed 5e7 steps,
    about 25 GB); the default cap keeps the record within MAX_RECORD_BYTES; max_steps moves
    it."""
    ctrl = OrientationController(IDENTITY, 4.0, 8.0)
    kw = {"mode": "sampled", "engine": engine}
    tracemalloc.start()
    t = time.perf_counter()
    with pytest.raises(ConfigError, match=r"max_steps=2000000\b"):  # just above the cap
        simulate(RigidBody(), ctrl, LAM0, None, duration=2000.0, dt=1e-3, **kw)
    assert time.perf_counter() - t < 5.0
    assert tracemalloc.get_traced_memory()[1] < 10_000_000
    tracemalloc.stop()
    cap = MAX_RECORD_BYTES // record_bytes_per_step(4, 3)
    assert 1_000_000 < cap < 2_000_000
    with pytest.raises(ConfigError, match="cap of 50"):
        simulate(RigidBody(), ctrl, LAM0, None, duration=0.1, dt=1e-3, max_steps=50, **kw)
    r = simulate(RigidBody(), ctrl, LAM0, None, duration=0.1, dt=1e-3, max_steps=100, **kw)
    assert r.t.size == 101
    with pytest.raises(ConfigError, match="max_steps"):
        simulate(RigidBody(), ctrl, LAM0, None, duration=0.1, dt=1e-3, max_steps=0, **kw)


def test_record_bytes_per_step_is_what_a_result_holds(run):
    """record_bytes_per_step(4, 3) is the byte count of one sample of a rigid-body SimResult."""
    fields = [f.name for f in dataclasses.fields(run) if f.name != "meta"]
    total = sum(getattr(run, f).nbytes for f in fields)
    assert total == run.t.size * record_bytes_per_step(4, 3)


# ------------------------------------------------------------------ edges of the contract

HUGE = 10**400


def _controller():
    c = OrientationController(IDENTITY, 4.0, 8.0)
    c.reset(0.0, [1.0, 0, 0, 0], [0.0, 0, 0])
    return c


@pytest.mark.parametrize(
    "call",
    [
        lambda: _controller().update(0.0, [HUGE, 0, 0, 0], [0.0, 0, 0], 1e-3),
        lambda: _controller().update(0.0, [1.0, 0, 0, 0], [HUGE, 0, 0], 1e-3),
        lambda: _controller().update(HUGE, [1.0, 0, 0, 0], [0.0, 0, 0], 1e-3),
        lambda: _controller().reset(0.0, [HUGE, 0, 0, 0]),
        lambda: _controller().set_states(0.0, [HUGE, 0], [1.0, 0, 0, 0]),
        lambda: OrientationController(IDENTITY, HUGE, 8.0),
        lambda: OrientationController(IDENTITY, [HUGE, 0, 0, 0], 8.0),
        lambda: ConstantOrientation([HUGE, 0, 0, 0]),
        lambda: quat.mul([HUGE, 0, 0, 0], [1.0, 0, 0, 0]),
        lambda: quat.normalize([HUGE, 0, 0, 0]),
        lambda: quat.norm([HUGE, 0, 0, 0]),
        lambda: quat.to_matrix([HUGE, 0, 0, 0]),
        lambda: quat.from_rotvec([HUGE, 0, 0]),
        lambda: simulate(RigidBody(), _controller(), [HUGE, 0, 0, 0], None, duration=0.1),
        lambda: simulate(RigidBody(), _controller(), LAM0, [HUGE, 0, 0], duration=0.1),
    ],
)
def test_ints_beyond_the_float_range_raise_our_error(call):
    """10**400 gives a ManipQuatError everywhere (before: OverflowError from numpy)."""
    with pytest.raises(ManipQuatError):
        call()


def test_settling_time_of_a_subnormal_tolerance():
    """settling_time(tol=5e-324) is finite (before: OverflowError); far out the error decays
    like e^{−ζω_n t}, so t_s grows by ln(tol₁/tol₂)/(ζω_n) between two tiny tolerances."""
    from manipquat.paper.response import settling_time

    k, l = 4.0, 8.0
    zeta_wn = k / 4.0
    a, b = settling_time(k, l, tol=1e-300), settling_time(k, l, tol=5e-324)
    half_period = math.pi / math.sqrt(l / 2.0 - zeta_wn**2)
    assert b - a == pytest.approx(math.log(1e-300 / 5e-324) / zeta_wn, abs=half_period)


def test_models_validate_at_construction():
    """Fault(kind=array), SensorModel(seed=-1), a NaN or 10**400 gyro bias, and a study with a
    NaN gyro bias raise ConfigError when built (before: ValueError at run time, or silently 0)."""
    from manipquat.sim.sensors import Fault, SensorModel
    from manipquat.sim.study import StudySpec

    with pytest.raises(ConfigError, match="kind"):
        Fault(np.array(["dropout"]), 1.0, 0.1)
    with pytest.raises(ConfigError, match="seed"):
        SensorModel(seed=-1)
    for bias in (math.nan, HUGE, [0.0, math.nan, 0.0]):
        with pytest.raises(ConfigError, match="gyro_bias"):
            SensorModel(gyro_bias=bias)
    with pytest.raises(ConfigError, match="gyro_bias"):
        StudySpec(gyro_bias=math.nan)


def test_quaternion_norm_scales_before_squaring():
    """|(1e200, 1e200, 1e200, 1e200)| = 2e200, as math.hypot gives (before: inf); tiny values
    keep their precision too."""
    assert quat.norm([1e200] * 4) == pytest.approx(2e200, rel=1e-15)
    assert quat.norm([3e-200, 4e-200, 0, 0]) == pytest.approx(5e-200, rel=1e-15)
    q = np.random.default_rng(2).normal(size=(5, 4))
    assert np.allclose(quat.norm(q), [math.hypot(*r) for r in q], rtol=1e-15)


def test_wrist_inverse_warns_in_the_near_singular_band():
    """ddq_from_eps_body at |cos β| = 1e-9 returns its exact 1e8-size q̈ with a
    SingularityWarning, as the Manipulator path warns there (before: silent); away from the
    band there is no warning."""
    from manipquat.paper import wrist as W

    beta = math.acos(1e-9)
    with pytest.warns(SingularityWarning, match="cos β"):
        ddq = W.ddq_from_eps_body([0.1, beta, 0.2], [0.0, 0.0, 0.0], [1.0, 0.5, 0.0])
    assert abs(ddq[0]) > 1e8
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        W.ddq_from_eps_body([0.1, 0.3, 0.2], [0.0, 0.0, 0.0], [1.0, 0.5, 0.0])
