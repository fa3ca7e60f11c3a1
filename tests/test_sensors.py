"""Sensor, actuator and disturbance models of the simulator (issue 5, items 1 and 5).

References: the steady errors derived from the law's equilibrium
(docs/robustness.md), the closed form of (2.2), and runs without the model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cases import LAM0, OMEGA0, K, L, bias_steady_angle, programs
from manipquat import ConstantOrientation, Manipulator, OrientationController, RigidBody, simulate
from manipquat import quaternion as Q
from manipquat.exceptions import ConfigError, ManipQuatError
from manipquat.programs import RotationChain, Sinusoid
from manipquat.sim.sensors import (
    ActuatorModel,
    BadMeasurementError,
    Disturbance,
    Fault,
    MeasurementGate,
    SensorModel,
)

TARGET = Q.from_axis_angle([0.0, 0.0, 1.0], 0.3)

#: A program the wrist can follow inside its joint limits (two oscillating factors).
WRIST_PROG = RotationChain(
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [Sinusoid(0.6, 0.8), Sinusoid(0.4, 1.1, 0.3)]
)


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_gyro_bias_steady_error_matches_derivation(mode, scale):
    """Constant gyro bias b: the steady error angle equals 2 atan(k|b|/(2l − |b|²)) within 10 %
    (it agrees to < 1 %), and the error rotation λ̄⁺∘λ° points along b.
    """
    b = scale * np.array([0.05, -0.03, 0.02])
    ctrl = OrientationController(ConstantOrientation(TARGET), K, L)
    r = simulate(
        RigidBody(),
        ctrl,
        LAM0,
        OMEGA0,
        duration=10.0,
        dt=4e-3,
        mode=mode,
        control_dt=8e-3 if mode == "sampled" else None,
        sensors=SensorModel(gyro_bias=b),
    )
    expected = bias_steady_angle(b, K, L)
    assert r.error_angle[-1] == pytest.approx(expected, rel=0.10)
    assert r.error_angle[-1] == pytest.approx(expected, rel=1e-2)  # in fact much closer
    s = Q.mul(Q.conj(r.lam[-1]), TARGET)
    s = s if s[0] > 0 else -s
    np.testing.assert_allclose(s[1:] / np.linalg.norm(s[1:]), b / np.linalg.norm(b), atol=1e-3)
    assert abs(r.dq[-1]).max() < 0.01 * np.linalg.norm(b)  # at rest: only the law sees b


def test_disturbance_steady_error_matches_derivation():
    """Constant disturbance ε* (the δε* of (2.1)): steady error angle = 2 atan(|ε*|/l)."""
    d = np.array([0.4, 0.2, -0.3])
    ctrl = OrientationController(ConstantOrientation(TARGET), K, L)
    r = simulate(
        RigidBody(), ctrl, LAM0, OMEGA0, duration=10.0, dt=4e-3, disturbance=Disturbance(d)
    )
    assert r.error_angle[-1] == pytest.approx(2 * math.atan(np.linalg.norm(d) / L), rel=1e-3)


def _fault_run(faults, **kw):
    ctrl = OrientationController(programs()["paper_chain"], K, L)
    return simulate(
        RigidBody(),
        ctrl,
        LAM0,
        OMEGA0,
        duration=6.0,
        dt=2e-3,
        mode="sampled",
        control_dt=4e-3,
        sensors=SensorModel(faults=faults, **kw),
    )


@pytest.fixture(scope="module")
def clean_run():
    """The fault-free run of ``_fault_run`` (an all-off SensorModel), shared by two tests."""
    return _fault_run([])


def test_dropout_spike_and_flip_are_rejected_or_absorbed(clean_run):
    """50 ms of NaN samples, an attitude/rate spike and a 200 ms sign flip: the run completes,
    exactly the 12 dropout ticks + 1 spike tick are rejected (the flip is absorbed, not
    rejected), and afterwards the error is back on the closed-form prediction
    (health <= 5e-3, the O(dt) level of a clean sampled run) and inside the predicted envelope.
    """
    faults = [
        Fault("dropout", 1.002, 0.05),  # ticks 1.004 … 1.048: 12 samples
        Fault("spike", 2.001, 0.0, magnitude=1.0, rate=30.0),  # one tick: 2.004
        Fault("flip", 3.001, 0.2),
    ]
    r = _fault_run(faults)
    clean = clean_run
    assert np.isfinite(r.eps).all() and np.isfinite(r.mu).all()
    assert r.n_rejected == 13 == r.meta["n_rejected"]
    rej = np.flatnonzero(r.rejected)
    assert rej[0] == 502 and rej[-1] == 1002  # t = 1.004 s … the spike at 2.004 s
    after = r.t >= 3.3
    assert np.nanmax(r.health[after]) <= 5e-3
    assert np.nanmax(clean.health) <= 5e-3
    # envelope: |μ − 1| of the run stays within the closed form's + 5e-3
    env = np.linalg.norm(r.predicted_error() - 1.0, axis=1)
    assert (np.linalg.norm(r.error - 1.0, axis=1)[after] <= env[after] + 5e-3).all()
    # and the run is hardly different from the fault-free one
    assert np.abs(r.mu - clean.mu).max() < 2e-3


def test_too_many_bad_samples_raise():
    """More than gate.max_consecutive rejections in a row raise BadMeasurementError."""
    gate = MeasurementGate(max_consecutive=5)
    with pytest.raises(BadMeasurementError, match="max_consecutive = 5"):
        _fault_run([Fault("dropout", 1.0, 0.1)], gate=gate)


def test_without_a_gate_nan_samples_reach_the_strict_controller():
    """gate=None: the strict controller (default) refuses the NaN sample with a ManipQuatError."""
    with pytest.raises(ManipQuatError):
        _fault_run([Fault("dropout", 1.0, 0.01)], gate=None)


def test_noisy_sensors_are_seeded_and_degrade_gracefully():
    """Gyro noise and bias drift, orientation noise, delay and jitter: finite, error small
    (< 0.05 rad at the end), reproducible for a seed, different for another seed.
    """
    kw = dict(
        gyro_noise=0.01,
        gyro_bias_drift=0.002,
        orientation_noise=2e-3,
        delay=4e-3,
        jitter=1e-3,
    )
    runs = [_fault_run([], seed=s, **kw) for s in (3, 3, 4)]
    for r in runs:
        assert np.isfinite(r.eps).all()
        assert r.error_angle[-1] < 0.05
    assert runs[0].equals(runs[1])
    assert not np.array_equal(runs[0].eps, runs[2].eps)


def test_zero_sensor_model_is_the_ideal_loop(clean_run):
    """SensorModel() with every effect off gives the ideal sampled loop to 1e-12."""
    a = clean_run
    ctrl = OrientationController(programs()["paper_chain"], K, L)
    b = simulate(
        RigidBody(), ctrl, LAM0, OMEGA0, duration=6.0, dt=2e-3, mode="sampled", control_dt=4e-3
    )
    assert np.abs(a.mu - b.mu).max() < 1e-12 and np.abs(a.eps - b.eps).max() < 1e-10
    assert b.n_rejected == 0 and b.linear.all()


@pytest.fixture(scope="module")
def wrist():
    return Manipulator.wrist()


def _wrist_run(wrist, sensors=None, actuator=None, duration=4.0):
    q0 = np.array([0.2, -0.3, 0.4])
    ctrl = OrientationController(WRIST_PROG, K, L)
    return simulate(
        wrist,
        ctrl,
        q0,
        None,
        duration=duration,
        dt=4e-3,
        mode="sampled",
        control_dt=8e-3,
        sensors=sensors,
        actuator=actuator,
    )


def test_encoder_quantization_and_wrap_on_the_wrist(wrist):
    """Encoders with 2^14 counts per turn: the error stays within a few quanta of the ideal
    run; a 2π-wrapped joint reading is absorbed (nothing rejected, same run).
    """
    res = 2 * math.pi / 2**14
    ideal = _wrist_run(wrist)
    quant = _wrist_run(wrist, SensorModel(encoder_resolution=res))
    assert np.abs(quant.error_angle - ideal.error_angle).max() < 20 * res
    wrapped = _wrist_run(
        wrist, SensorModel(encoder_resolution=res, faults=[Fault("wrap", 1.0, 1.0, joint=0)])
    )
    assert wrapped.n_rejected == 0
    np.testing.assert_allclose(wrapped.mu, quant.mu, atol=1e-9)


def test_actuator_lag_degrades_smoothly(wrist):
    """First-order lag τ on q̈: the run converges, and the deviation from the closed form grows
    with τ (0 for the ideal loop, monotone in τ).
    """
    devs = []
    for tau in (0.0, 0.01, 0.04):
        act = None if tau == 0.0 else ActuatorModel(lag=tau)
        r = _wrist_run(wrist, actuator=act, duration=6.0)
        assert r.error_angle[-1] < 0.02
        devs.append(r.deviation())
    assert devs[0] < devs[1] < devs[2]


def test_model_configuration_is_validated():
    """Bad model settings raise ConfigError naming the value and its range."""
    with pytest.raises(ConfigError, match="gyro_noise"):
        SensorModel(gyro_noise=-1.0)
    with pytest.raises(ConfigError, match="gyro_bias"):
        SensorModel(gyro_bias=[1.0, 2.0])
    with pytest.raises(ConfigError, match="kind"):
        Fault("glitch", 1.0)
    with pytest.raises(ConfigError, match="lag"):
        ActuatorModel(lag=-0.1)
    with pytest.raises(ConfigError, match="max_attitude_jump"):
        MeasurementGate(max_attitude_jump=4.0)
    with pytest.raises(ConfigError, match="max_consecutive"):
        MeasurementGate(max_consecutive=0)
    ctrl = OrientationController(programs()["hold"], K, L)
    with pytest.raises(ConfigError, match="sampled"):
        simulate(RigidBody(), ctrl, LAM0, duration=0.1, sensors=SensorModel(gyro_noise=0.1))
    with pytest.raises(ConfigError, match="jitter"):
        simulate(
            RigidBody(),
            ctrl,
            LAM0,
            duration=0.1,
            mode="sampled",
            sensors=SensorModel(jitter=0.1),
        )
    with pytest.raises(ConfigError, match="encoder"):
        simulate(
            RigidBody(),
            ctrl,
            LAM0,
            duration=0.1,
            mode="sampled",
            sensors=SensorModel(encoder_resolution=0.01),
        )
    with pytest.raises(ConfigError, match="SensorModel"):
        simulate(RigidBody(), ctrl, LAM0, duration=0.1, sensors={"gyro_noise": 1})


def test_models_from_config_mappings():
    """from_dict builds the models from config tables; unknown keys and bad values raise
    ConfigError naming the key and listing the valid settings.
    """
    sm = SensorModel.from_dict(
        {
            "gyro_bias": [0.01, 0, 0],
            "faults": [{"kind": "dropout", "t_start": 1.0}],
            "gate": {"max_consecutive": 7},
        }
    )
    assert sm.faults[0].kind == "dropout" and sm.gate is not None and sm.gate.max_consecutive == 7
    assert ActuatorModel.from_dict({"lag": 0.01}).lag == 0.01
    assert Disturbance.from_dict({"constant": 0.1}).constant.tolist() == [0.1] * 3
    with pytest.raises(ConfigError, match=r"gyro_nois.*valid settings are gyro_noise"):
        SensorModel.from_dict({"gyro_nois": 0.1})
    with pytest.raises(ConfigError, match="function"):
        Disturbance.from_dict({"function": "sin"})
    with pytest.raises(ConfigError, match="mapping"):
        ActuatorModel.from_dict([0.1])
    with pytest.raises(ConfigError, match="kind"):
        SensorModel.from_dict({"faults": [{"kind": "melt", "t_start": 0.0}]})
