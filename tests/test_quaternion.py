"""Quaternion algebra: Hamilton axioms, conversions, and input checks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from manipquat import quaternion as Q
from manipquat.exceptions import (
    InvalidQuaternionError,
    InvalidValueError,
    ManipQuatError,
    ShapeError,
)

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
quats = arrays(np.float64, (4,), elements=finite)
nonzero_quats = quats.filter(lambda q: np.linalg.norm(q) > 1e-3)


def _ref_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Independent Hamilton product: p ∘ q = (p0 q0 − p·q, p0 q + q0 p + p × q)."""
    return np.concatenate(
        ([p[0] * q[0] - p[1:] @ q[1:]], p[0] * q[1:] + q[0] * p[1:] + np.cross(p[1:], q[1:]))
    )


@given(quats, quats)
def test_mul_matches_vector_form(p, q):
    """Mul equals the scalar/vector form of the Hamilton product."""
    np.testing.assert_allclose(Q.mul(p, q), _ref_mul(p, q), atol=1e-12)


def test_unit_table():
    """i1∘i2 = i3, i2∘i3 = i1, i3∘i1 = i2, i_k∘i_k = −1 (Hamilton)."""
    one, i, j, k = np.eye(4)
    np.testing.assert_array_equal(Q.mul(i, j), k)
    np.testing.assert_array_equal(Q.mul(j, k), i)
    np.testing.assert_array_equal(Q.mul(k, i), j)
    np.testing.assert_array_equal(Q.mul(j, i), -k)
    for e in (i, j, k):
        np.testing.assert_array_equal(Q.mul(e, e), -one)
    np.testing.assert_array_equal(Q.mul(Q.mul(i, j), k), -one)


@given(quats, quats, quats)
def test_associative(p, q, r):
    """(p∘q)∘r = p∘(q∘r)."""
    a = Q.mul(Q.mul(p, q), r)
    b = Q.mul(p, Q.mul(q, r))
    np.testing.assert_allclose(a, b, atol=1e-9 * (1 + np.abs(a).max()))


