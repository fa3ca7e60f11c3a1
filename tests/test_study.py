"""Gain study: chunked, local and on a real Dask cluster (worker processes), same numbers.

References: the batch engine itself (tested against simulate in test_batch.py),
and the local run of the same study.
"""

from __future__ import annotations

import hashlib
import http.server
import importlib.util
import json
import os
import signal
import socket
import socketserver
import threading
import time

import numpy as np
import pytest

from manipquat.cli.study import main
from manipquat.exceptions import ConfigError
from manipquat.sim.study import (
    COLUMNS,
    StudySpec,
    parse_scheduler_address,
    probe_scheduler,
    run_chunk,
    run_study,
)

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


@pytest.mark.parametrize(
    "field", ["k", "l", "gyro_bias", "misalignment", "duration", "dt", "turn_duration"]
)
def test_spec_refuses_nan(field):
    """NaN is not silently taken as 0 (or as a valid gain): every numeric field refuses it."""
    value = (float("nan"),) if field in ("k", "l") else float("nan")
    with pytest.raises(ConfigError, match=field):
        StudySpec(**{field: value})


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


# ---------------------------------------------------------------------------
# A scheduler address that is wrong, answered by sockets the tests open themselves
# ---------------------------------------------------------------------------

QUICK = 0.5  # [s] the connect timeout of these tests


@pytest.fixture
def refused_port():
    """A local port nobody listens on (bound, then closed)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def silent_port():
    """A listening socket that accepts (the kernel's backlog) and never sends a byte."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    yield s.getsockname()[1]
    s.close()


@pytest.fixture
def http_port():
    """A tiny HTTP server: it waits for a request, as HTTP servers do."""

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    srv = socketserver.TCPServer(("127.0.0.1", 0), Quiet)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield srv.server_address[1]
    srv.shutdown()
    srv.server_close()


@pytest.fixture
def banner_port():
    """A service that greets every connection with text (an HTTP-like status line)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    stop = threading.Event()

    def serve():
        s.settimeout(0.1)
        while not stop.is_set():
            try:
                c, _ = s.accept()
            except OSError:
                continue
            c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
            c.close()

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    yield s.getsockname()[1]
    stop.set()
    t.join()
    s.close()


@pytest.mark.parametrize(
    ("port_fixture", "needle"),
    [
        ("refused_port", "refused"),
        ("silent_port", "sent no Dask greeting within 0.5 s"),
        ("http_port", "sent no Dask greeting within 0.5 s"),
        ("banner_port", "does not speak Dask's protocol"),
    ],
)
def test_a_wrong_scheduler_fails_quickly_with_a_clear_error(port_fixture, needle, request):
    """Refused port, silent service, HTTP server, text banner: a ConfigError naming the
    address within about the connect timeout (dask's client alone hangs for minutes, or reads
    text as a frame length and tries to allocate exabytes).
    """
    port = request.getfixturevalue(port_fixture)
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match=f"no Dask scheduler at tcp://127.0.0.1:{port}") as e:
        run_study(SMALL, scheduler=f"tcp://127.0.0.1:{port}", connect_timeout=QUICK)
    assert needle in str(e.value)
    assert time.monotonic() - t0 < 5 * QUICK + 1.0


@pytest.mark.parametrize(
    ("address", "needle"),
    [
        ("tcp://127.0.0.1", "expected tcp://HOST:PORT"),
        ("tcp://127.0.0.1:99999", "port 1-65535"),
        ("127.0.0.1:abc", "expected tcp://HOST:PORT"),
        ("udp://127.0.0.1:8786", "protocol 'udp'"),
        ("tls://127.0.0.1:8786", "needs certificates"),
        ("tcp://:8786", "expected tcp://HOST:PORT"),
    ],
)
def test_a_malformed_address_is_refused_before_connecting(address, needle):
    """A malformed address or a tls:// one: a clear ConfigError, no connection tried."""
    with pytest.raises(ConfigError, match="scheduler") as e:
        parse_scheduler_address(address)
    assert needle in str(e.value)


def test_the_study_command_reports_a_wrong_scheduler_on_one_line(refused_port, capsys, tmp_path):
    """The study command with --scheduler tcp://127.0.0.1:PORT (refused): one line, status 2."""
    from manipquat.cli import main as cli_main

    t0 = time.monotonic()
    rc = cli_main(["study", "--k", "4", "--l", "8", "--errors", "0.5", "--seeds", "0",
                   "--scheduler", f"tcp://127.0.0.1:{refused_port}", "--connect-timeout",
                   str(QUICK), "--no-progress", "--out", str(tmp_path / "s.csv")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith("manipquat study: error: no Dask scheduler at tcp://127.0.0.1:")
    assert time.monotonic() - t0 < 5.0
    assert list(tmp_path.iterdir()) == []


def test_probe_accepts_a_real_scheduler_greeting():
    """A service that sends what a Dask scheduler sends first (an 8-byte little-endian length
    of a small message) passes the probe.
    """
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)

    def greet():
        c, _ = s.accept()
        c.sendall((300).to_bytes(8, "little") + b"x" * 300)
        c.close()

    threading.Thread(target=greet, daemon=True).start()
    port = s.getsockname()[1]
    try:
        assert probe_scheduler(f"127.0.0.1:{port}", QUICK) == f"tcp://127.0.0.1:{port}"
    finally:
        s.close()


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


def test_a_chunk_lost_with_its_workers_is_a_config_error_and_keys_come_from_the_content():
    """With dask's allowed-failures = 0, SIGKILLing the worker that runs a chunk makes dask
    give up on it (KilledWorker): run_study raises the ConfigError its docstring promises.
    The keys the scheduler sees are the study's content hash (the same in every client, so
    two clients of one scheduler cannot collide on id()), not ids of Python objects.
    """
    _dask_or_skip()
    import dask
    from distributed import Client, LocalCluster

    spec = StudySpec(
        **{**SMALL.to_dict(), "duration": 2.0, "dt": 1e-3, "chunk_size": 2, "backend": "numpy"}
    )
    digest = hashlib.sha256(json.dumps(spec.to_dict(), sort_keys=True).encode()).hexdigest()[:20]
    seen: list[str] = []
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        LocalCluster(
            n_workers=1, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = client.run(os.getpid)

        def kill_a_busy_worker() -> None:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                busy = {a: keys for a, keys in client.processing().items() if keys}
                if busy:
                    seen.extend(str(k) for keys in busy.values() for k in keys)
                    os.kill(pids[next(iter(busy))], signal.SIGKILL)
                    return
                time.sleep(0.05)

        killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
        killer.start()
        with pytest.raises(ConfigError, match="lost with every worker that ran it"):
            run_study(spec, scheduler=client)
        killer.join()
    assert seen and all(k.startswith(f"manipquat-chunk-{digest}-") for k in seen), seen
