"""Faults, tolerant mode, monitoring and input validation (issue 5, items 3-6).

References: a clean controller fed the true state (for the tolerant mode), the
closed form of (2.2) (health), Remark 7 (effective gains), and the same run
without the fault.
"""

from __future__ import annotations

import importlib.resources
import math
from pathlib import Path

import numpy as np
import pytest

from cases import LAM0, OMEGA0, K, L, programs
from manipquat import (
    ConstantOrientation,
    Manipulator,
    OrientationController,
    RigidBody,
    SimResult,
    simulate,
)
from manipquat import quaternion as Q
from manipquat.exceptions import (
    ConfigError,
    FrameNotFoundError,
    InvalidJointStateError,
    InvalidQuaternionError,
    InvalidTimeError,
    InvalidValueError,
    ManipQuatError,
    RobotFileNotFoundError,
    RobotModelError,
    ShapeError,
)
from manipquat.programs import RotationChain, Sinusoid
from manipquat.sim.sensors import ActuatorModel, BadMeasurementError, MeasurementGate

URDF = Path(str(importlib.resources.files("manipquat") / "data" / "wrist3r.urdf"))


# ---------------------------------------------------------------------------
# A user's own loop: rigid body integrated with RK4 under the held command
# ---------------------------------------------------------------------------


def _plant_step(lam, om, eps, h, n=4):
    """Exact-enough rigid body over one hold (n RK4 sub-steps of 2λ' = λ∘ω, ω' = ε)."""
    hh = h / n
    for _ in range(n):

        def f(lm, w):
            return 0.5 * Q.mul(lm, Q.pure(w)), eps

        k1 = f(lam, om)
        k2 = f(lam + 0.5 * hh * k1[0], om + 0.5 * hh * k1[1])
        k3 = f(lam + 0.5 * hh * k2[0], om + 0.5 * hh * k2[1])
        k4 = f(lam + hh * k3[0], om + hh * k3[1])
        lam = lam + hh / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        om = om + hh / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return lam / np.linalg.norm(lam), om


def _user_loop(ctrl, n, h, corrupt=lambda i, lam, om: (lam, om)):
    lam, om = LAM0.copy(), OMEGA0.copy()
    out = []
    for i in range(n):
        lm, wm = corrupt(i, lam, om)
        eps = ctrl.update(i * h, lm, wm, h)
        out.append(eps)
        lam, om = _plant_step(lam, om, eps, h)
    return np.array(out), lam


def test_tolerant_mode_holds_through_dropouts_spikes_and_flips():
    """on_bad_measurement="hold": NaN samples for 50 ms, a 1-rad attitude spike, a 40 rad/s
    rate spike and sign flips are rejected or absorbed; the counter is exact, and the
    commands afterwards equal those of a controller that saw only true data to 1e-6 (the hold
    uses the controller's own RK4 prediction of the body, which is right for a true plant).
    """
    h = 0.01
    bad = set(range(100, 105))  # 50 ms of NaN
    spike = {150: "att", 170: "rate"}

    def corrupt(i, lam, om):
        if i in bad:
            return np.full(4, np.nan), np.full(3, np.nan)
        if spike.get(i) == "att":
            return Q.mul(lam, Q.from_axis_angle([0.0, 1.0, 0.0], 1.0)), om
        if spike.get(i) == "rate":
            return lam, om + 40.0
        if 200 <= i < 220:
            return -lam, om  # sign flip
        return lam, om

    tol = OrientationController(programs()["paper_chain"], K, L, on_bad_measurement="hold")
    ref = OrientationController(programs()["paper_chain"], K, L)
    e_tol, _ = _user_loop(tol, 400, h, corrupt)
    e_ref, _ = _user_loop(ref, 400, h)
    assert tol.n_rejected == 7 and tol.health.n_rejected == 7
    assert [e[0] for e in tol.events if e[1] == "rejected"] == pytest.approx(
        [1.0, 1.01, 1.02, 1.03, 1.04, 1.5, 1.7]
    )
    assert np.abs(e_tol - e_ref).max() < 1e-6
    assert tol.health.deviation < 5e-3  # the O(dt) level of a clean sampled loop


