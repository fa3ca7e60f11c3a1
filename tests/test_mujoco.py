"""MuJoCo as the plant (sim/mujoco.py): the model from the same URDF, measurements from MuJoCo.

Without MuJoCo these tests are skipped, except where the environment variable CI is set: there
the test extra installs MuJoCo, and its absence is a failure.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

try:
    import mujoco  # noqa: F401
except ImportError:
    if os.environ.get("CI"):
        pytest.fail("CI: MuJoCo is missing; the test extra must install it", pytrace=False)
    pytest.skip(
        "MuJoCo is not installed (pip install 'manipquat[mujoco]')", allow_module_level=True
    )

from manipquat import Manipulator, OrientationController, simulate
from manipquat.exceptions import ConfigError, RobotModelError
from manipquat.programs import PlaneEulerTurn
from manipquat.sim.mujoco import MujocoPlant, mujoco_model

UR5_WRIST = ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
DQ0 = np.array([0.2, -0.1, 0.3])


@pytest.fixture(scope="module")
def ur5_wrist() -> Manipulator:
    return Manipulator.from_example_robot_data("ur5", controlled_joints=UR5_WRIST)


def _robot(name: str) -> Manipulator:
    if name == "wrist":
        return Manipulator.wrist()
    if name in ("ur5", "panda"):
        return Manipulator.from_example_robot_data(name)
    return Manipulator.from_example_robot_data("ur5", controlled_joints=UR5_WRIST)


@pytest.mark.parametrize("name", ["wrist", "ur5", "ur5_wrist", "panda"])
def test_kinematics_and_dynamics_agree_with_pinocchio(name) -> None:
    """λ, ω_X, ω_ξ, J_X, J̇_X q̇ from MuJoCo's data equal Pinocchio's to 1e-12 (Panda: a hand
    whose inertia is not aligned with its frame, and finger joints coupled by a mimic); so do the
    forward dynamics under a torque and MuJoCo's inverse dynamics (locked joints included)."""
    m = _robot(name)
    p = MujocoPlant(m)
    pm = MujocoPlant(m, torque_source="mujoco")
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = m.reference_q + 0.5 * rng.standard_normal(m.nq)
        dq = rng.standard_normal(m.nq)
        k, s = p.kinematics(q, dq), m.end_link(q, dq)
        lam = k.lam if float(k.lam @ s.lam) > 0 else -k.lam
        assert np.abs(lam - s.lam).max() < 1e-12
        assert np.abs(k.omega_body - s.omega_body).max() < 1e-12
        assert np.abs(k.omega_inertial - s.omega_inertial).max() < 1e-12
        assert np.abs(k.jac_body - s.jac_body).max() < 1e-12
        assert np.abs(k.drift_body - s.drift_body).max() < 1e-12
        ddq = 3.0 * rng.standard_normal(m.nq)
        tau = m.torques(q, dq, ddq, limit=False)
        assert np.abs(p.forward(q, dq, tau) - ddq).max() < 1e-9
        assert np.abs(pm.command(q, dq, ddq) - tau).max() < 1e-10 * (1 + np.abs(tau).max())


def _run(m: Manipulator, dt: float, plant=None, **kw):
    q0 = m.reference_q + 0.2
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 2.0, start=m.end_link(q0, DQ0).lam)
    system = m if plant is None or isinstance(plant, str) else None  # a plant object: alone
    return simulate(system, OrientationController(prog, 4.0, 8.0), q0=q0, dq0=DQ0,
                    duration=1.0, dt=dt, plant=plant, **kw)  # fmt: skip


def test_closed_loop_follows_the_closed_form_within_the_sampling_error(ur5_wrist) -> None:
    """At 1 kHz MuJoCo's loop deviates from the closed form as the sampled kinematic loop does
    (the sampling error), and the deviation halves with the period."""
    r1 = _run(ur5_wrist, 1e-3, plant="mujoco")
    r2 = _run(ur5_wrist, 2e-3, plant="mujoco")
    kin = _run(ur5_wrist, 1e-3, mode="sampled")
    d1, d2, dk = (float(np.nanmax(r.health)) for r in (r1, r2, kin))
    assert r1.meta["mode"] == "sampled" and r1.meta["dynamics"]["engine"] == "mujoco"
    assert 0.8 * dk < d1 < 1.25 * dk
    assert 1.8 < d2 / d1 < 2.2
    # MuJoCo's inverse dynamics as the torque: the same run
    rm = _run(ur5_wrist, 1e-3, plant=MujocoPlant(ur5_wrist, torque_source="mujoco"))
    assert np.abs(rm.mu - r1.mu).max() < 1e-9


class _FlippingPlant(MujocoPlant):
    """A MuJoCo plant whose measured quaternion has a random sign."""

    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self.rng = np.random.default_rng(7)

    def measure(self, q, dq):
        meas = super().measure(q, dq)
        if self.rng.random() < 0.5:
            meas.lam = -meas.lam
        return meas


