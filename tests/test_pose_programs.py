"""Pose programs: every derivative they report against finite differences, and their limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipquat import quaternion as Q
from manipquat.exceptions import InvalidQuaternionError, InvalidTimeError, InvalidValueError
from manipquat.programs.motions import PlaneEulerTurn
from manipquat.programs.pose import PoseHold, PoseLine, PoseSamples, PoseState, PoseWaypoints
from pose_cases import line, samples

LAM_T = Q.from_axis_angle(np.array([0.3, 1.0, 0.2]), 1.2)


def _fd_check(program: object, times: np.ndarray, h: float = 1e-5, tol: float = 1e-6) -> None:
    """Central differences of λ°, r°, ω°_Z, v°_Z against ½λ°∘ω°_Z, R° v°_Z, ε°_Z, a°_Z."""
    for t in times:
        ps, pp, pm = (program.at(t + d) for d in (0.0, h, -h))  # type: ignore[attr-defined]
        lam_dot = (Q.align(pp.lam, ps.lam) - Q.align(pm.lam, ps.lam)) / (2 * h)
        np.testing.assert_allclose(lam_dot, 0.5 * Q.mul(ps.lam, Q.pure(ps.omega_body)), atol=tol)
        np.testing.assert_allclose((pp.pos - pm.pos) / (2 * h), Q.to_matrix(ps.lam) @ ps.v_body,
                                   atol=tol)  # fmt: skip
        np.testing.assert_allclose((pp.omega_body - pm.omega_body) / (2 * h), ps.eps_body,
                                   atol=tol)  # fmt: skip
        np.testing.assert_allclose((pp.v_body - pm.v_body) / (2 * h), ps.a_body, atol=tol)


def test_pose_state_is_keyword_only_and_checked() -> None:
    """PoseState takes keywords only; a non-unit λ° or a bad vector raises our errors."""
    ps = PoseState(lam=(1.0, 0.0, 0.0, 0.0), pos=(1.0, 2.0, 3.0))
    assert ps.v_body.tolist() == [0.0, 0.0, 0.0] and ps.pos.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(TypeError):
        PoseState((1.0, 0.0, 0.0, 0.0))  # type: ignore[misc]
    with pytest.raises(InvalidQuaternionError):
        PoseState(lam=(2.0, 0.0, 0.0, 0.0))
    with pytest.raises(InvalidValueError):
        PoseState(lam=(1.0, 0.0, 0.0, 0.0), v_body=(np.nan, 0.0, 0.0))


def test_line_derivatives_match_finite_differences() -> None:
    """PoseLine: ω°_Z, v°_Z = R°ᵀ r°', ε°_Z and a°_Z = d/dt v°_Z are the true derivatives."""
    _fd_check(line(), np.linspace(0.25, 2.15, 9))


