"""The torque-driven plant: computed torque into Pinocchio's forward dynamics (sim/dynamics.py).

Properties: with a perfect model in continuous time the loop is the kinematic one; a held torque
deviates from the closed form by O(Δt) (halving the period halves it), and a faster torque loop
removes most of it; a model mismatch keeps the error bounded and health shows it; friction, the
torque channel and the effort limits act as documented.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

from manipquat import Manipulator, OrientationController, simulate
from manipquat.exceptions import ConfigError
from manipquat.programs import PlaneEulerTurn
from manipquat.sim.dynamics import (
    DynamicsPlant,
    Friction,
    ModelMismatch,
    TorqueChannel,
)

Q0 = np.array([0.3, 0.2, -0.4])
DQ0 = np.array([0.2, -0.1, 0.3])


@pytest.fixture(scope="module")
def wrist() -> Manipulator:
    return Manipulator.wrist()


@pytest.fixture(scope="module")
def ur5_wrist() -> Manipulator:
    return Manipulator.from_example_robot_data(
        "ur5", controlled_joints=["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    )


def _ctrl(m: Manipulator, q0: np.ndarray) -> OrientationController:
    lam0 = m.end_link(q0, DQ0).lam
    return OrientationController(PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 2.0, start=lam0),
                                 4.0, 8.0)  # fmt: skip


@pytest.mark.parametrize("robot", ["wrist", "ur5_wrist"])
def test_continuous_perfect_model_is_the_kinematic_loop(robot, wrist, ur5_wrist) -> None:
    """Continuous time, exact model: ABA(RNEA(q̈)) = q̈, so μ(t) is the kinematic plant's."""
    m = wrist if robot == "wrist" else ur5_wrist
    q0 = Q0 if robot == "wrist" else m.reference_q + 0.2
    a = simulate(m, _ctrl(m, q0), q0, DQ0, duration=1.0, dt=2e-3)
    b = simulate(m, _ctrl(m, q0), q0, DQ0, duration=1.0, dt=2e-3, plant="pinocchio")
    assert b.meta["dynamics"]["engine"] == "pinocchio"
    assert np.abs(a.mu - b.mu).max() < 1e-12
    assert np.nanmax(b.health) < 1e-9


def _sampled(m: Manipulator, cdt: float, **kw) -> float:
    plant = kw.pop("plant", None) or DynamicsPlant(m, **kw)
    r = simulate(plant, _ctrl(m, Q0), Q0, DQ0, duration=1.0, dt=2.5e-4, mode="sampled",
                 control_dt=cdt)  # fmt: skip
    return float(np.nanmax(r.health))


def test_held_torque_deviation_halves_with_the_period(wrist) -> None:
    """A torque held over Δt deviates by O(Δt): 2 ms → 1 ms halves it; it exceeds the kinematic one."""
    d2 = _sampled(wrist, 2e-3)
    d1 = _sampled(wrist, 1e-3)
    kin = _sampled(wrist, 1e-3, plant=wrist)
    assert 1.7 < d2 / d1 < 2.3
    assert d1 > 5.0 * kin  # under gravity the held torque costs more than the held q̈


def test_faster_torque_loop_gains_on_the_wrist_under_gravity(wrist) -> None:
    """A 4 kHz torque loop under the 1 kHz law (gravity, Coriolis re-evaluated) cuts the deviation."""
    held = _sampled(wrist, 1e-3)
    inner = _sampled(wrist, 1e-3, torque_dt=2.5e-4)
    assert inner < 0.5 * held


