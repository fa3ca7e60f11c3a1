"""Program motions: ω° and ε° against finite differences of λ°, the turn profile, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cases import programs
from manipquat import ProgramState
from manipquat import quaternion as Q
from manipquat.exceptions import InvalidQuaternionError, InvalidTimeError, InvalidValueError
from manipquat.programs import Linear, PlaneEulerTurn, RotationChain, Sinusoid


@pytest.mark.parametrize("name", list(programs()))
def test_rates_match_finite_differences(name):
    """ω°_Z = 2 vect(λ̄°∘λ°'), ω°_ξ = 2 vect(λ°'∘λ̄°), ε° = d/dt ω° (central differences)."""
    p = programs()[name]
    h = 1e-5
    for t in np.linspace(0.05, 6.0, 23):
        s, sp, sm = p.at(t), p.at(t + h), p.at(t - h)
        dlam = (sp.lam - sm.lam) / (2 * h)
        w_body = 2 * Q.mul(Q.conj(s.lam), dlam)
        w_inert = 2 * Q.mul(dlam, Q.conj(s.lam))
        assert abs(w_body[0]) < 1e-9  # unit λ°: scalar part vanishes
        np.testing.assert_allclose(w_body[1:], s.omega_body, atol=1e-9)
        np.testing.assert_allclose(w_inert[1:], s.omega_inertial, atol=1e-9)
        np.testing.assert_allclose((sp.omega_body - sm.omega_body) / (2 * h), s.eps_body, atol=1e-8)
        np.testing.assert_allclose(
            (sp.omega_inertial - sm.omega_inertial) / (2 * h), s.eps_inertial, atol=1e-8
        )
        np.testing.assert_allclose(np.linalg.norm(s.lam), 1.0, atol=1e-14)


def test_time_varying_axis():
    """The precessing spin's rotation axis moves in both frames (not a fixed-axis motion)."""
    p = programs()["precessing_spin"]
    a, b = p.at(0.0), p.at(2.0)
    ua = a.omega_inertial / np.linalg.norm(a.omega_inertial)
    ub = b.omega_inertial / np.linalg.norm(b.omega_inertial)
    assert abs(ua @ ub) < 0.999
    assert np.linalg.norm(a.eps_body) > 0.1


def test_euler_turn_rest_to_rest():
    """The turn starts at `start`, ends at `target` (short way), at rest at both ends."""
    start = Q.from_axis_angle([0, 1, 0], 0.3)
    target = Q.mul(Q.from_axis_angle([1, 1, 1], 2.5), start)
    p = PlaneEulerTurn(start, -target, 4.0, t0=1.0)  # the sign of the target is irrelevant
    assert math.isclose(p.angle, 2.5, abs_tol=1e-12)
    s0, s1 = p.at(1.0), p.at(5.0)
    np.testing.assert_allclose(s0.lam, start, atol=1e-15)
    np.testing.assert_allclose(Q.align(s1.lam, target), target, atol=1e-14)
    for s in (p.at(0.0), s0, s1, p.at(9.0)):
        np.testing.assert_allclose(s.omega_body, 0, atol=1e-15)
        np.testing.assert_allclose(s.eps_body, 0, atol=1e-12)
    # the axis is fixed in both frames: ω°_ξ ∥ start-rotated axis at all times
    for t in (1.5, 2.5, 4.0):
        s = p.at(t)
        u = s.omega_inertial / np.linalg.norm(s.omega_inertial)
        np.testing.assert_allclose(u, Q.rotate(start, p.axis), atol=1e-14)


def test_euler_turn_limits():
    """With max_rate / max_accel the sampled peaks of |ω°| and |ε°| meet the bounds (tight)."""
    p = PlaneEulerTurn.about_axis([0, 0, 1], 2.0, max_rate=0.5, max_accel=0.4)
    ts = np.linspace(0, p.duration, 20001)
    w = max(np.linalg.norm(p.at(t).omega_body) for t in ts)
    e = max(np.linalg.norm(p.at(t).eps_body) for t in ts)
    assert w <= 0.5 + 1e-12 and e <= 0.4 + 1e-12
    assert max(w / 0.5, e / 0.4) > 0.999  # the binding limit is reached
    with pytest.raises(InvalidValueError):
        PlaneEulerTurn([1, 0, 0, 0], [0, 1, 0, 0])  # no duration, no limit


