"""Manipulator: Pinocchio end-link kinematics and the map ε → q̈.

References: the analytic wrist formulas (3.7)–(3.11) (themselves checked against
Pinocchio in test_wrist.py), central finite differences along q(t) = q0 + q̇ t,
direct Pinocchio calls, and the defining equation J q̈ = ε − J̇ q̇.
"""

from __future__ import annotations

import importlib.resources
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from manipquat import quaternion as Q
from manipquat import wrist as W
from manipquat.exceptions import (
    FrameNotFoundError,
    InvalidJointStateError,
    InvalidValueError,
    JointNotFoundError,
    ManipQuatError,
    RobotFileNotFoundError,
    RobotModelError,
    ShapeError,
    SingularityWarning,
    UnknownRobotError,
)
from manipquat.kernels import kinematics as K
from manipquat.kernels._jit import interpreted
from manipquat.robot.manipulator import EXAMPLE_ROBOTS, EndLinkState, Manipulator
from manipquat.robot.reference import null_space_target

REPO = Path(__file__).resolve().parents[1]
URDF = REPO / "urdf" / "wrist3r.urdf"
TOL = 1e-12


@pytest.fixture(scope="module")
def wrist():
    return Manipulator.wrist()


@pytest.fixture(scope="module")
def ur5():
    return Manipulator.from_example_robot_data("ur5")


@pytest.fixture(scope="module")
def panda():
    return Manipulator.from_example_robot_data("panda")


def wrist_states(rng, n, min_cos_beta):
    """Seeded wrist states with |cos β| >= min_cos_beta, q̇ ∈ [−2, 2], q̈ ∈ [−5, 5]."""
    out = []
    while len(out) < n:
        q = np.array(
            [rng.uniform(-np.pi, np.pi), rng.uniform(-2.5, 2.5), rng.uniform(-np.pi, np.pi)]
        )
        if abs(np.cos(q[1])) >= min_cos_beta:
            out.append((q, rng.uniform(-2, 2, 3), rng.uniform(-5, 5, 3)))
    return out


def vee(s):
    return np.array([s[2, 1] - s[1, 2], s[0, 2] - s[2, 0], s[1, 0] - s[0, 1]]) / 2.0


def arm_states(m, rng, n, spread=0.6):
    """Seeded states around the reference posture, inside the joint limits."""
    lo, hi = m.lower, m.upper
    out = []
    for _ in range(n):
        q = np.clip(m.reference_q + rng.uniform(-spread, spread, m.nq), lo + 0.05, hi - 0.05)
        out.append((q, rng.uniform(-1.5, 1.5, m.nq)))
    return out


# ---------------------------------------------------------------------------
# Loading and properties
# ---------------------------------------------------------------------------


def test_packaged_wrist_urdf_equals_repository_file():
    """The package data file (importlib.resources) is byte-identical to urdf/wrist3r.urdf."""
    res = importlib.resources.files("manipquat").joinpath("data/wrist3r.urdf")
    assert res.read_bytes() == URDF.read_bytes()


def test_wrist_properties(wrist):
    """The wrist has 3 joints α, β, γ with the URDF limits and the default accel limit."""
    assert wrist.nq == 3
    assert wrist.joint_names == ("alpha_joint", "beta_joint", "gamma_joint")
    assert wrist.frame == "end_link"
    np.testing.assert_allclose(wrist.upper, [np.pi, 2.5, np.pi], atol=1e-8)
    np.testing.assert_allclose(wrist.lower, -wrist.upper)
    np.testing.assert_allclose(wrist.velocity_limit, 6.0)
    np.testing.assert_allclose(wrist.accel_limit, 50.0)
    np.testing.assert_array_equal(wrist.neutral(), np.zeros(3))
    assert wrist.locked_joint_names == ()
    # the returned arrays are copies
    wrist.upper[0] = 0.0
    assert wrist.upper[0] > 3