def test_mismatch_keeps_the_error_bounded_and_health_reports_it(ur5_wrist) -> None:
    """Masses ±20 % and a 0.5 kg payload: the error stays bounded; health shows the deviation."""
    m = ur5_wrist
    q0 = m.reference_q + 0.2
    mm = ModelMismatch.random(3, 0.2, seed=1, payload_mass=0.5, payload_com=(0.0, 0.0, 0.05))
    r = simulate(DynamicsPlant(m, mismatch=mm), _ctrl(m, q0), q0, DQ0, duration=4.0, dt=2e-3)
    exact = simulate(m, _ctrl(m, q0), q0, DQ0, duration=4.0, dt=2e-3, plant="pinocchio")
    assert np.nanmax(exact.health) < 1e-9
    assert 1e-3 < np.nanmax(r.health) < 0.2
    late = r.t >= 3.0
    assert r.error_angle[late].max() <= r.error_angle[r.t <= 2.0].max()  # not growing
    assert r.meta["dynamics"]["mismatch"]["payload_mass"] == 0.5


def test_viscous_friction_decelerates_by_the_inverse_mass_matrix(wrist) -> None:
    """Commanding q̈ = 0 with friction b: the arm realizes q̈ = −M⁻¹ b q̇ (M from CRBA)."""
    b = np.array([0.01, 0.02, 0.005])
    p = DynamicsPlant(wrist, friction=Friction(viscous=tuple(b)))
    ddq, _ = p.realize(Q0, DQ0, np.zeros(3))
    M = pin.crba(wrist.model, wrist.model.createData(), Q0)
    M = np.triu(M) + np.triu(M, 1).T
    assert np.allclose(ddq, -np.linalg.solve(M, b * DQ0), atol=1e-10)
    assert np.allclose(DynamicsPlant(wrist).realize(Q0, DQ0, [1.0, -2.0, 0.5])[0],
                       [1.0, -2.0, 0.5], atol=1e-10)  # fmt: skip


def test_torque_channel_delays_and_quantizes(wrist) -> None:
    """The applied torque is the command of `delay` steps ago, quantized to the resolution."""
    p = DynamicsPlant(wrist, torque=TorqueChannel(delay=2e-3, resolution=0.01))
    p.prepare("sampled", 1e-3, 1e-3)
    x = np.concatenate((Q0, DQ0))
    cmds, applied = [], []
    for k in range(6):
        tau = p.command(Q0, DQ0, np.array([1.0, 2.0, 3.0]) * (k + 1))
        cmds.append(np.round(tau / 0.01) * 0.01)
        applied.append(p.hold_command(x, tau, k * 1e-3))
    for k in range(2, 6):
        assert np.array_equal(applied[k], cmds[k - 2])
    with pytest.raises(ConfigError, match="sampled"):
        simulate(p, _ctrl(wrist, Q0), Q0, DQ0, duration=0.1, dt=1e-3)


def test_effort_limit_scales_and_flags(wrist) -> None:
    """A command beyond the effort limits is scaled to them and the step is flagged."""
    p = DynamicsPlant(wrist)
    tau = p.command(Q0, DQ0, np.array([40.0, -30.0, 20.0]))  # within accel_limit
    assert np.abs(tau).max() < 20.0
    tau = DynamicsPlant(Manipulator.wrist(accel_limit=np.inf)).command(Q0, DQ0, [1e5, 0.0, 0.0])
    assert np.abs(tau).max() == pytest.approx(20.0)
    p2 = DynamicsPlant(Manipulator.wrist(accel_limit=np.inf))
    _, flags = p2.realize(Q0, DQ0, [1e5, 0.0, 0.0])
    assert flags[2] == 1.0


def test_plant_choice_is_checked(wrist) -> None:
    """plant= picks the plant; wrong combinations are refused with our errors."""
    c = _ctrl(wrist, Q0)
    with pytest.raises(ConfigError, match="plant"):
        simulate(wrist, c, Q0, duration=0.1, plant="bullet")
    with pytest.raises(ConfigError, match="once"):
        simulate(wrist, c, Q0, duration=0.1, plant=DynamicsPlant(wrist))
    with pytest.raises(ConfigError, match="fast"):
        simulate(wrist, c, Q0, duration=0.1, mode="sampled", plant="pinocchio", engine="fast")
    with pytest.raises(ConfigError, match="torque_dt"):
        simulate(DynamicsPlant(wrist, torque_dt=3e-4), c, Q0, duration=0.1, dt=2.5e-4,
                 mode="sampled", control_dt=1e-3)  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = simulate(plant=DynamicsPlant(wrist), controller=c, q0=Q0, duration=0.1)
    assert r.meta["dynamics"]["engine"] == "pinocchio"


