"""PoseController reliability: the clock, runaway commands, t growth, out-of-range measurements.

The same guards as the orientation controller's (``tests/test_reliability.py``), with the same
names: ``max_time_gap``, ``eps_runaway`` (and ``acc_runaway`` for the linear part),
``tensor_max`` on the real part of the dual tensor T, and bounds on the measured |v| and |r|.
Each test shows a behaviour that failed before the guard (docs/robustness.md, section 6): the
"before" is measured here too, with the guard switched off (``math.inf``) where it has a switch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipquat import quaternion as Q
from manipquat.control.pose import PoseController
from manipquat.control.pose_checks import POS_MAX, V_MAX
from manipquat.exceptions import ConfigError, InvalidTimeError, InvalidValueError
from manipquat.kernels import _jit
from manipquat.kernels.layout import BAD_INPUT
from manipquat.programs.pose import PoseHold, PoseLine, PoseState

BACKENDS = ["python"] + (["numba"] if _jit.HAVE_NUMBA else [])
GAINS = (4.0, 8.0, 6.0, 18.0)
LAM = Q.from_rotvec([0.2, 0.1, 0.0])
POS = np.array([0.3, 0.1, 0.2])
Z = np.zeros(3)
H = 1e-3


class Wrapped:
    """A PoseHold as a plain object: the controller evaluates it in Python, not in the kernel."""

    def __init__(self) -> None:
        self.program = PoseHold()

    def at(self, t: float) -> PoseState:
        """The wrapped program's state."""
        return self.program.at(t)


def _ctrl(backend: str = "python", program: str = "native", **kw: object) -> PoseController:
    prog = PoseHold() if program == "native" else Wrapped()
    return PoseController(prog, *GAINS, backend=backend, **kw)  # type: ignore[arg-type]


def _started(n: int = 10, **kw: object) -> PoseController:
    """A controller with updates at t = 0 … (n − 1) ms."""
    c = _ctrl(**kw)  # type: ignore[arg-type]
    for i in range(n):
        c.update(i * H, LAM, POS, Z, Z, H)
    return c


# --------------------------------------------------------------------------- the clock


@pytest.mark.parametrize("mode", ["raise", "hold"])
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("program", ["native", "wrapped"])
@pytest.mark.parametrize("glitch", [1000.0, 1e300])
def test_a_clock_glitch_is_rejected_and_not_kept(mode, backend, program, glitch):
    """update(t = 1000 or 1e300) raises InvalidTimeError naming max_time_gap, the state as it
    was, and the next normal sample commands what a run without the glitch does (before: the
    glitch was accepted and every later sample raised "before the last update")."""
    c = _started(2, on_bad_measurement=mode, backend=backend, program=program)
    clean = _started(2, on_bad_measurement=mode, backend=backend, program=program)
    S = c.S.copy()
    with pytest.raises(InvalidTimeError, match="max_time_gap"):
        c.update(glitch, LAM, POS, Z, Z, H)
    assert np.array_equal(c.S, S)
    np.testing.assert_array_equal(c.update(2 * H, LAM, POS, Z, Z, H),
                                  clean.update(2 * H, LAM, POS, Z, Z, H))  # fmt: skip
    np.testing.assert_array_equal(c.S, clean.S)


def test_max_time_gap_bounds_the_clock_step():
    """A step up to max_time_gap is taken, a larger one is not; inf disables the bound; the first
    update after a reset may come at any time; the bound is validated."""
    c = _started(1, max_time_gap=0.5)
    c.update(0.5, LAM, POS, Z, Z, H)
    with pytest.raises(InvalidTimeError):
        c.update(1.0 + 1e-6, LAM, POS, Z, Z, H)
    _started(1, max_time_gap=math.inf).update(1e6, LAM, POS, Z, Z, H)
    late = _ctrl(max_time_gap=0.5)
    late.reset(0.0, LAM, POS, Z, Z)
    late.update(100.0, LAM, POS, Z, Z, H)
    assert late.max_time_gap == 0.5
    for bad in (0.0, -1.0, float("nan"), "1", True):
        with pytest.raises(ConfigError, match="max_time_gap"):
            _ctrl(max_time_gap=bad)