def test_tolerant_mode_stream_limit_and_state_untouched():
    """A stream of bad samples beyond gate.max_consecutive raises BadMeasurementError without
    touching the state; the next good sample continues as a fresh run of the held state would.
    """
    ctrl = OrientationController(
        programs()["hold"], K, L, on_bad_measurement="hold", gate=MeasurementGate(max_consecutive=3)
    )
    ctrl.update(0.0, LAM0, OMEGA0, 1e-2)
    for i in range(3):
        ctrl.update(0.01 * (i + 1), [np.nan] * 4, OMEGA0, 1e-2)
    before = ctrl.state
    with pytest.raises(BadMeasurementError, match="max_consecutive = 3"):
        ctrl.update(0.04, [np.nan] * 4, OMEGA0, 1e-2)
    assert ctrl.state == before and ctrl.n_rejected == 3
    # shapes and types still raise in tolerant mode
    with pytest.raises(InvalidQuaternionError):
        ctrl.update(0.04, [1.0, 0.0, 0.0], OMEGA0, 1e-2)
    with pytest.raises(ShapeError):
        ctrl.update(0.04, LAM0, [1.0, 2.0], 1e-2)
    # a first sample that is bad cannot be held
    fresh = OrientationController(programs()["hold"], K, L, on_bad_measurement="hold")
    with pytest.raises(BadMeasurementError, match="first sample"):
        fresh.update(0.0, [np.nan] * 4, OMEGA0, 1e-2)


def test_strict_mode_raises_on_bad_measurements():
    """Default mode (the core contract): NaN, inf and zero quaternions raise ManipQuatErrors."""
    ctrl = OrientationController(programs()["hold"], K, L)
    ctrl.update(0.0, LAM0, OMEGA0, 1e-2)
    for lam, om in (([np.nan] * 4, OMEGA0), (LAM0, [np.inf, 0, 0]), ([0.0] * 4, OMEGA0)):
        with pytest.raises(ManipQuatError):
            ctrl.update(0.01, lam, om, 1e-2)
    assert ctrl.n_rejected == 0


def test_health_figures():
    """health: the deviation from the closed form is the O(dt) error of the sampled loop (it
    halves with dt) when the plant follows, and large when it does not; k_eff = ω0 + k/2 and
    l_eff = l/|λ| (Remark 7); min |λ| is tracked.
    """
    devs = []
    for h in (0.01, 0.005):
        ctrl = OrientationController(programs()["paper_chain"], K, L)
        _user_loop(ctrl, round(2.0 / h), h)
        hl = ctrl.health
        assert hl.linear and not hl.saturated and not hl.rejected
        devs.append(hl.deviation)
    assert devs[0] < 5e-3 and devs[0] / devs[1] == pytest.approx(2.0, rel=0.15)
    assert hl.k_eff == pytest.approx(ctrl.omega0 + K / 2)
    assert hl.l_eff == pytest.approx(L / ctrl.tensor)
    assert hl.min_tensor <= ctrl.tensor and hl.min_tensor > 0.5
    # a plant that does not move: the deviation becomes large and says so
    frozen = OrientationController(programs()["paper_chain"], K, L)
    for i in range(100):
        frozen.update(i * 0.01, LAM0, OMEGA0, 0.01)
    assert frozen.health.deviation > 0.1


def test_stuck_joint_is_recovered_and_reported():
    """A wrist whose last joint is stuck for 5 s while the program swings ±2.2 rad about it:
    the error passes 180°, ω0 runs away, the controller re-initializes (recoveries reported),
    |ε| stays within eps_limit and finite, and after the joint is freed the error converges.
    With recovery="off" the same run raises.
    """
    m = Manipulator.wrist()
    q0 = np.array([0.1, 0.2, 0.0])
    prog = RotationChain(
        [[0.0, 0.0, 1.0]], [Sinusoid(2.2, 1.0)], lam_const=m.end_link(q0, np.zeros(3)).lam
    )
    act = ActuatorModel(stuck_joints=(2,), stuck_from=1.0, stuck_until=6.0)
    kw = dict(duration=12.0, dt=4e-3, mode="sampled", control_dt=8e-3, actuator=act)
    ctrl = OrientationController(prog, K, L, eps_limit=30.0)
    r = simulate(m, ctrl, q0, None, **kw)
    assert r.n_recoveries >= 1
    assert np.isfinite(r.eps).all() and np.linalg.norm(r.eps, axis=1).max() <= 30.0
    stuck = (r.t >= 1.0) & (r.t < 6.0)
    assert np.abs(r.dq[stuck, 2]).max() == 0.0
    assert not r.linear[stuck].any()
    assert r.error_angle[-1] < 0.01
    off = OrientationController(prog, K, L, eps_limit=30.0, recovery="off")
    with pytest.raises(InvalidValueError), np.errstate(all="ignore"):
        simulate(m, off, q0, None, **kw)


