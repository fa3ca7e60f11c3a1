"""The alternative orientation laws: formulas, textbook convergence, small-signal matching.

Independent references: rotation matrices and logarithms from scipy's ``Rotation``
(not manipquat's quaternion kernels), scipy's DOP853 integrator (not manipquat's
simulator), each paper's own Lyapunov function, and the closed form of (2.2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from cases import programs
from manipquat import OrientationController, RigidBody, error_response, simulate
from manipquat import quaternion as Q
from manipquat.control.alternatives import (
    GeometricSO3,
    LogPD,
    QuaternionFeedback,
    geometric_so3,
    log_pd,
    quaternion_feedback,
)
from manipquat.exceptions import (
    ConfigError,
    InvalidGainError,
    InvalidTimeError,
    InvalidValueError,
    ManipQuatError,
)
from manipquat.programs import ConstantOrientation, precessing_spin

WN, ZETA = 2.0, 0.5


def _rot(q_wxyz):
    """Scipy rotation of a wxyz quaternion (scipy uses xyzw)."""
    q = np.asarray(q_wxyz, dtype=float)
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


def _vee(m):
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


def _random_states(seed, n=40):
    rng = np.random.default_rng(seed)
    progs = programs()
    out = []
    for i in range(n):
        p = progs[("euler_turn", "precessing_spin", "paper_chain")[i % 3]]
        ps = p.at(rng.uniform(0.0, 5.0))
        lam = Q.normalize(rng.normal(size=4))
        om = rng.normal(size=3)
        out.append((ps, lam, om))
    return out


# ---------------------------------------------------------------------------
# Formulas against an independent evaluation
# ---------------------------------------------------------------------------


def test_quaternion_feedback_matches_its_formula():
    """ε = R_eᵀε°_Z − ω × R_eᵀω°_Z − K sgn(q0) vect(q_e) − C(ω − R_eᵀω°_Z), from scipy matrices."""
    K, C = 8.0, 2.0
    for ps, lam, om in _random_states(1):
        r, rd = _rot(lam).as_matrix(), _rot(ps.lam).as_matrix()
        re = rd.T @ r
        qe = Rotation.from_matrix(re).as_quat()  # xyzw, scipy's own sign choice
        v, w = qe[:3], qe[3]
        w_d = re.T @ ps.omega_body
        ref = re.T @ ps.eps_body - np.cross(om, w_d) - K * np.sign(w) * v - C * (om - w_d)
        got = quaternion_feedback(ps, lam, om, K, C)
        np.testing.assert_allclose(got, ref, atol=1e-12)
        # sign-independent: λ and −λ (and −λ°) are the same attitude
        np.testing.assert_allclose(quaternion_feedback(ps, -lam, om, K, C), got, atol=1e-12)
        np.testing.assert_allclose(
            QuaternionFeedback(ConstantOrientation(), K, C)._eps_body(ps.negated(), lam, om),
            got,
            atol=1e-12,
        )


def test_naive_quaternion_pd_is_not_sign_independent():
    """With s = +1 fixed, λ and −λ give different commands (the cause of unwinding)."""
    ps, lam, om = _random_states(2, 1)[0]
    a = quaternion_feedback(ps, lam, om, 8.0, 2.0, sign=1.0)
    b = quaternion_feedback(ps, -lam, om, 8.0, 2.0, sign=1.0)
    assert np.abs(a - b).max() > 1e-3


def test_geometric_so3_matches_lee_2010():
    """Lee et al. (2010) with J = I, from scipy matrices; and e_R = sin θ n."""
    kr, kw = 4.0, 2.0
    for ps, lam, om in _random_states(3):
        r, rd = _rot(lam).as_matrix(), _rot(ps.lam).as_matrix()
        e_r = 0.5 * _vee(rd.T @ r - r.T @ rd)
        e_w = om - r.T @ rd @ ps.omega_body
        ref = -kr * e_r - kw * e_w - np.cross(om, r.T @ rd @ ps.omega_body) + r.T @ rd @ ps.eps_body
        np.testing.assert_allclose(geometric_so3(ps, lam, om, kr, kw), ref, atol=1e-12)
        rv = Rotation.from_matrix(rd.T @ r).as_rotvec()
        th = np.linalg.norm(rv)
        np.testing.assert_allclose(e_r, np.sin(th) * rv / th, atol=1e-12)


@pytest.mark.parametrize("ff", ["tsid", "exact"])
def test_log_pd_matches_tsid_form(ff):
    """ε = −K_p log₃(R_dᵀR) − K_d(ω − RᵀR_dω°_Z) + Rᵀε°_ξ [− ω × RᵀR_dω°_Z if exact], scipy log."""
    kp, kd = 4.0, 2.0
    for ps, lam, om in _random_states(4):
        r, rd = _rot(lam).as_matrix(), _rot(ps.lam).as_matrix()
        e_p = Rotation.from_matrix(rd.T @ r).as_rotvec()
        w_d = r.T @ ps.omega_inertial
        ref = -kp * e_p - kd * (om - w_d) + r.T @ ps.eps_inertial
        if ff == "exact":
            ref -= np.cross(om, w_d)
        np.testing.assert_allclose(log_pd(ps, lam, om, kp, kd, ff), ref, atol=1e-10)


@pytest.mark.parametrize(
    "cls,gains", [(QuaternionFeedback, (8.0, 2.0)), (GeometricSO3, (4.0, 2.0)), (LogPD, (4.0, 2.0))]
)
def test_inertial_variant_is_the_rotated_body_law(cls, gains):
    """frame="inertial": ε_ξ = R ε_X evaluated at ω_X = Rᵀω_ξ (ω × ω = 0)."""
    p = programs()["paper_chain"]
    body, inertial = cls(p, *gains), cls(p, *gains, frame="inertial")
    rng = np.random.default_rng(5)
    for _ in range(20):
        t = rng.uniform(0, 5)
        lam, om_b = Q.normalize(rng.normal(size=4)), rng.normal(size=3)
        r = _rot(lam).as_matrix()
        e_b, s_b = body.evaluate(t, lam, om_b, body.initial_states())
        e_i, s_i = inertial.evaluate(t, lam, r @ om_b, inertial.initial_states())
        np.testing.assert_allclose(e_i, r @ e_b, atol=1e-12)
        assert s_b.shape == s_i.shape == (0,)


def test_update_is_a_thin_wrapper_of_evaluate():
    """update(t, λ, ω, dt) returns evaluate(t, λ, ω, [])[0] and keeps no state."""
    p = programs()["precessing_spin"]
    rng = np.random.default_rng(6)
    for ctrl in (QuaternionFeedback(p, 8, 2), GeometricSO3(p, 4, 2), LogPD(p, 4, 2)):
        for i in range(5):
            lam, om = Q.normalize(rng.normal(size=4)), rng.normal(size=3)
            e1 = ctrl.update(0.1 * i, lam, om, 0.1)
            e2, _ = ctrl.evaluate(0.1 * i, lam, om, ctrl.current_states())
            np.testing.assert_allclose(e1, e2, rtol=0, atol=1e-13)
        assert ctrl.initial_states().shape == (0,)
        assert ctrl.describe()["law"].endswith("-body")


# ---------------------------------------------------------------------------
# Textbook convergence: each paper's Lyapunov function, independent integrator
# ---------------------------------------------------------------------------


def _closed_loop(ctrl, program, lam0, om0, t_end=10.0):
    """Rigid body 2λ' = λ∘ω, ω' = ε under ``ctrl.evaluate``, DOP853 (rtol = atol = 1e-11)."""
    ctrl.reset(0.0, lam0, om0)

    def rhs(t, y):
        lam, om = y[:4], y[4:]
        eps, _ = ctrl.evaluate(t, lam / np.linalg.norm(lam), om, ctrl.initial_states())
        return np.concatenate((0.5 * Q.mul(lam, Q.pure(om)), eps))

    t = np.linspace(0.0, t_end, 401)
    sol = solve_ivp(
        rhs, (0, t_end), np.concatenate((lam0, om0)), "DOP853", t_eval=t, rtol=1e-11, atol=1e-11
    )
    assert sol.success
    lam = sol.y[:4].T / np.linalg.norm(sol.y[:4].T, axis=1, keepdims=True)
    om = sol.y[4:].T
    states = [program.at(tt) for tt in t]
    r = np.array([_rot(x).as_matrix() for x in lam])
    rd = np.array([_rot(ps.lam).as_matrix() for ps in states])
    re = np.einsum("nji,njk->nik", rd, r)  # R_dᵀ R
    w_d = np.einsum("nji,nj->ni", re, np.array([ps.omega_body for ps in states]))
    return t, re, om - w_d


LYAPUNOV = {
    # Wie et al. (1989): V = 2K(1 − |q0|) + ½|δω|², V' = −C|δω|²
    "quaternion-feedback": (
        lambda g: QuaternionFeedback(precessing_spin(1.3, 0.7, 0.6), g, 2.0),
        lambda re, g: 2 * g * (1 - np.abs(Rotation.from_matrix(re).as_quat()[:, 3])),
    ),
    # Lee et al. (2010): V = k_R Ψ + ½|e_Ω|², Ψ = ½ tr(I − R_dᵀR), V' = −k_Ω|e_Ω|²
    "geometric-so3": (
        lambda g: GeometricSO3(precessing_spin(1.3, 0.7, 0.6), g, 2.0),
        lambda re, g: g * 0.5 * (3.0 - np.trace(re, axis1=1, axis2=2)),
    ),
    # log-PD: V = ½K_p θ² + ½|e_v|²; the TSID feedforward's missing −ω×ω_d term does no work
    "log-pd": (
        lambda g: LogPD(precessing_spin(1.3, 0.7, 0.6), g, 2.0),
        lambda re, g: 0.5 * g * np.linalg.norm(Rotation.from_matrix(re).as_rotvec(), axis=1) ** 2,
    ),
}


@pytest.mark.parametrize("law", list(LYAPUNOV))
def test_textbook_lyapunov_function_decreases_and_error_converges(law):
    """Tracking a precessing spin from a 120° error with a rate error: the paper's V(t)
    never increases (to 1e-8), V(10 s) < 1e-3 V(0) and θ(10 s) < 1e-2 rad.
    """
    make, potential = LYAPUNOV[law]
    gain = 4.0
    ctrl = make(gain)
    prog = ctrl.program
    mu0 = Q.from_axis_angle([0.3, -0.8, 0.5], math.radians(120.0))
    lam0 = Q.mul(prog.at(0.0).lam, mu0)
    _, re, dw = _closed_loop(ctrl, prog, lam0, np.array([0.5, -0.4, 0.3]))
    V = potential(re, gain) + 0.5 * np.sum(dw**2, axis=1)
    assert np.diff(V).max() <= 1e-8, np.diff(V).max()
    assert V[-1] < 1e-3 * V[0]
    theta = np.linalg.norm(Rotation.from_matrix(re).as_rotvec(), axis=1)
    assert theta[0] > 2.0 and theta[-1] < 1e-2


def test_quaternion_feedback_eigenaxis_rotation():
    """Wie et al. (1989): regulation from rest turns about the fixed eigenaxis (axis of
    vect(q_e) parallel to n to 1e-9, also through the overshoot) and reaches the target.
    """
    target = Q.from_axis_angle([0.0, 0.0, 1.0], 0.3)
    prog = ConstantOrientation(target)
    ctrl = QuaternionFeedback(prog, 8.0, 3.0)
    n = np.array([0.48, -0.6, 0.64])
    lam0 = Q.mul(target, Q.from_axis_angle(n, 2.5))
    _, re, _ = _closed_loop(ctrl, prog, lam0, np.zeros(3), t_end=8.0)
    rv = Rotation.from_matrix(re).as_rotvec()
    big = np.linalg.norm(rv, axis=1) > 1e-6
    axes = rv[big] / np.linalg.norm(rv[big], axis=1, keepdims=True)
    assert np.abs(np.cross(axes, n)).max() < 1e-9
    assert np.linalg.norm(rv[-1]) < 1e-3


# ---------------------------------------------------------------------------
# Small-signal matching
# ---------------------------------------------------------------------------


def _one_degree_deviation(ctrl, prog):
    """max_t |θ(t) − θ_linear(t)| / 1° for a 1° error at rest (θ_linear: closed form of (2.2))."""
    mu0 = Q.from_axis_angle([0.3, -0.8, 0.5], math.radians(1.0))
    lam0 = Q.mul(mu0, prog.at(0.0).lam)
    r = simulate(RigidBody(), ctrl, lam0, prog.at(0.0).omega_body, duration=6.0, dt=0.01)
    th = Q.angle(Q.mul(r.lam, Q.conj(r.lam_prog)))
    pred = error_response(mu0, np.zeros(4), 4 * ZETA * WN, 2 * WN * WN, r.t)
    return np.abs(th - Q.angle(pred.mu)).max() / math.radians(1.0)


def test_small_signal_gains_give_the_same_1deg_response():
    """With gains from the same (ω_n, ζ), a 1° error at rest gives θ(t) equal to the closed form
    of Chelnokov's linear equation to 2e-3·θ0 for every law with the exact feedforward, under a
    moving program. The TSID-form log-PD matches under a constant program only: its missing
    −ω×ω_d term is linear in the rate error, so its linearization depends on ω° (measured > 1e-2).
    """
    moving = programs()["euler_turn"]
    for make in (
        lambda p: OrientationController(p, 4 * ZETA * WN, 2 * WN * WN),
        lambda p: QuaternionFeedback.from_frequency(p, WN, ZETA),
        lambda p: GeometricSO3.from_frequency(p, WN, ZETA),
        lambda p: LogPD.from_frequency(p, WN, ZETA, feedforward="exact"),
    ):
        c = make(moving)
        assert _one_degree_deviation(c, moving) < 2e-3, type(c).__name__
    hold = programs()["hold"]
    assert _one_degree_deviation(LogPD.from_frequency(hold, WN, ZETA), hold) < 2e-3
    assert _one_degree_deviation(LogPD.from_frequency(moving, WN, ZETA), moving) > 1e-2


# ---------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------


def test_bad_input_raises_named_errors():
    """Gains, frame, sign rule, feedforward, time and λ are checked with ManipQuatError subclasses."""
    p = ConstantOrientation()
    with pytest.raises(InvalidGainError, match=r"K: .*-1"):
        QuaternionFeedback(p, -1.0, 2.0)
    with pytest.raises(InvalidGainError, match="k_Omega"):
        GeometricSO3(p, 1.0, 0.0)
    with pytest.raises(InvalidGainError, match="K_d"):
        LogPD(p, 1.0, float("nan"))
    with pytest.raises(ConfigError, match=r"'body' or 'inertial'.*'world'"):
        LogPD(p, 1.0, 1.0, frame="world")
    with pytest.raises(ConfigError, match=r"sign_rule.*'hysteresis'"):
        QuaternionFeedback(p, 1.0, 1.0, sign_rule="hysteresis")
    with pytest.raises(ConfigError, match=r"feedforward.*'none'"):
        LogPD(p, 1.0, 1.0, feedforward="none")
    with pytest.raises(InvalidValueError, match=r"sign: .*0\.5"):
        quaternion_feedback(p.at(0.0), Q.identity(), np.zeros(3), 1.0, 1.0, sign=0.5)
    with pytest.raises(TypeError, match="at"):
        GeometricSO3(object(), 1.0, 1.0)
    c = GeometricSO3(p, 1.0, 1.0)
    c.update(1.0, Q.identity(), np.zeros(3), 0.01)
    with pytest.raises(InvalidTimeError, match="backwards"):
        c.update(0.5, Q.identity(), np.zeros(3), 0.01)
    with pytest.raises(InvalidTimeError, match="dt"):
        c.update(2.0, Q.identity(), np.zeros(3), 0.0)
    with pytest.raises(ManipQuatError, match="lam"):
        c.update(2.0, None, np.zeros(3), 0.01)
    with pytest.raises(ManipQuatError, match="lam"):
        c.update(2.0, [0.0, 0.0, 0.0, 0.0], np.zeros(3), 0.01)
    with pytest.raises(ManipQuatError, match="omega"):
        c.update(2.0, Q.identity(), [1.0, 2.0], 0.01)


def test_simresult_error_is_defined_for_alternative_laws():
    """For a law without |λ|, ω0 states SimResult.mu is the unit error λ⁺∘λ̄° (not NaN)."""
    import manipquat as mq
    from manipquat import quaternion as Q
    from manipquat.control.alternatives import QuaternionFeedback

    prog = mq.ConstantOrientation(Q.from_axis_angle([0.0, 0.0, 1.0], 0.3))
    ctrl = QuaternionFeedback.from_frequency(prog, 2.0, 0.7)
    lam0 = Q.from_axis_angle([1.0, 0.0, 0.0], 1.0)
    r = mq.simulate(mq.RigidBody(), ctrl, lam0, None, duration=1.0, dt=1e-2)
    assert np.isfinite(r.mu).all()
    np.testing.assert_allclose(r.mu, Q.mul(r.lam, Q.conj(r.lam_prog)), atol=1e-15)
    np.testing.assert_array_equal(r.tensor, 1.0)