@pytest.mark.parametrize("mode", ["raise", "hold"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_real_pause_reacquires_the_clock_after_three_agreeing_samples(mode, backend):
    """After a 3 s pause the samples at 3.000 and 3.001 s are rejected with the state kept; the
    third re-initializes there, as one recovery, with the command of a controller started at
    3.002 s (to 1e-12), and the run goes on from there."""
    c = _started(on_bad_measurement=mode, backend=backend)
    S = c.S.copy()
    for t in (3.0, 3.001):
        with pytest.raises(InvalidTimeError, match="max_time_gap"):
            c.update(t, LAM, POS, Z, Z, H)
        assert np.array_equal(c.S, S)
    cmd = c.update(3.002, LAM, POS, Z, Z, H)
    assert c.n_recoveries == 1 and c.health.n_recoveries == 1 and "clock" in c.events[-1][2]
    fresh = _ctrl(on_bad_measurement=mode, backend=backend)
    np.testing.assert_allclose(cmd, fresh.update(3.002, LAM, POS, Z, Z, H), rtol=0, atol=1e-12)
    for i in range(3, 8):
        c.update(3.0 + i * H, LAM, POS, Z, Z, H)
    assert c.n_recoveries == 1 and c.health.linear


def test_without_recovery_the_clock_is_never_reacquired():
    """recovery="off": the controller never re-initializes itself, so every sample after a
    pause raises (naming reset), the state as it was; reset() starts it on the new clock."""
    c = _started(recovery="off")
    S = c.S.copy()
    for i in range(5):
        with pytest.raises(InvalidTimeError, match="reset"):
            c.update(3.0 + i * H, LAM, POS, Z, Z, H)
    assert np.array_equal(c.S, S) and c.n_recoveries == 0
    c.reset(3.005, LAM, POS, Z, Z)
    c.update(3.005, LAM, POS, Z, Z, H)


def test_far_samples_that_do_not_agree_stay_glitches():
    """Far samples re-acquire only as an unbroken run: glitches split by normal samples, or
    further apart than max_time_gap, are each rejected and the normal run is unchanged."""
    c, clean = _started(), _started()
    for k, glitch in enumerate((1000.0, 1000.001, 1000.002)):
        with pytest.raises(InvalidTimeError):
            c.update(glitch, LAM, POS, Z, Z, H)
        t = 0.01 + k * H
        np.testing.assert_array_equal(c.update(t, LAM, POS, Z, Z, H),
                                      clean.update(t, LAM, POS, Z, Z, H))  # fmt: skip
    for glitch in (100.0, 200.0, 300.0, 300.0):
        with pytest.raises(InvalidTimeError):
            c.update(glitch, LAM, POS, Z, Z, H)
    assert c.n_recoveries == 0


def test_invalid_far_samples_do_not_reacquire_in_hold_mode():
    """Tolerant mode: a far sample with a NaN velocity breaks the run (two good far samples, a
    bad one, two good ones: all rejected); the third good one in a row re-acquires."""
    c = _started(on_bad_measurement="hold")
    nan = np.array([np.nan, 0.0, 0.0])
    for t, vel in ((3.0, Z), (3.001, Z), (3.002, nan), (3.003, Z), (3.004, Z)):
        with pytest.raises(InvalidTimeError):
            c.update(t, LAM, POS, Z, vel, H)
    c.update(3.005, LAM, POS, Z, Z, H)
    assert c.n_recoveries == 1 and c.n_rejected == 0


# ---------------------------------------------------------------------- runaway commands


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_tiny_tensor_gives_no_astronomic_command(backend):
    """set_states(t = 1e-8) then update: the law asks for |ε| = 8.9e7 rad/s² (returned before,
    as with eps_runaway = inf here); recovery="off" raises InvalidValueError naming eps_runaway,
    the state untouched; recovery="reset" recovers and commands within both bounds."""
    tiny = [1e-8, 0.0, 0.0, 0.0]
    before = _started(1, backend=backend, eps_runaway=math.inf, acc_runaway=math.inf)
    before.set_states(H, tiny, LAM)
    assert np.linalg.norm(before.update(H, LAM, POS, Z, Z, H)[:3]) > 1e7
    off = _started(1, backend=backend, recovery="off")
    off.set_states(H, tiny, LAM)
    S = off.S.copy()
    with pytest.raises(InvalidValueError, match="eps_runaway"):
        off.update(H, LAM, POS, Z, Z, H)
    assert np.array_equal(off.S, S)
    on = _started(1, backend=backend)
    on.set_states(H, tiny, LAM)
    cmd = on.update(H, LAM, POS, Z, Z, H)
    assert on.n_recoveries == 1 and "eps_runaway" in on.events[-1][2]
    assert np.linalg.norm(cmd[:3]) <= on.eps_runaway and np.linalg.norm(cmd[3:]) <= 1e5


@pytest.mark.parametrize("backend", BACKENDS)
def test_acc_runaway_bounds_the_linear_part(backend):
    """A linear command above acc_runaway (here half of what a 0.33 m error asks for at once) is
    no command: "off" raises naming acc_runaway, the controller left as it was; "reset"
    re-initializes, and what the measurements themselves still ask for is scaled to the bound,
    its direction kept, and flagged saturated."""
    free = _ctrl(backend, acc_runaway=math.inf).update(0.0, LAM, POS, Z, Z, H)
    bound = 0.5 * float(np.linalg.norm(free[3:]))
    off = _ctrl(backend, recovery="off", acc_runaway=bound)
    with pytest.raises(InvalidValueError, match="acc_runaway"):
        off.update(0.0, LAM, POS, Z, Z, H)
    assert not off.initialized
    on = _ctrl(backend, acc_runaway=bound)
    cmd = on.update(0.0, LAM, POS, Z, Z, H)
    assert np.linalg.norm(cmd[3:]) <= bound and on.acc_runaway == bound
    np.testing.assert_allclose(cmd[3:] / np.linalg.norm(cmd[3:]),
                               free[3:] / np.linalg.norm(free[3:]), atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(cmd[:3], free[:3], atol=1e-12)  # the rotation part is a command
    assert on.health.saturated and on.n_saturated == 1 and on.n_recoveries == 1


def test_a_runaway_without_recovery_never_returns_a_command_no_arm_follows():
    """A tool that does not move while the program turns it through 180°: ω0 runs to −∞. With
    recovery="off" every command returned before the error is at most eps_runaway and
    acc_runaway (measured: 4.4e3 rad/s², 5.7e3 m/s²), then InvalidValueError; with the guards
    off the loop returned |ε| up to 2.9e14 rad/s² first (and raised only when non-finite)."""
    prog = PoseLine(Q.from_rotvec([0.0, 0.0, 2.0]), (0.0, 0.0, 0.0),
                    Q.from_rotvec([0.0, 0.0, 4.5]), (0.3, 0.0, 0.0), 2.0)  # fmt: skip
    lam, pos = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
    tops = []
    for kw in ({}, {"eps_runaway": math.inf, "acc_runaway": math.inf}):
        c = PoseController(prog, *GAINS, recovery="off", **kw)  # type: ignore[arg-type]
        top = np.zeros(2)
        with pytest.raises(InvalidValueError):
            for i in range(4000):
                cmd = c.update(i * H, lam, pos, Z, Z, H)
                top = np.maximum(top, [np.linalg.norm(cmd[:3]), np.linalg.norm(cmd[3:])])
        tops.append(top)
    assert tops[0][0] <= 1e5 and tops[0][1] <= 1e5
    assert tops[1][0] > 1e10  # what the guard prevents


def test_runaway_bounds_are_validated():
    """eps_runaway and acc_runaway must be numbers > 0 (inf disables), tensor_max > 1."""
    for name, bad in (("eps_runaway", 0.0), ("acc_runaway", -1.0), ("acc_runaway", "1e5"),
                      ("tensor_max", 1.0), ("tensor_max", float("nan"))):  # fmt: skip
        with pytest.raises(ConfigError, match=name):
            _ctrl(**{name: bad})
    c = _ctrl(eps_runaway=math.inf, acc_runaway=math.inf, tensor_max=math.inf)
    assert c.eps_runaway == c.acc_runaway == c.tensor_max == math.inf


# --------------------------------------------------------------- growth of t under noise


@pytest.mark.parametrize("backend", BACKENDS)
def test_tensor_growth_under_rate_noise_is_bounded_by_tensor_max(backend):
    """A tool held at a pose near the program, its rate measured with noise σ = 3 rad/s (mean
    |δω|² = 27 > 2 l_rot = 16): the real part t of T grows without bound as |λ| does in the
    orientation law (measured: 443 in 6 s with tensor_max = inf). Now t stays at most
    tensor_max, each time it reaches it the controller recovers, and needs_recovery says so
    to a continuous-time simulator."""
    tops = []
    for tm in (10.0, math.inf):
        c = _ctrl(backend, tensor_max=tm)
        rng = np.random.default_rng(1)
        top = 0.0
        for i in range(1500):
            c.update(i * 4e-3, LAM, POS, 3.0 * rng.normal(size=3), Z, 4e-3)
            top = max(top, float(c.tensor[0]))
        tops.append((top, c.n_recoveries, list(c.events)))
    (top, n, events), (top_off, n_off, _) = tops
    assert top <= 1.01 * 10.0 and n >= 2 and all("t = 10" in e[2] for e in events)
    assert top_off > 100.0 and n_off == 0
    c = _ctrl(backend)
    c.reset(0.0, LAM, POS, Z, Z)
    assert c.needs_recovery([10.5, 0.0, 0.1, 0.0]) is not None
    assert c.needs_recovery([9.5, 0.0, 0.1, 0.0]) is None


# -------------------------------------------------------------- out-of-range measurements


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("which", ["v_body", "pos", "omega_body"])
@pytest.mark.parametrize("value", [1e300, 1e20])
def test_out_of_range_rates_and_positions_raise_our_error(backend, which, value):
    """|v| = 1e20 or 1e300 m/s, |r| = 1e20 or 1e300 m (before: accepted, commands of 1e300 and
    the dual tensor at 1e293) and |ω| beyond OMEGA_MAX raise InvalidValueError naming the value
    and its range, the state untouched; the next good sample runs on as if nothing happened."""
    c, clean = _started(2, backend=backend), _started(2, backend=backend)
    args = {"pos": POS, "omega_body": Z, "v_body": Z}
    args[which] = np.array([value, 0.0, 0.0])
    S = c.S.copy()
    with pytest.raises(InvalidValueError, match=which):
        c.update(2 * H, LAM, args["pos"], args["omega_body"], args["v_body"], H)
    assert np.array_equal(c.S, S)
    np.testing.assert_array_equal(c.update(2 * H, LAM, POS, Z, Z, H),
                                  clean.update(2 * H, LAM, POS, Z, Z, H))  # fmt: skip


def test_the_bounds_admit_what_an_arm_does():
    """|v| = V_MAX and |r| = POS_MAX themselves are taken (the bounds are inclusive)."""
    c = _started(1)
    c.update(H, LAM, np.array([0.0, POS_MAX, 0.0]), Z, np.array([0.0, 0.0, V_MAX]), H)
    assert np.isfinite(c.S[:40]).all()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("which", ["v_body", "pos"])
def test_tolerant_mode_holds_an_out_of_range_sample_as_a_dropout(backend, which):
    """on_bad_measurement="hold": |v| or |r| = 1e300 is held on the prediction like a NaN
    sample (the same command and state as a dropout), counted; the first sample, with no
    prediction yet, raises InvalidValueError naming it."""
    a = _started(2, backend=backend, on_bad_measurement="hold")
    b = _started(2, backend=backend, on_bad_measurement="hold")
    huge, nan = {"pos": POS, "v_body": Z}, {"pos": POS, "v_body": Z}
    huge[which], nan[which] = np.array([1e300, 0.0, 0.0]), np.array([np.nan, 0.0, 0.0])
    np.testing.assert_array_equal(a.update(2 * H, LAM, huge["pos"], Z, huge["v_body"], H),
                                  b.update(2 * H, LAM, nan["pos"], Z, nan["v_body"], H))  # fmt: skip
    np.testing.assert_array_equal(a.S, b.S)
    assert a.health.rejected and a.n_rejected == 1
    first = _ctrl(backend, on_bad_measurement="hold")
    with pytest.raises(InvalidValueError, match=which):
        first.update(0.0, LAM, huge["pos"], Z, huge["v_body"], H)
    assert not first.initialized


# -------------------------------------------------------------- the kernel's own refusal


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_kernel_refuses_what_the_checked_path_explains(backend):
    """pose_update_packed itself returns BAD_INPUT and leaves the packed arrays untouched for a
    far clock step, |v| and |r| out of range and a runaway law output (out holds the refused
    command), so that the fused step and update() hand these calls to the checked path."""
    c = _started(2, backend=backend)
    kern = c._kernel_packed
    far = np.array([1e300, 0.0, 0.0])
    for t, pos, vel in ((1000.0, POS, Z), (2 * H, POS, far), (2 * H, far, Z)):
        C, out = c._C.copy(), np.zeros(6)
        assert kern(t, H, LAM, pos, Z, vel, c._C, out) == BAD_INPUT
        assert np.array_equal(c._C, C)
    c.set_states(H, [1e-8, 0.0, 0.0, 0.0], LAM)
    C, out = c._C.copy(), np.zeros(6)
    assert kern(2 * H, H, LAM, POS, Z, Z, c._C, out) == BAD_INPUT
    assert np.array_equal(c._C, C) and np.linalg.norm(out[:3]) > c.eps_runaway


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_fused_step_rejects_a_glitch_as_the_three_calls_do(backend):
    """FastLoop(UR5, pose controller): a clock glitch raises the update's InvalidTimeError with
    the controller untouched (before: the fused kernel took it), and the fused loop then runs
    on bit for bit with a twin that never saw it."""
    from manipquat import Manipulator
    from manipquat.sim.fast import FastLoop

    q, dq = np.array([0.1, -1.1, 1.6, -1.5, -1.3, 0.4]), np.zeros(6)
    loops = []
    for _ in range(2):
        m = Manipulator.from_example_robot_data("ur5")
        s = m.end_link(q, dq)
        goal = Q.mul(Q.from_rotvec([0.0, 0.0, 0.4]), s.lam)
        c = PoseController(PoseLine(s.lam, s.pos, goal, s.pos + [0.05, 0.0, 0.0], 1.0),
                           8.0, 16.0, 10.0, 25.0)  # fmt: skip
        loops.append((FastLoop(m, c, backend), c))
    (la, ca), (lb, cb) = loops
    for i in range(3):
        np.testing.assert_array_equal(la.step(i * H, q, dq, H), lb.step(i * H, q, dq, H))
    S = ca.S.copy()
    with pytest.raises(InvalidTimeError, match="max_time_gap"):
        la.step(1000.0, q, dq, H)
    assert np.array_equal(ca.S, S)
    np.testing.assert_array_equal(la.step(3 * H, q, dq, H), lb.step(3 * H, q, dq, H))
    np.testing.assert_array_equal(ca.S, cb.S)


# --------------------------------------------------------------------------- the gate


@pytest.mark.parametrize("offset", ["position", "attitude"])
def test_the_pose_gate_reacquires_a_measurement_that_moved_for_good(offset):
    """Tolerant mode: from t = 10 ms the sensor reads 5 cm (or 90°) away and stays there. Before,
    each sample was held on the prediction until max_consecutive, then BadMeasurementError;
    now the reacquire_after-th agreeing sample re-initializes on it (one recovery, an event
    "reacquired") and the loop goes on with the new measurement. A lone spike is still held,
    and with recovery="off" the gate raises instead of re-initializing."""
    from manipquat.control.gate import MeasurementGate
    from manipquat.exceptions import BadMeasurementError

    gate = MeasurementGate(max_consecutive=20, reacquire_after=5)
    lam_off = Q.mul(Q.from_axis_angle([0.0, 0.0, 1.0], math.pi / 2), LAM)
    pos_off = POS + [0.05, 0.0, 0.0]
    moved = (LAM, pos_off) if offset == "position" else (lam_off, POS)

    def run(n_moved, **kw):
        kw.setdefault("gate", gate)
        c = _started(10, on_bad_measurement="hold", max_position_jump=0.01, **kw)
        for i in range(10, 10 + n_moved):
            c.update(i * H, *moved, Z, Z, H)
        return c

    c = run(4)
    assert c.n_recoveries == 0 and c.consecutive_rejected == 4  # held so far
    c = run(5)
    assert c.n_recoveries == 1 and c.consecutive_rejected == 0
    assert any(e[1] == "reacquired" for e in c.events)
    c.update(15 * H, *moved, Z, Z, H)  # the new measurement is now the accepted one
    assert c.consecutive_rejected == 0 and c.S[15] == 0.0  # lay.REJECTED
    with pytest.raises(BadMeasurementError):  # never re-acquired: the limit of the gate
        run(25, gate=MeasurementGate(max_consecutive=20, reacquire_after=None))
    spike = _started(10, on_bad_measurement="hold", gate=gate, max_position_jump=0.01)
    for i in range(10, 30):  # a spike every other sample: never five agreeing in a row
        spike.update(i * H, *(moved if i % 2 else (LAM, POS)), Z, Z, H)
    assert spike.n_recoveries == 0
    with pytest.raises(BadMeasurementError, match="recovery='off'"):
        run(5, recovery="off")


def test_an_invalid_sample_does_not_count_towards_reacquiring():
    """A sample that jumped in attitude but has a NaN or huge velocity or position is held as
    invalid, not counted: the run goes on past it (before: it counted, re-acquired on it, and
    the call raised "v_body: expected finite values" with the counters already changed)."""
    from manipquat.control.gate import MeasurementGate

    gate = MeasurementGate(max_consecutive=20, reacquire_after=3)
    lam_off = Q.mul(Q.from_axis_angle([0.0, 0.0, 1.0], math.pi / 2), LAM)
    for bad in ({"vel": np.full(3, np.nan)}, {"vel": np.array([1e5, 0.0, 0.0])},
                {"pos": np.array([1e7, 0.0, 0.0])}):  # fmt: skip
        c = _started(10, on_bad_measurement="hold", gate=gate)
        for i in range(10, 12):
            c.update(i * H, lam_off, POS, Z, Z, H)
        c.update(12 * H, lam_off, bad.get("pos", POS), Z, bad.get("vel", Z), H)  # held
        assert c.n_recoveries == 0 and c.consecutive_rejected == 3
        c.update(13 * H, lam_off, POS, Z, Z, H)  # the third valid one: re-acquired
        assert c.n_recoveries == 1 and c.consecutive_rejected == 0


def test_the_sample_that_raises_is_not_counted_as_held():
    """The (max_consecutive + 1)-th rejected sample raises BadMeasurementError and, as in the
    orientation controller, is not counted as a held one (before: 5 rejections counted and
    logged for a limit of 4, the raising one among them)."""
    from manipquat.control.gate import MeasurementGate
    from manipquat.exceptions import BadMeasurementError

    c = _started(10, on_bad_measurement="hold", gate=MeasurementGate(max_consecutive=4,
                                                                      reacquire_after=None))  # fmt: skip
    bad = np.full(4, np.nan)
    for i in range(10, 14):
        c.update(i * H, bad, POS, Z, Z, H)
    with pytest.raises(BadMeasurementError, match="max_consecutive = 4"):
        c.update(14 * H, bad, POS, Z, Z, H)
    assert c.n_rejected == 4 and c.consecutive_rejected == 4
    assert sum(e[1] == "rejected" for e in c.events) == 4
