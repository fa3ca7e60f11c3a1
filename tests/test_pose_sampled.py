"""The sampled full-pose loop of manipquat.simulate (mode="sampled", control_dt).

References: the closed form of 2M'' + K M' + L(M − 1) = 0 from the controller's (M0, M0')
(the continuous loop follows it to ~1e-13; a held command leaves it by O(control_dt)); a loop
written here of the three documented calls (end_link, PoseController.update,
pose_joint_accelerations) with the exact hold q += q̇ h + q̈ h²/2, q̇ += q̈ h; the map
pose_joint_accelerations itself (a torque plant realizes the commanded q̈ at a sample, then
holds the torque); the orientation sampled loop's own errors for the same bad arguments.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from manipquat import Manipulator, OrientationController, RigidBody, simulate
from manipquat import quaternion as quat
from manipquat.control.pose import PoseController
from manipquat.programs import ConstantOrientation
from manipquat.programs.pose import PoseLine
from manipquat.sim.dynamics import DynamicsPlant
from manipquat.sim.pose import PoseSimResult

Q0 = np.array([0.0, -1.2, 1.5, -1.6, -1.4, 0.3])
GAINS = (8.0, 16.0, 10.0, 25.0)  # k_rot, l_rot, k_pos, l_pos


@pytest.fixture(scope="module")
def ur5():
    return Manipulator.from_example_robot_data("ur5")


def _program(m):
    """A line move starting 17° and 7 cm off the tool, 0.5 rad and 14 cm in 1 s from t = 0.1 s."""
    s = m.end_link(Q0, np.zeros(6))
    lam0 = quat.mul(quat.from_axis_angle([0.6, -0.3, 0.5], 0.3), s.lam)
    pos0 = s.pos + np.array([0.05, -0.04, 0.03])
    lam1 = quat.mul(quat.from_axis_angle([0.0, 0.2, 1.0], 0.5), lam0)
    return PoseLine(lam0, pos0, lam1, pos0 + np.array([0.1, 0.08, -0.05]), 1.0, t0=0.1)


def _sampled(m, cdt, frame="body", dt=5e-4, duration=1.0, **kw):
    ctrl = PoseController(_program(m), *GAINS, frame=frame)
    return simulate(m, ctrl, Q0, duration=duration, dt=dt, mode="sampled", control_dt=cdt, **kw)


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_sampled_error_leaves_the_closed_form_by_first_order_in_control_dt(ur5, frame):
    """UR5 at 500 Hz, 1 kHz, 2 kHz (recorded every 0.5 ms): halving control_dt halves
    max |M − closed form| (ratios within 2 ± 0.2), and at 1 kHz it is below 5e-4 while the
    closed form moves by more than 0.05 (measured: 1.9e-4 / 1.8e-4 body / inertial)."""
    runs = [_sampled(ur5, cdt, frame) for cdt in (2e-3, 1e-3, 5e-4)]
    for r in runs:
        assert isinstance(r, PoseSimResult)
        assert r.meta["mode"] == "sampled" and not r.limit_flags.any() and r.n_damped == 0
    dev = [r.deviation() for r in runs]
    assert dev[0] / dev[1] == pytest.approx(2.0, abs=0.2)
    assert dev[1] / dev[2] == pytest.approx(2.0, abs=0.2)
    assert dev[1] < 5e-4
    assert np.abs(runs[1].predicted - runs[1].predicted[0]).max() > 5e-2


def test_rigid_body_sampled_is_first_order_too():
    """A free body (Λ⁺, W_X) under the held screw rate, dual-number gains: the same halving."""
    prog = PoseLine([1, 0, 0, 0], [0, 0, 0], quat.from_axis_angle([0, 1, 0], 1.0), [1, 0, 0], 2.0)
    lam0 = quat.from_axis_angle([1.0, 0.5, 0.0], 1.1)
    dev = []
    for cdt in (2e-3, 1e-3):
        ctrl = PoseController(prog, K=(4.0, 1.2), L=(8.0, -2.0))
        r = simulate(RigidBody(), ctrl, (lam0, [0.3, -0.2, 0.1]), [0.2, -0.1, 0.3, 0.1, 0.0, -0.2],
                     duration=1.0, dt=5e-4, mode="sampled", control_dt=cdt)  # fmt: skip
        dev.append(r.deviation())
    assert dev[0] / dev[1] == pytest.approx(2.0, abs=0.2) and dev[1] < 1e-3


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_sampled_loop_is_the_three_documented_calls_with_the_exact_hold(ur5, frame):
    """control_dt = 2 dt: the recorded joints, commands and controller states are those of the
    loop written here (the controller every 2 ms, the joints advanced exactly every 1 ms)."""
    h, ratio, n = 1e-3, 2, 120
    res = _sampled(ur5, ratio * h, frame, dt=h, duration=n * h)
    ctrl = PoseController(_program(ur5), *GAINS, frame=frame)
    ur5.reset_sign()
    ur5.capture_posture(Q0)
    q, dq = Q0.copy(), np.zeros(6)
    s = ur5.end_link(q, dq)
    ctrl.reset(0.0, s.lam, s.pos, s.omega_body, s.v_body)
    qs, dqs, cmds, tens = [], [], [], []
    cmd = ddq = states = None
    for k in range(n + 1):
        qs.append(q)
        dqs.append(dq)
        if k % ratio == 0 and k < n:
            states = ctrl.current_states()
            s = ur5.end_link(q, dq)
            cmd = ctrl.update(k * h, s.lam, s.pos, s.omega_body, s.v_body, ratio * h)
            ddq = ur5.pose_joint_accelerations(q, dq, cmd)
        cmds.append(cmd)
        tens.append(states if k < n else ctrl.current_states())
        q, dq = q + dq * h + 0.5 * ddq * h**2, dq + ddq * h
    np.testing.assert_allclose(res.q, np.array(qs), rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.dq, np.array(dqs), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.hstack((res.eps, res.accel)), np.array(cmds), rtol=0,
                               atol=1e-12)  # fmt: skip
    tens = np.array(tens)
    np.testing.assert_allclose(np.stack((res.tensor, res.tensor_dual, res.omega0, res.v0), -1),
                               tens, rtol=0, atol=1e-12)  # fmt: skip
    # the command is held: it changes only at the samples
    assert np.array_equal(res.accel[1::2], res.accel[0:-1:2])
    assert not res.limit_flags.any()


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_torque_plant_realizes_the_q_ddot_at_a_sample_then_holds_the_torque(ur5, plant):
    """plant="pinocchio" / "mujoco" (perfect model): at each sample the realized q̈ is
    pose_joint_accelerations of the recorded command (≤ 1e-10, measured 4e-14); between samples
    the torque is held and q̈ drifts from it (> 1e-7, measured 7e-6); the deviation from the
    closed form is within 10 % of the kinematic run's (measured 3 % smaller)."""
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    res = _sampled(ur5, 2e-3, dt=1e-3, duration=0.3, plant=plant)
    kin = _sampled(ur5, 2e-3, dt=1e-3, duration=0.3)
    assert res.meta["dynamics"]["engine"] == plant and res.meta["control_dt"] == 2e-3
    cmd = np.hstack((res.eps, res.accel))
    want = np.array([ur5.pose_joint_accelerations(res.q[i], res.dq[i], cmd[i])
                     for i in range(len(res.t))])  # fmt: skip
    gap = np.abs(res.ddq - want).max(axis=1)
    assert gap[0:-1:2].max() <= 1e-10
    assert gap[1::2].min() > 1e-7
    assert res.deviation() == pytest.approx(kin.deviation(), rel=0.1)


