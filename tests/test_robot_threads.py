"""One Manipulator shared by threads: each thread's numbers are those it would compute alone.

Two threads run their own controller on one manipulator (the README's user loop), with the
interpreter switching threads every microsecond; their records (λ, ε, q̈) equal, bit for bit,
the same episodes run one after the other on a single thread. Without per-thread state one
thread's Pinocchio pass lands between the other's pass and its kernel read.
"""

from __future__ import annotations

import copy
import sys
import threading

import numpy as np
import pytest

import manipquat as mq
from manipquat.exceptions import ConfigError
from manipquat.kernels._jit import HAVE_NUMBA

BACKENDS = [
    pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")),
    "python",
]


def _episode(m, q0, axis, steps):
    """The user loop from rest at q0 (a new episode: sign reference and posture reset)."""
    m.reset_sign()
    m.capture_posture()
    q, dq, t, dt = np.array(q0, dtype=float), np.zeros(m.nq), 0.0, 1e-3
    prog = mq.PlaneEulerTurn.about_axis(axis, 1.2, 0.5, start=m.end_link(q, dq).lam)
    ctrl = mq.OrientationController(prog, 4.0, 8.0)
    rows = []
    for _ in range(steps):
        s = m.end_link(q, dq)
        eps = ctrl.update(t, s.lam, s.omega_body, dt)
        ddq = m.joint_accelerations(q, dq, eps)
        rows.append(np.concatenate([s.lam, eps, ddq, [m.last_singularity]]))
        q, dq, t = q + dq * dt + 0.5 * ddq * dt**2, dq + ddq * dt, t + dt
    return np.array(rows), m.posture


@pytest.fixture
def fast_switching():
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    yield
    sys.setswitchinterval(old)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_two_threads_on_one_manipulator_match_single_thread_runs(robot, backend, fast_switching):
    """UR5 (6 joints) and Panda (7: each thread holds its own start posture): two threads,
    two controllers, two start configurations on one Manipulator; each record equals the
    single-thread run bit for bit."""
    m = mq.Manipulator.from_example_robot_data(robot, backend=backend)
    steps = 400 if backend == "numba" else 150
    starts = ((m.reference_q + 0.2, [1.0, 0.0, 0.0]), (m.reference_q - 0.25, [0.0, 1.0, 1.0]))
    alone = [_episode(m, q0, ax, steps) for q0, ax in starts]
    got: list = [None, None]

    def work(i):
        got[i] = _episode(m, *starts[i], steps)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for i in range(2):
        np.testing.assert_array_equal(got[i][0], alone[i][0])
        np.testing.assert_array_equal(got[i][1], alone[i][1])  # its own start posture


def test_settings_reach_every_thread_and_fused_loops_stay_on_the_owner():
    """A setting changed after another thread started reaches that thread's copy; the fused
    loop refuses another thread with our error; a deep copy belongs to the copying thread."""
    m = mq.Manipulator.from_example_robot_data("panda")
    q, dq, e = m.reference_q + 0.1, np.full(7, 0.2), np.array([0.3, -0.2, 0.1])
    out: dict = {}
    go, done = threading.Event(), threading.Event()

    def other():
        m.joint_accelerations(q, dq, e)  # this thread's copy exists from here on
        done.set()
        go.wait(5)
        out["ddq"] = m.joint_accelerations(q, dq, e)
        try:
            mq.simulate(m, mq.OrientationController(mq.ConstantOrientation(), 4.0, 8.0), q,
                        duration=0.01, mode="sampled", engine="fast")  # fmt: skip
        except ConfigError as exc:
            out["error"] = str(exc)
        mine = copy.deepcopy(m)
        out["copy"] = mine.end_link(q, dq).lam

    th = threading.Thread(target=other)
    th.start()
    done.wait(5)
    m.posture_kp, m.damping = 3.0, 0.2
    m.capture_posture(q)  # this thread's episode: the other thread keeps its own posture
    go.set()
    th.join()
    np.testing.assert_array_equal(out["ddq"], m.joint_accelerations(q, dq, e))
    assert "thread" in out["error"] and "copy.deepcopy" in out["error"]
    np.testing.assert_array_equal(out["copy"], m.end_link(q, dq).lam)


def test_a_posture_set_on_the_owner_holds_in_every_thread():
    """A fixed posture set after a worker thread made its copy reaches the copy's mode too:
    the worker's capture_posture() no longer re-takes the posture from q, so owner and worker
    compute the same q̈ (before: the worker held q1 as its posture)."""
    import queue

    m = mq.Manipulator.from_example_robot_data("panda")
    q0 = np.asarray(m.reference_q, float)
    dq, eps = np.zeros(m.nq), np.zeros(3)
    jobs: queue.Queue = queue.Queue()
    done: queue.Queue = queue.Queue()

    def worker():
        while (f := jobs.get()) is not None:
            done.put(f())

    th = threading.Thread(target=worker)
    th.start()

    def call(f):
        jobs.put(f)
        return done.get()

    try:
        call(lambda: m.joint_accelerations(q0, dq, eps))  # the worker's copy, mode "start"
        m.posture = q0  # the owner fixes the posture
        call(lambda: m.capture_posture())  # a new episode on the worker
        q1 = q0 + 0.4
        own = m.joint_accelerations(q1, dq, eps)
        theirs = call(lambda: m.joint_accelerations(q1, dq, eps).copy())
        assert call(lambda: m.posture_mode) == "fixed"
        np.testing.assert_array_equal(theirs, own)
    finally:
        jobs.put(None)
        th.join()
