"""Manipulator: the frame of ε comes from the command, both backends run the same kernels,
the packed EndLinkState behaves as an ordinary value, and the documented attributes."""

from __future__ import annotations

import copy
import math
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest

from manipquat import Manipulator
from manipquat import quaternion as Q
from manipquat.cli.demos import build_scenario
from manipquat.exceptions import (
    ConfigError,
    FrameMismatchError,
    InvalidValueError,
    SingularityWarning,
)
from manipquat.frames import Command
from manipquat.kernels import kinematics as K
from manipquat.kernels import pose_kinematics as PK
from manipquat.kernels import solve as S
from manipquat.kernels._jit import HAVE_NUMBA, entry_point
from manipquat.robot.state import EndLinkState

BACKENDS = [
    pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba")),
    "python",
]
FIELDS = (
    "lam",
    "rotation",
    "omega_body",
    "omega_inertial",
    "jac_body",
    "jac_inertial",
    "drift_body",
    "drift_inertial",
    "singularity",
)


@pytest.fixture(scope="module")
def ur5():
    return Manipulator.from_example_robot_data("ur5")


def _state(m, seed=0):
    rng = np.random.default_rng(seed)
    q = np.clip(m.reference_q + rng.uniform(-0.6, 0.6, m.nq), m.lower + 0.05, m.upper - 0.05)
    return q, rng.uniform(-1.5, 1.5, m.nq), rng.uniform(-3.0, 3.0, 3)


# ---------------------------------------------------------------------------
# The frame of ε (issue 11, item 6)
# ---------------------------------------------------------------------------


def _wrist_loop(dt, tag, duration=2.5):
    """The documented three-call loop: wrist, an inertial-frame law (2.15), joints integrated
    exactly with q̈ held over each sample. Returns max_t |μ*(t) − closed form of (2.3)|."""
    m, ctrl, q, dq = build_scenario("wrist", "turn", frame="inertial")
    assert ctrl.frame == "inertial"
    s = m.end_link(q, dq)
    ctrl.reset(0.0, s.lam, s.omega_inertial)
    steps = round(duration / dt)
    ts, mus = np.arange(steps + 1) * dt, np.empty((steps + 1, 4))
    for i, t in enumerate(ts):
        s = m.end_link(q, dq)
        # μ* = λ̄°∘λ with λ = |λ| λ⁺ (the error the inertial law makes linear)
        mus[i] = Q.mul(Q.conj(ctrl.program_state(t).lam), ctrl.tensor * s.lam)
        if i == steps:
            break
        eps = ctrl.update(t, s.lam, s.omega_inertial, dt)
        # tagged: a Command in the law's frame (what update returns); untagged: a plain array
        eps = Command._new(eps, ctrl.frame) if tag else np.array(eps)
        ddq = m.joint_accelerations(q, dq, eps)  # no frame=: the command says which
        q, dq = q + dq * dt + 0.5 * dt * dt * ddq, dq + dt * ddq
    pred = ctrl.predicted_error(ts)
    return float(np.abs(Q.align(mus, pred) - pred).max())


def test_inertial_command_drives_the_wrist_along_the_closed_form():
    """An inertial-frame controller whose ε goes through joint_accelerations(q, dq, eps) with no
    frame= follows the closed form of (2.3) to within the sampling error, which halves with
    dt (first order: q̈, not ε, is held over a sample). The same ε as an untagged array is
    solved as a body ε (the documented default) and leaves the closed form (the divergence
    this fix prevents), so the test fails if the command's frame were ignored."""
    fine, coarse = _wrist_loop(1e-3, tag=True), _wrist_loop(2e-3, tag=True)
    assert fine < 3e-4
    assert 1.6 < coarse / fine < 2.4
    assert _wrist_loop(1e-3, tag=False) > 30 * fine


