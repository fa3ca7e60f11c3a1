"""Program motions: ω° and ε° against finite differences of λ°, the turn profile, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cases import programs
from manipquat import ProgramState
from manipquat import quaternion as Q
from manipquat.exceptions import InvalidQuaternionError, InvalidTimeError, InvalidValueError
from manipquat.program import PlaneEulerTurn, RotationChain, Sinusoid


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