def test_sampled_run_saves_and_loads(ur5, tmp_path):
    """A saved run says mode="sampled" and its control_dt; error, closed form, Δr survive."""
    res = _sampled(ur5, 1e-3, dt=1e-3, duration=0.05)
    back = PoseSimResult.load(res.save(tmp_path / "run.npz"))
    assert back.meta["mode"] == "sampled" and back.meta["control_dt"] == pytest.approx(1e-3)
    for name in ("error", "predicted", "position_error", "q", "accel"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))


def _orientation(m):
    s = m.end_link(Q0, np.zeros(6))
    return OrientationController(ConstantOrientation(s.lam), k=4.0, l=8.0)


BAD = [
    ({"mode": "sampled", "control_dt": 1.5e-3}, "integer multiple"),  # not a multiple of dt
    ({"mode": "sampled", "control_dt": 5e-4}, "integer multiple"),  # shorter than dt
    ({"mode": "sampled", "control_dt": 0.0}, "positive"),
    ({"mode": "sampled", "control_dt": float("nan")}, "control_dt"),
    ({"mode": "stepped"}, "mode"),
    ({"mode": "sampled", "plant": DynamicsPlant, "torque_dt": 3e-3}, "torque_dt"),
]


@pytest.mark.parametrize("kw, words", BAD)
def test_bad_sampled_arguments_give_the_orientation_loops_errors(ur5, kw, words):
    """Each bad set-up raises our exception with a message naming it, of the same type as the
    orientation sampled loop raises for it (dt = 1 ms)."""
    kw = dict(kw)
    raised = []
    for ctrl in (_orientation(ur5), PoseController(_program(ur5), *GAINS)):
        args = dict(kw)
        system = ur5
        if args.pop("plant", None) is not None:
            system = None
            args["plant"] = DynamicsPlant(ur5, torque_dt=args.pop("torque_dt"))
        with warnings.catch_warnings(), pytest.raises(Exception) as info:
            warnings.simplefilter("ignore")
            simulate(system, ctrl, Q0, duration=0.01, dt=1e-3, **args)
        raised.append(info.value)
    assert type(raised[0]) is type(raised[1])
    assert type(raised[1]).__module__ == "manipquat.exceptions"
    assert words in str(raised[1])


