"""The dual algebra of manipquat.dualquat against Pinocchio's SE3 and the quaternion identities."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manipquat import dualquat as dq
from manipquat import quaternion as Q
from manipquat.exceptions import InvalidQuaternionError, ShapeError

RNG = np.random.default_rng(20261218)


def _rand_dq(n: int = 5) -> np.ndarray:
    return RNG.normal(size=(n, 8))


def _rand_se3() -> pin.SE3:
    return pin.SE3(Q.to_matrix(Q.normalize(RNG.normal(size=4))), RNG.normal(size=3))


def _dq_of(m: pin.SE3) -> np.ndarray:
    """Λ of a placement, crossing through the rotation matrix (not Eigen's xyzw storage)."""
    return dq.from_pose(Q.from_matrix(m.rotation), m.translation)


def _same_pose(a: np.ndarray, b: np.ndarray) -> float:
    """Distance of two unit dual quaternions up to the double cover (Λ and −Λ)."""
    return float(min(np.abs(a - b).max(), np.abs(a + b).max()))


def test_product_is_associative_and_conjugate_reverses_it() -> None:
    """(A∘B)∘C = A∘(B∘C) and bar(A∘B) = B̄∘Ā, for generic (non-unit) dual quaternions."""
    a, b, c = _rand_dq(), _rand_dq(), _rand_dq()
    np.testing.assert_allclose(dq.mul(dq.mul(a, b), c), dq.mul(a, dq.mul(b, c)), atol=1e-12)
    np.testing.assert_allclose(dq.conj(dq.mul(a, b)), dq.mul(dq.conj(b), dq.conj(a)), atol=1e-12)


def test_dual_norm_is_a_multiplicative_dual_scalar() -> None:
    """A∘Ā has zero vector parts, equals |a|² + s 2 a·a_s, and N(A∘B) = N(A) N(B)."""
    a, b = _rand_dq(), _rand_dq()
    full = dq.mul(a, dq.conj(a))
    np.testing.assert_allclose(full[:, [1, 2, 3, 5, 6, 7]], 0.0, atol=1e-12)
    np.testing.assert_allclose(dq.norm(a), full[:, [0, 4]], atol=1e-12)
    np.testing.assert_allclose(dq.norm(dq.mul(a, b)), dq.dual_mul(dq.norm(a), dq.norm(b)),
                               atol=1e-11)  # fmt: skip


def test_inverse_is_two_sided() -> None:
    """P⁻¹∘P = P∘P⁻¹ = 1 for a non-unit P with an arbitrary dual part."""
    p = _rand_dq()
    one = dq.identity((5,))
    np.testing.assert_allclose(dq.mul(dq.inv(p), p), one, atol=1e-12)
    np.testing.assert_allclose(dq.mul(p, dq.inv(p)), one, atol=1e-12)


def test_decomposition_into_dual_tensor_and_unit_part() -> None:
    """P = T∘P⁺ with T = |P| = √N, P⁺ unit (N = 1: |p⁺| = 1 and p⁺ ⊥ p⁺_s)."""
    p = _rand_dq()
    T, u = dq.decompose(p)
    np.testing.assert_allclose(dq.scale(T, u), p, atol=1e-12)
    np.testing.assert_allclose(dq.norm(u), np.tile([1.0, 0.0], (5, 1)), atol=1e-12)
    np.testing.assert_allclose(dq.dual_mul(T, T), dq.norm(p), atol=1e-11)
    np.testing.assert_allclose(dq.tensor(p), T, atol=1e-12)


def test_dual_numbers_extend_functions_by_their_derivative() -> None:
    """f(a + s b) = f(a) + s b f'(a) for the inverse and the square root."""
    a = np.array([[2.0, 0.3], [0.5, -1.0]])
    np.testing.assert_allclose(dq.dual_inv(a), np.stack((1 / a[:, 0], -a[:, 1] / a[:, 0] ** 2), -1))
    r = dq.dual_sqrt(a)
    np.testing.assert_allclose(dq.dual_mul(r, r), a, atol=1e-14)
    np.testing.assert_allclose(r[:, 1], a[:, 1] / (2 * np.sqrt(a[:, 0])))


def test_composition_of_placements_is_the_product() -> None:
    """Λ(oMa · aMb) = Λ(oMa) ∘ Λ(aMb) up to sign, and Λ(M⁻¹) = bar Λ(M) (Pinocchio SE3)."""
    for _ in range(5):
        oma, amb = _rand_se3(), _rand_se3()
        assert _same_pose(_dq_of(oma * amb), dq.mul(_dq_of(oma), _dq_of(amb))) < 1e-12
        assert _same_pose(_dq_of(oma.inverse()), dq.conj(_dq_of(oma))) < 1e-12


def test_pose_round_trip_and_translation_on_both_axes() -> None:
    """to_pose(from_pose(λ, r)) = (λ, r); position_body gives Rᵀ r; any dual tensor is ignored."""
    lam = Q.normalize(RNG.normal(size=(4, 4)))
    r = RNG.normal(size=(4, 3))
    p = dq.from_pose(lam, r)
    lam2, r2 = dq.to_pose(p)
    np.testing.assert_allclose(lam2, lam, atol=1e-14)
    np.testing.assert_allclose(r2, r, atol=1e-14)
    T = np.stack((RNG.uniform(0.5, 2.0, 4), RNG.normal(size=4)), -1)
    np.testing.assert_allclose(dq.position(dq.scale(T, p)), r, atol=1e-13)
    body = np.einsum("nji,nj->ni", Q.to_matrix(lam), r)
    np.testing.assert_allclose(dq.position_body(dq.scale(T, p)), body, atol=1e-13)


def test_sandwich_maps_local_velocity_to_world() -> None:
    """Λ∘W_X∘Λ̄ is Pinocchio's WORLD velocity of the frame: oMf.act(LOCAL motion)."""
    m = _rand_se3()
    w_x = RNG.normal(size=6)  # [angular, linear]
    world = m.act(pin.Motion(w_x[3:], w_x[:3]))
    got = dq.sandwich(_dq_of(m), w_x)
    np.testing.assert_allclose(got, np.concatenate((world.angular, world.linear)), atol=1e-12)
    np.testing.assert_allclose(dq.sandwich(dq.conj(_dq_of(m)), got), w_x, atol=1e-12)


def test_screw_product_is_minus_dot_plus_cross() -> None:
    """A∘B = −A·B + A×B for pure dual vectors (the dual version of the quaternion identity)."""
    a, b = RNG.normal(size=(3, 6)), RNG.normal(size=(3, 6))
    prod = dq.mul(dq.screw(a), dq.screw(b))
    d, c = dq.screw_dot(a, b), dq.screw_cross(a, b)
    np.testing.assert_allclose(prod[:, [0, 4]], -d, atol=1e-13)
    np.testing.assert_allclose(dq.vect(prod), c, atol=1e-13)
    np.testing.assert_allclose(dq.screw_cross(a[0], b[0]), c[0], atol=1e-14)


def test_velocity_kinematics_2_lam_dot_equals_lam_times_screw() -> None:
    """d/dt Λ(t) = ½ Λ∘W_X for a frame moving with body screw W_X (finite differences).

    The frame: λ(t) = λ0∘exp(ω t/2) (ω constant on body axes), r(t) = r0 + u t + ½ c t²;
    v_X = Rᵀ r' (the origin velocity on the frame's axes).
    """
    lam0, om = Q.normalize(RNG.normal(size=4)), RNG.normal(size=3)
    r0, u, c = RNG.normal(size=(3, 3))

    def pose(t: float) -> np.ndarray:
        lam = Q.mul(lam0, Q.from_rotvec(om * t))
        return dq.from_pose(lam, r0 + u * t + 0.5 * c * t * t)

    t, h = 0.7, 1e-6
    fd = (pose(t + h) - pose(t - h)) / (2 * h)
    lam = Q.mul(lam0, Q.from_rotvec(om * t))
    v_x = Q.to_matrix(lam).T @ (u + c * t)
    np.testing.assert_allclose(fd, 0.5 * dq.mul(pose(t), dq.screw(np.concatenate((om, v_x)))),
                               atol=1e-8)  # fmt: skip


def test_bad_input_raises_our_errors() -> None:
    """Wrong shapes, non-finite values and zero real parts raise manipquat exceptions."""
    with pytest.raises(ShapeError):
        dq.mul(np.zeros(7), np.zeros(8))
    with pytest.raises(InvalidQuaternionError):
        dq.mul(np.full(8, np.nan), np.zeros(8))
    with pytest.raises(InvalidQuaternionError):
        dq.inv(np.array([0, 0, 0, 0, 1.0, 0, 0, 0]))
    with pytest.raises(InvalidQuaternionError):
        dq.dual_inv([0.0, 1.0])
    with pytest.raises(InvalidQuaternionError):
        dq.from_pose(np.zeros(4), np.zeros(3))