def test_sign_flips_of_the_measured_quaternion_change_nothing(ur5_wrist) -> None:
    """Random signs of MuJoCo's xquat: the simulated run and a user's own loop are unchanged."""
    a = _run(ur5_wrist, 1e-3, plant="mujoco")
    b = _run(ur5_wrist, 1e-3, plant=_FlippingPlant(ur5_wrist))
    assert np.array_equal(a.q, b.q)
    # the loop a user writes around MuJoCo: read, update, torques, step
    m = ur5_wrist
    q0 = m.reference_q + 0.2
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 2.0, start=m.end_link(q0, DQ0).lam)
    rng = np.random.default_rng(3)
    finals = []
    for flip in (False, True):
        plant = MujocoPlant(m)
        plant.reset(q0, DQ0, dt=1e-3)
        ctrl = OrientationController(prog, 4.0, 8.0)
        taus = []
        for k in range(300):
            q, dq, lam, om = plant.read()
            if flip and rng.random() < 0.5:
                lam = -lam
            if k == 0:
                ctrl.reset(0.0, lam, om)
            eps = ctrl.update(k * 1e-3, lam, om, 1e-3)
            tau = m.torques(q, dq, m.joint_accelerations(q, dq, eps))
            taus.append(tau)
            plant.step(tau)
        finals.append(np.array(taus))
    assert np.abs(finals[0] - finals[1]).max() < 1e-12


def test_a_model_of_your_own(ur5_wrist) -> None:
    """A user's MjModel with the end body named: the same run; an unknown body is refused."""
    model = mujoco_model(ur5_wrist, dt=1e-3)
    a = _run(ur5_wrist, 1e-3, plant="mujoco")
    b = _run(ur5_wrist, 1e-3, plant=MujocoPlant(ur5_wrist, model, body="tool0"))
    assert np.abs(a.mu - b.mu).max() < 1e-12
    with pytest.raises(RobotModelError, match="wrist_3_link"):
        MujocoPlant(ur5_wrist, model, body="flange")
    # its own time step differs from dt: refused, not run with MuJoCo's step
    with pytest.raises(ConfigError, match="timestep"):
        _run(ur5_wrist, 1e-3, plant=MujocoPlant(ur5_wrist, mujoco_model(ur5_wrist, dt=2e-3)))


@pytest.mark.filterwarnings("ignore::manipquat.exceptions.JointLimitWarning")
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_simulates_own_loop_gives_the_general_loops_numbers(ur5_wrist, frame) -> None:
    """The MuJoCo loop of simulate (its default set-up) records what the general loop records,
    field by field (1e-12), in either law frame, on a fast turn that hits the acceleration
    limit: flags, saturation and the health figure included."""
    m = ur5_wrist
    q0 = m.reference_q + 0.2
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 0.3, start=m.end_link(q0, DQ0).lam)
    runs = []
    for fused in (True, False):
        p = MujocoPlant(m)
        p.fused = fused
        ctrl = OrientationController(prog, 4.0, 8.0, frame=frame)
        runs.append(simulate(None, ctrl, q0=q0, dq0=DQ0, duration=0.3, plant=p))
        own = p.fused_loop(ctrl, "sampled", 1, "state", (None, None, None))
        assert (own is not None) == fused  # the run took simulate's own loop, or not
    a, b = runs
    assert a.saturated.any() and a.linear.any()
    for f in ("q", "dq", "ddq", "lam", "lam_prog", "omega", "eps", "tensor", "omega0",
              "singularity", "mu", "health"):  # fmt: skip
        x, y = getattr(a, f), getattr(b, f)
        assert np.abs(x - y).max() < 1e-12 * (1.0 + np.abs(y).max()), f
    for f in ("limit_flags", "saturated", "damped", "recovered", "linear"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert a.meta["anchors"] == b.meta["anchors"]


def test_a_loop_on_the_joint_state_matches_the_loop_on_mujocos_measurements(ur5_wrist) -> None:
    """MujocoPlant.joints + FastLoop (λ, ω from the library's kinematics of MuJoCo's joint
    state) commands the torques of the read() loop (λ, ω from MuJoCo's xquat and
    mj_objectVelocity): the two kinematics agree to 1e-12, so the runs do to rounding."""
    from manipquat.sim.fast import FastLoop

    m, dt = ur5_wrist, 1e-3
    q0 = m.reference_q + 0.2
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 2.0, start=m.end_link(q0, DQ0).lam)
    runs = []
    for fused in (False, True):
        plant = MujocoPlant(m)
        plant.reset(q0, DQ0, dt=dt)
        ctrl = OrientationController(prog, 4.0, 8.0)
        ctrl.reset(0.0, *plant.read()[2:])
        loop = FastLoop(m, ctrl) if fused else None
        taus = []
        for k in range(300):
            if loop is not None:
                q, dq = plant.joints()
                tau = m.torques(q, dq, loop.step(k * dt, q, dq, dt))
            else:
                q, dq, lam, om = plant.read()
                tau = m.torques(
                    q, dq, m.joint_accelerations(q, dq, ctrl.update(k * dt, lam, om, dt))
                )
            taus.append(tau)
            plant.step(tau)
        runs.append(np.array(taus))
    assert np.abs(runs[0] - runs[1]).max() < 1e-9 * np.abs(runs[0]).max()


def test_an_unstable_mujoco_state_raises_and_writes_no_log(tmp_path, monkeypatch) -> None:
    """A torque MuJoCo cannot integrate makes mj_step warn and reset its data: the plant raises
    our error (a loop would otherwise go on from the model's initial state without a word), and
    MuJoCo's MUJOCO_LOG.TXT is not written into the current folder."""
    from manipquat.exceptions import InvalidJointStateError

    monkeypatch.chdir(tmp_path)
    m = Manipulator.wrist()
    p = MujocoPlant(m)
    p.reset(np.array([0.3, 0.2, -0.4]), dt=1e-3)
    with pytest.raises(InvalidJointStateError, match="unstable"):
        for _ in range(64):
            p.read()
            p.step(np.full(3, 1e200))
    assert list(tmp_path.iterdir()) == []
    p.reset(np.array([0.3, 0.2, -0.4]), dt=1e-3)  # a reset starts a clean count
    for _ in range(64):
        p.read()
        p.step(np.zeros(3))
