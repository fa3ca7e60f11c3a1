"""Gain study: chunked, local and on a real Dask cluster (worker processes), same numbers.

References: the batch engine itself (tested against simulate in test_batch.py),
and the local run of the same study.
"""

from __future__ import annotations

import importlib.util
import os
import signal

import numpy as np
import pytest

from manipquat.exceptions import ConfigError
from manipquat.sim.study import COLUMNS, StudySpec, main, run_chunk, run_study

SMALL = StudySpec(
    k=(3.0, 6.0),
    l=(6.0, 18.0),
    error_angles=(0.2, 1.0),
    seeds=(0, 1, 2),
    duration=3.0,
    dt=5e-3,
    turn_angle=0.8,
    turn_duration=1.0,
    gyro_bias=0.002,
    misalignment=0.001,
    chunk_size=2,
)


def test_chunks_cover_the_grid_once_and_do_not_depend_on_chunking():
    """Every case appears once, in case order; a case's numbers do not depend on chunk size."""
    a = run_study(SMALL)
    assert a.n_rows == SMALL.n_cases == 24
    assert a.columns["case"] == list(range(24))
    assert a.chunks == {c: 1 for c in range(SMALL.n_chunks)}
    b = run_study(StudySpec(**{**SMALL.to_dict(), "chunk_size": 7}))
    for c in COLUMNS:
        if c != "chunk":
            np.testing.assert_array_equal(a.columns[c], b.columns[c])


def test_study_metrics_are_physical():
    """Without sensor errors every case settles; faster gains settle sooner; overshoot >= 0."""
    sp = StudySpec(**{**SMALL.to_dict(), "gyro_bias": 0.0, "misalignment": 0.0, "duration": 8.0})
    r = run_study(sp)
    st = r.array("settling_time")
    assert (st > 0).all() and (st < sp.duration).all()
    assert (r.array("overshoot") >= 0).all()
    band = sp.settle_tol * np.maximum(r.array("error_angle"), sp.turn_angle)
    assert (r.array("final_error") <= band).all()
    grid = r.summary()  # rows k, columns l
    assert grid[1, 1] < grid[0, 0]  # k=6, l=18 settles before k=3, l=6
    assert (r.array("peak_error") >= np.array(r.columns["error_angle"]) - 1e-12).all()


def test_run_chunk_is_pure_and_checked():
    """A chunk is a function of (spec, id): the same twice; an out-of-range id raises."""
    assert run_chunk(SMALL.to_dict(), 3) == run_chunk(SMALL, 3)
    with pytest.raises(ConfigError):
        run_chunk(SMALL, SMALL.n_chunks)
    with pytest.raises(ConfigError):
        StudySpec(k=())


def test_outputs(tmp_path):
    """CSV round-trips at full precision; the plot is written; the CLI entry point runs."""
    r = run_study(SMALL)
    p = r.to_csv(tmp_path / "s.csv")
    data = np.genfromtxt(p, delimiter=",", names=True)
    np.testing.assert_array_equal(data["settling_time"], r.array("settling_time"))
    assert r.plot(tmp_path / "s.png").stat().st_size > 1000
    rc = main(
        ["--k", "3,6", "--l", "6", "--errors", "0.5", "--seeds", "0:2", "--duration", "1",
         "--dt", "0.005", "--out", str(tmp_path / "c.csv"), "--no-progress"]
    )  # fmt: skip
    assert rc == 0 and (tmp_path / "c.csv").exists()


def _dask_or_skip() -> None:
    have = importlib.util.find_spec("distributed") is not None
    if not have:
        if os.environ.get("CI"):
            pytest.fail("CI is set but dask[distributed] is not installed (optional extra 'dask')")
        pytest.skip("dask[distributed] not installed")


def test_dask_cluster_with_a_killed_worker_gives_the_local_table():
    """LocalCluster of 3 worker processes; one is SIGKILLed mid-study.

    The study still completes, every chunk's result is taken exactly once, and
    the table is identical (bit for bit) to the local run.
    """
    _dask_or_skip()
    from distributed import Client, LocalCluster

    # numpy backend and 2 s per chunk: each chunk takes long enough to be in flight
    spec = StudySpec(
        **{**SMALL.to_dict(), "duration": 2.0, "dt": 1e-3, "chunk_size": 2, "backend": "numpy"}
    )
    local = run_study(spec)
    killed: list[tuple[int, int]] = []
    with (
        LocalCluster(
            n_workers=3, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = client.run(os.getpid)

        def on_progress(done: int, total: int) -> None:
            if done == 2 and not killed:  # mid-study: kill a worker that holds a running chunk
                busy = [a for a, keys in client.processing().items() if keys]
                addr = busy[0] if busy else sorted(pids)[0]
                os.kill(pids[addr], signal.SIGKILL)
                killed.append((pids[addr], total - done))

        dist = run_study(spec, scheduler=client, progress=on_progress)
    assert killed and killed[0][1] > 2, "the worker was not killed mid-study"
    assert dist.chunks == {c: 1 for c in range(spec.n_chunks)}
    assert dist.columns["case"] == list(range(spec.n_cases))
    assert dist.same_numbers(local)