def test_accel_limit_forms():
    """accel_limit accepts a scalar, n values or a {joint: value} mapping, and rejects <= 0."""
    assert (Manipulator.wrist(accel_limit=7.0).accel_limit == 7.0).all()
    np.testing.assert_array_equal(
        Manipulator.wrist(accel_limit=[1, 2, 3]).accel_limit, [1.0, 2.0, 3.0]
    )
    np.testing.assert_array_equal(
        Manipulator.wrist(accel_limit={"beta_joint": 2.0}).accel_limit, [50.0, 2.0, 50.0]
    )
    assert np.isinf(Manipulator.wrist(accel_limit=np.inf).accel_limit).all()
    for bad in (0.0, -1.0, [1.0, 2.0], np.nan, "x"):
        with pytest.raises(InvalidValueError, match="accel_limit"):
            Manipulator.wrist(accel_limit=bad)


def test_example_robot_defaults(ur5, panda):
    """UR5: 6 joints, tool0, home posture; Panda: 7 joints (fingers locked), datasheet q̈ limits."""
    assert ur5.nq == 6 and ur5.frame == "tool0"
    np.testing.assert_allclose(
        ur5.reference_q, [0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0]
    )
    assert panda.nq == 7 and panda.frame == "panda_hand"
    assert panda.locked_joint_names == ("panda_finger_joint1", "panda_finger_joint2")
    np.testing.assert_allclose(panda.accel_limit, [15, 7.5, 10, 12.5, 15, 20, 20])
    assert panda.full_model.nq == 9
    assert set(EXAMPLE_ROBOTS) >= {"ur5", "panda"}


@pytest.mark.parametrize("name", sorted(EXAMPLE_ROBOTS))
def test_every_example_robot_loads_at_a_regular_home_posture(name):
    """Each known robot loads from example-robot-data; its home posture is not singular."""
    m = Manipulator.from_example_robot_data(name.upper())
    s = m.end_link(m.reference_q, np.zeros(m.nq))
    assert s.singularity > 0.5
    np.testing.assert_allclose(Q.to_matrix(s.lam), s.rotation, atol=1e-14)
    assert (m.lower < m.upper).all() and (m.velocity_limit > 0).all()


def test_unknown_robot_lists_choices():
    """An unknown example-robot-data name raises UnknownRobotError listing the names."""
    with pytest.raises(UnknownRobotError) as exc:
        Manipulator.from_example_robot_data("ur42")
    for name in ("ur5", "panda"):
        assert name in str(exc.value)
    assert isinstance(exc.value, ManipQuatError)


def test_missing_and_malformed_urdf(tmp_path):
    """A missing file raises RobotFileNotFoundError; a malformed one RobotModelError."""
    with pytest.raises(RobotFileNotFoundError) as exc:
        Manipulator.from_urdf(tmp_path / "nope.urdf", "tool")
    assert isinstance(exc.value, FileNotFoundError) and "nope.urdf" in str(exc.value)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(RobotModelError, match=r"bad\.urdf"):
        Manipulator.from_urdf(bad, "a")


def test_unknown_frame_lists_frames():
    """A frame not in the model raises FrameNotFoundError whose message lists the frames."""
    with pytest.raises(FrameNotFoundError) as exc:
        Manipulator.from_urdf(URDF, "flange")
    msg = str(exc.value)
    assert "flange" in msg and "end_link" in msg and "tool" in msg
    assert "end_link" in exc.value.choices


def test_joint_selection_errors():
    """Unknown joint names, both selections at once, and < 3 joints are rejected."""
    with pytest.raises(JointNotFoundError) as exc:
        Manipulator.wrist(locked_joints=["delta_joint"])
    assert "alpha_joint" in str(exc.value)
    with pytest.raises(InvalidValueError):
        Manipulator.wrist(locked_joints=["alpha_joint"], controlled_joints=["beta_joint"])
    with pytest.raises(RobotModelError, match="at least 3"):
        Manipulator.wrist(locked_joints=["alpha_joint"])
    with pytest.raises(InvalidJointStateError, match="reference_q"):
        Manipulator.wrist(reference_q=[0.0, 0.0])


