"""Reliability: growth of |λ| under rate noise, the clock, runaway commands, the tolerant gate.

Each test shows a behaviour that failed before it was fixed (docs/robustness.md, the table of
section 6); the result-file and input-contract edges are in ``test_reliability_files.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipquat import OrientationController, RigidBody, simulate
from manipquat import quaternion as quat
from manipquat.control.gate import MeasurementGate
from manipquat.exceptions import (
    BadMeasurementError,
    ConfigError,
    InvalidTimeError,
    InvalidValueError,
)
from manipquat.programs import ConstantOrientation
from manipquat.sim.sensors import SensorModel

K, L = 4.0, 8.0
IDENTITY = ConstantOrientation([1.0, 0.0, 0.0, 0.0])
LAM0 = quat.from_rotvec([0.3, 0.2, 0.0])
BACKENDS = ("python", "auto")


def _noisy_run(sigma: float, backend: str = "auto", duration: float = 12.0):
    ctrl = OrientationController(IDENTITY, K, L, backend=backend)
    r = simulate(RigidBody(), ctrl, LAM0, None, duration=duration, dt=4e-3, mode="sampled",
                 sensors=SensorModel(gyro_noise=sigma, seed=3))  # fmt: skip
    return ctrl, r


# --------------------------------------------------------------- |λ| growth under rate noise


def test_tensor_under_rate_noise_matches_the_omega0_balance():
    """With mean |δω|² = 3σ² below 2l the law settles at |λ| = 1/(1 − 3σ²/(2l)) (the mean of
    ω0' = ½(|δω|² − ω0² − kω0) + (l/|λ|) scal − l vanishing at ω0 = 0, scal ≈ 1), so the
    stiffness in force is l/|λ| = l − 3σ²/2; health reports it and flags the drift."""
    for sigma, flagged in ((0.5, False), (2.0, True)):
        ctrl, r = _noisy_run(sigma)
        predicted = 1.0 / (1.0 - 3.0 * sigma**2 / (2.0 * L))
        settled = float(np.mean(r.tensor[r.t > 6.0]))
        assert settled == pytest.approx(predicted, rel=0.1), (sigma, settled, predicted)
        h = ctrl.health
        assert h.l_eff == pytest.approx(L / h.tensor)
        assert h.stiffness_ratio == pytest.approx(1.0 / h.tensor, rel=0.05)
        assert h.linear is not flagged and r.n_recoveries == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_tensor_growth_beyond_the_noise_bound_is_detected_and_recovered(backend):
    """Mean |δω|² above 2l has no equilibrium: ω0 stays positive and |λ| grows without bound
    (1.8e8 in 20 s before the fix, no recovery). Now |λ| never passes tensor_max: each time it
    reaches it the controller recovers, counted, and the stiffness is restored."""
    ctrl, r = _noisy_run(3.0, backend)
    assert r.tensor.max() <= 1.01 * ctrl.tensor_max
    assert r.n_recoveries >= 2
    assert all(e[1] == "recovery" and "|λ| = 10" in e[2] for e in ctrl.events)
    off = OrientationController(IDENTITY, K, L, backend=backend, tensor_max=math.inf)
    r_off = simulate(RigidBody(), off, LAM0, None, duration=12.0, dt=4e-3, mode="sampled",
                     sensors=SensorModel(gyro_noise=3.0, seed=3))  # fmt: skip
    assert r_off.tensor.max() > 1e3 and r_off.n_recoveries == 0  # what the guard prevents


def test_a_vibration_through_the_gate_is_bounded_too():
    """A 6 rad/s, 25 Hz rate vibration (mean |δω|² = 18 > 2l = 16) passes the tolerant gate
    (it moves 1 rad/s a sample, below max_rate_jump); before, |λ| grew without bound (670 in
    20 s); now it stays at most tensor_max, with recoveries."""
    ctrl = OrientationController(IDENTITY, K, L, on_bad_measurement="hold")
    lam = quat.from_rotvec([0.2, 0.0, 0.0])
    h, top = 2e-3, 0.0
    for i in range(6000):
        t = i * h
        ctrl.update(t, lam, np.array([6.0 * math.sin(2 * math.pi * 25 * t), 0.0, 0.0]), h)
        top = max(top, ctrl.tensor)
    assert ctrl.n_rejected == 0
    assert top <= 1.01 * ctrl.tensor_max and ctrl.n_recoveries >= 1


def test_tensor_max_is_validated():
    """tensor_max must be a number > 1 (inf disables)."""
    for bad in (1.0, 0.5, float("nan"), "10", True):
        with pytest.raises(ConfigError, match="tensor_max"):
            OrientationController(IDENTITY, K, L, tensor_max=bad)
    assert OrientationController(IDENTITY, K, L, tensor_max=math.inf).tensor_max == math.inf


# --------------------------------------------------------------------------- clock glitches


def _started(**kw):
    c = OrientationController(IDENTITY, K, L, **kw)
    c.update(0.0, LAM0, np.zeros(3), 1e-3)
    return c


@pytest.mark.parametrize("mode", ["raise", "hold"])
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("glitch", [1000.0, 1e300])
def test_a_clock_glitch_is_rejected_and_not_kept(mode, backend, glitch):
    """update(t = 1000 or 1e300) raises InvalidTimeError naming max_time_gap, leaves the state
    as it was, and the next normal sample gives the command of a run without the glitch
    (before: the glitch was accepted and every later sample raised "time went backwards")."""
    c = _started(on_bad_measurement=mode, backend=backend)
    clean = _started(on_bad_measurement=mode, backend=backend)
    S = c.S.copy()
    with pytest.raises(InvalidTimeError, match="max_time_gap"):
        c.update(glitch, LAM0, np.zeros(3), 1e-3)
    assert np.array_equal(c.S, S, equal_nan=True)
    e = c.update(1e-3, LAM0, np.zeros(3), 1e-3)
    assert np.array_equal(np.asarray(e), np.asarray(clean.update(1e-3, LAM0, np.zeros(3), 1e-3)))


def test_max_time_gap_bounds_the_clock_step():
    """A step up to max_time_gap is accepted, a larger one is not; inf disables the bound; the
    first update after a reset is free (the reset time is the user's)."""
    c = _started(max_time_gap=0.5)
    c.update(0.5, LAM0, np.zeros(3), 1e-3)
    with pytest.raises(InvalidTimeError):
        c.update(1.0 + 1e-6, LAM0, np.zeros(3), 1e-3)
    _started(max_time_gap=math.inf).update(1e6, LAM0, np.zeros(3), 1e-3)
    late = OrientationController(IDENTITY, K, L, max_time_gap=0.5)
    late.reset(0.0, LAM0, np.zeros(3))
    late.update(100.0, LAM0, np.zeros(3), 1e-3)  # the first update after a reset: any time
    with pytest.raises(ConfigError, match="max_time_gap"):
        OrientationController(IDENTITY, K, L, max_time_gap=0.0)


def _paused(mode, backend):
    """A controller with updates at t = 0 … 0.009 (then the clock jumps)."""
    c = OrientationController(IDENTITY, K, L, on_bad_measurement=mode, backend=backend)
    for i in range(10):
        c.update(i * 1e-3, LAM0, np.zeros(3), 1e-3)
    return c


@pytest.mark.parametrize("mode", ["raise", "hold"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_real_pause_reacquires_the_clock_after_three_agreeing_samples(mode, backend):
    """After a pause of 3 s (max_time_gap 1 s) the samples t = 3.000, 3.001 are rejected with
    the state kept, the third re-anchors there as a recovery and its command is that of a
    controller started at 3.002 (before: every later sample raised InvalidTimeError)."""
    c = _paused(mode, backend)
    S = c.S.copy()
    for t in (3.0, 3.001):
        with pytest.raises(InvalidTimeError, match="max_time_gap"):
            c.update(t, LAM0, np.zeros(3), 1e-3)
        assert np.array_equal(c.S, S, equal_nan=True)
    e = c.update(3.002, LAM0, np.zeros(3), 1e-3)
    assert c.last_recovered and c.n_recoveries == 1
    assert "clock" in c.events[-1][2]
    fresh = OrientationController(IDENTITY, K, L, on_bad_measurement=mode, backend=backend)
    np.testing.assert_allclose(np.asarray(e), np.asarray(fresh.update(3.002, LAM0, np.zeros(3),
                               1e-3)), rtol=0, atol=1e-12)  # fmt: skip
    for i in range(3, 8):  # and it runs on from there
        c.update(3.0 + i * 1e-3, LAM0, np.zeros(3), 1e-3)
    assert c.n_recoveries == 1 and not c.last_recovered


@pytest.mark.parametrize("backend", BACKENDS)
def test_far_samples_that_do_not_agree_stay_glitches(backend):
    """Far samples re-acquire only as an unbroken run: glitches split by normal samples, or
    far apart from one another, are each rejected and the normal samples run on unchanged."""
    c, clean = _paused("raise", backend), _paused("raise", backend)
    for k, glitch in enumerate((1000.0, 1000.001, 1000.002)):  # one glitch between samples
        with pytest.raises(InvalidTimeError):
            c.update(glitch, LAM0, np.zeros(3), 1e-3)
        t = 0.01 + k * 1e-3
        e = c.update(t, LAM0, np.zeros(3), 1e-3)
        assert np.array_equal(np.asarray(e), np.asarray(clean.update(t, LAM0, np.zeros(3), 1e-3)))
    for glitch in (100.0, 200.0, 300.0, 300.0):  # steps beyond max_time_gap, then a repeat
        with pytest.raises(InvalidTimeError):
            c.update(glitch, LAM0, np.zeros(3), 1e-3)
    assert c.n_recoveries == 0


def test_invalid_far_samples_do_not_reacquire_in_hold_mode():
    """In tolerant mode a far sample with a NaN rate breaks the run: two good far samples, a bad
    one, two good ones are all rejected; the third good one in a row re-acquires."""
    c = _paused("hold", "python")
    nan = np.array([np.nan, 0.0, 0.0])
    for t, om in ((3.0, None), (3.001, None), (3.002, nan), (3.003, None), (3.004, None)):
        with pytest.raises(InvalidTimeError):
            c.update(t, LAM0, np.zeros(3) if om is None else om, 1e-3)
    c.update(3.005, LAM0, np.zeros(3), 1e-3)
    assert c.last_recovered and c.n_recoveries == 1


# ------------------------------------------------------------------------ runaway commands


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_tiny_tensor_gives_no_astronomic_command(backend):
    """set_states(|λ| = 1e-300) then update: with recovery="off" InvalidValueError (the state
    untouched); with recovery="reset" a recovery and a bounded ε (before: ε = 8e300 rad/s² at
    a 180° error, where scal(λ̄⁺∘λ°) = 0 keeps the hold finite)."""
    lam = np.array([0.0, 1.0, 0.0, 0.0])
    off = _started(recovery="off", backend=backend)
    off.set_states(1e-3, [1e-300, 0.0], lam)
    S = off.S.copy()
    with pytest.raises(InvalidValueError, match="eps_runaway"):
        off.update(1e-3, lam, np.zeros(3), 1e-3)
    assert np.array_equal(off.S, S, equal_nan=True)
    on = _started(backend=backend)
    on.set_states(1e-3, [1e-300, 0.0], lam)
    e = np.asarray(on.update(1e-3, lam, np.zeros(3), 1e-3))
    assert on.last_recovered and np.linalg.norm(e) <= on.eps_runaway


def test_runaway_without_recovery_never_returns_a_command_no_arm_follows():
    """A body limited to 0.5 rad/s² against a 2 rad/s program runs away; with recovery="off"
    every command it returns before it raises is at most eps_runaway (before: up to 4.3e5
    rad/s² while ω0 went to −1e39)."""
    from manipquat.programs import Linear, RotationChain

    spin = RotationChain([[0.0, 0.0, 1.0]], [Linear(2.0)])
    ctrl = OrientationController(spin, K, L, recovery="off")
    seen: list[float] = []
    update = ctrl.update

    def spy(*a):
        e = update(*a)
        seen.append(float(np.linalg.norm(np.asarray(e))))
        return e

    ctrl.update = spy  # type: ignore[method-assign]
    with pytest.raises(InvalidValueError):
        simulate(RigidBody(max_accel=0.5), ctrl, [1.0, 0, 0, 0], [0.0, 0, 0], duration=6.0,
                 dt=1e-3, mode="sampled")  # fmt: skip
    assert seen and max(seen) <= ctrl.eps_runaway


# ------------------------------------------------------------ the tolerant gate re-acquires


def _spin_stream(t: float, offset: float = 0.0, offset_from: float = math.inf):
    """A body spinning at 2 rad/s about z (λ⁺, ω_body), optionally seen with a constant
    rotation offset from t = offset_from on."""
    lam = quat.from_rotvec([0.0, 0.0, 2.0 * t])
    if t >= offset_from:
        lam = quat.mul(lam, quat.from_rotvec([offset, 0.0, 0.0]))
    return lam, np.array([0.0, 0.0, 2.0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_gate_reacquires_after_a_long_dropout_on_a_spin(backend):
    """A 600 ms NaN dropout on a 2 rad/s spin (10 ms samples): the prediction drifts by more
    than max_attitude_jump, and before the fix every later good sample was rejected until
    BadMeasurementError. Now, after reacquire_after agreeing samples the gate re-anchors on
    the measurement (one recovery, event "reacquired") and accepts the rest."""
    ctrl = OrientationController(IDENTITY, K, L, on_bad_measurement="hold", backend=backend)
    h = 0.01
    n_after = 0
    for i in range(300):
        t = i * h
        lam, om = _spin_stream(t)
        if 1.0 <= t < 1.6:
            lam, om = np.full(4, np.nan), np.full(3, np.nan)
        ctrl.update(t, lam, om, h)
        if t >= 1.6 and not ctrl.last_rejected:
            n_after += 1
    gate = ctrl.gate
    assert ctrl.n_recoveries == 1
    assert [e[1] for e in ctrl.events].count("reacquired") == 1
    assert ctrl.n_rejected == 60 + gate.reacquire_after - 1
    assert n_after == 140 - gate.reacquire_after + 1
    assert ctrl.consecutive_rejected == 0 and not ctrl.last_rejected


def test_gate_reacquires_on_a_constant_offset_but_not_on_a_spike():
    """A sensor that turns 90° off for good re-acquires after reacquire_after samples (before:
    latched until BadMeasurementError); a single 90° spike is still rejected and held."""
    h = 0.01
    for offset_until, recoveries in ((math.inf, 1), (1.0 + h / 2, 0)):
        ctrl = OrientationController(IDENTITY, K, L, on_bad_measurement="hold")
        for i in range(200):
            t = i * h
            lam, om = _spin_stream(t, math.pi / 2, 1.0)
            if t > offset_until:
                lam, om = _spin_stream(t)
            ctrl.update(t, lam, om, h)
        assert ctrl.n_recoveries == recoveries
        assert ctrl.n_rejected == (ctrl.gate.reacquire_after - 1 if recoveries else 1)
    never = MeasurementGate(reacquire_after=None)
    ctrl = OrientationController(IDENTITY, K, L, on_bad_measurement="hold", gate=never)
    with pytest.raises(BadMeasurementError):
        for i in range(300):
            ctrl.update(i * h, *_spin_stream(i * h, math.pi / 2, 1.0), h)
    with pytest.raises(ConfigError, match="reacquire_after"):
        MeasurementGate(reacquire_after=0)


def test_simulated_gate_reacquires_on_a_constant_sensor_offset():
    """The simulator's sensor gate shares the rule: a sensor that turns 90° off at t = 1 s for
    good (a spike fault that never ends) is re-acquired after reacquire_after samples (before:
    BadMeasurementError after max_consecutive rejections); the loop then follows the sensor,
    so the true body ends 90° from the program."""
    from manipquat.sim.sensors import Fault

    ctrl = OrientationController(IDENTITY, K, L)
    sm = SensorModel(faults=[Fault("spike", 1.0, 100.0, magnitude=math.pi / 2)], seed=0)
    r = simulate(RigidBody(), ctrl, [1.0, 0, 0, 0], None, duration=4.0, dt=1e-3,
                 mode="sampled", control_dt=1e-2, sensors=sm)  # fmt: skip
    assert sm.gate is not None
    assert r.n_rejected == sm.gate.reacquire_after - 1
    assert math.degrees(r.error_angle[-1]) == pytest.approx(90.0, abs=2.0)
