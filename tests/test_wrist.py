"""The analytic wrist formulas (3.7)–(3.11) and Remark 6 against Pinocchio.

The reference is Pinocchio on ``urdf/wrist3r.urdf``, called directly here (not
through :mod:`manipquat.robot`), at 1000 seeded random states with
|cos β| >= 0.05, q̇ ∈ [−2, 2] rad/s, q̈ ∈ [−5, 5] rad/s².
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from manipquat import quaternion as Q
from manipquat import wrist as W
from manipquat.exceptions import (
    InvalidJointStateError,
    ManipQuatError,
    ShapeError,
    SingularConfigurationError,
    SingularityWarning,
)

URDF = Path(__file__).resolve().parents[1] / "urdf" / "wrist3r.urdf"
N_STATES = 1000
TOL = 1e-12

LOCAL = pin.ReferenceFrame.LOCAL
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def random_states(rng: np.random.Generator, n: int, min_cos_beta: float = 0.05):
    """Seeded (q, q̇, q̈) with |cos β| >= min_cos_beta; β over the whole joint range."""
    q = np.empty((n, 3))
    k = 0
    while k < n:
        cand = np.column_stack(
            (
                rng.uniform(-np.pi, np.pi, n),
                rng.uniform(-2.5, 2.5, n),
                rng.uniform(-np.pi, np.pi, n),
            )
        )
        cand = cand[np.abs(np.cos(cand[:, 1])) >= min_cos_beta]
        take = min(n - k, len(cand))
        q[k : k + take] = cand[:take]
        k += take
    dq = rng.uniform(-2.0, 2.0, (n, 3))
    ddq = rng.uniform(-5.0, 5.0, (n, 3))
    return q, dq, ddq


@pytest.fixture(scope="module")
def ref():
    """Pinocchio quantities of end_link at the random states (one pass per state)."""
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    fid = model.getFrameId("end_link")
    q, dq, ddq = random_states(np.random.default_rng(20240601), N_STATES)
    out = {k: np.empty((N_STATES, 3)) for k in ("wb", "wi", "db", "di", "eb", "ei", "jdb")}
    out.update({k: np.empty((N_STATES, 3, 3)) for k in ("R", "Jb", "Ji")})
    out["quat"] = np.empty((N_STATES, 4))
    zero = np.zeros(3)
    for i in range(N_STATES):
        pin.forwardKinematics(model, data, q[i], dq[i], zero)
        m = pin.updateFramePlacement(model, data, fid)
        out["R"][i] = m.rotation
        pq = pin.Quaternion(m.rotation)
        out["quat"][i] = (pq.w, pq.x, pq.y, pq.z)  # named fields, no coefficient order
        out["wb"][i] = pin.getFrameVelocity(model, data, fid, LOCAL).angular
        out["wi"][i] = pin.getFrameVelocity(model, data, fid, LWA).angular
        out["db"][i] = pin.getFrameClassicalAcceleration(model, data, fid, LOCAL).angular
        out["di"][i] = pin.getFrameClassicalAcceleration(model, data, fid, LWA).angular
        out["Jb"][i] = pin.computeFrameJacobian(model, data, q[i], fid, LOCAL)[3:]
        out["Ji"][i] = pin.computeFrameJacobian(model, data, q[i], fid, LWA)[3:]
        pin.computeJointJacobiansTimeVariation(model, data, q[i], dq[i])
        out["jdb"][i] = pin.getFrameJacobianTimeVariation(model, data, fid, LOCAL)[3:] @ dq[i]
        pin.forwardKinematics(model, data, q[i], dq[i], ddq[i])
        out["eb"][i] = pin.getFrameClassicalAcceleration(model, data, fid, LOCAL).angular
        out["ei"][i] = pin.getFrameClassicalAcceleration(model, data, fid, LWA).angular
    out.update(q=q, dq=dq, ddq=ddq)
    return out


def rot_xyz(q: np.ndarray) -> np.ndarray:
    """Rx(α) Ry(β) Rz(γ) built from elementary rotation matrices."""

    def rx(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    return np.stack([rx(a) @ ry(b) @ rz(g) for a, b, g in q])


# ---------------------------------------------------------------------------
# The URDF itself
# ---------------------------------------------------------------------------


def test_urdf_joint_origins_have_zero_rpy_and_paper_axes():
    """All joint origins have rpy = 0 and the revolute axes are x, y, z in order (3.7)."""
    root = ET.parse(URDF).getroot()
    joints = root.findall("joint")
    for j in joints:
        rpy = [float(x) for x in j.find("origin").get("rpy", "0 0 0").split()]
        assert rpy == [0.0, 0.0, 0.0], j.get("name")
    rev = [j for j in joints if j.get("type") == "revolute"]
    axes = [j.find("axis").get("xyz") for j in rev]
    assert axes == ["1 0 0", "0 1 0", "0 0 1"]
    beta = rev[1].find("limit")
    assert float(beta.get("upper")) > np.pi / 2 and float(beta.get("lower")) < -np.pi / 2


def test_urdf_inertias_positive_definite_and_limits():
    """Every link with mass has a positive-definite inertia obeying the triangle inequality."""
    model = pin.buildModelFromUrdf(str(URDF))
    assert model.nq == 3
    for inertia in list(model.inertias)[1:]:
        assert inertia.mass > 0
        ev = np.linalg.eigvalsh(inertia.inertia)
        assert ev.min() > 0
        assert ev[0] + ev[1] >= ev[2] - 1e-15
    np.testing.assert_allclose(model.velocityLimit, 6.0)
    np.testing.assert_allclose(model.upperPositionLimit, [np.pi, 2.5, np.pi], atol=1e-8)


# ---------------------------------------------------------------------------
# (3.7)
# ---------------------------------------------------------------------------


def test_orientation_matches_pinocchio_rotation(ref):
    """to_matrix((3.7)) equals Pinocchio's oMf.rotation and Rx Ry Rz, within 1e-12."""
    lam = W.orientation(ref["q"])
    np.testing.assert_allclose(Q.norm(lam), 1.0, atol=TOL)
    np.testing.assert_allclose(Q.to_matrix(lam), ref["R"], atol=TOL, rtol=0)
    np.testing.assert_allclose(rot_xyz(ref["q"]), ref["R"], atol=TOL, rtol=0)


