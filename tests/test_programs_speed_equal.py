"""The scalar hot paths of RotationChain.at and PoseWaypoints.at against independent evaluations.

``RotationChain.at`` and the waypoint blend evaluate in plain floats (quaternion tails, Horner).
Here they are compared with readable numpy evaluations of the documented formulas (rotation
matrices of the tails, ``numpy.polynomial`` on the segment coefficients), to rounding: the bound
is 1e-15 relative to the size of the terms each quantity sums (a value that cancels to near zero
cannot be asked for more than that), and with finite differences of λ°, r° and the rates.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly

from manipquat import quaternion as Q
from manipquat.exceptions import InvalidTimeError
from manipquat.programs import Linear, RotationChain, Sinusoid
from manipquat.programs.pose import PoseWaypoints, _waypoints

REL = 1e-15


def _chain_reference(chain: RotationChain, vals: np.ndarray) -> tuple[np.ndarray, ...]:
    """(λ°, ω°_Z, ε°_Z, ω°_ξ, ε°_ξ) and the term scales of ω° and ε°, by the class formula.

    ``vals`` (m, 3): (θ_i, θ_i', θ_i''). C_i is the rotation matrix of the tail
    P_i = q_{i+1}∘…∘q_m; ω°_Z = Σ C_iᵀ n_i θ_i', ε°_Z = Σ (C_iᵀ n_i θ_i'' − w_i × C_iᵀ n_i θ_i').
    """
    qs = [Q.from_axis_angle(n, th) for n, th in zip(chain.axes, vals[:, 0], strict=True)]
    lam = chain.lam_const
    for q in qs:
        lam = Q.mul(lam, q)
    tail = np.eye(3)
    w = np.zeros(3)
    e = np.zeros(3)
    for i in range(len(qs) - 1, -1, -1):
        nb = tail.T @ chain.axes[i]
        e = e + nb * vals[i, 2] - np.cross(w, nb) * vals[i, 1]
        w = w + nb * vals[i, 1]
        tail = Q.to_matrix(qs[i]) @ tail
    r = Q.to_matrix(lam)
    d = np.abs(vals[:, 1])
    w_scale = d.sum()
    e_scale = np.abs(vals[:, 2]).sum() + 0.5 * (d.sum() ** 2 - (d**2).sum())
    return lam, w, e, r @ w, r @ e, w_scale, e_scale


def _random_chain(rng: np.random.Generator, m: int) -> RotationChain:
    axes = [rng.standard_normal(3) for _ in range(m)]
    profiles = [Sinusoid(*rng.uniform(-2.0, 2.0, 5)) for _ in range(m)]
    return RotationChain(axes, profiles, lam_const=rng.standard_normal(4))


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_rotation_chain_equals_the_matrix_formula(m: int) -> None:
    """RotationChain.at = the documented tail-matrix formula to 1e-15 of the terms, 300 times."""
    rng = np.random.default_rng(10 + m)
    chain = _random_chain(rng, m)
    for t in rng.uniform(-10.0, 10.0, 300).tolist():
        s = chain.at(t)
        vals = np.array([f(t) for f in chain.angles])
        lam, w, e, wx, ex, ws, es = _chain_reference(chain, vals)
        assert np.abs(s.lam - lam).max() <= REL
        assert np.abs(s.omega_body - w).max() <= REL * ws
        assert np.abs(s.eps_body - e).max() <= REL * es
        # the inertial projections also sum R°'s terms: |ω°|₁, |ε°|₁ more
        assert np.abs(s.omega_inertial - wx).max() <= REL * (ws + np.abs(w).sum())
        assert np.abs(s.eps_inertial - ex).max() <= REL * (es + np.abs(e).sum())


def test_rotation_chain_rates_match_finite_differences() -> None:
    """ω°_Z = 2 vect(λ̄°∘λ°'), ε° = dω°/dt (central differences) for random 3- and 4-chains."""
    rng = np.random.default_rng(3)
    h = 1e-5
    for m in (3, 4):
        chain = _random_chain(rng, m)
        for t in rng.uniform(-3.0, 3.0, 10).tolist():
            s, sp, sm = chain.at(t), chain.at(t + h), chain.at(t - h)
            dlam = (sp.lam - sm.lam) / (2 * h)
            np.testing.assert_allclose(2 * Q.mul(Q.conj(s.lam), dlam)[1:], s.omega_body,
                                       atol=1e-8)  # fmt: skip
            np.testing.assert_allclose(2 * Q.mul(dlam, Q.conj(s.lam))[1:], s.omega_inertial,
                                       atol=1e-8)  # fmt: skip
            np.testing.assert_allclose((sp.omega_body - sm.omega_body) / (2 * h), s.eps_body,
                                       atol=1e-7)  # fmt: skip
            np.testing.assert_allclose((sp.omega_inertial - sm.omega_inertial) / (2 * h),
                                       s.eps_inertial, atol=1e-7)  # fmt: skip


def test_rotation_chain_time_and_attributes() -> None:
    """Any real t gives the float-t state; bad t raises; the stored axes cannot be changed."""
    chain = RotationChain([[0.0, 0.0, 2.0], [1.0, 0.0, 0.0]], [Linear(0.7), Linear(0.2, 0.3)])
    ref = chain.at(2.0)
    for t in (2, np.float64(2.0), np.array(2.0)):
        np.testing.assert_array_equal(chain.at(t).eps_inertial, ref.eps_inertial)
    for bad in (math.nan, math.inf, np.float64(-math.inf)):
        with pytest.raises(InvalidTimeError):
            chain.at(bad)
    with pytest.raises(TypeError):
        chain.at("1.0")  # type: ignore[arg-type]
    np.testing.assert_array_equal(chain.axes[0], [0.0, 0.0, 1.0])  # normalized
    with pytest.raises(ValueError):
        chain.axes[0][0] = 1.0  # read-only: the evaluation uses the values read at construction
    with pytest.raises(ValueError):
        chain.lam_const[0] = 0.5
    with pytest.raises(AttributeError):
        chain.axes = ()  # type: ignore[misc]


def _poses(rng: np.random.Generator, k: int) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(Q.normalize(rng.standard_normal(4)), 0.3 * rng.standard_normal(3)) for _ in range(k)]