def test_jittery_times_are_accepted_backwards_are_not():
    """Update may come a little early or late (jitter); going back in time raises."""
    ctrl = OrientationController(programs()["hold"], K, L)
    ctrl.update(0.0, LAM0, OMEGA0, 0.01)
    ctrl.update(0.0095, LAM0, OMEGA0, 0.01)  # early
    ctrl.update(0.0207, LAM0, OMEGA0, 0.01)  # late
    with pytest.raises(InvalidTimeError, match="backwards"):
        ctrl.update(0.02, LAM0, OMEGA0, 0.01)


def test_controller_options_are_validated():
    """Robustness options: wrong values raise ConfigError/InvalidGainError naming them."""
    prog = programs()["hold"]
    for kw, match in (
        ({"on_bad_measurement": "ignore"}, "on_bad_measurement"),
        ({"recovery": "restart"}, "recovery"),
        ({"tensor_min": 2.0}, "tensor_min"),
        ({"gate": "strict"}, "gate"),
    ):
        with pytest.raises(ConfigError, match=match):
            OrientationController(prog, K, L, **kw)
    with pytest.raises(ManipQuatError, match="eps_limit"):
        OrientationController(prog, K, L, eps_limit=-1.0)
    with pytest.raises(ManipQuatError, match="omega0_limit"):
        OrientationController(prog, K, L, omega0_limit=0.0)


def test_simresult_round_trip_with_new_fields(tmp_path):
    """save/load keeps the robustness fields (flags, health, anchors); a file written without
    them (the first format) still loads.
    """
    ctrl = OrientationController(ConstantOrientation(LAM0), K, L, eps_limit=1.0)
    r = simulate(RigidBody(), ctrl, [1.0, 0, 0, 0], OMEGA0, duration=2.0, dt=1e-2)
    assert r.n_saturated > 0
    back = SimResult.load(r.save(tmp_path / "run.npz"))
    assert back.equals(r) and back.n_saturated == r.n_saturated
    old = tmp_path / "old.npz"
    keep = {
        k: getattr(r, k)
        for k in [
            "t",
            "q",
            "dq",
            "ddq",
            "lam",
            "lam_prog",
            "mu",
            "mu_body",
            "omega",
            "eps",
            "tensor",
            "omega0",
            "singularity",
            "limit_flags",
        ]
    }
    np.savez(old, meta=np.array('{"frame": "body"}'), **keep)
    o = SimResult.load(old)
    assert o.saturated.size == 0 and np.array_equal(o.eps, r.eps)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match=r"bad\.npz"):
        SimResult.load(bad)


# ---------------------------------------------------------------------------
# Robot descriptions and joint inputs (Manipulator validation, owned by issue 6)
# ---------------------------------------------------------------------------


def test_urdf_inputs_are_rejected_with_our_errors(tmp_path):
    """Missing, empty, malformed URDFs and a directory raise RobotModelError subclasses naming
    the file; an unknown frame lists the frames; a non-string frame names the bad value.
    """
    with pytest.raises(RobotFileNotFoundError, match=r"nope\.urdf"):
        Manipulator.from_urdf(tmp_path / "nope.urdf", "end_link")
    with pytest.raises(RobotFileNotFoundError):
        Manipulator.from_urdf(tmp_path, "end_link")
    for name, text in (("empty.urdf", ""), ("junk.urdf", "<robot><link"), ("x.urdf", "hello")):
        p = tmp_path / name
        p.write_text(text)
        with pytest.raises(RobotModelError, match=name.replace(".", r"\.")):
            Manipulator.from_urdf(p, "end_link")
    with pytest.raises(FrameNotFoundError) as exc:
        Manipulator.from_urdf(URDF, "flange")
    assert "end_link" in str(exc.value)
    with pytest.raises(InvalidValueError, match="frame"):
        Manipulator.from_urdf(URDF, 5)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "q",
    [
        [0.0, 0.0],
        [0.0, np.nan, 0.0],
        [0.0, np.inf, 0.0],
        ["a", "b", "c"],
        [[0.0, 0.0, 0.0]],
    ],
)
def test_bad_joint_vectors(q):
    """Joint vectors of the wrong shape, with NaN/inf or not numbers: InvalidJointStateError,
    from the Manipulator and from simulate alike.
    """
    m = Manipulator.wrist()
    with pytest.raises(InvalidJointStateError):
        m.end_link(q, [0.0, 0.0, 0.0])
    ctrl = OrientationController(programs()["hold"], K, L)
    with pytest.raises(InvalidJointStateError):
        simulate(m, ctrl, q, None, duration=0.1, dt=0.01)