def test_orientation_matches_pinocchio_quaternion_up_to_sign(ref):
    """(3.7) equals pin.Quaternion(R) (read by .w .x .y .z) after sign normalization."""
    lam = W.orientation(ref["q"])
    pq = Q.align(ref["quat"], lam)
    np.testing.assert_allclose(pq, lam, atol=TOL, rtol=0)


def test_orientation_is_the_product_of_axis_rotations(ref):
    """(3.7) is the Hamilton product of the three half-angle quaternions, sign included."""
    q = ref["q"]
    ex, ey, ez = np.eye(3)
    prod = Q.mul(
        Q.mul(Q.from_axis_angle(ex, q[:, 0]), Q.from_axis_angle(ey, q[:, 1])),
        Q.from_axis_angle(ez, q[:, 2]),
    )
    np.testing.assert_allclose(W.orientation(q), prod, atol=TOL, rtol=0)


def test_orientation_is_4pi_periodic_and_flips_sign_at_2pi():
    """Wrapping α by 2π gives −λ+ (same attitude); by 4π gives λ+ back."""
    q = np.array([0.3, -0.7, 1.1])
    lam = W.orientation(q)
    np.testing.assert_allclose(W.orientation(q + [2 * np.pi, 0, 0]), -lam, atol=1e-14)
    np.testing.assert_allclose(W.orientation(q + [4 * np.pi, 0, 0]), lam, atol=1e-14)


# ---------------------------------------------------------------------------
# (3.8), (3.9), Jacobians, drift
# ---------------------------------------------------------------------------


def test_omega_body_and_inertial_match_pinocchio(ref):
    """(3.8) = LOCAL and (3.9) = LOCAL_WORLD_ALIGNED angular velocity of Pinocchio."""
    np.testing.assert_allclose(W.omega_body(ref["q"], ref["dq"]), ref["wb"], atol=TOL, rtol=0)
    np.testing.assert_allclose(W.omega_inertial(ref["q"], ref["dq"]), ref["wi"], atol=TOL, rtol=0)


def test_jacobians_match_pinocchio_and_det_is_cos_beta(ref):
    """J_X, J_ξ equal Pinocchio's angular frame Jacobians; det J = cos β; J_ξ = R J_X."""
    jb, ji = W.jac_body(ref["q"]), W.jac_inertial(ref["q"])
    np.testing.assert_allclose(jb, ref["Jb"], atol=TOL, rtol=0)
    np.testing.assert_allclose(ji, ref["Ji"], atol=TOL, rtol=0)
    cb = np.cos(ref["q"][:, 1])
    np.testing.assert_allclose(np.linalg.det(jb), cb, atol=TOL)
    np.testing.assert_allclose(np.linalg.det(ji), cb, atol=TOL)
    np.testing.assert_allclose(ref["R"] @ jb, ji, atol=TOL)
    np.testing.assert_allclose(W.singularity(ref["q"]), np.abs(cb), atol=0)


