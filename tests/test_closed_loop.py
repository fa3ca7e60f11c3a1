"""The paper's central claim: with the correction law the error equation is linear and exact.

The closed loop of a free rigid body is integrated here with scipy's DOP853
(rtol = atol = 1e-12), independently of manipquat's own simulator, and the
error quaternion is compared with the closed form of (2.2)/(2.3) from
:func:`manipquat.error_response`.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cases import K_QUAT, L_QUAT, LAM0, OMEGA0, K, L, programs
from manipquat import OrientationController, RigidBody, error_response, simulate
from manipquat import quaternion as Q
from manipquat.paper import laws
from manipquat.programs import PlaneEulerTurn, precessing_spin

T_END = 10.0


def _closed_loop_ivp(program, frame, k, l, lam0, omega0_body, t_eval):
    """Integrate plant + law with DOP853; returns (μ or μ*, sign) sampled at t_eval.

    State: λ⁺ (4), ω (3; body projections for the body law, inertial for the
    inertial law), |λ|, ω0. The plant is 2λ⁺' = λ⁺∘ω_X (or ω_ξ∘λ⁺), ω' = ε.
    """
    ps0 = program.at(0.0)
    sign = 1.0 if lam0 @ ps0.lam >= 0 else -1.0
    law = laws.body_frame if frame == "body" else laws.inertial_frame
    om0 = omega0_body if frame == "body" else Q.rotate(lam0, omega0_body)

    def prog(t):
        ps = program.at(t)
        return ps if sign > 0 else ps.negated()

    def rhs(t, y):
        lam, om, ten, w0 = y[:4], y[4:7], y[7], y[8]
        out = law(program_state=prog(t), lam=lam, omega=om, tensor=ten, omega0=w0, k=k, l=l)
        w = Q.pure(om)
        dlam = 0.5 * (Q.mul(lam, w) if frame == "body" else Q.mul(w, lam))
        return np.concatenate((dlam, out.eps, [0.5 * w0 * ten, out.omega0_rate]))

    y0 = np.concatenate((lam0, om0, [1.0, 0.0]))
    sol = solve_ivp(
        rhs, (0.0, t_eval[-1]), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t_eval
    )
    assert sol.success
    lam_full = sol.y[7][:, None] * sol.y[:4].T
    lp = np.array([prog(t).lam for t in t_eval])
    if frame == "body":
        err = Q.mul(lam_full, Q.conj(lp))
    else:
        err = Q.mul(Q.conj(lp), lam_full)
    # initial data of the error (|λ| = 1, ω0 = 0), computed from the definitions (1.3), (1.4)
    ps = prog(0.0)
    if frame == "body":
        mu0 = Q.mul(lam0, Q.conj(ps.lam))
        dmu0 = 0.5 * Q.mul(Q.mul(lam0, Q.pure(om0 - ps.omega_body)), Q.conj(ps.lam))
    else:
        mu0 = Q.mul(Q.conj(ps.lam), lam0)
        dmu0 = 0.5 * Q.mul(Q.mul(Q.conj(ps.lam), Q.pure(om0 - ps.omega_inertial)), lam0)
    return err, mu0, dmu0, sol.y[7], sol.y[8]


#: Every program in both frames with scalar gains, and quaternion gains (a separate branch
#: of the law) in both frames on the paper's chain: each program, frame and gain form once.
CASES = [
    (prog, frame, gains)
    for prog in ("euler_turn", "precessing_spin", "paper_chain")
    for frame in ("body", "inertial")
    for gains in ("scalar", "quaternion")
    if gains == "scalar" or prog == "paper_chain"
]


@pytest.mark.parametrize("prog,frame,gains", CASES)
def test_error_is_exactly_linear(prog, frame, gains):
    """max_t |μ(t) − closed form of (2.2)| (body) or |μ*(t) − (2.3)| (inertial) <= 1e-9 over 10 s."""
    k, l = (K, L) if gains == "scalar" else (K_QUAT, L_QUAT)
    t = np.linspace(0.0, T_END, 501)
    err, mu0, dmu0, tensor, omega0 = _closed_loop_ivp(
        programs()[prog], frame, k, l, LAM0, OMEGA0, t
    )
    side = "left" if frame == "body" else "right"
    pred = error_response(mu0, dmu0, k, l, t, side=side)
    dev = np.abs(err - pred.mu).max()
    assert dev <= 1e-9, dev
    # the controller states follow too: |λ| = |μ|, ω0 = 2 μ·μ'/|μ|²
    assert np.abs(tensor - pred.tensor).max() <= 1e-9
    assert np.abs(omega0 - pred.omega0).max() <= 1e-8
    # and the error really decays (not a trivially small motion)
    assert Q.angle(err[0]) > 1.0 and Q.angle(err[-1]) < 1e-3


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_invariance_to_the_program(frame):
    """Same initial error, two very different programs: the error trajectories coincide."""
    t = np.linspace(0.0, T_END, 201)
    p1 = PlaneEulerTurn.about_axis([0.0, 1.0, 0.3], 2.5, 4.0)
    p2 = precessing_spin(2.0, 0.9, 1.1, tilt_axis=[0.0, 1.0, 0.0])
    err_mu0 = Q.from_axis_angle([0.4, 0.2, -1.0], 1.4)  # μ0 = λ⁺∘λ̄° or λ̄°∘λ⁺
    runs = []
    for p in (p1, p2):
        lp = p.at(0.0).lam
        lam0 = Q.mul(err_mu0, lp) if frame == "body" else Q.mul(lp, err_mu0)
        # same μ0' too: μ0' = ½ μ0∘(λ°∘δω∘λ̄°) and μ*0' = ½ (λ̄°∘Δω_ξ∘λ°)∘μ*0,
        # so fix the rotated rate error W = OMEGA0 for both programs
        if frame == "body":
            om = p.at(0.0).omega_body + Q.rotate(Q.conj(lp), OMEGA0)
        else:
            om_in = p.at(0.0).omega_inertial + Q.rotate(lp, OMEGA0)
            om = Q.rotate(Q.conj(lam0), om_in)
        runs.append(_closed_loop_ivp(p, frame, K, L, lam0, om, t)[0])
    assert np.abs(runs[0] - runs[1]).max() <= 1e-9


def test_scalar_and_quaternion_forms_agree():
    """(3.3)/(3.12) with scalar k, l equal (2.6)/(2.7) with k = (k,0,0,0), l = (l,0,0,0)."""
    rng = np.random.default_rng(11)
    p = programs()["paper_chain"]
    for _ in range(50):
        ps = p.at(rng.uniform(0, 5))
        kw = dict(
            program_state=ps,
            lam=Q.normalize(rng.normal(size=4)),
            omega=rng.normal(size=3),
            tensor=rng.uniform(0.3, 2.0),
            omega0=rng.normal(),
        )
        for law in (laws.body_frame, laws.inertial_frame):
            a = law(k=K, l=L, **kw)
            b = law(k=np.array([K, 0, 0, 0]), l=np.array([L, 0, 0, 0]), **kw)
            np.testing.assert_allclose(a.eps, b.eps, atol=1e-12)
            assert abs(a.omega0_rate - b.omega0_rate) < 1e-12
            assert a.tensor_rate == pytest.approx(0.5 * kw["omega0"] * kw["tensor"])


def test_body_law_matches_2_14_by_hand():
    """Law (2.14) evaluated from its printed form (independent code) equals laws.body_frame."""
    rng = np.random.default_rng(12)
    p = programs()["precessing_spin"]
    for _ in range(50):
        ps = p.at(rng.uniform(0, 5))
        lam_u = Q.normalize(rng.normal(size=4))
        ten, w0, om = rng.uniform(0.3, 2), rng.normal(), rng.normal(size=3)
        lam = ten * lam_u
        dw = om - ps.omega_body
        mu_star_inv = Q.mul(Q.inv(lam), ps.lam)
        # δε_kX = ½(dw² − ω0² − kω0) − (ω0 + k/2) dw − ω × dw − l (1 − (μ*)⁻¹)
        q = np.zeros(4)
        q[0] = 0.5 * (dw @ dw - w0**2 - K * w0)
        q[1:] = -(w0 + K / 2) * dw - np.cross(om, dw)
        q -= L * (Q.identity() - mu_star_inv)
        out = laws.body_frame(
            program_state=ps, lam=lam_u, omega=om, tensor=ten, omega0=w0, k=K, l=L
        )
        assert out.omega0_rate == pytest.approx(q[0], abs=1e-12)
        np.testing.assert_allclose(out.eps - ps.eps_body, q[1:], atol=1e-12)


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_simulator_matches_closed_form_at_1ms(frame):
    """simulate() (law inside the RK4 stages, states part of the simulated state), dt = 1 ms:
    max |error − closed form| <= 1e-8 over 7 s, while the error falls from 1.15 rad below
    1e-3 rad (the largest deviation, ~1e-13, comes at t ≈ 1.2 s: a 10-s run gives the same).
    """
    ctrl = OrientationController(programs()["paper_chain"], K, L, frame=frame)
    r = simulate(RigidBody(), ctrl, LAM0, OMEGA0, duration=7.0, dt=1e-3)
    assert r.deviation() <= 1e-8
    assert np.isfinite(r.eps).all() and r.error_angle[-1] < 1e-3


def test_sampled_controller_is_first_order():
    """The stateful controller in a sampled loop (ZOH) follows the prediction to O(dt):
    halving the control period roughly halves the deviation (measured: see docs/accuracy).

    The largest deviation comes during the transient (t ≈ 1.2 s at both periods), so 3 s
    give the same two figures, to the last bit, as 10 s.
    """
    devs = []
    for cdt in (2e-3, 1e-3):
        ctrl = OrientationController(programs()["paper_chain"], K, L)
        r = simulate(
            RigidBody(),
            ctrl,
            LAM0,
            OMEGA0,
            duration=3.0,
            dt=cdt / 4,
            mode="sampled",
            control_dt=cdt,
        )
        devs.append(r.deviation())
    ratio = devs[0] / devs[1]
    assert 1.6 < ratio < 2.5, (devs, ratio)
    assert devs[1] < 5e-3  # 1 kHz