def test_unsupported_joint_type_is_rejected():
    """A model with a free-flyer joint raises RobotModelError naming the joint and its type."""
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base_free")
    for k, jm in enumerate([pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ()]):
        jid = model.addJoint(jid, jm, pin.SE3.Identity(), f"j{k}")
    model.addBodyFrame("ee", jid, pin.SE3.Identity(), 0)
    with pytest.raises(RobotModelError, match=r"base_free.*FreeFlyer"):
        Manipulator(model, "ee")


def test_geometry_of_the_wrist_is_primitives(wrist):
    """The wrist's visual model loads lazily: 6 primitive geometries, no meshes, with colours."""
    vis = wrist.visual_model
    assert vis.ngeoms == 6
    for g in vis.geometryObjects:
        assert g.meshPath in ("", "BOX", "CYLINDER", "SPHERE") or not g.meshPath.endswith(
            (".stl", ".dae", ".obj")
        )
        assert g.meshColor[3] == 1.0
    vis2, col = wrist.load_geometry()
    assert vis2 is vis and col.ngeoms == 4  # the tool sphere is visual only


def test_model_without_urdf_has_no_geometry():
    """A Manipulator built from a bare pin.Model says why it has no geometry."""
    m = Manipulator(pin.buildModelFromUrdf(str(URDF)), "end_link")
    with pytest.raises(RobotModelError, match="no URDF path"):
        _ = m.visual_model


# ---------------------------------------------------------------------------
# Wrist against the analytic formulas
# ---------------------------------------------------------------------------


def test_wrist_end_link_matches_analytic_formulas(wrist):
    """end_link on the wrist equals (3.7)–(3.9), the Jacobians and drifts, at 1000 states."""
    wrist.reset_sign()
    for q, dq, _ in wrist_states(np.random.default_rng(1), 1000, 0.05):
        s = wrist.end_link(q, dq)
        np.testing.assert_allclose(s.lam, Q.align(W.orientation(q), s.lam), atol=TOL, rtol=0)
        np.testing.assert_allclose(s.rotation, Q.to_matrix(W.orientation(q)), atol=TOL, rtol=0)
        np.testing.assert_allclose(s.omega_body, W.omega_body(q, dq), atol=TOL, rtol=0)
        np.testing.assert_allclose(s.omega_inertial, W.omega_inertial(q, dq), atol=TOL, rtol=0)
        np.testing.assert_allclose(s.jac_body, W.jac_body(q), atol=TOL, rtol=0)
        np.testing.assert_allclose(s.jac_inertial, W.jac_inertial(q), atol=TOL, rtol=0)
        np.testing.assert_allclose(s.drift_body, W.drift_body(q, dq), atol=TOL, rtol=0)
        np.testing.assert_allclose(s.drift_inertial, W.drift_inertial(q, dq), atol=TOL, rtol=0)


def test_wrist_singularity_measure_is_sigma_min(wrist):
    """σ_min(J) = sqrt(1 − |sin β|) for the wrist, = numpy's SVD, and ≈ |cos β|/√2 near lock."""
    rng = np.random.default_rng(2)
    for q, dq, _ in wrist_states(rng, 200, 1e-4):
        s = wrist.end_link(q, dq)
        ref = np.linalg.svd(W.jac_body(q), compute_uv=False).min()
        np.testing.assert_allclose(s.singularity, ref, rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(s.singularity, np.sqrt(1 - abs(np.sin(q[1]))), rtol=1e-9)
    q = np.array([0.3, np.pi / 2 - 1e-7, 0.2])
    s = wrist.end_link(q, np.zeros(3))
    np.testing.assert_allclose(s.singularity, abs(np.cos(q[1])) / np.sqrt(2), rtol=1e-6)


KERNEL_BACKENDS = [pytest.param(lambda f: f, id="compiled"), pytest.param(interpreted, id="python")]


@pytest.mark.parametrize("backend", KERNEL_BACKENDS)
@pytest.mark.parametrize("n", [3, 4, 7])
def test_sigma_min_kernel_against_svd(n, backend):
    """The closed-form σ_min of J Jᵀ (kernels.kinematics: gram, sigma_min, and singularity on
    a packed array) equals numpy's SVD for random 3 x n Jacobians, compiled and interpreted.

    Square J: relative accuracy (det J refines the small eigenvalue). n > 3: the
    smallest eigenvalue of J Jᵀ has an absolute error ~1e-16, so σ_min ~1e-8 absolute.
    """
    gram, sigma_min, singularity = backend(K.gram), backend(K.sigma_min), backend(K.singularity)
    rng = np.random.default_rng(5 + n)
    for _ in range(300):
        j = rng.normal(size=(3, n))
        if rng.random() < 0.3:  # nearly rank-deficient cases
            j[2] = j[0] + 10.0 ** rng.uniform(-7, -2) * rng.normal(size=n)
        a = j @ j.T
        det_a = np.linalg.det(j) ** 2 if n == 3 else np.linalg.det(a)
        sym = gram(j)
        np.testing.assert_allclose(sym[:6], a[np.triu_indices(3)], rtol=1e-13, atol=1e-15)
        # det A to rounding: ~1e-16 |A|³ absolute (det J: LU; det A: the expansion)
        np.testing.assert_allclose(sym[6], det_a, rtol=1e-9, atol=1e-14 * np.abs(a).max() ** 3)
        got = sigma_min(*sym)
        ref = np.linalg.svd(j, compute_uv=False).min()
        np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-14 if n == 3 else 1e-8)
        buf = np.concatenate((np.full(K.JAC_START, np.nan), j.ravel()))
        assert singularity(buf) == got