def test_simulate_arguments_are_validated():
    """Time steps, durations, modes and plants: our errors name the bad value."""
    ctrl = OrientationController(programs()["hold"], K, L)
    for kw, err, match in (
        ({"dt": 0.0}, InvalidTimeError, "dt"),
        ({"dt": math.nan}, InvalidTimeError, "dt"),
        ({"duration": -1.0}, InvalidTimeError, "duration"),
        ({"mode": "fast"}, ConfigError, "mode"),
        ({"sensor": "camera"}, ConfigError, "sensor"),
        ({"mode": "sampled", "control_dt": 1.5e-3, "dt": 1e-3}, ConfigError, "multiple"),
        ({"duration": 1e-4, "dt": 1e-3}, ConfigError, "shorter"),
    ):
        with pytest.raises(err, match=match):
            simulate(RigidBody(), ctrl, LAM0, None, **{"duration": 0.1, **kw})
    with pytest.raises(TypeError):
        simulate("robot", ctrl, LAM0)
    with pytest.raises(InvalidQuaternionError):
        simulate(RigidBody(), ctrl, [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match="stuck_joints"):
        simulate(RigidBody(), ctrl, LAM0, duration=0.1, actuator=ActuatorModel(stuck_joints=(5,)))


# ---------------------------------------------------------------------------
# review fixes
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_gyro_sensor_needs_a_strapdown_controller(mode):
    """sensor='gyro' with a measured-mode controller raises ConfigError up front naming the
    mode and the fix; with mode='strapdown' (what build_scenario makes for the gyro) it runs."""
    from manipquat.cli.demos import build_scenario, run_demo

    prog = programs()["precessing_spin"]
    kw = dict(duration=0.2, dt=1e-3, mode=mode, sensor="gyro")
    with pytest.raises(ConfigError, match=r"mode='measured'.*mode='strapdown'"):
        simulate(RigidBody(), OrientationController(prog, K, L), LAM0, OMEGA0, **kw)
    ctrl = OrientationController(prog, K, L, mode="strapdown")
    assert np.isfinite(simulate(RigidBody(), ctrl, LAM0, OMEGA0, **kw).mu).all()
    _, c, _, _ = build_scenario("rigid-body", "turn", sensor="gyro")
    assert c.mode == "strapdown"
    run, _, _ = run_demo("rigid-body", "turn", duration=0.5, dt=1e-3, mode=mode, sensor="gyro")
    assert run.meta["sensor"] == "gyro" and np.isfinite(run.mu).all()


def test_load_checks_shapes_and_predicted_error_checks_meta(tmp_path):
    """SimResult.load rejects a truncated or mis-shaped array (ConfigError naming the file and
    the array); predicted_error raises ConfigError when meta lacks the Chelnokov initial error."""
    ctrl = OrientationController(ConstantOrientation([1.0, 0, 0, 0]), K, L)
    r = simulate(RigidBody(), ctrl, LAM0, OMEGA0, duration=0.1, dt=1e-2)
    good = r.save(tmp_path / "good.npz")
    back = SimResult.load(good)
    assert back.equals(r) and back.damped.shape == r.t.shape
    with np.load(good) as z:
        data = {k: z[k] for k in z.files}
    for name, bad in (("t", data["t"][:-1]), ("lam", data["lam"][:, :3]), ("eps", data["eps"][0])):
        d = dict(data)
        d[name] = bad
        p = tmp_path / f"bad_{name}.npz"
        np.savez(p, **d)
        with pytest.raises(ConfigError, match=rf"bad_{name}\.npz.*{name}"):
            SimResult.load(p)
    d = dict(data)
    d["meta"] = np.array('{"frame": "body", "law": "other"}')
    np.savez(tmp_path / "alt.npz", **d)
    alt = SimResult.load(tmp_path / "alt.npz")
    with pytest.raises(ConfigError, match=r"'k'.*'other'"):
        alt.predicted_error()
