"""Robot backends: end_link and joint_accelerations on every backend equal the numpy references."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from manipquat import Manipulator
from manipquat.exceptions import SingularityWarning
from manipquat.kernels._jit import HAVE_NUMBA
from manipquat.kernels.kinematics import gram

TOL = 1e-12
FIELDS = (
    "rotation",
    "omega_body",
    "omega_inertial",
    "jac_body",
    "jac_inertial",
    "drift_body",
    "drift_inertial",
)


BACKENDS = [
    pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")),
    "python",
]


def _robot(name, **kw):
    if name == "wrist":
        return Manipulator.wrist(**kw)
    return Manipulator.from_example_robot_data(name, **kw)


@pytest.fixture(scope="module")
def robots():
    return {name: _robot(name) for name in ("wrist", "ur5", "panda")}


@pytest.fixture(scope="module")
def robots_by_backend():
    return {
        (name, b): _robot(name, backend=b)
        for name in ("wrist", "ur5", "panda")
        for b in (("numba", "python") if HAVE_NUMBA else ("python",))
    }


def _states(m, rng, n, spread=0.8):
    q = np.clip(
        m.reference_q + rng.uniform(-spread, spread, (n, m.nq)), m.lower + 0.05, m.upper - 0.05
    )
    return q, rng.uniform(-1.5, 1.5, (n, m.nq))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ["wrist", "ur5", "panda"])
def test_end_link_equals_reference(robots_by_backend, name, backend):
    """Every field of the lean end_link equals the plain reference (both frames, λ, σ_min).

    The reference uses other Pinocchio calls (forwardKinematics, getFrameVelocity,
    getFrameClassicalAcceleration in both frames) and numpy's SVD.
    """
    m = robots_by_backend[name, backend]
    assert m.backend == backend
    qs, dqs = _states(m, np.random.default_rng(11), 60)
    for q, dq in zip(qs, dqs, strict=True):
        s = m.end_link(q, dq)
        r = m.end_link_reference(q, dq, lam_ref=s.lam)
        np.testing.assert_allclose(s.lam, r.lam, atol=TOL, rtol=0)
        for f in FIELDS:
            np.testing.assert_allclose(getattr(s, f), getattr(r, f), atol=TOL, rtol=0, err_msg=f)
        np.testing.assert_allclose(s.singularity, r.singularity, atol=1e-9 if m.nq > 3 else TOL)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ["wrist", "ur5", "panda"])
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_joint_accelerations_equal_reference(robots_by_backend, name, frame, backend):
    """Q̈ of the lean kernel = the numpy reference, undamped and damped (near singular)."""
    m = robots_by_backend[name, backend]
    rng = np.random.default_rng(12)
    qs, dqs = _states(m, rng, 40)
    if name == "wrist":  # include the damped band around gimbal lock (β -> π/2)
        qs[:15, 1] = np.pi / 2 + rng.uniform(-0.004, 0.004, 15)
    for q, dq in zip(qs, dqs, strict=True):
        eps = rng.uniform(-3, 3, 3)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SingularityWarning)
            got = m.joint_accelerations(q, dq, eps, frame=frame)
        ref = m.joint_accelerations_reference(q, dq, eps, frame=frame)
        # relative to the size of q̈ (large in the damped band near gimbal lock)
        scale = max(1.0, float(np.abs(ref).max()))
        np.testing.assert_allclose(got, ref, atol=TOL * scale, rtol=0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("frame", ["forearm_link", "wrist_2_link", "tool0"])
def test_end_link_of_an_inner_frame_and_strided_inputs(frame, backend):
    """A frame that not every joint moves (zero Jacobian columns), strided q / q̇ views,
    read-only arrays, and a replaced Pinocchio Data: all equal the reference."""
    m = Manipulator.from_example_robot_data("ur5", frame=frame, backend=backend)
    rng = np.random.default_rng(16)
    qs, dqs = _states(m, rng, 20)
    both = np.stack([qs, dqs], axis=2)  # (20, n, 2): both[:, :, 0] is strided
    for i in range(20):
        q, dq = both[i, :, 0], both[i, :, 1]
        if i % 2:
            q = q.copy()
            q.flags.writeable = False
        if i == 10:
            m.data = m.model.createData()
        s = m.end_link(q, dq)
        r = m.end_link_reference(q, dq, lam_ref=s.lam)
        for f in (*FIELDS, "lam"):
            np.testing.assert_allclose(getattr(s, f), getattr(r, f), atol=TOL, rtol=0, err_msg=f)
        eps = rng.uniform(-3, 3, 3)
        if frame == "tool0":  # a singular J (zero columns) has no exact solve: only here
            np.testing.assert_allclose(
                m.joint_accelerations(q, dq, eps), m.joint_accelerations_reference(q, dq, eps),
                atol=1e-10, rtol=0,
            )  # fmt: skip


def test_damping_bound_never_skips_a_needed_damping():
    """4 det A >= σ0² tr(A)² implies σ_min(J) >= σ0 (the cheap test of kernels.solve), random J."""
    rng = np.random.default_rng(13)
    s0 = 0.05
    for _ in range(3000):
        n = int(rng.integers(3, 8))
        j = rng.normal(size=(3, n)) * 10.0 ** rng.uniform(-2, 0.5)
        if rng.random() < 0.5:
            j[2] = j[0] + 10.0 ** rng.uniform(-4, 0) * rng.normal(size=n)
        a00, _, _, a11, _, a22, det_a = gram(j)
        tr = a00 + a11 + a22
        if 4.0 * det_a >= s0 * s0 * tr * tr:
            assert np.linalg.svd(j, compute_uv=False).min() >= s0 * (1 - 1e-12)


def test_last_singularity_is_exact(robots):
    """last_singularity reports σ_min of the last solve even when the cheap test skipped it."""
    m = robots["ur5"]
    q, dq = _states(m, np.random.default_rng(14), 1)
    m.joint_accelerations(q[0], dq[0], np.ones(3))
    ref = np.linalg.svd(m.end_link_reference(q[0], dq[0]).jac_body, compute_uv=False).min()
    np.testing.assert_allclose(m.last_singularity, ref, rtol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_manipulator_pickles_and_copies_independently(backend):
    """pickle, deepcopy and copy of a Manipulator give the same kinematics and solves, and a
    copy's settings (posture, gains) do not leak into the original's compiled kernels."""
    import copy
    import pickle

    m = Manipulator.from_example_robot_data("ur5", backend=backend)
    rng = np.random.default_rng(17)
    qs, dqs = _states(m, rng, 5)
    eps = rng.uniform(-2, 2, 3)
    m.end_link(qs[0], dqs[0])
    want = [m.joint_accelerations(q, dq, eps) for q, dq in zip(qs, dqs, strict=True)]
    for other in (pickle.loads(pickle.dumps(m)), copy.deepcopy(m), copy.copy(m)):
        assert other.backend == m.backend
        got = [other.joint_accelerations(q, dq, eps) for q, dq in zip(qs, dqs, strict=True)]
        np.testing.assert_allclose(got, want, atol=TOL, rtol=0)
        other.posture_kp = 2.0 * m.posture_kp
        other.posture = m.posture + 0.3
        again = [m.joint_accelerations(q, dq, eps) for q, dq in zip(qs, dqs, strict=True)]
        np.testing.assert_allclose(again, want, atol=TOL, rtol=0)  # the original is unchanged
        changed = [other.joint_accelerations(q, dq, eps) for q, dq in zip(qs, dqs, strict=True)]
        assert np.abs(np.array(changed) - np.array(want)).max() > 1e-3  # the copy did change