@pytest.mark.parametrize("backend", KERNEL_BACKENDS)
def test_quaternion_kernel_matches_from_matrix(backend):
    """The kernel's rotation → wxyz (lam_from_rot) equals quaternion.from_matrix on generic R,
    takes the sign of its reference (λ · ref >= 0) and stores λ there, compiled and interpreted."""
    lam_from_rot = backend(K.lam_from_rot)
    rng = np.random.default_rng(4)
    lam = Q.normalize(rng.normal(size=(500, 4)))
    lam[:50, 0] = 1e-9  # near-180° rotations exercise the other branches
    lam = Q.normalize(lam)
    rs = Q.to_matrix(lam)
    ref = Q.from_matrix(rs)
    for r, e in zip(rs, ref, strict=True):
        sref = rng.normal(size=4)
        got = np.array(lam_from_rot(r, sref))
        np.testing.assert_array_equal(sref, got)  # stored as the next reference
        assert got @ sref >= 0.0
        np.testing.assert_allclose(Q.align(got, e), e, atol=1e-14)
        np.testing.assert_allclose(Q.to_matrix(got), r, atol=1e-14)


def test_lam_sign_is_continuous_along_a_path(wrist):
    """Along γ: 0 → 4π, end_link's λ has λ_k·λ_{k−1} > 0 and, seeded, equals (3.7) exactly."""
    path = np.column_stack(
        (0.3 * np.ones(400), np.full(400, 0.4), np.linspace(0.0, 4 * np.pi, 400))
    )
    q0 = path[0]
    wrist.reset_sign(W.orientation(q0))
    lams = np.array([wrist.end_link(q, np.zeros(3)).lam for q in path])
    assert (np.einsum("ij,ij->i", lams[1:], lams[:-1]) > 0).all()
    np.testing.assert_allclose(lams, W.orientation(path), atol=TOL)  # (3.7) is continuous too
    # canonical sign after a plain reset
    wrist.reset_sign()
    assert wrist.end_link(path[200], np.zeros(3)).lam[0] >= 0


def test_wrist_joint_accelerations_equal_3_10_and_3_11(wrist):
    """Away from singularity joint_accelerations = (3.10) (body) and (3.11) (inertial), 1e-12."""
    for q, dq, ddq in wrist_states(np.random.default_rng(8), 1000, 0.1):
        eb = W.jac_body(q) @ ddq + W.drift_body(q, dq)
        ei = W.jac_inertial(q) @ ddq + W.drift_inertial(q, dq)
        got_b = wrist.joint_accelerations(q, dq, eb)
        got_i = wrist.joint_accelerations(q, dq, ei, frame="inertial")
        np.testing.assert_allclose(got_b, W.ddq_from_eps_body(q, dq, eb), atol=TOL, rtol=0)
        np.testing.assert_allclose(got_i, W.ddq_from_eps_inertial(q, dq, ei), atol=TOL, rtol=0)
        np.testing.assert_allclose(got_b, ddq, atol=TOL, rtol=0)