@pytest.mark.parametrize("backend", BACKENDS)
def test_frame_comes_from_the_command(backend):
    """frame=None takes the Command's frame (and body for a plain array); an explicit frame
    equal to the command's is accepted; both equal the numpy reference in that frame."""
    m = Manipulator.from_example_robot_data("ur5", backend=backend)
    q, dq, e = _state(m, 1)
    for frame in ("body", "inertial"):
        ref = m.joint_accelerations_reference(q, dq, e, frame=frame)
        cmd = Command._new(e, frame)
        for got in (m.joint_accelerations(q, dq, cmd), m.joint_accelerations(q, dq, cmd, frame)):
            np.testing.assert_allclose(got, ref, atol=1e-12, rtol=0)
        np.testing.assert_allclose(m.joint_accelerations_reference(q, dq, cmd), ref, atol=0)
    np.testing.assert_allclose(
        m.joint_accelerations(q, dq, e), m.joint_accelerations_reference(q, dq, e, "body"),
        atol=1e-12, rtol=0,
    )  # fmt: skip
    np.testing.assert_allclose(  # a list, a strided view: body, as before
        m.joint_accelerations(q, dq, list(e)), m.joint_accelerations(q, dq, e), atol=0
    )
    np.testing.assert_allclose(
        m.joint_accelerations(q, dq, np.repeat(e, 2)[::2]), m.joint_accelerations(q, dq, e), atol=0
    )


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_frame_mismatch_raises(backend):
    """An explicit frame that differs from the command's raises FrameMismatchError (a
    ConfigError storing both frames), in the solve and its reference; an unknown frame name
    is an InvalidValueError; nothing is solved in the wrong frame."""
    m = Manipulator.wrist(backend=backend)
    q, dq = np.array([0.2, 0.4, -0.3]), np.array([0.3, -0.2, 0.1])
    for given, carried in (("body", "inertial"), ("inertial", "body")):
        cmd = Command._new([0.5, -1.0, 2.0], carried)
        for solve in (m.joint_accelerations, m.joint_accelerations_reference):
            with pytest.raises(FrameMismatchError) as exc:
                solve(q, dq, cmd, frame=given)
            assert isinstance(exc.value, ConfigError)
            assert (exc.value.frame, exc.value.command_frame) == (given, carried)
            assert repr(given) in str(exc.value) and repr(carried) in str(exc.value)
    with pytest.raises(InvalidValueError, match="world"):
        m.joint_accelerations(q, dq, Command._new([0.0, 0.0, 1.0], "body"), frame="world")


# ---------------------------------------------------------------------------
# One set of kernels, chosen at construction
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
def test_both_backends_bind_the_same_kernels(backend):
    """The bound kernels are kernels.kinematics / kernels.solve themselves: compiled for numba
    (σ_min as its entry point for the packed array), their interpreted versions (the same
    code objects) for python."""
    m = Manipulator.wrist(backend=backend)
    assert m.backend == backend
    pairs = (
        (m._k_end_link, PK.end_link),
        (m._k_joint_accelerations, S.joint_accelerations),
        (m._k_singularity, K.singularity),
    )
    for bound, source in pairs:
        if backend == "numba" and source is K.singularity:
            assert bound is entry_point(K.singularity, np.empty(m._buf_len))
        elif backend == "numba":
            assert bound is source
        else:
            fn = getattr(bound, "__wrapped__", bound)  # guarded(...) wraps the kernel
            assert fn.__code__ is getattr(source, "py_func", source).__code__
            assert not hasattr(fn, "py_func")  # plain Python, not a numba dispatcher


@pytest.mark.parametrize("backend", BACKENDS)
def test_settings_are_the_solve_kernels_array(backend):
    """_M = [σ0, ρ_max, K_p, K_d, q_posture, capture, K_l, 2√K_l, limits...] follows every
    setting (the fused loops read it), and a setting changed after a solve changes the next
    solve."""
    m = Manipulator.from_example_robot_data("panda", backend=backend)
    n = m.nq
    q, dq, e = _state(m, 2)
    before = m.joint_accelerations(q, dq, e)
    m.singularity_threshold, m.damping, m.posture_kp, m.posture_kd = 0.07, 0.02, 3.0, 4.0
    m.posture, m.limit_kp = m.reference_q + 0.1, 9.0
    assert len(m._M) == S.settings_length(n) == 7 + 6 * n
    np.testing.assert_array_equal(
        m._M[: 7 + n], [0.07, 0.02, 3.0, 4.0, *(m.reference_q + 0.1), 0.0, 9.0, 6.0]
    )
    np.testing.assert_array_equal(m._M[7 + n : 7 + 3 * n], [*m.lower, *m.upper])
    after = m.joint_accelerations(q, dq, e)
    np.testing.assert_allclose(after, m.joint_accelerations_reference(q, dq, e), atol=1e-12)
    assert np.abs(after - before).max() > 1e-3