def _blend_reference(wp: PoseWaypoints, t: float) -> tuple[tuple[np.ndarray, ...], tuple]:
    """The waypoint state at t from the segment's quintics (numpy.polynomial) and chain."""
    blend = wp._impl
    i = min(bisect.bisect_right(blend.knots, t) - 1, len(blend.segments) - 1)
    t_i, h, chans, chain = blend.segments[i]
    x = (t - t_i) / h
    out, scales = [], []
    for ch in chans:
        c = np.array(ch[:6])
        d1, d2 = npoly.polyder(c), npoly.polyder(c, 2)
        out.append((npoly.polyval(x, c), npoly.polyval(x, d1) / h, npoly.polyval(x, d2) / h**2))
        scales.append((npoly.polyval(x, np.abs(c)), npoly.polyval(x, np.abs(d1)) / h,
                       npoly.polyval(x, np.abs(d2)) / h**2))  # fmt: skip
    vals, sc = np.array(out), np.array(scales)  # (channels, 3)
    lam, w, e, _, _, ws, es = _chain_reference(chain, vals[3:])
    rt = Q.to_matrix(lam).T
    vb = rt @ vals[:3, 1]
    ab = rt @ vals[:3, 2] - np.cross(w, vb)
    ang = sc[3:]  # the angle terms' sizes give the scales of ω° and ε° (as for the chain)
    ws = max(ws, ang[:, 1].sum())
    es = max(es, ang[:, 2].sum() + ang[:, 1].sum() ** 2)
    v_s, a_s = sc[:3, 1].max(), sc[:3, 2].max() + ws * sc[:3, 1].max()
    return (lam, vals[:3, 0], w, vb, e, ab), (1.0, sc[:3, 0].max(), ws, v_s, es, a_s)


@pytest.mark.parametrize("case", range(4))
def test_waypoints_equal_the_polynomial_evaluation(case: int) -> None:
    """PoseWaypoints.at = numpy.polynomial on each segment's quintics + the chain formula."""
    rng = np.random.default_rng(40 + case)
    poses = _poses(rng, 3 + case)
    kw = ({"max_speed": 0.5, "max_accel": 2.0, "max_rate": 1.0, "max_ang_accel": 3.0}
          if case % 2 == 0 else {"durations": rng.uniform(0.5, 2.0, 2 + case).tolist()})  # fmt: skip
    wp = PoseWaypoints(poses, **kw)
    names = ("lam", "pos", "omega_body", "v_body", "eps_body", "a_body")
    for t in np.linspace(wp.t0, wp.t_end, 402)[1:-1].tolist():
        s = wp.at(t)
        ref, scale = _blend_reference(wp, t)
        for name, r, sc in zip(names, ref, scale, strict=True):
            err = np.abs(getattr(s, name) - r).max()
            assert err <= REL * sc, (name, t, err, sc)


def test_waypoints_hit_each_pose_and_match_the_generic_chain() -> None:
    """At times[k] the pose is waypoint k (position bit for bit, λ° to 2 ulp), at rest at the
    ends; inside, λ°, ω°, ε° equal those of the segment's RotationChain.at (the generic path)."""
    rng = np.random.default_rng(5)
    poses = _poses(rng, 5)
    wp = PoseWaypoints(poses, max_speed=0.4, max_accel=1.5, max_rate=0.8, max_ang_accel=2.0)
    lams, pos = _waypoints(poses)
    for k, t in enumerate(wp.times.tolist()):
        s = wp.at(t)
        np.testing.assert_array_equal(s.pos, pos[k])
        assert np.abs(s.lam - lams[k]).max() <= 4.5e-16
    for t in (wp.t0, wp.t_end):
        s = wp.at(t)
        assert not np.any(np.r_[s.omega_body, s.v_body, s.eps_body, s.a_body])
    blend = wp._impl
    for t in np.linspace(wp.t0, wp.t_end, 97)[1:-1].tolist():
        i = min(bisect.bisect_right(blend.knots, t) - 1, len(blend.segments) - 1)
        s, c = wp.at(t), blend.segments[i][3].at(t)
        for name in ("lam", "omega_body", "eps_body"):
            np.testing.assert_array_equal(getattr(s, name), getattr(c, name))


def test_waypoints_time_argument() -> None:
    """An int or numpy t gives the float-t state; a non-finite t raises InvalidTimeError."""
    wp = PoseWaypoints(_poses(np.random.default_rng(8), 3), durations=[1.0, 2.0])
    ref = wp.at(1.0)
    for t in (1, np.float64(1.0)):
        np.testing.assert_array_equal(wp.at(t).a_body, ref.a_body)
    with pytest.raises(InvalidTimeError):
        wp.at(math.nan)