def test_joint_accelerations_reuses_end_link(wrist, monkeypatch):
    """end_link then joint_accelerations at the same (q, q̇) runs the Pinocchio pass once."""
    calls = []
    # the pass that starts each backend's end_link (compiled / plain Python)
    for name in ("computeJointJacobiansTimeVariation", "forwardKinematics"):
        f = getattr(pin, name)
        monkeypatch.setattr(pin, name, lambda *a, f=f: (calls.append(1), f(*a))[1])
    q, dq = np.array([0.1, 0.2, 0.3]), np.array([0.3, 0.2, 0.1])
    s = wrist.end_link(q, dq)
    wrist.joint_accelerations(q, dq, np.ones(3))
    wrist.joint_accelerations(q.copy(), list(dq), np.ones(3), frame="inertial")
    assert wrist.end_link(q, dq) is s
    assert len(calls) == 1
    q[0] = 0.5  # values changed in place: recomputed
    s2 = wrist.end_link(q, dq)
    assert len(calls) == 2 and s2 is not s
    np.testing.assert_allclose(s2.rotation, Q.to_matrix(W.orientation(q)), atol=TOL)


# ---------------------------------------------------------------------------
# Finite differences on UR5 and Panda
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_jacobian_by_finite_differences(robot, request):
    """J q̇ = ω: ω_ξ = vee(Ṙ Rᵀ), ω_X = vee(Rᵀ Ṙ) with Ṙ central differences along q0 + q̇ t."""
    m = request.getfixturevalue(robot)
    h = 1e-6
    for q, dq in arm_states(m, np.random.default_rng(9), 20):
        s = m.end_link(q, dq)
        rp = m.end_link(q + h * dq, dq).rotation
        rm = m.end_link(q - h * dq, dq).rotation
        rdot = (rp - rm) / (2 * h)
        np.testing.assert_allclose(s.jac_inertial @ dq, vee(rdot @ s.rotation.T), atol=1e-8)
        np.testing.assert_allclose(s.jac_body @ dq, vee(s.rotation.T @ rdot), atol=1e-8)
        np.testing.assert_allclose(s.omega_body, s.jac_body @ dq, atol=1e-13)
        np.testing.assert_allclose(s.omega_inertial, s.jac_inertial @ dq, atol=1e-13)


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_drift_by_finite_differences(robot, request):
    """J̇ q̇ = d/dt ω(q0 + q̇ t) at q̈ = 0, by central differences, in both frames."""
    m = request.getfixturevalue(robot)
    h = 1e-5
    for q, dq in arm_states(m, np.random.default_rng(10), 20):
        s = m.end_link(q, dq)
        sp, sm = m.end_link(q + h * dq, dq), m.end_link(q - h * dq, dq)
        fd_b = (sp.omega_body - sm.omega_body) / (2 * h)
        fd_i = (sp.omega_inertial - sm.omega_inertial) / (2 * h)
        np.testing.assert_allclose(s.drift_body, fd_b, atol=1e-7)
        np.testing.assert_allclose(s.drift_inertial, fd_i, atol=1e-7)


def test_inertial_jacobian_matches_pinocchio_lwa(ur5):
    """jac_inertial = Pinocchio's LOCAL_WORLD_ALIGNED angular Jacobian (not just R J_X)."""
    model = ur5.model
    data = model.createData()
    for q, dq in arm_states(ur5, np.random.default_rng(12), 10):
        ref = pin.computeFrameJacobian(
            model, data, q, ur5.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )[3:]
        np.testing.assert_allclose(ur5.end_link(q, dq).jac_inertial, ref, atol=1e-13)