@pytest.mark.parametrize("kw, duration", [({"tensor_min": 0.9999}, 0.4),
                                          ({"omega0_limit": 1e-4}, 0.1)])  # fmt: skip
def test_recovery_in_both_loops_reanchors_the_closed_form(ur5, kw, duration):
    """A runaway threshold the run crosses (t < tensor_min = 0.9999, a few times; ω0 < −1e-4,
    at every step) makes the controller re-initialize (T = 1, W0 = 0): both loops flag the same
    samples, record T = 1 there, and re-anchor the closed form there (continuous ≤ 1e-9, sampled
    ≤ 5e-4 from it). The continuous loop used to re-anchor at t + h, a rounding after the
    recorded time, and the closed form refused the negative time."""
    runs = {}
    for mode in ("continuous", "sampled"):
        ctrl = PoseController(_program(ur5), *GAINS, **kw)
        runs[mode] = simulate(ur5, ctrl, Q0, duration=duration, dt=1e-3, mode=mode)
    cont, samp = runs["continuous"], runs["sampled"]
    rec = np.flatnonzero(cont.recovered[:-1])  # the last sample has no update to recover in
    assert len(rec) >= 3 and np.array_equal(rec, np.flatnonzero(samp.recovered))
    assert samp.n_recoveries == len(rec)
    np.testing.assert_array_equal(samp.tensor[rec], 1.0)
    np.testing.assert_allclose(samp.predicted[rec], samp.error[rec], rtol=0, atol=1e-14)
    assert cont.deviation() <= 1e-9 and samp.deviation() <= 5e-4


def test_mujoco_runs_a_pose_controller_sampled_by_default(ur5):
    """mode=None picks what it picks for orientation: sampled for MuJoCo (which steps itself),
    the same numbers as mode="sampled"; continuous for the kinematic arm."""
    pytest.importorskip("mujoco")
    ctrl = PoseController(_program(ur5), *GAINS)
    auto = simulate(ur5, ctrl, Q0, duration=0.02, dt=1e-3, plant="mujoco")
    ctrl = PoseController(_program(ur5), *GAINS)
    same = simulate(ur5, ctrl, Q0, duration=0.02, dt=1e-3, plant="mujoco", mode="sampled")
    assert auto.meta["mode"] == "sampled"
    np.testing.assert_array_equal(auto.q, same.q)
    ctrl = PoseController(_program(ur5), *GAINS)
    assert simulate(ur5, ctrl, Q0, duration=0.02, dt=1e-3).meta["mode"] == "continuous"