@given(quats, quats)
def test_norm_multiplicative(p, q):
    """|p∘q| = |p| |q| and conj(p∘q) = conj(q)∘conj(p)."""
    np.testing.assert_allclose(Q.norm(Q.mul(p, q)), Q.norm(p) * Q.norm(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Q.conj(Q.mul(p, q)), Q.mul(Q.conj(q), Q.conj(p)), atol=1e-10)


@given(nonzero_quats)
def test_inverse(q):
    """q∘q⁻¹ = q⁻¹∘q = 1."""
    np.testing.assert_allclose(Q.mul(q, Q.inv(q)), Q.identity(), atol=1e-12)
    np.testing.assert_allclose(Q.mul(Q.inv(q), q), Q.identity(), atol=1e-12)


def test_broadcasting():
    """Mul broadcasts (N,1,4) with (M,4) to (N,M,4) and equals the loop."""
    rng = np.random.default_rng(1)
    p = rng.normal(size=(5, 1, 4))
    q = rng.normal(size=(3, 4))
    out = Q.mul(p, q)
    assert out.shape == (5, 3, 4)
    for a in range(5):
        for b in range(3):
            np.testing.assert_allclose(out[a, b], _ref_mul(p[a, 0], q[b]), atol=1e-14)


def _rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    n = axis / np.linalg.norm(axis)
    K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def test_to_matrix_is_active_rotation():
    """to_matrix(from_axis_angle(n, φ)) is Rodrigues' formula, and R r = vect(q∘r∘q⁻¹)."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        n = rng.normal(size=3)
        phi = rng.uniform(-2 * np.pi, 2 * np.pi)
        q = Q.from_axis_angle(n, phi)
        R = Q.to_matrix(q)
        np.testing.assert_allclose(R, _rodrigues(n, phi), atol=1e-13)
        r = rng.normal(size=3)
        rq = Q.mul(Q.mul(q, Q.pure(r)), Q.inv(q))
        np.testing.assert_allclose(R @ r, rq[1:], atol=1e-13)
        np.testing.assert_allclose(Q.rotate(3.0 * q, r), R @ r, atol=1e-13)


def test_matrix_round_trip_generic():
    """from_matrix ∘ to_matrix is the identity up to the sign of q (random generic rotations)."""
    rng = np.random.default_rng(3)
    q = Q.normalize(rng.normal(size=(2000, 4)))
    q2 = Q.from_matrix(Q.to_matrix(q))
    np.testing.assert_allclose(Q.align(q2, q), q, atol=1e-14)
    assert np.all(q2[:, 0] >= 0)
    # Near-180° rotations exercise the other branches of Shepperd's method.
    q180 = Q.from_axis_angle(rng.normal(size=(500, 3)), np.pi - rng.uniform(0, 1e-6, 500))
    np.testing.assert_allclose(
        np.abs(np.einsum("ij,ij->i", Q.from_matrix(Q.to_matrix(q180)), q180)), 1.0, atol=1e-13
    )


def test_matrix_composition_order():
    """to_matrix(p∘q) = to_matrix(p) @ to_matrix(q)."""
    rng = np.random.default_rng(4)
    p, q = rng.normal(size=(2, 100, 4))
    np.testing.assert_allclose(
        Q.to_matrix(Q.mul(p, q)), Q.to_matrix(p) @ Q.to_matrix(q), atol=1e-13
    )


def test_exp_log_rotvec():
    """exp(log q) = q; from_rotvec(φn) = from_axis_angle(n, φ); to_rotvec inverts it for |φ| < π."""
    rng = np.random.default_rng(5)
    q = rng.normal(size=(300, 4))
    np.testing.assert_allclose(Q.exp(Q.log(q)), q, atol=1e-12)
    n = rng.normal(size=(300, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    phi = rng.uniform(-3.1, 3.1, 300)
    rv = n * phi[:, None]
    np.testing.assert_allclose(Q.from_rotvec(rv), Q.from_axis_angle(n, phi), atol=1e-14)
    np.testing.assert_allclose(Q.to_rotvec(Q.from_rotvec(rv)), rv, atol=1e-12)
    np.testing.assert_allclose(Q.exp(np.zeros(4)), Q.identity())


def test_angle_and_sign():
    """angle(q) = angle(−q) = |φ| for φ in [−π, π]; to_axis_angle inverts from_axis_angle."""
    rng = np.random.default_rng(6)
    n = rng.normal(size=(100, 3))
    phi = rng.uniform(0, np.pi, 100)
    q = Q.from_axis_angle(n, phi)
    np.testing.assert_allclose(Q.angle(q), phi, atol=1e-12)
    np.testing.assert_allclose(Q.angle(-q), phi, atol=1e-12)
    ax, ang = Q.to_axis_angle(q)
    np.testing.assert_allclose(ang, phi, atol=1e-12)
    np.testing.assert_allclose(ax, n / np.linalg.norm(n, axis=1, keepdims=True), atol=1e-10)


def test_make_continuous():
    """Random sign flips along a smooth path are undone; the first sample keeps its sign."""
    rng = np.random.default_rng(7)
    t = np.linspace(0, 10, 400)
    q = Q.from_axis_angle(np.array([0.3, 1.0, -0.2]), 1.7 * t)
    flips = rng.choice([-1.0, 1.0], size=400)
    flips[0] = 1.0
    out = Q.make_continuous(q * flips[:, None])
    np.testing.assert_allclose(out, q, atol=0)


@pytest.mark.parametrize(
    "bad, err",
    [
        ([1.0, 0.0, 0.0], InvalidQuaternionError),
        ([np.nan, 0, 0, 0], InvalidQuaternionError),
        ([np.inf, 0, 0, 0], InvalidQuaternionError),
        ("abcd", TypeError),
        ([[1, 2], [3, 4]], InvalidQuaternionError),
    ],
)
def test_bad_quaternions(bad, err):
    """Malformed quaternions raise our errors (or TypeError for non-numbers)."""
    with pytest.raises(err):
        Q.mul(bad, [1.0, 0, 0, 0])


def test_zero_quaternion_has_no_inverse():
    """inv, normalize and to_matrix of 0 raise InvalidQuaternionError, not NaN."""
    for f in (Q.inv, Q.normalize, Q.to_matrix, Q.angle):
        with pytest.raises(InvalidQuaternionError):
            f(np.zeros(4))


def test_from_matrix_rejects_non_rotations():
    """A reflection or a non-orthogonal matrix is rejected; so is a wrong shape."""
    with pytest.raises(InvalidValueError):
        Q.from_matrix(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InvalidValueError):
        Q.from_matrix(np.eye(3) * 1.1)
    with pytest.raises(ShapeError):
        Q.from_matrix(np.eye(4))
    with pytest.raises(InvalidValueError):
        Q.from_axis_angle([0.0, 0.0, 0.0], 1.0)
    assert issubclass(InvalidQuaternionError, ManipQuatError)


@settings(max_examples=50)
@given(arrays(np.float64, (3, 4), elements=finite))
def test_vect_scal_pure(q):
    """Q = scal(q) + pure(vect(q))."""
    rebuilt = Q.pure(Q.vect(q)) + np.stack([Q.scal(q), *np.zeros((3, 3))], axis=-1)
    np.testing.assert_array_equal(rebuilt, q)


def test_from_axis_angle_huge_and_tiny_axis_is_unit():
    """An axis of any finite non-zero length gives the same unit quaternion as its direction."""
    ref = Q.from_axis_angle([1.0, 1.0, 0.0], 1.0)
    for scale in (1e200, 1e-200, 1e-320):
        q = Q.from_axis_angle(np.array([1.0, 1.0, 0.0]) * scale, 1.0)
        np.testing.assert_allclose(q, ref, atol=1e-15)
    with pytest.raises(InvalidValueError, match="non-zero"):
        Q.from_axis_angle([0.0, 0.0, 0.0], 1.0)


@pytest.mark.parametrize(
    ("func", "args"),
    [
        (Q.mul, (np.ones((2, 4)), np.ones((3, 4)))),
        (Q.dot, (np.ones((2, 4)), np.ones((3, 4)))),
        (Q.rotate, (np.ones((2, 4)), np.ones((3, 3)))),
        (Q.from_axis_angle, (np.ones((2, 3)), np.ones(3))),
    ],
)
def test_shape_mismatch_raises_shape_error(func, args):
    """Leading dimensions that do not broadcast raise ShapeError naming both shapes."""
    with pytest.raises(ShapeError, match=r"\(2, .*\(3,"):
        func(*args)


@pytest.mark.parametrize(
    ("func", "args"),
    [
        (Q.mul, ([1e200, 0, 0, 0], [1e200, 0, 0, 0])),
        (Q.dot, ([1e200, 0, 0, 0], [1e200, 0, 0, 0])),
        (Q.exp, ([1000.0, 0, 0, 0],)),
        (Q.exp, ([0.0, 1e300, 0, 0],)),
        (Q.from_rotvec, ([1e300, 0, 0],)),
    ],
)
def test_overflow_raises_instead_of_inf_nan(func, args):
    """Finite inputs whose result overflows float64 raise InvalidValueError, not inf/NaN."""
    with pytest.raises(InvalidValueError, match="overflows float64"):
        func(*args)


def test_from_matrix_checks_atol():
    """Atol must be a finite number >= 0 (atol=nan used to accept 2·I)."""
    for bad in (np.nan, np.inf, -1.0):
        with pytest.raises(InvalidValueError, match="atol"):
            Q.from_matrix(2.0 * np.eye(3), atol=bad)
    with pytest.raises(InvalidValueError, match="rotation matrix"):
        Q.from_matrix(2.0 * np.eye(3), atol=0.5)
    np.testing.assert_allclose(Q.from_matrix(np.eye(3), atol=0.0), Q.identity())


def test_make_continuous_checks_axis():
    """Axis must be a sequence axis, never the quaternion (last) axis or out of range."""
    rng = np.random.default_rng(3)
    qs = rng.normal(size=(5, 2, 4))
    ref = Q.make_continuous(qs, axis=0)
    np.testing.assert_array_equal(Q.make_continuous(qs, axis=-3), ref)
    d = np.einsum("...i,...i->...", Q.make_continuous(qs, axis=1)[:, 1:], qs[:, :1])
    assert d.shape == (5, 1)
    for bad in (2, -1, 5, -4):
        with pytest.raises(InvalidValueError, match="axis"):
            Q.make_continuous(qs, axis=bad)
    with pytest.raises(InvalidValueError, match="axis"):
        Q.make_continuous(np.ones((3, 4)), axis=1)
    with pytest.raises(TypeError):
        Q.make_continuous(qs, axis=0.0)