# ---------------------------------------------------------------------------
# Solving J q̈ = ε − J̇ q̇ on redundant arms
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_panda_task_exact_with_posture_term(panda, frame):
    """Redundant Panda: J q̈ = ε − J̇ q̇ to 1e-9 with the posture term active."""
    rng = np.random.default_rng(13)
    for q, dq in arm_states(panda, rng, 50):
        eps = rng.uniform(-5, 5, 3)
        ddq = panda.joint_accelerations(q, dq, eps, frame=frame)
        s = panda.end_link(q, dq)
        assert s.singularity > panda.singularity_threshold
        if frame == "body":
            res = s.jac_body @ ddq + s.drift_body - eps
        else:
            res = s.jac_inertial @ ddq + s.drift_inertial - eps
        assert np.abs(res).max() < 1e-9


def test_panda_posture_term_lives_in_the_null_space(panda):
    """q̈(K) − q̈(K = 0) is in ker J, non-zero, and the null-space target z (posture and
    limit terms, numpy reference) has z·q̈_null >= 0."""
    rng = np.random.default_rng(14)
    kp, kd, kl = panda.posture_kp, panda.posture_kd, panda.limit_kp
    try:
        for q, dq in arm_states(panda, rng, 30):
            eps = rng.uniform(-3, 3, 3)
            panda.posture_kp, panda.posture_kd, panda.limit_kp = kp, kd, kl
            with_posture = panda.joint_accelerations(q, dq, eps)
            z = null_space_target(panda, q, dq)
            panda.posture_kp = panda.posture_kd = panda.limit_kp = 0.0
            min_norm = panda.joint_accelerations(q, dq, eps)
            j = panda.end_link(q, dq).jac_body
            diff = with_posture - min_norm
            assert np.abs(j @ diff).max() < 1e-9
            assert np.linalg.norm(diff) > 1e-3
            assert z @ diff >= -1e-9
            # minimum norm: min_norm is orthogonal to ker J (lies in the row space of J)
            assert (
                np.abs(min_norm - j.T @ np.linalg.lstsq(j.T, min_norm, rcond=None)[0]).max() < 1e-9
            )
    finally:
        panda.posture_kp, panda.posture_kd, panda.limit_kp = kp, kd, kl


def test_ur5_six_joint_and_inertial_solves(ur5):
    """UR5 (n = 6): exact task solution; inertial ε equals body ε rotated by Rᵀ."""
    rng = np.random.default_rng(15)
    for q, dq in arm_states(ur5, rng, 20):
        ei = rng.uniform(-4, 4, 3)
        s = ur5.end_link(q, dq)
        a = ur5.joint_accelerations(q, dq, ei, frame="inertial")
        b = ur5.joint_accelerations(q, dq, s.rotation.T @ ei, frame="body")
        np.testing.assert_allclose(a, b, atol=1e-12)
        assert np.abs(s.jac_inertial @ a + s.drift_inertial - ei).max() < 1e-9


