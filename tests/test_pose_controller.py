"""PoseController: its kernels against the numpy reference, both backends, its closed loop.

The continuous loop integrates the controller's pure ``evaluate`` with the free body (DOP853,
1e-12) and compares the error with ``predicted_error``; the sampled loop checks the health
figure and the bookkeeping of ``update``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipquat import dualquat as dq
from manipquat import quaternion as Q
from manipquat.control.pose import PoseController
from manipquat.exceptions import (
    BadMeasurementError,
    ConfigError,
    InvalidGainError,
    InvalidQuaternionError,
    InvalidTimeError,
    ShapeError,
)
from manipquat.kernels import _jit
from manipquat.paper import pose as pp
from manipquat.programs.pose import PoseLine, PoseState
from pose_cases import (
    K_DQ,
    K_DUAL,
    L_DQ,
    L_DUAL,
    LAM0,
    OMEGA0,
    POS0,
    V0,
    free_body_loop,
    line,
)

BACKENDS = ["python"] + (["numba"] if _jit.HAVE_NUMBA else [])
CASES = {"split": {"k_rot": 4.0, "l_rot": 8.0, "k_pos": 7.0, "l_pos": 18.0},
         "dual": {"K": K_DUAL, "L": L_DUAL}, "dq": {"K": K_DQ, "L": L_DQ}}  # fmt: skip


class Wrapped:
    """The same program as a plain object (the controller evaluates it in Python)."""

    def __init__(self, program: PoseLine) -> None:
        self.program = program

    def at(self, t: float) -> PoseState:
        """The wrapped program's state."""
        return self.program.at(t)


