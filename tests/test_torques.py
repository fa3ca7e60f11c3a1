"""Computed torque, gravity compensation and effort limits (robot/dynamics.py).

References independent of the RNEA the library calls: Pinocchio's CRBA mass matrix and
nonLinearEffects, its ABA (the inverse map), finite differences of the potential energy, the
URDF file read as XML, and the full (unreduced) model.
"""

from __future__ import annotations

import pickle
import sys
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from manipquat import Manipulator
from manipquat.exceptions import InvalidJointStateError, InvalidValueError
from manipquat.robot.dynamics import RigidBodyDynamics

UR5_WRIST = ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


@pytest.fixture(scope="module")
def ur5() -> Manipulator:
    return Manipulator.from_example_robot_data("ur5")


@pytest.fixture(scope="module")
def wrist() -> Manipulator:
    return Manipulator.wrist()


def _state(m: Manipulator, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = m.reference_q + 0.5 * rng.standard_normal(m.nq)
    return q, rng.standard_normal(m.nq), 3.0 * rng.standard_normal(m.nq)


@pytest.mark.parametrize("name", ["ur5", "wrist"])
def test_torques_equal_crba_mass_matrix_and_nonlinear_effects(name, ur5, wrist) -> None:
    """τ = M(q) q̈ + h(q, q̇) with M from CRBA and h from nonLinearEffects (other algorithms)."""
    m = ur5 if name == "ur5" else wrist
    d = m.model.createData()
    for seed in range(5):
        q, dq, ddq = _state(m, seed)
        M = pin.crba(m.model, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(m.model, d, q, dq)
        tau = m.torques(q, dq, ddq, limit=False)
        assert np.allclose(tau, M @ ddq + h, rtol=0, atol=1e-10 * (1 + np.abs(tau).max()))
        assert np.allclose(m.dynamics.mass_matrix(q), M, atol=1e-12)


def test_forward_dynamics_inverts_the_computed_torque(ur5) -> None:
    """ABA(q, q̇, RNEA(q, q̇, q̈)) = q̈: the two maps are inverse to rounding."""
    for seed in range(5):
        q, dq, ddq = _state(ur5, seed)
        tau = ur5.torques(q, dq, ddq, limit=False)
        assert np.allclose(ur5.dynamics.forward(q, dq, tau), ddq, atol=1e-9)


def test_gravity_torque_is_the_gradient_of_the_potential_energy(ur5) -> None:
    """g(q) = ∂V/∂q (central differences of Pinocchio's potential energy), and the arm at rest."""
    d = ur5.model.createData()
    q = _state(ur5, 3)[0]
    h = 1e-6
    grad = np.empty(ur5.nq)
    for j in range(ur5.nq):
        e = np.zeros(ur5.nq)
        e[j] = h
        grad[j] = (
            pin.computePotentialEnergy(ur5.model, d, q + e)
            - pin.computePotentialEnergy(ur5.model, d, q - e)
        ) / (2 * h)
    g = ur5.gravity_torques(q)
    assert np.allclose(g, grad, atol=1e-6)
    assert np.allclose(ur5.torques(q, np.zeros(6), np.zeros(6), limit=False), g, atol=1e-12)
    # without gravity: τ = M q̈ + C q̇
    q, dq, ddq = _state(ur5, 4)
    full = ur5.torques(q, dq, ddq, limit=False)
    assert np.allclose(ur5.torques(q, dq, ddq, gravity=False, limit=False), full - ur5.gravity_torques(q),
                       atol=1e-12)  # fmt: skip


def test_effort_limits_come_from_the_urdf(ur5) -> None:
    """effort_limit = the <limit effort=...> of each controlled joint, read from the file."""
    root = ET.parse(ur5.urdf_path).getroot()
    effort = {j.get("name"): float(j.find("limit").get("effort")) for j in root.iter("joint")
              if j.find("limit") is not None}  # fmt: skip
    assert ur5.effort_limit.tolist() == [effort[n] for n in ur5.joint_names]


def test_a_torque_beyond_the_limits_is_scaled_and_flagged(ur5) -> None:
    """Beyond τ_max the whole τ is scaled, its direction kept, so that max |τ_j|/τ_max,j = 1."""
    q, dq, ddq = _state(ur5, 1)
    raw = ur5.torques(q, dq, 100.0 * ddq, limit=False)
    lim = ur5.effort_limit
    assert np.max(np.abs(raw) / lim) > 1.0
    tau = ur5.torques(q, dq, 100.0 * ddq)
    assert ur5.last_torque_limited
    assert np.max(np.abs(tau) / lim) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(tau * (np.abs(raw) / lim).max(), raw, rtol=1e-12)
    small = ur5.torques(q, dq, 0.01 * ddq)
    assert not ur5.last_torque_limited
    assert np.array_equal(small, ur5.torques(q, dq, 0.01 * ddq, limit=False))


def test_locked_joints_carry_their_links(ur5) -> None:
    """The reduced wrist's torques are the full arm's wrist rows with the locked joints at rest."""
    w = Manipulator.from_example_robot_data("ur5", controlled_joints=UR5_WRIST)
    q, dq, ddq = _state(w, 2)
    full_q = w.full_reference_q.copy()
    idx = [list(w.full_joint_names).index(n) for n in UR5_WRIST]
    full_q[idx] = q
    fdq, fddq = np.zeros(6), np.zeros(6)
    fdq[idx], fddq[idx] = dq, ddq
    ref = pin.rnea(ur5.full_model, ur5.full_model.createData(), full_q, fdq, fddq)[idx]
    assert np.allclose(w.torques(q, dq, ddq, limit=False), ref, atol=1e-10)


def test_payload_adds_the_gravity_torque_of_a_point_mass(wrist) -> None:
    """The gravity torque with a payload = g + J_pᵀ (−m g_vec): the point mass at p in the end frame."""
    mass, com = 0.3, np.array([0.02, -0.01, 0.12])
    dyn = RigidBodyDynamics(wrist, payload_mass=mass, payload_com=com)
    q = np.array([0.4, -0.3, 0.7])
    md = wrist.model
    d = md.createData()
    pin.forwardKinematics(md, d, q)
    pin.updateFramePlacements(md, d)
    J = pin.computeFrameJacobian(md, d, q, wrist.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    R = d.oMf[wrist.frame_id].rotation
    # linear Jacobian of the point p: v_p = v_o + ω × (R com)
    r = R @ com
    Jp = J[:3] - np.cross(r, J[3:].T).T
    expect = wrist.gravity_torques(q) + Jp.T @ (-mass * md.gravity.linear)
    assert np.allclose(dyn.gravity_torques(q), expect, atol=1e-12)


def test_scaling_every_mass_scales_the_torque(wrist) -> None:
    """RNEA is linear in the inertias: all masses × s gives τ × s."""
    q, dq, ddq = _state(wrist, 5)
    dyn = RigidBodyDynamics(wrist, mass_scale=1.2)
    assert np.allclose(dyn.torques(q, dq, ddq, limit=False),
                       1.2 * wrist.torques(q, dq, ddq, limit=False), atol=1e-13)  # fmt: skip
    assert wrist.dynamics.model is wrist.model  # the nominal model is not copied


def test_bad_input_is_refused(wrist) -> None:
    """Wrong shapes and non-finite values raise our errors; bad perturbations too."""
    with pytest.raises(InvalidJointStateError):
        wrist.torques([0.0, 0.0], np.zeros(3), np.zeros(3))
    with pytest.raises(InvalidJointStateError):
        wrist.torques(np.zeros(3), np.zeros(3), [0.0, np.nan, 0.0])
    with pytest.raises(InvalidValueError):
        RigidBodyDynamics(wrist, mass_scale=[1.0, -1.0, 1.0])
    with pytest.raises(InvalidValueError):
        RigidBodyDynamics(wrist, payload_mass=-1.0)


def test_pickled_manipulator_keeps_its_torques(wrist) -> None:
    """A copy made by pickle computes the same torques."""
    q, dq, ddq = _state(wrist, 6)
    tau = wrist.torques(q, dq, ddq)
    twin = pickle.loads(pickle.dumps(wrist))
    assert np.array_equal(twin.torques(q, dq, ddq), tau)


def _continuous_wrist(tmp_path: Path) -> Manipulator:
    """The wrist with a continuous γ joint: Pinocchio's q is (α, β, cos γ, sin γ)."""
    text = Manipulator.wrist().urdf_path.read_text()
    start = text.index('<joint name="gamma_joint" type="revolute">')
    end = text.index("</joint>", start)
    block = text[start:end].replace('type="revolute"', 'type="continuous"')
    urdf = tmp_path / "wrist_cont.urdf"
    urdf.write_text(text[:start] + block + text[end:])
    return Manipulator.from_urdf(urdf, "end_link")


def _torque_stream(m: Manipulator, seed: int, steps: int) -> np.ndarray:
    """τ and the limit flag of ``steps`` random states, about half of them beyond the limits."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(steps):
        q, dq, ddq = m.reference_q + rng.standard_normal(m.nq), rng.standard_normal(m.nq), \
            rng.standard_normal(m.nq) * (1e4 if k % 2 else 1.0)  # fmt: skip
        tau = m.torques(q, dq, ddq, gravity=bool(k % 3))
        rows.append(np.concatenate([tau, [m.last_torque_limited]]))
    return np.array(rows)


@pytest.mark.parametrize("robot", ["ur5", "continuous wrist"])
def test_two_threads_on_one_manipulator_get_the_single_thread_torques(robot, tmp_path) -> None:
    """Two threads computing torques on one Manipulator, the interpreter switching every
    microsecond: each thread's τ and last_torque_limited equal its single-thread run bit for
    bit (a continuous joint: the conversion to Pinocchio's q goes through a buffer)."""
    m = (
        Manipulator.from_example_robot_data("ur5")
        if robot == "ur5"
        else _continuous_wrist(tmp_path)
    )
    steps = 300
    alone = [_torque_stream(m, seed, steps) for seed in (1, 2)]
    got: list = [None, None]

    def work(i: int) -> None:
        got[i] = _torque_stream(m, i + 1, steps)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    finally:
        sys.setswitchinterval(old)
    for i in range(2):
        np.testing.assert_array_equal(got[i], alone[i])
    assert 0 < alone[0][:, -1].sum() < steps  # some steps limited, some not


def test_the_limit_flag_belongs_to_the_calling_thread(ur5) -> None:
    """Thread A's torque is limited; thread B then computes an unlimited one: A still reads
    last_torque_limited = True, B reads False (and the dynamics objects are per thread)."""
    q, dq, ddq = _state(ur5, 1)
    out: dict = {}
    limited, unlimited = threading.Event(), threading.Event()

    def a() -> None:
        ur5.torques(q, dq, 100.0 * ddq)
        limited.set()
        unlimited.wait(5)
        out["a"] = ur5.last_torque_limited
        out["dyn"] = ur5.dynamics

    th = threading.Thread(target=a)
    th.start()
    limited.wait(5)
    ur5.torques(q, dq, 0.01 * ddq)
    unlimited.set()
    th.join()
    assert out["a"] is True and ur5.last_torque_limited is False
    assert out["dyn"] is not ur5.dynamics and out["dyn"].model is ur5.dynamics.model


def test_a_torque_that_overflows_raises_instead_of_returning_nan():
    """Finite but huge accelerations make RNEA overflow: our error, not a NaN torque."""
    from manipquat.exceptions import InvalidValueError

    m = Manipulator.from_example_robot_data("ur5")
    with pytest.raises(InvalidValueError, match="overflows"):
        m.torques(m.reference_q, np.zeros(6), np.full(6, 1e308))