def test_ur5_wrist_only_reduced_model():
    """UR5 with the first three joints locked: a 3-joint wrist whose λ matches the full FK."""
    m = Manipulator.from_example_robot_data(
        "ur5", controlled_joints=["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    )
    assert m.nq == 3 and m.locked_joint_names[0] == "shoulder_pan_joint"
    full = m.full_model
    data = full.createData()
    fid = full.getFrameId("tool0")
    rng = np.random.default_rng(16)
    for _ in range(20):
        q = m.reference_q + rng.uniform(-1, 1, 3)
        dq = rng.uniform(-1, 1, 3)
        qf = m.full_configuration(q)
        np.testing.assert_allclose(qf[:3], m.full_reference_q[:3])
        pin.forwardKinematics(full, data, qf)
        r = pin.updateFramePlacement(full, data, fid).rotation
        s = m.end_link(q, dq)
        np.testing.assert_allclose(s.rotation, r, atol=1e-13)
        eps = rng.uniform(-2, 2, 3)
        ddq = m.joint_accelerations(q, dq, eps)
        if s.singularity > m.singularity_threshold:  # square and non-singular: exact
            np.testing.assert_allclose(s.jac_body @ ddq + s.drift_body, eps, atol=1e-10)
    assert m.full_configuration(np.zeros((5, 3))).shape == (5, 6)
    same = Manipulator.from_example_robot_data(
        "ur5", locked_joints=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]
    )
    assert same.joint_names == m.joint_names


@pytest.mark.filterwarnings("ignore::manipquat.exceptions.JointLimitWarning")  # γ beyond ±π
def test_continuous_joint_is_mapped_to_an_angle(tmp_path):
    """A continuous γ joint (Pinocchio nq = 2) behaves like the revolute wrist, angle unwrapped."""
    text = URDF.read_text()
    start = text.index('<joint name="gamma_joint" type="revolute">')
    end = text.index("</joint>", start)
    block = text[start:end].replace('type="revolute"', 'type="continuous"')
    block = block.replace('lower="-3.14159265" upper="3.14159265" ', "")
    urdf = tmp_path / "wrist_cont.urdf"
    urdf.write_text(text[:start] + block + text[end:])
    m = Manipulator.from_urdf(urdf, "end_link")
    assert m.nq == 3 and m.model.nq == 4
    assert np.isinf(m.upper[2]) and np.isinf(m.lower[2])
    ref = Manipulator.wrist()
    rng = np.random.default_rng(17)
    for q, dq, _ in wrist_states(rng, 50, 0.2):
        q[2] += 6 * np.pi * rng.random()  # beyond ±π: unwrapped angle
        a, b = m.end_link(q, dq), ref.end_link(q, dq)
        np.testing.assert_allclose(a.rotation, b.rotation, atol=TOL)
        np.testing.assert_allclose(a.drift_inertial, b.drift_inertial, atol=TOL)
        eps = rng.uniform(-3, 3, 3)
        np.testing.assert_allclose(
            m.joint_accelerations(q, dq, eps), ref.joint_accelerations(q, dq, eps), atol=1e-11
        )
    qf = m.full_configuration(np.array([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(qf, [0.1, 0.2, np.cos(0.3), np.sin(0.3)])


# ---------------------------------------------------------------------------
# Near the singularity
# ---------------------------------------------------------------------------


def test_wrist_near_gimbal_lock_is_bounded_and_warns_once():
    """β → 90°: q̈ stays finite and bounded, SingularityWarning once, re-armed after leaving."""
    m = Manipulator.wrist()
    betas = np.concatenate((np.linspace(1.2, np.pi / 2, 300), [np.pi / 2]))
    dq = np.array([0.5, 0.3, -0.4])
    eps = np.array([1.0, -2.0, 0.5])
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        out = []
        for b in betas:
            q = np.array([0.2, b, 0.1])
            ddq = m.joint_accelerations(q, dq, eps)
            out.append(ddq)
            assert m.last_singularity == pytest.approx(np.sqrt(1 - abs(np.sin(b))), abs=1e-7)
            # damped least-squares gain bound for ρ_max = σ0: |q̈| <= 1.07 |b| / σ0
            rhs = np.linalg.norm(eps - m.end_link(q, dq).drift_body)
            assert np.linalg.norm(ddq) <= 1.07 * rhs / m.singularity_threshold
        out = np.array(out)
        assert np.isfinite(out).all()
        sing = [w for w in rec if issubclass(w.category, SingularityWarning)]
        assert len(sing) == 1 and "σ_min" in str(sing[0].message)
        m.joint_accelerations([0.2, 0.3, 0.1], dq, eps)  # far away: re-arm
        m.joint_accelerations([0.2, np.pi / 2, 0.1], dq, eps)
        m.joint_accelerations([0.2, np.pi / 2 - 1e-3, 0.1], dq, eps)
        sing = [w for w in rec if issubclass(w.category, SingularityWarning)]
        assert len(sing) == 2


def test_damping_turns_on_continuously():
    """q̈ is continuous in β across the damping onset σ_min = σ0 (no jump)."""
    m = Manipulator.wrist()
    s0 = m.singularity_threshold
    b0 = np.arcsin(1 - s0**2)  # σ_min = sqrt(1 − sin β) = σ0
    dq, eps = np.array([0.2, -0.1, 0.3]), np.array([0.4, 0.3, -0.2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)
        lo = m.joint_accelerations([0.0, b0 + 1e-9, 0.0], dq, eps)
        hi = m.joint_accelerations([0.0, b0 - 1e-9, 0.0], dq, eps)
    assert np.abs(lo - hi).max() < 1e-4 * (1 + np.abs(hi).max())


# ---------------------------------------------------------------------------
# Bad joint input and value type
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "q, dq",
    [
        ([0.0, 0.0], [0.0, 0.0, 0.0]),
        ([0.0, 0.0, 0.0], [0.0] * 4),
        ([[0.0, 0.0, 0.0]], [0.0, 0.0, 0.0]),
        ([0.0, np.nan, 0.0], [0.0, 0.0, 0.0]),
        ([0.0, 0.0, 0.0], [np.inf, 0.0, 0.0]),
        ("abc", [0.0, 0.0, 0.0]),
    ],
)
def test_bad_joint_state_raises(wrist, q, dq):
    """Wrong length or non-finite q / q̇ raise InvalidJointStateError naming the argument."""
    with pytest.raises(InvalidJointStateError) as exc:
        wrist.end_link(q, dq)
    assert "q" in str(exc.value)
    with pytest.raises(InvalidJointStateError):
        wrist.joint_accelerations(q, dq, np.zeros(3))


def test_nan_after_a_valid_call_is_caught(wrist):
    """A NaN written into a cached q is not served from the cache."""
    q = np.array([0.1, 0.2, 0.3])
    wrist.end_link(q, np.zeros(3))
    q[1] = np.nan
    with pytest.raises(InvalidJointStateError, match="finite"):
        wrist.end_link(q, np.zeros(3))


def test_bad_eps_and_frame(wrist):
    """A bad ε raises ShapeError / InvalidValueError; an unknown frame name InvalidValueError."""
    q = np.zeros(3)
    with pytest.raises(ShapeError):
        wrist.joint_accelerations(q, q, [1.0, 2.0])
    with pytest.raises(InvalidValueError):
        wrist.joint_accelerations(q, q, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(InvalidValueError, match="inertial"):
        wrist.joint_accelerations(q, q, np.zeros(3), frame="world")


def test_end_link_state_checks_shapes():
    """EndLinkState built directly checks its shapes (ShapeError)."""
    good = dict(
        lam=np.array([1.0, 0, 0, 0]),
        rotation=np.eye(3),
        omega_body=np.zeros(3),
        omega_inertial=np.zeros(3),
        jac_body=np.eye(3),
        jac_inertial=np.eye(3),
        drift_body=np.zeros(3),
        drift_inertial=np.zeros(3),
        singularity=1.0,
    )
    assert EndLinkState(**good).n == 3
    with pytest.raises(ShapeError, match="lam"):
        EndLinkState(**{**good, "lam": np.zeros(3)})
    with pytest.raises(ShapeError, match="jac_inertial"):
        EndLinkState(**{**good, "jac_inertial": np.zeros((3, 4))})


@pytest.mark.parametrize("robot", ["wrist", "ur5"])
def test_last_damped_records_the_damped_solve(robot):
    """last_damped is True after a damped least-squares solve (σ_min < threshold) and False
    after an exact one, in both joint_accelerations and joint_accelerations_reference."""
    m = Manipulator.wrist() if robot == "wrist" else Manipulator.from_example_robot_data(robot)
    q_ok = m.reference_q if robot != "wrist" else np.array([0.1, 0.3, -0.2])
    dq = np.zeros(m.nq)
    eps = np.array([0.1, -0.2, 0.3])
    assert m.last_damped is False
    m.joint_accelerations(q_ok, dq, eps)
    assert m.end_link(q_ok, dq).singularity > m.singularity_threshold
    assert m.last_damped is False
    m.damping = 0.1
    m.singularity_threshold = 1e9  # every configuration counts as near-singular
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)
        m.joint_accelerations(q_ok, dq, eps)
    assert m.last_damped is True
    m.singularity_threshold = 0.05
    m.joint_accelerations_reference(q_ok, dq, eps)
    assert m.last_damped is False


def test_complex_and_string_joint_vectors_are_rejected(wrist):
    """Complex joint arrays are not silently cast to real; strings are not numbers."""
    for bad in (np.array([1j, 0, 0]), "abc", np.array(["a", "b", "c"])):
        with pytest.raises(InvalidJointStateError):
            wrist.end_link(bad, np.zeros(3))