def test_program_state_checks():
    """ProgramState validates λ° (unit, finite) and vector shapes; inertial values are derived."""
    lam = Q.from_axis_angle([0, 0, 1], 1.0)
    s = ProgramState(lam=lam, omega_body=[1.0, 0, 0])
    np.testing.assert_allclose(s.omega_inertial, Q.rotate(lam, [1.0, 0, 0]), atol=1e-15)
    with pytest.raises(InvalidQuaternionError):
        ProgramState(lam=[2.0, 0, 0, 0])
    with pytest.raises(InvalidQuaternionError):
        ProgramState(lam=[np.nan, 0, 0, 0])
    with pytest.raises(ValueError):
        ProgramState(lam=lam, omega_body=[1.0, 2.0])
    with pytest.raises(InvalidTimeError):
        programs()["euler_turn"].at(float("nan"))
    with pytest.raises(InvalidValueError):
        RotationChain([[0, 0, 0]], [Sinusoid(1, 1)])
    with pytest.raises(InvalidValueError):
        RotationChain([[1, 0, 0]], [Sinusoid(1, 1), Sinusoid(1, 1)])


def test_program_state_rates_keyword_only_and_consistent():
    """Rates are keyword-only; given inertial rates must equal R(λ°) times the body rates."""
    lam = Q.from_axis_angle([0, 1, 0], 0.7)
    w, e = np.array([1.0, 2.0, 3.0]), np.array([-0.5, 0.1, 0.2])
    s = ProgramState(lam, omega_body=w, eps_body=e)
    ok = ProgramState(
        lam, omega_body=w, omega_inertial=s.omega_inertial, eps_body=e, eps_inertial=s.eps_inertial
    )
    np.testing.assert_array_equal(ok.omega_inertial, s.omega_inertial)
    # λ° unit only to 1e-6, rates rotated with the non-unit quaternion: still accepted.
    ProgramState(lam * (1 + 4e-7), omega_body=w, omega_inertial=s.omega_inertial * (1 + 8e-7))
    with pytest.raises(TypeError):
        ProgramState(lam, w)  # type: ignore[misc]
    with pytest.raises(InvalidValueError, match="omega_inertial"):
        ProgramState(lam, omega_inertial=[0.0, 0.0, 5.0])
    with pytest.raises(InvalidValueError, match="eps_inertial"):
        ProgramState(lam, omega_body=w, eps_body=e, eps_inertial=e)
    neg = s.negated()
    np.testing.assert_array_equal(neg.lam, -s.lam)
    np.testing.assert_array_equal(neg.omega_inertial, s.omega_inertial)


def test_euler_turn_duration_checks():
    """A non-zero turn needs a finite T >= 1e-9 s; a zero-angle hold accepts any T > 0."""
    with pytest.raises(InvalidTimeError, match="inf"):
        PlaneEulerTurn([1, 0, 0, 0], [0, 1, 0, 0], max_rate=1e-320)
    with pytest.raises(InvalidTimeError, match="1e-09"):
        PlaneEulerTurn([1, 0, 0, 0], [0, 1, 0, 0], 1e-12)
    tiny = PlaneEulerTurn([1, 0, 0, 0], Q.from_axis_angle([0, 0, 1], 1e-12), max_rate=1.0)
    assert tiny.duration == 1e-9  # limits bound T from below only
    for kw in ({"duration": 1e-12}, {"max_rate": 1e-320}, {"max_accel": 1.0}):
        hold = PlaneEulerTurn([1, 0, 0, 0], [1, 0, 0, 0], **kw)
        assert hold.duration > 0.0
        np.testing.assert_array_equal(hold.at(0.5).lam, [1.0, 0.0, 0.0, 0.0])


def test_angle_profiles_validate_fields():
    """Linear and Sinusoid require finite real numbers and store floats."""
    with pytest.raises(InvalidValueError, match="amplitude"):
        Sinusoid(math.nan, 1.0)
    with pytest.raises(InvalidValueError, match="rate"):
        Linear(math.inf)
    with pytest.raises(TypeError):
        Linear("a")  # type: ignore[arg-type]
    s = Sinusoid(np.float64(1.0), 2)
    assert type(s.frequency) is float and s(0.0) == (0.0, 2.0, -0.0)


@pytest.mark.parametrize(
    "profile",
    [lambda t: 1 / 0, lambda t: (1.0, 2.0), lambda t: ("a", 1.0, 2.0), lambda t: None],
)
def test_rotation_chain_wraps_profile_errors(profile):
    """Any non-ManipQuatError from a profile becomes InvalidValueError naming angles[i] and t."""
    chain = RotationChain([[1, 0, 0], [0, 1, 0]], [Linear(1.0), profile])
    with pytest.raises(InvalidValueError, match=r"angles\[1\].*t=0\.5") as info:
        chain.at(0.5)
    assert info.value.__cause__ is not None
    nan_chain = RotationChain([[1, 0, 0]], [lambda t: (math.nan, 0.0, 0.0)])
    with pytest.raises(InvalidValueError, match=r"angles\[0\]"):
        nan_chain.at(0.0)