def test_the_pose_law_runs_through_the_torques() -> None:
    """The pose controller's q̈ goes through the computed torque: exact model, continuous time,
    the closed form still holds; a payload the model lacks breaks it (the torques are used)."""
    pose = pytest.importorskip("manipquat.control.pose")
    from manipquat.programs.pose import PoseLine

    m = Manipulator.from_example_robot_data("ur5")
    q0 = m.reference_q + np.array([0.1, -0.2, 0.3, 0.2, 0.3, -0.1])
    dq0 = np.array([0.3, -0.2, 0.4, 0.3, -0.3, 0.2])
    s = m.end_link(q0, dq0)
    prog = PoseLine(s.lam, s.pos, s.lam, s.pos + np.array([0.05, -0.04, 0.03]), 1.0)

    def run(plant):
        ctrl = pose.PoseController(prog, 8.0, 16.0, 10.0, 25.0)
        return simulate(None, ctrl, q0, dq0, duration=0.5, dt=2e-3, plant=plant)

    assert run(DynamicsPlant(m)).deviation() < 1e-8
    assert run(DynamicsPlant(m, mismatch=ModelMismatch(payload_mass=1.0))).deviation() > 1e-4


def test_demo_and_comparison_run_through_the_torques(tmp_path, capsys) -> None:
    """`manipquat demo --dynamics pinocchio` and the comparison harness's `dynamics` setting
    run the torque plant (recorded in the run's meta); the kinematic default does not."""
    from manipquat.cli import main
    from manipquat.cli.compare import Case, HarnessConfig, run_case
    from manipquat.sim import SimResult

    out = tmp_path / "run.npz"
    argv = ["demo", "--dynamics", "pinocchio", "--duration", "0.2", "--no-browser", "--out"]
    assert main([*argv, str(out)]) == 0
    assert SimResult.load(out).meta["dynamics"]["engine"] == "pinocchio"
    case = Case("wrist", 30.0, plant="wrist")
    torque = run_case("chelnokov", case, HarnessConfig(dynamics="pinocchio", duration=0.2))
    kin = run_case("chelnokov", case, HarnessConfig(duration=0.2))
    assert torque.result.meta["dynamics"]["engine"] == "pinocchio"
    assert "dynamics" not in kin.result.meta
    capsys.readouterr()


def test_an_effort_limit_is_named_as_such_in_the_warning():
    """A torque scaled to the URDF's effort limits is reported as the effort (or acceleration)
    limit of the torque plant, not as an acceleration limit alone (UR5 with no acceleration limit
    to speak of, driven hard enough for its 150 / 28 N m limits to bind)."""
    import warnings

    import manipquat as mq
    from manipquat.exceptions import JointLimitWarning
    from manipquat.programs import PlaneEulerTurn

    m = mq.Manipulator.from_example_robot_data("ur5", accel_limit=1e6)
    q0 = m.reference_q + 0.1
    lam = m.end_link(q0, np.zeros(6)).lam
    start = mq.quaternion.mul(mq.quaternion.from_axis_angle([0.2, 1, -0.4], 1.5), lam)
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 2.0, start=start)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = mq.simulate(m, mq.OrientationController(prog, 40.0, 800.0), q0, duration=0.02,
                          dt=1e-3, plant="pinocchio")
    assert run.limit_flags[:, 2].any()
    text = " ".join(str(w.message) for w in caught if issubclass(w.category, JointLimitWarning))
    assert "effort or acceleration limit first at t = 0 s" in text
