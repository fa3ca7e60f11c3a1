"""The pose law of manipquat.paper.pose: closed form, exactness on a free body, and its pitfalls.

References: scipy's expm and DOP853 (rtol = atol = 1e-12), finite differences in the gains, the
orientation law's closed form for the real part.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from manipquat import dualquat as dq
from manipquat import quaternion as Q
from manipquat.exceptions import ConfigError, InvalidGainError
from manipquat.paper import pose as pp
from manipquat.paper.response import error_response
from pose_cases import (
    K_DQ,
    K_DUAL,
    L_DQ,
    L_DUAL,
    LAM0,
    OMEGA0,
    POS0,
    SPLIT,
    V0,
    Law,
    free_body_loop,
    line,
    samples,
    state_with_error,
)

GAINS = {
    "dual": pp.PoseGains.dual(K_DUAL, L_DUAL),
    "split": pp.PoseGains.split(*SPLIT),
}


def _gains(kind: str, frame: str) -> pp.PoseGains:
    if kind == "dq":
        return pp.PoseGains.dual_quaternion(K_DQ, L_DQ, "left" if frame == "body" else "right")
    return GAINS[kind]


def _reference_law(frame: str, gains: pp.PoseGains, program: object) -> Law:
    def law(t, st, lam, pos, om, vel):  # type: ignore[no-untyped-def]
        out = pp.general_law(frame, program.at(t), lam, pos, om, vel, st[:2], st[2:], gains)
        return out.cmd, np.concatenate((out.tensor_rate, out.w0_rate))

    return law


@pytest.mark.parametrize("k,l", [(4.0, 8.0), (4.0, 2.0), (4.0, 1.0 + 1e-9), (3.0, 20.0)])
def test_dual_basis_against_the_real_4_state_system(k: float, l: float) -> None:
    """F, G over the dual numbers = expm of [x, x', x_s, x_s'] (2x_s'' + k x_s' + l x_s = −k'x' − l'x).

    Under-, over- and (nearly) critically damped real parts, each with dual parts k', l'.
    """
    kd, ld = 1.2, -2.0
    a = np.array([[0, 1, 0, 0], [-l / 2, -k / 2, 0, 0], [0, 0, 0, 1], [-ld / 2, -kd / 2, -l / 2, -k / 2]])
    t = np.array([0.0, 0.3, 1.0, 2.5, 6.0])
    f, fs, g, gs, df, dfs, dg, dgs = pp.dual_basis(t, (k, kd), (l, ld))
    for i, ti in enumerate(t):
        e = expm(a * ti)
        # F: x(0) = 1, x'(0) = 0; G: x'(0) = 1 (dual parts start at 0)
        np.testing.assert_allclose(e[:, 0], [f[i], df[i], fs[i], dfs[i]], atol=1e-13)
        np.testing.assert_allclose(e[:, 1], [g[i], dg[i], gs[i], dgs[i]], atol=1e-13)


def test_dual_parts_are_gain_derivatives() -> None:
    """f_s = k' ∂f/∂k + l' ∂f/∂l (and likewise g_s), by central differences in the gains."""
    t, (k, kd), (l, ld), h = np.linspace(0.0, 4.0, 9), K_DUAL, L_DUAL, 1e-6
    _, fs, _, gs = pp.dual_basis(t, (k, kd), (l, ld))[:4]
    fk = (pp.dual_basis(t, k + h, l)[0] - pp.dual_basis(t, k - h, l)[0]) / (2 * h)
    fl = (pp.dual_basis(t, k, l + h)[0] - pp.dual_basis(t, k, l - h)[0]) / (2 * h)
    gk = (pp.dual_basis(t, k + h, l)[2] - pp.dual_basis(t, k - h, l)[2]) / (2 * h)
    gl = (pp.dual_basis(t, k, l + h)[2] - pp.dual_basis(t, k, l - h)[2]) / (2 * h)
    np.testing.assert_allclose(fs, kd * fk + ld * fl, atol=1e-8)
    np.testing.assert_allclose(gs, kd * gk + ld * gl, atol=1e-8)


def test_closed_forms_agree_with_the_matrix_exponential_and_the_orientation_law() -> None:
    """Dual-number gains = the 16-state expm with K, L as dual scalars; split real part = (2.2)."""
    m0, dm0 = pp.initial_error("body", line().at(0.0), LAM0, POS0, OMEGA0, V0)
    t = np.linspace(0.0, 5.0, 11)
    a = pp.pose_error_response(m0, dm0, K_DUAL, L_DUAL, t)
    kq, lq = pp._dual_scalar8(np.array(K_DUAL)), pp._dual_scalar8(np.array(L_DUAL))
    b = pp.pose_error_response_dq(m0, dm0, kq, lq, t)
    np.testing.assert_allclose(a.M, b.M, atol=1e-12)
    np.testing.assert_allclose(a.dM, b.dM, atol=1e-12)
    s = pp.pose_error_response_split(m0, dm0, *SPLIT, t)
    np.testing.assert_allclose(s.M[:, :4], error_response(m0[:4], dm0[:4], 4.0, 8.0, t).mu,
                               atol=1e-14)  # fmt: skip
    e0 = np.array([1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(s.M[:, 4:], error_response(m0[4:] + e0, dm0[4:], 7.0, 18.0, t).mu
                               - e0, atol=1e-14)  # fmt: skip


@pytest.mark.parametrize("frame", ["body", "inertial"])
@pytest.mark.parametrize("kind", ["dual", "split", "dq"])
def test_free_body_error_follows_the_closed_form(frame: str, kind: str) -> None:
    """Integrated closed loop (DOP853 1e-12) against the closed form: max deviation <= 1e-9.

    A 63° and 0.45 m initial error with rate errors, a line-and-turn program, three gain kinds.
    """
    gains, prog = _gains(kind, frame), line()
    ts, m = free_body_loop(_reference_law(frame, gains, prog), prog, frame, LAM0, POS0, OMEGA0,
                           V0, 3.0)  # fmt: skip
    m0, dm0 = pp.initial_error(frame, prog.at(0.0), LAM0, POS0, OMEGA0, V0)
    pred = pp.response_for(gains, m0, dm0, ts, "left" if frame == "body" else "right").M
    assert np.abs(m - pred).max() <= 1e-9
    assert np.abs(m[-1] - dq.identity()).max() < 0.5 * np.abs(m0 - dq.identity()).max()


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_error_motion_does_not_depend_on_the_program(frame: str) -> None:
    """Two different programs started with the same (M0, M0') give the same M(t) (<= 1e-9)."""
    gains, p1, p2 = GAINS["split"], line(), samples()
    m0, dm0 = pp.initial_error(frame, p1.at(0.0), LAM0, POS0, OMEGA0, V0)
    runs = []
    for prog in (p1, p2):
        lam, pos, om, vel = state_with_error(prog, frame, m0, dm0)
        np.testing.assert_allclose(np.concatenate(pp.initial_error(frame, prog.at(0.0), lam, pos,
                                                                   om, vel)),
                                   np.concatenate((m0, dm0)), atol=1e-13)  # fmt: skip
        runs.append(free_body_loop(_reference_law(frame, gains, prog), prog, frame, lam, pos,
                                   om, vel, 2.0, n=11)[1])  # fmt: skip
    assert np.abs(runs[0] - runs[1]).max() <= 1e-9
    # ... while the programs themselves differ by much more
    assert np.abs(p1.at(2.0).pos - p2.at(2.0).pos).max() > 0.1


def test_explicit_laws_equal_the_general_form() -> None:
    """§4.1 and §4.2 explicit laws (dual-number gains) = the general form with that operator."""
    ps, T, W0 = line().at(1.1), (0.9, 0.04), (-0.3, 0.2)
    for frame, law in (("body", pp.body_law), ("inertial", pp.inertial_law)):
        a = law(ps, LAM0, POS0, OMEGA0, V0, T, W0, K_DUAL, L_DUAL)
        b = pp.general_law(frame, ps, LAM0, POS0, OMEGA0, V0, T, W0, GAINS["dual"])
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(x, y, atol=1e-13)


def test_position_error_from_the_error_is_exact() -> None:
    """§2: Δr_ξ = 2 vect(μ_s μ⁻¹) + (R(μ) − I) r° (body), Δr_X = 2 vect(μ*⁻¹ μ*_s) (inertial).

    For any dual tensor T (the extraction ignores it), against r − r° computed directly.
    """
    ps = line().at(1.3)
    T = (1.3, -0.07)
    mb, _ = pp.pose_error("body", ps, LAM0, POS0, OMEGA0, V0, T, (0.0, 0.0))
    mi, _ = pp.pose_error("inertial", ps, LAM0, POS0, OMEGA0, V0, T, (0.0, 0.0))
    dr = POS0 - ps.pos
    np.testing.assert_allclose(pp.position_error(mb, "body", ps.pos), dr, atol=1e-14)
    np.testing.assert_allclose(pp.position_error(mi, "inertial"), Q.to_matrix(LAM0).T @ dr,
                               atol=1e-14)  # fmt: skip
    with pytest.raises(ConfigError):
        pp.position_error(mb, "body")


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_pure_translation_error_is_linear_even_with_dual_gains(frame: str) -> None:
    """§6.3: μ0 = 1, no rotation-rate error: M = 1 + s Δr/2 and 2Δr'' + k Δr' + l Δr = 0.

    Δr is read from M by position_error (base axes for the body law, program = tool axes for
    the inertial law) and compared with the scalar closed form from Δr(0), Δr'(0).
    """
    prog = line()
    ps = prog.at(0.0)
    dr0, ddr0 = np.array([0.2, -0.1, 0.15]), np.array([0.05, 0.1, -0.1])
    rt = Q.to_matrix(ps.lam).T
    vel = ps.v_body + rt @ ddr0
    ts, m = free_body_loop(_reference_law(frame, GAINS["dual"], prog), prog, frame, ps.lam,
                           ps.pos + dr0, ps.omega_body, vel, 3.0)  # fmt: skip
    np.testing.assert_allclose(m[:, :4], np.tile(dq.identity()[:4], (len(ts), 1)), atol=1e-10)
    x = error_response(np.r_[1.0, dr0 if frame == "body" else rt @ dr0],
                       np.r_[0.0, ddr0 if frame == "body" else rt @ ddr0], K_DUAL[0], L_DUAL[0],
                       ts).mu[:, 1:]  # fmt: skip
    for i, t in enumerate(ts):
        pos_prog = prog.at(t).pos
        got = pp.position_error(m[i], frame, pos_prog)  # inertial: tool axes = program axes
        np.testing.assert_allclose(got, x[i], atol=1e-9)


def _wrong_cross_law(gains: pp.PoseGains, program: object) -> Law:
    """The body law with δW × W_vX in place of W_vX × δW (the cross product order swapped)."""
    good = _reference_law("body", gains, program)

    def law(t, st, lam, pos, om, vel):  # type: ignore[no-untyped-def]
        cmd, rates = good(t, st, lam, pos, om, vel)
        w = np.r_[om, vel]
        d = w - program.at(t).screw  # type: ignore[attr-defined]
        return cmd + 2.0 * dq.screw_cross(w, d), rates

    return law


def _world_aligned_velocity_law(gains: pp.PoseGains, program: object) -> Law:
    """The body law fed LOCAL_WORLD_ALIGNED linear velocity R v_X (= dr/dt) as v_X."""
    good = _reference_law("body", gains, program)

    def law(t, st, lam, pos, om, vel):  # type: ignore[no-untyped-def]
        return good(t, st, lam, pos, om, Q.to_matrix(lam) @ vel)

    return law


@pytest.mark.parametrize("make", [_wrong_cross_law, _world_aligned_velocity_law])
def test_pitfalls_break_the_exactness(make: object) -> None:
    """Negative controls: each pitfall of §8 makes the loop leave the closed form (> 1e-4)."""
    gains, prog = GAINS["split"], line()
    ts, m = free_body_loop(make(gains, prog), prog, "body", LAM0, POS0, OMEGA0, V0, 1.5,  # type: ignore[operator]
                           n=7)  # fmt: skip
    m0, dm0 = pp.initial_error("body", prog.at(0.0), LAM0, POS0, OMEGA0, V0)
    pred = pp.response_for(gains, m0, dm0, ts, "left").M
    assert np.abs(m - pred).max() > 1e-4


def test_states_along_the_closed_form() -> None:
    """dual_tensor_and_w0_from_error gives T = |M| and W0 = N'/N; T' = ½ W0 T along M(t)."""
    m0, dm0 = pp.initial_error("body", line().at(0.0), LAM0, POS0, OMEGA0, V0)
    t, h = np.array([0.5, 0.5 + 1e-6, 0.5 - 1e-6]), 1e-6
    r = pp.pose_error_response(m0, dm0, K_DUAL, L_DUAL, t)
    T, W0 = pp.dual_tensor_and_w0_from_error(r.M, r.dM)
    np.testing.assert_allclose((T[1] - T[2]) / (2 * h), 0.5 * dq.dual_mul(W0[0], T[0]), atol=1e-8)
    T0, W00 = pp.dual_tensor_and_w0_from_error(m0, dm0)
    np.testing.assert_allclose(np.r_[T0, W00], [1.0, 0.0, 0.0, 0.0], atol=1e-14)


def test_gains_are_validated() -> None:
    """Non-positive or unstable gains raise InvalidGainError."""
    with pytest.raises(InvalidGainError):
        pp.PoseGains.split(4.0, 8.0, -1.0, 8.0)
    with pytest.raises(InvalidGainError):
        pp.PoseGains.dual((0.0, 1.0), (8.0, 0.0))
    with pytest.raises(InvalidGainError):
        pp.PoseGains.dual_quaternion(-K_DQ, L_DQ)