def _controller(kind: str, frame: str, backend: str = "python", program: object = None,
                **kw: object) -> PoseController:  # fmt: skip
    return PoseController(line() if program is None else program, frame=frame, backend=backend,
                          **CASES[kind], **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("frame", ["body", "inertial"])
@pytest.mark.parametrize("kind", ["split", "dual", "dq"])
def test_kernel_law_equals_the_reference(kind: str, frame: str, backend: str) -> None:
    """Evaluate (the kernel) = paper.pose.general_law to 1e-12, native and Python programs."""
    ps = line().at(1.1)
    st = np.array([0.9, 0.05, -0.3, 0.2])
    for prog in (line(), Wrapped(line())):
        c = _controller(kind, frame, backend, prog)
        c.reset(0.0, LAM0, POS0, OMEGA0, V0)
        assert c.sign == 1
        cmd, rates = c.evaluate(1.1, st, LAM0, POS0, OMEGA0, V0)
        ref = pp.general_law(frame, ps, LAM0, POS0, OMEGA0, V0, st[:2], st[2:], c.gains)
        np.testing.assert_allclose(cmd, ref.cmd, atol=1e-12)
        np.testing.assert_allclose(rates, np.r_[ref.tensor_rate, ref.w0_rate], atol=1e-12)


@pytest.mark.parametrize("frame", ["body", "inertial"])
@pytest.mark.parametrize("kind", ["split", "dual", "dq"])
def test_continuous_loop_through_evaluate_follows_predicted_error(kind: str, frame: str) -> None:
    """The free body under the controller's pure law: |M − predicted_error| <= 1e-9."""
    c = _controller(kind, frame, BACKENDS[-1])
    c.reset(0.0, LAM0, POS0, OMEGA0, V0)
    ts, m = free_body_loop(c.evaluate, c.program, frame, LAM0, POS0, OMEGA0, V0, 2.5, n=11)
    assert np.abs(m - c.predicted_error(ts)).max() <= 1e-9
    np.testing.assert_allclose(c.predicted_error(0.0), c.initial_error()[0], atol=1e-15)


def _sampled_run(c: PoseController, dt: float, n: int, lam0: np.ndarray = LAM0) -> list[float]:
    """A sampled loop: the free body moves exactly (RK4 in 4 substeps) under each held command."""
    lp = dq.from_pose(lam0, POS0)
    w = np.r_[OMEGA0, V0]
    t, devs = 0.0, []
    for _ in range(n):
        cmd = c.update(t, lp[:4].copy(), dq._position(lp), w[:3].copy(), w[3:].copy(), dt)

        def f(y: np.ndarray, cmd: np.ndarray = cmd) -> np.ndarray:
            return np.r_[0.5 * dq._mul8(y[:8], dq._screw8(y[8:])), cmd]

        y, h = np.r_[lp, w], dt / 4
        for _ in range(4):
            k1 = f(y)
            k2 = f(y + 0.5 * h * k1)
            k3 = f(y + 0.5 * h * k2)
            k4 = f(y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        lp, w, t = dq._decompose(y[:8])[1], y[8:], t + dt
        devs.append(c.health.deviation)
    return devs


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_backends_agree_on_a_sampled_run(frame: str) -> None:
    """Update on the numba and the Python backend: the same commands and states to 1e-12."""
    if len(BACKENDS) < 2:
        pytest.skip("numba not available")
    runs = []
    for backend in BACKENDS:
        c = _controller("split", frame, backend)
        _sampled_run(c, 0.01, 30)
        runs.append(np.r_[c.S[:40]])
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-12, rtol=0)


def test_sampled_health_deviation_shrinks_with_the_step() -> None:
    """With a held command the loop is exact only as dt → 0: the deviation halves with dt."""
    worst = [max(_sampled_run(_controller("split", "body", BACKENDS[-1]), dt, round(0.4 / dt)))
             for dt in (0.02, 0.01)]  # fmt: skip
    assert 1e-5 < worst[1] < 0.1
    assert 1.7 < worst[0] / worst[1] < 2.3


def test_update_reports_error_position_error_and_states() -> None:
    """Error is M at the update; position_error is r − r°; the hold advances T, W0 as predicted.

    After one update the states are the closed form's T = |M|, W0 = N'/N at t = dt, to the
    order of the hold (the command is held: 2e-6 for dt = 0.01 s).
    """
    c = _controller("split", "inertial", BACKENDS[-1])
    c.update(0.0, LAM0, POS0, OMEGA0, V0, 0.01)
    m0, dm0 = c.initial_error()
    np.testing.assert_allclose(c.error, m0, atol=1e-15)
    np.testing.assert_allclose(c.position_error, Q.to_matrix(LAM0).T @ (POS0 - line().at(0).pos),
                               atol=1e-14)  # fmt: skip
    r = pp.response_for(c.gains, m0, dm0, [0.01], "right")
    T, W0 = pp.dual_tensor_and_w0_from_error(r.M[0], r.dM[0])
    np.testing.assert_allclose(np.r_[c.tensor, c.omega0], np.r_[T, W0], atol=1e-5)
    assert np.abs(W0).max() > 1e-3  # the states did move
    assert c.describe()["law"] == "biquaternion-inertial"


def test_program_sign_is_chosen_once() -> None:
    """A program given with −λ° is the same pose: the controller flips it and commands the same."""
    ps = line()
    neg = Wrapped(ps)
    neg.at = lambda t: ps.at(t).negated()  # type: ignore[method-assign]
    a, b = _controller("split", "body", program=ps), _controller("split", "body", program=neg)
    ca = a.update(0.0, LAM0, POS0, OMEGA0, V0, 0.01)
    cb = b.update(0.0, LAM0, POS0, OMEGA0, V0, 0.01)
    assert a.sign == -b.sign
    np.testing.assert_allclose(ca, cb, atol=1e-13)
    np.testing.assert_allclose(a.error, b.error, atol=1e-14)


def test_limits_scale_the_command_and_flag_it() -> None:
    """eps_limit and acc_limit bound each part; health.saturated and linear report it."""
    c = _controller("split", "body", eps_limit=0.1, acc_limit=0.05)
    cmd = c.update(0.0, LAM0, POS0, OMEGA0, V0, 0.01)
    assert np.linalg.norm(cmd[:3]) <= 0.1 and np.linalg.norm(cmd[3:]) <= 0.05
    h = c.health
    assert h.saturated and not h.linear and c.n_saturated == 1


def test_tolerant_mode_replaces_a_bad_sample_by_the_prediction() -> None:
    """on_bad_measurement='hold': a NaN position is replaced and counted; too many raise."""
    from manipquat.control.gate import MeasurementGate

    c = _controller("split", "body", on_bad_measurement="hold",
                    gate=MeasurementGate(max_consecutive=2))  # fmt: skip
    c.update(0.0, LAM0, POS0, OMEGA0, V0, 0.01)
    bad = np.array([np.nan, 0.0, 0.0])
    c.update(0.01, LAM0, bad, OMEGA0, V0, 0.01)
    assert c.health.rejected and c.n_rejected == 1 and not c.health.linear
    c.update(0.02, LAM0, bad, OMEGA0, V0, 0.01)
    with pytest.raises(BadMeasurementError):
        c.update(0.03, LAM0, bad, OMEGA0, V0, 0.01)


def test_recovery_reinitializes_the_states() -> None:
    """recover() restarts at T = 1, W0 = 0 with the current error; it is counted and flagged."""
    c = _controller("split", "body")
    c.update(0.0, LAM0, POS0, OMEGA0, V0, 0.01)
    st = c.recover(0.5, LAM0, POS0, OMEGA0, V0)
    np.testing.assert_array_equal(st, c.initial_states())
    assert c.n_recoveries == 1 and c.health.n_recoveries == 1
    assert c.needs_recovery([1.0, 0.0, -1e3, 0.0]) is not None
    assert c.needs_recovery([1.0, 0.0, 0.0, 0.0]) is None


def test_bad_arguments_raise_our_errors() -> None:
    """Gains, shapes, quaternions and times are checked; the state is left unchanged."""
    with pytest.raises(ConfigError):
        PoseController(line(), 4.0, 8.0, K=K_DUAL, L=L_DUAL)
    with pytest.raises(ConfigError):
        PoseController(line())
    with pytest.raises(InvalidGainError):
        PoseController(line(), 4.0, -8.0)
    with pytest.raises(ConfigError):
        PoseController(line(), 4.0, 8.0, frame="world")  # type: ignore[arg-type]
    c = _controller("split", "body")
    c.update(1.0, LAM0, POS0, OMEGA0, V0, 0.01)
    before = c.S.copy()
    with pytest.raises(ShapeError):
        c.update(1.01, LAM0, POS0[:2], OMEGA0, V0, 0.01)
    with pytest.raises(InvalidQuaternionError):
        c.update(1.01, np.zeros(4), POS0, OMEGA0, V0, 0.01)
    with pytest.raises(InvalidTimeError):
        c.update(0.5, LAM0, POS0, OMEGA0, V0, 0.01)
    with pytest.raises(InvalidTimeError):
        c.update(1.01, LAM0, POS0, OMEGA0, V0, 2.0)
    np.testing.assert_array_equal(c.S, before)
    assert math.isfinite(c.health.deviation)


def test_runaway_in_the_loop_is_recovered_at_the_next_update() -> None:
    """A plant that does not move: t falls below tensor_min, and the next update re-initializes.

    (Measured: t settles at 0.59 with this error, so tensor_min = 0.7 must trigger.)
    """
    c = _controller("split", "body", BACKENDS[-1], tensor_min=0.7)
    z = np.zeros(3)
    for i in range(3000):
        c.update(i * 1e-3, LAM0, POS0, z, z, 1e-3)
        if c.n_recoveries:
            break
    assert c.n_recoveries == 1 and c.events[0][1] == "recovery"
    np.testing.assert_allclose(c.error, c.initial_error()[0], atol=1e-15)
    assert c.tensor[0] > 0.99 and not c.health.linear


def _inputs(n: int) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Measurements (t, λ⁺, r, ω, v), n of them, near the start and a few per cent apart."""
    rng = np.random.default_rng(3)
    return [(0.01 * i, LAM0 + 0.01 * rng.normal(size=4), POS0 + 0.01 * rng.normal(size=3),
             OMEGA0 + 0.05 * rng.normal(size=3), V0 + 0.05 * rng.normal(size=3))
            for i in range(n)]  # fmt: skip


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("program", ["native", "wrapped"])
def test_a_copy_continues_on_its_own_state(backend: str, how: str, program: str) -> None:
    """A controller copied mid-run commands what the original does, bit for bit, and updating
    the copy leaves the original untouched (each has its own state for its kernels)."""
    import copy
    import pickle

    prog = line() if program == "native" else Wrapped(line())
    c = _controller("split", "body", backend, program=prog)
    seq = _inputs(12)
    for x in seq[:6]:
        c.update(*x, 0.01)
    d = copy.deepcopy(c) if how == "deepcopy" else pickle.loads(pickle.dumps(c))
    frozen = c.S.copy()
    mine = [d.update(*x, 0.01) for x in seq[6:]]
    np.testing.assert_array_equal(c.S, frozen)  # the copy wrote only its own state
    theirs = [c.update(*x, 0.01) for x in seq[6:]]
    np.testing.assert_array_equal(np.array(mine), np.array(theirs))
    np.testing.assert_array_equal(d.S, c.S)


@pytest.mark.parametrize("backend", BACKENDS)
def test_strided_measurements_give_the_same_command(backend: str) -> None:
    """Measurements as strided views (every other element of a larger array) command exactly
    what contiguous copies of them do."""
    a, b = _controller("dq", "inertial", backend), _controller("dq", "inertial", backend)
    for t, lam, pos, om, vel in _inputs(8):
        big = [np.repeat(x, 2) for x in (lam, pos, om, vel)]
        views = [x[::2] for x in big]
        assert not views[0].flags.c_contiguous
        np.testing.assert_array_equal(a.update(t, lam, pos, om, vel, 0.01),
                                      b.update(t, *views, 0.01))  # fmt: skip
    np.testing.assert_array_equal(a.S, b.S)


@pytest.mark.parametrize("backend", ["python", "numba"])
@pytest.mark.parametrize("kw", [{"acc_limit": 1e6}, {"on_bad_measurement": "hold"}])
def test_a_recovery_flags_only_its_own_update(backend, kw):
    """On the checked path (limits, hold mode) health.linear is True again on the clean updates
    after a recovery, as on the fast path (the flag used to stick after one recovery)."""
    from manipquat.programs.pose import PoseHold

    lam, pos, z = Q.from_rotvec([0.2, 0.1, 0.0]), np.array([0.3, 0.1, 0.2]), np.zeros(3)
    c = PoseController(PoseHold(), 4.0, 8.0, 6.0, 18.0, backend=backend, **kw)
    t = 0.0
    for _ in range(3):
        c.update(t, lam, pos, z, z, 1e-3)
        t += 1e-3
    c.recover(t, lam, pos, z, z)
    lin = []
    for _ in range(5):
        c.update(t, lam, pos, z, z, 1e-3)
        t += 1e-3
        lin.append(c.health.linear)
    assert lin == [True] * 5


def test_a_backwards_time_in_hold_mode_counts_no_rejection():
    """A call that raises for a time before the last update leaves the hold-mode screening
    untouched (no rejection counted), so repeated bad clocks cannot turn into a
    BadMeasurementError."""
    from manipquat.exceptions import InvalidTimeError
    from manipquat.programs.pose import PoseHold

    lam, pos, z = Q.from_rotvec([0.2, 0.1, 0.0]), np.array([0.3, 0.1, 0.2]), np.zeros(3)
    c = PoseController(PoseHold(), 4.0, 8.0, 6.0, 18.0, on_bad_measurement="hold")
    for i in range(3):
        c.update(0.01 * i, lam, pos, z, z, 1e-3)
    far = Q.mul(Q.from_rotvec([np.pi, 0.0, 0.0]), lam)  # an attitude jump the gate rejects
    for _ in range(5):
        with pytest.raises(InvalidTimeError):
            c.update(0.0, far, pos, z, z, 1e-3)
    assert c.n_rejected == 0 and c.consecutive_rejected == 0