def test_jacobian_times_rate_is_omega(ref):
    """ω = J q̇ in both frames (the matrices of (3.8), (3.9))."""
    q, dq = ref["q"], ref["dq"]
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", W.jac_body(q), dq), W.omega_body(q, dq), atol=TOL
    )
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", W.jac_inertial(q), dq), W.omega_inertial(q, dq), atol=TOL
    )


def test_drift_matches_pinocchio_two_ways(ref):
    """Drift = Pinocchio acceleration at q̈ = 0, and = J̇ q̇ from getFrameJacobianTimeVariation."""
    q, dq = ref["q"], ref["dq"]
    db, di = W.drift_body(q, dq), W.drift_inertial(q, dq)
    np.testing.assert_allclose(db, ref["db"], atol=TOL, rtol=0)
    np.testing.assert_allclose(di, ref["di"], atol=TOL, rtol=0)
    np.testing.assert_allclose(db, ref["jdb"], atol=1e-11, rtol=0)


def test_omega_body_from_quaternion_derivative():
    """(3.8) equals 2 vect(λ̄ ∘ λ') with λ' from central differences of (3.7) (no Pinocchio)."""
    rng = np.random.default_rng(7)
    q, dq, _ = random_states(rng, 200)
    h = 1e-6
    lam = W.orientation(q)
    dlam = (W.orientation(q + h * dq) - W.orientation(q - h * dq)) / (2 * h)
    w_body = 2.0 * Q.mul(Q.conj(lam), dlam)[:, 1:]
    w_inertial = 2.0 * Q.mul(dlam, Q.conj(lam))[:, 1:]
    np.testing.assert_allclose(W.omega_body(q, dq), w_body, atol=1e-8)
    np.testing.assert_allclose(W.omega_inertial(q, dq), w_inertial, atol=1e-8)


# ---------------------------------------------------------------------------
# (3.10), (3.11), Remark 6
# ---------------------------------------------------------------------------


def test_eq_3_10_recovers_joint_accelerations(ref):
    """(3.10) (γ'' corrected) applied to Pinocchio's ε_X gives back the q̈ that produced it."""
    ddq = W.ddq_from_eps_body(ref["q"], ref["dq"], ref["eb"])
    np.testing.assert_allclose(ddq, ref["ddq"], atol=TOL, rtol=0)


def test_eq_3_11_recovers_joint_accelerations(ref):
    """(3.11) applied to Pinocchio's ε_ξ gives back q̈."""
    ddq = W.ddq_from_eps_inertial(ref["q"], ref["dq"], ref["ei"])
    np.testing.assert_allclose(ddq, ref["ddq"], atol=TOL, rtol=0)


def test_ocr_typo_in_eq_3_10_is_wrong(ref):
    """The OCR γ'' = ε3 − α'' sβ − α'β' cos γ misses q̈ by α'β'(cos β − cos γ), up to rad/s²."""
    q, dq, eps = ref["q"], ref["dq"], ref["eb"]
    ddq = W.ddq_from_eps_body(q, dq, eps)
    a1, b1 = dq[:, 0], dq[:, 1]
    g_ocr = eps[:, 2] - ddq[:, 0] * np.sin(q[:, 1]) - a1 * b1 * np.cos(q[:, 2])
    err = g_ocr - ref["ddq"][:, 2]
    np.testing.assert_allclose(err, a1 * b1 * (np.cos(q[:, 1]) - np.cos(q[:, 2])), atol=1e-11)
    assert np.abs(err).max() > 1.0  # the typo matters: an error of order rad/s²


def test_remark_6_and_inertial_analogue_invert_omega(ref):
    """Remark 6 on Pinocchio's ω_X, and the inverse of (3.9) on ω_ξ, give back q̇."""
    np.testing.assert_allclose(W.dq_from_omega_body(ref["q"], ref["wb"]), ref["dq"], atol=TOL)
    np.testing.assert_allclose(W.dq_from_omega_inertial(ref["q"], ref["wi"]), ref["dq"], atol=TOL)


def test_inverse_formulas_are_exact_inverses_of_the_forward_ones():
    """ε = J q̈ + drift, then (3.10)/(3.11) recover q̈ (pure formulas, any q̈, |cos β| >= 0.05)."""
    q, dq, ddq = random_states(np.random.default_rng(3), 500)
    eb = np.einsum("nij,nj->ni", W.jac_body(q), ddq) + W.drift_body(q, dq)
    ei = np.einsum("nij,nj->ni", W.jac_inertial(q), ddq) + W.drift_inertial(q, dq)
    np.testing.assert_allclose(W.ddq_from_eps_body(q, dq, eb), ddq, atol=TOL)
    np.testing.assert_allclose(W.ddq_from_eps_inertial(q, dq, ei), ddq, atol=TOL)