@pytest.mark.parametrize("backend", BACKENDS)
def test_last_singularity_after_each_solve(backend):
    """last_singularity is σ_min (numpy's SVD) of the last solve's J, a float, on both sides
    of the damping onset; nan before any solve."""
    m = Manipulator.wrist(backend=backend)
    assert math.isnan(m.last_singularity)
    dq, e = np.array([0.2, -0.1, 0.3]), np.array([0.4, 0.3, -0.2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)
        for beta in (0.3, 1.2, np.pi / 2 - 1e-3, 1.0):
            q = np.array([0.1, beta, -0.2])
            m.joint_accelerations(q, dq, e)
            ref = np.linalg.svd(m.end_link_reference(q, dq).jac_body, compute_uv=False).min()
            assert type(m.last_singularity) is float
            np.testing.assert_allclose(m.last_singularity, ref, rtol=1e-9)


# ---------------------------------------------------------------------------
# The packed EndLinkState
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
def test_packed_state_lists_and_copies_every_field(backend):
    """A state from end_link shows every field in dir() (tab completion) before any is read,
    and pickle / deepcopy / copy give states with the same values that do not share the
    kinematics array of the manipulator's cache."""
    m = Manipulator.from_example_robot_data("ur5", backend=backend)
    q, dq, _ = _state(m, 3)
    s = m.end_link(q, dq)
    assert set(FIELDS) | {"n"} <= set(dir(s))
    assert not {"_buf", "_sigma"} & set(dir(s))
    for other in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s), copy.copy(s)):
        assert isinstance(other, EndLinkState)
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(other, f), getattr(s, f), err_msg=f)
        assert not np.shares_memory(other.lam, s.lam)
    plain = m.end_link_reference(q, dq, lam_ref=s.lam)  # a state built by the constructor
    again = pickle.loads(pickle.dumps(plain))
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(again, f), getattr(plain, f), err_msg=f)


def test_the_class_lists_every_field_for_tab_completion():
    """dir(EndLinkState), the class, lists every public attribute (the fields have no class
    attributes: without help it showed only n), on both backends' states alike."""
    from dataclasses import fields

    names = {f.name for f in fields(EndLinkState)}
    assert set(FIELDS) <= names
    listed = set(dir(EndLinkState))
    assert names | {"n"} <= listed
    assert {"__init__", "__getattr__"} <= listed  # the ordinary class attributes are kept


def test_joint_names_and_urdf_path_are_as_documented():
    """joint_names: the controlled joints in model order (the order of q); urdf_path: the file
    read, the packaged one for the wrist, the full robot's file for a reduced model."""
    wrist = Manipulator.wrist()
    assert wrist.joint_names == ("alpha_joint", "beta_joint", "gamma_joint")
    assert wrist.urdf_path is not None and wrist.urdf_path.name == "wrist3r.urdf"
    repo_file = Path(__file__).resolve().parents[1] / "urdf" / "wrist3r.urdf"
    assert wrist.urdf_path.read_bytes() == repo_file.read_bytes()
    assert Manipulator.from_urdf(repo_file, "end_link").urdf_path == repo_file
    full = Manipulator.from_example_robot_data("ur5")
    arm = Manipulator.from_example_robot_data(
        "ur5", controlled_joints=["wrist_3_joint", "wrist_1_joint", "wrist_2_joint"]
    )
    assert arm.joint_names == ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint")  # model order
    assert arm.full_joint_names == full.joint_names
    assert arm.locked_joint_names == full.joint_names[:3]
    assert arm.urdf_path == full.urdf_path and arm.urdf_path.name == "ur5_robot.urdf"
    assert arm.urdf_path.is_file()
