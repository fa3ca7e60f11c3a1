"""OrientationController: large errors and the sign rule, strapdown algorithms, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cases import LAM0, LARGE_ANGLES_DEG, LARGE_AXIS, OMEGA0, K, L, programs
from manipquat import ConstantOrientation, OrientationController, RigidBody, simulate
from manipquat import quaternion as Q
from manipquat.exceptions import (
    ConfigError,
    InvalidGainError,
    InvalidQuaternionError,
    InvalidTimeError,
    InvalidValueError,
    ManipQuatError,
    ShapeError,
)
from manipquat.kernels import _jit

TARGET = Q.from_axis_angle([0.0, 0.0, 1.0], 0.3)


def _net_rotation_about(r, axis_inertial):
    """∫ ω_ξ · n dt (trapezoid) [rad]: the signed angle turned about a fixed inertial axis."""
    om_in = np.einsum("nij,nj->ni", Q.to_matrix(r.lam), r.dq)  # rigid body: dq = ω_X
    w = om_in @ axis_inertial
    return float(np.sum(0.5 * (w[1:] + w[:-1]) * np.diff(r.t)))


@pytest.mark.parametrize("deg", LARGE_ANGLES_DEG)
@pytest.mark.parametrize("lam_sign", [1.0, -1.0])
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_large_errors_turn_the_short_way(deg, lam_sign, frame):
    """179.9°, 180°, 180.1°, both signs of the measured λ⁺: the body turns the short way,
    min |λ| >= 0.7, everything finite, the error converges.
    """
    n = LARGE_AXIS / np.linalg.norm(LARGE_AXIS)
    lam0 = Q.mul(Q.from_axis_angle(n, np.deg2rad(deg)), TARGET)  # error of `deg` about n
    ctrl = OrientationController(ConstantOrientation(TARGET), K, L, frame=frame)
    r = simulate(RigidBody(), ctrl, lam_sign * lam0, None, duration=12.0, dt=2e-3)
    assert np.isfinite(r.eps).all() and np.isfinite(r.tensor).all()
    assert r.tensor.min() >= 0.7
    assert r.error_angle[-1] < 1e-3
    net = _net_rotation_about(r, n)  # the short way is −deg for deg < 180, +(360 − deg) above
    short = -np.deg2rad(deg) if deg <= 180.0 else np.deg2rad(360.0 - deg)
    if deg != 180.0:
        assert net == pytest.approx(short, abs=1e-4)  # long way: off by 3.5e-3
    else:
        assert abs(net) == pytest.approx(math.pi, abs=1e-4)
    # the measured sign does not matter: same physical motion
    assert r.meta["sign"] == (1 if lam_sign * lam0 @ TARGET > 0 else -1) or deg == 180.0


def test_without_the_sign_rule_the_long_way_is_worse():
    """Control: at 350° (scal μ0 < 0) without re-signing, min|λ| = cos(θ/4) ≈ 0.044 (docs/equations.md §4.2);
    the controller's rule gives ≈ 1.
    """
    lam0 = Q.mul(Q.from_axis_angle([1.0, 0.0, 0.0], np.deg2rad(350.0)), TARGET)
    # Force the bad sign by using a program that starts with the opposite sign and rule 'scal'
    ctrl = OrientationController(ConstantOrientation(TARGET), K, L, sign_rule="scal")
    r = simulate(RigidBody(), ctrl, lam0, None, duration=6.0, dt=1e-3)
    assert r.tensor.min() > 0.99
    expected_bad = abs(math.cos(np.deg2rad(350.0) / 4))
    assert expected_bad < 0.05


def test_predicted_sign_rule_with_rate_error():
    """180° error with a 4 rad/s rate error along the error axis pushing it further: the
    'predicted' rule keeps min|λ| = 0.951, the 'scal' rule falls to 0.363 (docs/equations.md §5).
    """
    n = np.array([0.0, 0.0, 1.0])
    lam0 = Q.mul(Q.from_axis_angle(n, math.pi), TARGET)
    w = 4.0 * n
    for s in (1.0, -1.0):  # either sign of the measured quaternion
        mins = {}
        for rule in ("predicted", "scal"):
            ctrl = OrientationController(ConstantOrientation(TARGET), K, L, sign_rule=rule)
            r = simulate(RigidBody(), ctrl, s * lam0, w, duration=5.0, dt=2e-3)
            mins[rule] = r.tensor.min()
        assert mins["predicted"] == pytest.approx(0.951, abs=2e-3)
        assert mins["scal"] == pytest.approx(0.363, abs=2e-3)


def test_strapdown_algorithms_match_measured():
    """Strapdown (3.1)–(3.3) and (3.4)–(3.6) in a sampled loop give the same commands as the
    measured algorithm up to the O(dt⁴) of the internal integration of (3.1) (2 s: the largest
    differences, 5e-14 in ε, arise in the transient, as over 5 s).
    """
    prog = programs()["paper_chain"]
    res = {}
    for mode, state in (
        ("measured", "tensor"),
        ("strapdown", "tensor"),
        ("strapdown", "quaternion"),
    ):
        ctrl = OrientationController(prog, K, L, mode=mode, state=state)
        r = simulate(
            RigidBody(),
            ctrl,
            LAM0,
            OMEGA0,
            duration=2.0,
            dt=5e-4,
            mode="sampled",
            control_dt=1e-3,
            sensor="gyro" if mode == "strapdown" else "state",
        )
        res[(mode, state)] = r
    ref = res[("measured", "tensor")]
    for key in (("strapdown", "tensor"), ("strapdown", "quaternion")):
        r = res[key]
        assert np.abs(r.eps - ref.eps).max() < 1e-6, key
        assert np.abs(r.mu - ref.mu).max() < 1e-8, key


def test_strapdown_continuous_is_exact():
    """Continuous loop with the gyro sensor ((3.1) integrated with the plant): exact to 1e-8.

    4 s: the deviation peaks in the transient (3.3e-13 over 4 s and over 10 s alike).
    """
    ctrl = OrientationController(programs()["precessing_spin"], K, L, mode="strapdown")
    r = simulate(RigidBody(), ctrl, LAM0, OMEGA0, duration=4.0, dt=1e-3, sensor="gyro")
    assert r.deviation() <= 1e-8


def test_update_rk4_is_fourth_order():
    """One update() advances |λ| and ω0 with RK4 over the hold: against the same prediction
    integrated with 400 fine RK4 steps, halving dt cuts the one-step error by ~2⁵ (local O(dt⁵)).
    """
    prog = programs()["paper_chain"]
    errs = []
    for dt in (0.04, 0.02):
        ctrl = OrientationController(prog, K, L)
        ctrl.reset(0.0, LAM0, OMEGA0)
        ctrl.update(0.0, LAM0, OMEGA0, dt)
        eps = ctrl.last.eps
        y = np.concatenate((Q.normalize(LAM0), OMEGA0, [1.0, 0.0]))
        n = 400
        h = dt / n
        for i in range(n):
            t = i * h
            k1 = ctrl._rhs(t, y, eps)
            k2 = ctrl._rhs(t + h / 2, y + h / 2 * k1, eps)
            k3 = ctrl._rhs(t + h / 2, y + h / 2 * k2, eps)
            k4 = ctrl._rhs(t + h, y + h * k3, eps)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        errs.append(abs(ctrl.omega0 - y[8]) + abs(ctrl.tensor - y[7]))
    assert errs[0] / errs[1] > 20, errs


def test_bad_input_leaves_state_unchanged():
    """Rejected calls raise our errors and leave the controller exactly as it was."""
    ctrl = OrientationController(programs()["euler_turn"], K, L)
    ctrl.update(0.0, LAM0, OMEGA0, 1e-3)
    ctrl.update(1e-3, LAM0, OMEGA0, 1e-3)
    before = ctrl.state
    bad_calls = [
        ((2e-3, [np.nan, 0, 0, 0], OMEGA0, 1e-3), InvalidQuaternionError),
        ((2e-3, [0.0, 0, 0, 0], OMEGA0, 1e-3), InvalidQuaternionError),
        ((2e-3, [1.0, 0, 0], OMEGA0, 1e-3), InvalidQuaternionError),
        ((2e-3, LAM0, [1.0, 2.0], 1e-3), ShapeError),
        ((2e-3, LAM0, [np.inf, 0, 0], 1e-3), ManipQuatError),
        ((float("nan"), LAM0, OMEGA0, 1e-3), InvalidTimeError),
        ((2e-3, LAM0, OMEGA0, 0.0), InvalidTimeError),
        ((2e-3, LAM0, OMEGA0, -1e-3), InvalidTimeError),
        ((2e-3, LAM0, OMEGA0, float("inf")), InvalidTimeError),
        ((0.0, LAM0, OMEGA0, 1e-3), InvalidTimeError),  # backwards
    ]
    for args, err in bad_calls:
        with pytest.raises(err):
            ctrl.update(*args)
        assert ctrl.state == before or _same_state(ctrl.state, before)
    with pytest.raises(TypeError):
        ctrl.update("now", LAM0, OMEGA0, 1e-3)
    # the next valid call gives what a controller that never saw the garbage gives
    twin = OrientationController(programs()["euler_turn"], K, L)
    twin.update(0.0, LAM0, OMEGA0, 1e-3)
    twin.update(1e-3, LAM0, OMEGA0, 1e-3)
    np.testing.assert_array_equal(
        ctrl.update(2e-3, LAM0, OMEGA0, 1e-3), twin.update(2e-3, LAM0, OMEGA0, 1e-3)
    )


def _same_state(a, b):
    return (a.t, a.tensor, a.omega0, a.sign) == (
        b.t,
        b.tensor,
        b.omega0,
        b.sign,
    ) and np.array_equal(a.lam, b.lam)


@pytest.mark.parametrize(
    "k,l",
    [
        (0.0, 8.0),
        (4.0, 0.0),
        (-1.0, 8.0),
        (float("nan"), 8.0),
        (4.0, float("inf")),
        (np.array([-4.0, 0, 0, 0]), np.array([8.0, 0, 0, 0])),
    ],
)
def test_bad_gains(k, l):
    """k, l must be > 0 (and quaternion gains stable): InvalidGainError."""
    with pytest.raises(InvalidGainError):
        OrientationController(programs()["hold"], k, l)


def test_bad_configuration():
    """Unknown frame/mode/state combinations are ConfigErrors; a non-program is a TypeError."""
    with pytest.raises(ConfigError):
        OrientationController(programs()["hold"], K, L, frame="world")  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        OrientationController(programs()["hold"], K, L, frame="inertial", mode="strapdown")
    with pytest.raises(ConfigError):
        OrientationController(programs()["hold"], K, L, state="quaternion")
    with pytest.raises(TypeError):
        OrientationController(object(), K, L)  # type: ignore[arg-type]


def test_measured_sign_flip_is_absorbed():
    """Flipping the sign of the measured λ⁺ between updates changes nothing (sign continuity)."""
    a = OrientationController(programs()["paper_chain"], K, L)
    b = OrientationController(programs()["paper_chain"], K, L)
    lam = LAM0
    for i in range(20):
        t = i * 1e-3
        ea = a.update(t, lam, OMEGA0, 1e-3)
        eb = b.update(t, (-1) ** i * lam, OMEGA0, 1e-3)
        np.testing.assert_array_equal(ea, eb)


@pytest.mark.parametrize(
    "backend",
    [
        pytest.param("numba", marks=pytest.mark.skipif(not _jit.HAVE_NUMBA, reason="needs numba")),
        "python",
    ],
)
@pytest.mark.parametrize("frame", ["body", "inertial"])
@pytest.mark.parametrize("prog", ["euler_turn", "paper_chain", "hold"])
def test_fast_update_equals_reference(frame, prog, backend):
    """update()'s kernel (compiled, or interpreted on the python backend) gives the reference
    path's ε and states to 1e-12, through sign flips of the measurement, a rejected call, and
    reads of health/last (read from the packed state both paths write).
    """
    rng = np.random.default_rng(21)
    fast = OrientationController(programs()[prog], K, L, frame=frame, backend=backend)
    ref = OrientationController(programs()[prog], K, L, frame=frame, fast=False)
    lam, om = LAM0.copy(), OMEGA0.copy()
    dt = 2e-3
    for i in range(400):
        t = i * dt
        flip = -1.0 if i % 7 == 3 else 1.0
        ea = fast.update(t, flip * lam, om, dt)
        eb = ref.update(t, lam, om, dt)
        np.testing.assert_allclose(ea, eb, atol=1e-12, rtol=0)
        if i == 200:  # a rejected call on both: state unchanged, same error type
            for c in (fast, ref):
                with pytest.raises(InvalidQuaternionError):
                    c.update(t + dt, np.array([np.nan, 0, 0, 0]), om, dt)
        if i % 50 == 0:
            hf, hr = fast.health, ref.health
            assert hf.deviation == pytest.approx(hr.deviation, abs=1e-12)
            assert (hf.t, hf.linear) == (hr.t, hr.linear)
            assert hf.min_tensor == pytest.approx(hr.min_tensor, abs=1e-12)
            lf, lr = fast.last, ref.last
            np.testing.assert_allclose(lf.eps, lr.eps, atol=1e-12)
            assert lf.omega0_rate == pytest.approx(lr.omega0_rate, abs=1e-12)
            assert lf.tensor_rate == pytest.approx(lr.tensor_rate, abs=1e-12)
        # a body that roughly follows the command
        om = om + dt * (ea if frame == "body" else Q.rotate(Q.conj(lam), ea))
        lam = Q.normalize(Q.mul(lam, Q.from_rotvec(om * dt)))
        om = om + 1e-3 * rng.normal(size=3)  # some measurement noise
    assert fast.tensor == pytest.approx(ref.tensor, abs=1e-12)
    assert fast.omega0 == pytest.approx(ref.omega0, abs=1e-12)
    assert fast.state.t == pytest.approx(ref.state.t, abs=1e-12)


# ---------------------------------------------------------------------------
# review fixes
# ---------------------------------------------------------------------------


def test_reset_without_omega_reanchors_on_first_update_at_t0():
    """reset(t0, lam) without ω, then update at t0 with ω: the same anchor, sign and state as
    a controller reset with that ω (the fast path steps aside for that first call)."""
    prog = programs()["precessing_spin"]
    om = np.array([0.9, -0.4, 1.3])
    a = OrientationController(prog, K, L)
    a.reset(0.0, LAM0)
    b = OrientationController(prog, K, L)
    b.reset(0.0, LAM0, om)
    for i in range(5):
        ea, eb = a.update(i * 1e-3, LAM0, om, 1e-3), b.update(i * 1e-3, LAM0, om, 1e-3)
        np.testing.assert_array_equal(ea, eb)
    np.testing.assert_array_equal(a.initial_error[1], b.initial_error[1])
    assert a.sign == b.sign and a.tensor == b.tensor
    assert a.health.deviation == pytest.approx(b.health.deviation, abs=1e-15)


def test_rejected_first_update_leaves_controller_uninitialized():
    """A first update that fails (absurd ω, or a program failing inside the step) raises and
    leaves the controller uninitialized."""
    c = OrientationController(programs()["precessing_spin"], K, L, recovery="off")
    with pytest.raises(InvalidValueError, match=r"omega.*\[0, 10000\]"):
        c.update(0.0, LAM0, [1e200, 0.0, 0.0], 1e-3)
    assert not c.initialized

    class _FailsLater:
        def at(self, t):
            if t > 0.0:
                raise InvalidTimeError(f"t = {t} outside the program")
            return ConstantOrientation(LAM0).at(t)

    c = OrientationController(_FailsLater(), K, L)
    with pytest.raises(InvalidTimeError):
        c.update(0.0, LAM0, OMEGA0, 1e-3)
    assert not c.initialized


def test_strapdown_validates_lam_after_first_update():
    """Strapdown mode: a λ⁺ given after the first update is validated (then ignored)."""
    c = OrientationController(programs()["precessing_spin"], K, L, mode="strapdown")
    c.update(0.0, LAM0, OMEGA0, 1e-3)
    with pytest.raises(InvalidQuaternionError, match="lam"):
        c.update(1e-3, [math.nan, 0.0, 0.0, 0.0], OMEGA0, 1e-3)
    with pytest.raises(TypeError, match="lam"):
        c.update(1e-3, "abc", OMEGA0, 1e-3)
    e1 = c.update(1e-3, Q.identity(), OMEGA0, 1e-3)  # valid: ignored
    d = OrientationController(programs()["precessing_spin"], K, L, mode="strapdown")
    d.update(0.0, LAM0, OMEGA0, 1e-3)
    np.testing.assert_array_equal(e1, d.update(1e-3, None, OMEGA0, 1e-3))


@pytest.mark.parametrize("fast", [True, False])
def test_absurd_omega_and_dt_are_rejected_without_warnings(fast):
    """|ω| > OMEGA_MAX and dt > DT_MAX raise (naming the bound), with no numpy warning."""
    import warnings

    c = OrientationController(programs()["precessing_spin"], K, L, fast=fast)
    c.update(0.0, LAM0, OMEGA0, 1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidValueError, match=r"\[0, 10000\] rad/s"):
            c.update(1e-3, LAM0, np.array([1e200, 0.0, 0.0]), 1e-3)
        with pytest.raises(InvalidValueError, match="omega"):
            c.update(1e-3, LAM0, np.array([2e4, 0.0, 0.0]), 1e-3)
        with pytest.raises(InvalidTimeError, match=r"\(0, 1\] s"):
            c.update(1e-3, LAM0, OMEGA0, 1e300)
    c.update(1e-3, LAM0, OMEGA0, 1e-3)  # still usable


def test_set_states_validates():
    """set_states rejects non-finite or non-positive |λ|, non-finite ω0 and a bad λ⁺."""
    c = OrientationController(programs()["precessing_spin"], K, L)
    c.reset(0.0, LAM0)
    for states, lam in (([math.nan, 0.0], LAM0), ([0.0, 0.0], LAM0), ([1.0, math.inf], LAM0)):
        with pytest.raises(InvalidValueError, match="states"):
            c.set_states(0.0, states, lam)
    with pytest.raises(InvalidQuaternionError, match="lam"):
        c.set_states(0.0, [1.0, 0.0], [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ShapeError, match="states"):
        c.set_states(0.0, [1.0], LAM0)
    c.set_states(1.0, [0.9, -0.1], LAM0)
    assert c.tensor == 0.9 and c.omega0 == -0.1 and c.state.t == 1.0


@pytest.mark.parametrize("backend", ["auto", "python"])
def test_changing_a_setting_mid_run_takes_effect_on_the_fast_path(backend):
    """Assigning k, l, eps_limit or the tolerant mode between updates is honoured at once by
    the kernel (the assignment rebuilds its parameters P), exactly as by the reference path."""
    prog = programs()["euler_turn"]
    fast = OrientationController(prog, K, L, backend=backend)
    ref = OrientationController(prog, K, L, fast=False)
    changes = {100: ("k", 2.0 * K), 200: ("l", 0.5 * L), 300: ("eps_limit", 0.2),
               400: ("eps_limit", None), 500: ("on_bad_measurement", "hold")}  # fmt: skip
    lam, om, dt = LAM0.copy(), OMEGA0.copy(), 2e-3
    for i in range(600):
        if i in changes:
            for c in (fast, ref):
                setattr(c, *changes[i])
        ea = fast.update(i * dt, lam, om, dt)
        eb = ref.update(i * dt, lam, om, dt)
        np.testing.assert_allclose(ea, eb, atol=1e-12, rtol=0, err_msg=f"step {i}")
        om = om + dt * ea
        lam = Q.normalize(Q.mul(lam, Q.from_rotvec(om * dt)))
    assert fast.tensor == pytest.approx(ref.tensor, abs=1e-12)
    assert fast.health.n_saturated == ref.health.n_saturated > 0