def test_line_is_rest_to_rest_between_the_given_poses() -> None:
    """Before t0 the start pose at rest, after t0 + T the target pose at rest."""
    prog = line()
    a, b = prog.at(0.0), prog.at(5.0)
    np.testing.assert_allclose(a.pos, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(b.pos, [0.6, -0.2, 0.5], atol=1e-15)
    assert Q.angle(Q.mul(Q.conj(b.lam), LAM_T)) < 1e-12
    for ps in (a, b):
        assert not np.any(np.r_[ps.omega_body, ps.v_body, ps.eps_body, ps.a_body])


def test_line_duration_meets_the_limits() -> None:
    """The shortest T that keeps |r°'| <= max_speed, |r°''| <= max_accel and the turn's limits."""
    prog = PoseLine((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), LAM_T, (0.6, 0.0, 0.8),
                    max_speed=0.5, max_accel=1.0, max_rate=1.0, max_ang_accel=3.0)  # fmt: skip
    ts = np.linspace(0.0, prog.duration, 2001)
    st = [prog.at(t) for t in ts]
    speed = max(float(np.linalg.norm(s.v_body)) for s in st)
    rate = max(float(np.linalg.norm(s.omega_body)) for s in st)
    acc = max(float(np.linalg.norm(Q.to_matrix(s.lam) @ (s.a_body + np.cross(s.omega_body,
                                                                              s.v_body))))
              for s in st)  # fmt: skip
    assert speed <= 0.5 * (1 + 1e-9) and rate <= 1.0 * (1 + 1e-9) and acc <= 1.0 * (1 + 1e-6)
    # one of the limits is attained (the duration is the shortest)
    assert max(speed / 0.5, acc / 1.0, rate / 1.0) > 0.99
    assert prog.duration == pytest.approx(max(PlaneEulerTurn.PEAK_RATE * 1.0 / 0.5,
                                              math.sqrt(PlaneEulerTurn.PEAK_ACCEL / 1.0),
                                              PlaneEulerTurn.PEAK_RATE * 1.2 / 1.0,
                                              math.sqrt(PlaneEulerTurn.PEAK_ACCEL * 1.2 / 3.0)))


WAYPOINTS = [((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), (LAM_T, (0.3, 0.2, 0.0)),
             (Q.from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.5), (0.3, 0.2, 0.4)),
             (-Q.from_axis_angle(np.array([0.0, 1.0, 1.0]), 2.5), (0.0, 0.5, 0.4))]  # fmt: skip
LIMITS = {"max_speed": 0.4, "max_accel": 2.0, "max_rate": 1.5, "max_ang_accel": 4.0}


@pytest.fixture(scope="module")
def blend() -> PoseWaypoints:
    """The waypoints passed through without stopping, within LIMITS, from t = 0.5 s."""
    return PoseWaypoints(WAYPOINTS, t0=0.5, **LIMITS)


def _peak_ratios(prog: PoseWaypoints, ts: np.ndarray) -> np.ndarray:
    """The peaks of |r°'|, |r°''|, |ω°|, |ε°| over ts, each divided by its limit in LIMITS."""
    peaks = np.zeros(4)
    for t in ts:
        s = prog.at(t)
        acc = Q.to_matrix(s.lam) @ (s.a_body + np.cross(s.omega_body, s.v_body))  # r°''
        peaks = np.maximum(peaks, [np.linalg.norm(x) for x in (s.v_body, acc, s.omega_body,
                                                                 s.eps_body)])  # fmt: skip
    return peaks / np.array(list(LIMITS.values()))


def test_waypoints_pass_through_each_pose_at_its_time_without_stopping(blend) -> None:
    """Pose k is reached at times[k]; the interior ones in motion, the first and last at rest."""
    for k, (lam, pos) in enumerate(WAYPOINTS):
        ps = blend.at(blend.times[k])
        np.testing.assert_allclose(ps.pos, pos, atol=1e-15)
        assert Q.angle(Q.mul(Q.conj(ps.lam), lam)) < 1e-12
        speed = float(np.linalg.norm(ps.v_body)) + float(np.linalg.norm(ps.omega_body))
        assert speed > 0.1 if 0 < k < len(WAYPOINTS) - 1 else speed == 0.0
    for t in (0.0, blend.t0, blend.t_end, blend.t_end + 1.0):
        ps = blend.at(t)
        assert not np.any(np.r_[ps.omega_body, ps.v_body, ps.eps_body, ps.a_body])


def test_waypoints_derivatives_are_consistent_and_continuous(blend) -> None:
    """ω°_Z, v°_Z, ε°_Z, a°_Z are the derivatives of λ°, r° (finite differences); at every knot,
    t0 and t_end included, the pose and all of them are continuous (C²)."""
    _fd_check(blend, np.linspace(blend.t0 + 0.05, blend.t_end - 0.05, 13))
    d = 1e-8
    for t in blend.times:
        a, b = blend.at(t - d), blend.at(t + d)
        for name in ("lam", "pos", "omega_body", "v_body", "eps_body", "a_body"):
            assert np.abs(getattr(b, name) - getattr(a, name)).max() < 1e-6, (t, name)


def test_waypoints_meet_the_limits_and_are_quicker_than_stopping(blend) -> None:
    """Dense samples (not the ones the times were chosen from) keep every limit; one is reached
    within 0.3 %; the rest-to-rest legs of stop=True under the same limits take longer."""
    ratios = _peak_ratios(blend, np.linspace(0.0, blend.t_end + 0.2, 4001))
    assert ratios.max() <= 1.0 and ratios.max() > 0.997
    stop = PoseWaypoints(WAYPOINTS, t0=0.5, stop=True, **LIMITS)
    assert blend.t_end - blend.t0 < 0.95 * (stop.t_end - stop.t0)


def test_waypoints_about_one_axis_follow_the_position_scheme() -> None:
    """Turns about one fixed axis z by the angles θ_k = x_k (the positions' x [m]) give
    rotvec_z(t) = x(t), ω_z = x' and ε_z = x'' (the factors commute); with equal spacing in time
    and space the middle segments run at constant speed (the scheme reproduces lines)."""
    x = np.array([0.0, 0.4, 0.1, 0.9, 1.3])
    poses = [(Q.from_axis_angle(np.array([0.0, 0.0, 1.0]), xi), (xi, 0.0, 0.0)) for xi in x]
    prog = PoseWaypoints(poses, durations=[0.5, 0.8, 0.6, 1.0])
    np.testing.assert_allclose(np.diff(prog.times), [0.5, 0.8, 0.6, 1.0], rtol=1e-15)
    for t in np.linspace(0.05, prog.t_end - 0.05, 17):
        s = prog.at(t)
        r = Q.to_matrix(s.lam)
        acc = r @ (s.a_body + np.cross(s.omega_body, s.v_body))
        np.testing.assert_allclose(Q.to_rotvec(s.lam), [0.0, 0.0, s.pos[0]], atol=1e-12)
        np.testing.assert_allclose(s.omega_body, [0.0, 0.0, (r @ s.v_body)[0]], atol=1e-12)
        np.testing.assert_allclose(s.eps_body, [0.0, 0.0, acc[0]], atol=1e-12)
    line_poses = [((1.0, 0.0, 0.0, 0.0), (0.2 * k, 0.1 * k, 0.0)) for k in range(5)]
    lin = PoseWaypoints(line_poses, durations=[0.5] * 4)
    for t in np.linspace(0.5, 1.5, 7):
        np.testing.assert_allclose(lin.at(t).v_body, [0.4, 0.2, 0.0], atol=1e-13)


def test_waypoint_durations_are_lower_bounds_under_limits() -> None:
    """Given durations are kept in proportion and only lengthened to meet the limits."""
    durs = [0.3, 0.3, 0.3]
    prog = PoseWaypoints(WAYPOINTS, durations=durs, max_rate=1.5)
    assert np.all(np.diff(prog.times) >= np.array(durs) * (1 - 1e-15))
    np.testing.assert_allclose(np.diff(prog.times) / np.diff(prog.times)[0], 1.0)
    rate = max(np.linalg.norm(prog.at(t).omega_body) for t in np.linspace(0, prog.t_end, 2001))
    assert 0.997 * 1.5 < rate <= 1.5


def test_waypoints_stop_rests_at_each_pose_within_limits() -> None:
    """stop=True reaches every waypoint at rest, dwells there, is C² and keeps the speed limit."""
    poses = WAYPOINTS[:3]
    prog = PoseWaypoints(poses, max_speed=0.4, max_accel=2.0, max_rate=1.5, dwell=0.1, t0=0.5,
                         stop=True)  # fmt: skip
    for leg, (lam, pos) in zip(prog.legs, poses[1:], strict=True):
        for end in (prog.at(leg.t0 + leg.duration), prog.at(leg.t0 + leg.duration + 0.05)):
            np.testing.assert_allclose(end.pos, pos, atol=1e-14)
            assert Q.angle(Q.mul(Q.conj(end.lam), Q.normalize(lam))) < 1e-12
            assert not np.any(end.v_body) and not np.any(end.omega_body)
    ts = np.linspace(0.0, prog.t_end + 0.5, 1500)
    assert max(float(np.linalg.norm(prog.at(t).v_body)) for t in ts) <= 0.4 * (1 + 1e-9)
    _fd_check(prog, np.linspace(0.6, prog.t_end - 0.1, 11))


_ID = (1.0, 0.0, 0.0, 0.0)
_TWO = [(_ID, (0.0, 0.0, 0.0)), (_ID, (1.0, 0.0, 0.0))]
_V = {"max_speed": 1.0}


@pytest.mark.parametrize(
    ("poses", "kw", "exc"),
    [
        (_TWO[:1], _V, InvalidValueError),
        ([_TWO[0], (_ID, (np.nan, 0.0, 0.0))], _V, InvalidValueError),
        ([_TWO[0], ((0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0))], _V, InvalidQuaternionError),
        ([_TWO[0], ((2.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0))], _V, InvalidQuaternionError),
        ([_TWO[0], ((np.inf, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0))], _V, InvalidQuaternionError),
        ([*_TWO, _TWO[1]], _V, InvalidValueError),
        (_TWO, {"max_speed": 0.0}, InvalidValueError),
        (_TWO, {"max_accel": -1.0}, InvalidValueError),
        (_TWO, {"max_rate": np.nan}, InvalidValueError),
        (_TWO, {"durations": [1.0, 1.0]}, InvalidValueError),
        (_TWO, {"durations": [0.0]}, InvalidTimeError),
        (_TWO, {"dwell": 0.5, **_V}, InvalidValueError),
        ([_TWO[0], (LAM_T, (0.0, 0.0, 0.0))], _V, InvalidValueError),
        (_TWO, {}, InvalidValueError),
        (_TWO, {"stop": True}, InvalidValueError),
    ],
    ids=["one pose", "nan position", "zero quaternion", "non-unit quaternion",
         "inf quaternion", "repeated pose", "zero limit", "negative limit", "nan limit",
         "durations length", "zero duration", "dwell without stop", "limit bounds nothing",
         "no limits", "no limits stop"],
)  # fmt: skip
def test_waypoints_reject_bad_input(poses, kw, exc) -> None:
    """Bad waypoints, limits or options raise our errors, not NaN or numpy tracebacks."""
    with pytest.raises(exc):
        PoseWaypoints(poses, **kw)


def test_samples_interpolate_and_have_consistent_derivatives() -> None:
    """PoseSamples passes through the samples; its reported derivatives are the true ones."""
    prog = samples()
    t = np.linspace(0.0, 3.0, 6)
    rv = np.stack((0.4 * np.sin(t), 0.3 * t, -0.2 * np.cos(1.3 * t)), -1)
    for ti, q in zip(t, Q.from_rotvec(rv), strict=True):
        assert Q.angle(Q.mul(Q.conj(prog.at(ti).lam), q)) < 1e-12
    _fd_check(prog, np.array([0.1, 0.55, 1.3, 2.2, 2.9]))


def test_samples_clamped_end_at_rest_and_hold_outside() -> None:
    """bc='clamped' gives zero velocity at both ends; outside the range the end pose holds."""
    t = np.array([0.0, 0.5, 1.2, 2.0])
    lams = Q.from_rotvec(np.array([[0, 0, 0], [0.2, 0, 0], [0.2, 0.3, 0], [0, 0.3, 0.1]]))
    pos = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.2, 0], [0, 0.2, 0.1]])
    prog = PoseSamples(t, -lams, pos)  # the sign of the samples does not matter
    for ti in (0.0, 2.0):
        ps = prog.at(ti)
        assert np.abs(np.r_[ps.omega_body, ps.v_body]).max() < 1e-14
    np.testing.assert_allclose(prog.at(7.0).pos, pos[-1])
    _fd_check(prog, np.array([0.2, 0.9, 1.7]))
    with pytest.raises(InvalidTimeError):
        PoseSamples([0.0, 0.0], lams[:2], pos[:2])


def test_hold_is_constant() -> None:
    """PoseHold returns its pose at rest at any time."""
    ps = PoseHold(LAM_T, (1.0, 2.0, 3.0)).at(12.0)
    np.testing.assert_allclose(ps.lam, LAM_T)
    assert not np.any(np.r_[ps.omega_body, ps.v_body, ps.eps_body, ps.a_body])