# ---------------------------------------------------------------------------
# Singularity, broadcasting, validation
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("beta", [np.pi / 2, -np.pi / 2])
def test_inverse_formulas_raise_at_gimbal_lock(beta):
    """At cos β = 0 the inverse formulas raise SingularConfigurationError (no inf/NaN)."""
    q = np.array([0.2, beta, -0.4])
    v3 = np.array([0.1, 0.2, 0.3])
    for f in (W.ddq_from_eps_body, W.ddq_from_eps_inertial):
        with pytest.raises(SingularConfigurationError) as exc:
            f(q, v3, v3)
        assert exc.value.measure < W.SINGULAR_TOL
    for g in (W.dq_from_omega_body, W.dq_from_omega_inertial):
        with pytest.raises(SingularConfigurationError, match="cos β"):
            g(q, v3)
    # the forward formulas have no singularity
    assert np.isfinite(W.omega_body(q, v3)).all()
    assert np.isfinite(W.drift_inertial(q, v3)).all()
    assert W.singularity(q) < 1e-15


def test_singular_check_is_per_element_in_a_batch():
    """One singular state in a batch raises; a batch just off the singularity is finite."""
    q = np.array([[0.0, 0.3, 0.0], [0.0, np.pi / 2, 0.0]])
    with pytest.raises(SingularConfigurationError):
        W.dq_from_omega_body(q, [1.0, 0.0, 0.0])
    q[1, 1] = np.pi / 2 - 1e-6
    with pytest.warns(SingularityWarning):  # finite, but in the near-singular band
        assert np.isfinite(W.dq_from_omega_body(q, [1.0, 0.0, 0.0])).all()


def test_broadcasting_matches_loop():
    """A (N, 3) batch with a single (3,) rate broadcasts like a Python loop."""
    rng = np.random.default_rng(11)
    q, _, _ = random_states(rng, 20)
    dq = np.array([0.5, -1.0, 2.0])
    eps = rng.normal(size=(20, 3))
    batch = W.ddq_from_eps_inertial(q, dq, eps)
    loop = np.stack([W.ddq_from_eps_inertial(q[i], dq, eps[i]) for i in range(20)])
    np.testing.assert_array_equal(batch, loop)
    assert W.omega_body(q, dq).shape == (20, 3)
    assert W.jac_body(q[0]).shape == (3, 3)
    assert W.orientation(q.reshape(4, 5, 3)).shape == (4, 5, 4)


@pytest.mark.parametrize(
    "bad",
    [[0.0, 1.0], [[1.0, 2.0, 3.0, 4.0]], 3.0, [0.0, np.nan, 0.0], [np.inf, 0.0, 0.0], "abc"],
)
def test_bad_joint_input_raises(bad):
    """Wrong trailing shape or non-finite joint values raise InvalidJointStateError."""
    with pytest.raises((InvalidJointStateError, TypeError)) as exc:
        W.orientation(bad)
    if not isinstance(exc.value, TypeError):
        assert "q" in str(exc.value)
    with pytest.raises((InvalidJointStateError, TypeError)):
        W.omega_body([0.0, 0.0, 0.0], bad)


def test_bad_vector_input_raises():
    """A bad ε or ω raises a ManipQuatError (ShapeError for shape) naming the argument."""
    q = [0.1, 0.2, 0.3]
    with pytest.raises(ShapeError, match="eps"):
        W.ddq_from_eps_body(q, q, [1.0, 2.0])
    with pytest.raises(ManipQuatError, match="omega"):
        W.dq_from_omega_inertial(q, [np.nan, 0.0, 0.0])


def test_mismatched_stacks_and_complex_input_raise_our_errors():
    """Leading dimensions that do not broadcast, and complex joint arrays, are our errors."""
    from manipquat.exceptions import InvalidJointStateError, ShapeError

    q = np.zeros((2, 3))
    dq = np.zeros((5, 3))
    for f in (W.omega_body, W.omega_inertial, W.drift_body, W.drift_inertial):
        with pytest.raises(ShapeError):
            f(q, dq)
    with pytest.raises(ShapeError):
        W.ddq_from_eps_body(q, np.zeros((2, 3)), np.zeros((4, 3)))
    with pytest.raises(ShapeError):
        W.dq_from_omega_body(q, np.zeros((3, 3)))
    with pytest.raises(InvalidJointStateError):
        W.orientation(np.array([1j, 0, 0]))
    # broadcasting that is valid still works: one state against a stack of rates
    assert W.omega_body(np.zeros(3), np.ones((4, 3))).shape == (4, 3)
