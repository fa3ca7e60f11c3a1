"""Property-based and fuzz tests (hypothesis) of the closed loop and the public API.

Documented range of the properties (docs/robustness.md): gains with
ω_n = √(l/2) in [1.5, 3] rad/s and ζ = k/(2√(2l)) in [0.5, 1.2]; program
rotation chains of two factors with amplitudes <= 1 rad and rates <= 1 rad/s;
initial errors of any angle in [0°, 180°] about any axis with rate errors
<= 0.5 rad/s; sensors with gyro noise <= 0.01 rad/s, bias <= 0.05 rad/s,
orientation noise <= 5 mrad, delay <= 2 control periods.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cases import bias_steady_angle
from manipquat import (
    ConstantOrientation,
    OrientationController,
    RigidBody,
    error_response,
    gains_from_frequency,
    laws,
    simulate,
)
from manipquat import quaternion as Q
from manipquat.exceptions import ManipQuatError
from manipquat.programs import ProgramState, RotationChain, Sinusoid
from manipquat.sim.sensors import Fault, MeasurementGate, SensorModel

FUZZ = settings(
    max_examples=12,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)

unit = st.floats(-1.0, 1.0, allow_nan=False)
axis = st.tuples(unit, unit, unit).filter(lambda a: np.linalg.norm(a) > 0.2)


@st.composite
def loops(draw):
    """A random program, gains, initial error (<= 180°) and rate error."""
    wn = draw(st.floats(1.5, 3.0))
    zeta = draw(st.floats(0.5, 1.2))
    k, l = gains_from_frequency(wn, zeta)
    ax1, ax2 = draw(axis), draw(axis)
    prog = RotationChain(
        [ax1, ax2],
        [
            Sinusoid(draw(st.floats(0.0, 1.0)), draw(st.floats(0.1, 1.5)), rate=draw(unit)),
            Sinusoid(draw(st.floats(0.0, 1.0)), draw(st.floats(0.1, 1.5)), draw(unit)),
        ],
    )
    err_axis = np.array(draw(axis))
    angle = draw(st.floats(0.0, math.pi))
    lam0 = Q.mul(Q.from_axis_angle(err_axis, angle), prog.at(0.0).lam)
    w0 = 0.5 * np.array(draw(st.tuples(unit, unit, unit)))
    return prog, k, l, lam0, w0


@FUZZ
@given(loops(), st.sampled_from(["body", "inertial"]))
def test_noise_free_loop_matches_the_closed_form(case, frame):
    """Any program, gains in range, any initial error up to 180°: the continuous loop is
    finite and follows the closed form of (2.2)/(2.3) to 1e-7 (RK4 at 5 ms).
    """
    prog, k, l, lam0, w0 = case
    ctrl = OrientationController(prog, k, l, frame=frame)
    r = simulate(RigidBody(), ctrl, lam0, w0, duration=3.0, dt=5e-3)
    assert np.isfinite(r.mu).all() and np.isfinite(r.eps).all()
    assert r.deviation() < 1e-7
    assert r.tensor.min() > 0.1


@FUZZ
@given(
    loops(),
    st.floats(0.0, 0.01),
    st.floats(0.0, 0.05),
    st.floats(0.0, 5e-3),
    st.integers(0, 2),
    st.integers(0, 2**31),
)
def test_noisy_loop_stays_finite_and_bounded(case, noise, bias, onoise, delay, seed):
    """With gyro noise, bias, orientation noise and delay in range: no non-finite value, no
    recovery, and the error ends small: within 0.1 rad of the steady error θ_b that the bias
    alone causes (docs/robustness.md, B; θ_b reaches 0.14 rad in this range, so a bare
    0.1-rad bound does not hold there). The plant takes one RK4 step per 10-ms hold (its
    own error, ~1e-8 rad, is far below what is asserted).
    """
    prog, k, l, lam0, w0 = case
    ctrl = OrientationController(prog, k, l)
    sm = SensorModel(
        gyro_noise=noise,
        gyro_bias=bias,
        orientation_noise=onoise,
        delay=delay * 0.01,
        seed=seed,
    )
    r = simulate(
        RigidBody(),
        ctrl,
        lam0,
        w0,
        duration=8.0,
        dt=1e-2,
        mode="sampled",
        control_dt=1e-2,
        sensors=sm,
    )
    assert np.isfinite(r.mu).all() and np.isfinite(r.eps).all()
    assert r.error_angle[-1] < bias_steady_angle(np.full(3, bias), k, l) + 0.1
    assert r.n_recoveries == 0


# ---------------------------------------------------------------------------
# Garbage in: only ManipQuatError (or TypeError for wrong Python types) comes out
# ---------------------------------------------------------------------------

garbage = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=5),
    st.binary(max_size=4),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.complex_numbers(max_magnitude=10),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6),
    st.lists(st.text(max_size=2), max_size=4),
    st.lists(st.lists(st.floats(-1e300, 1e300), max_size=4), max_size=3),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    st.builds(lambda n: np.full(n, np.nan), st.integers(0, 5)),
    st.builds(lambda n: np.full(n, 1e308), st.integers(3, 4)),
    st.builds(lambda n: np.zeros(n, dtype=np.int8), st.integers(0, 5)),
    st.builds(lambda n: np.full(n, 1j), st.integers(3, 4)),
    st.builds(lambda n: np.ones(n, dtype=bool), st.integers(3, 4)),
    st.builds(lambda n: np.ones(n, dtype=object), st.integers(3, 4)),
    st.just(object()),
)

LAM = Q.from_axis_angle([1.0, -1.0, 0.5], 1.1)
OM = np.array([0.3, -0.5, 0.2])
PROG = RotationChain([[0.0, 0.0, 1.0]], [Sinusoid(0.5, 0.7, rate=0.8)])


def _ok(exc: BaseException) -> bool:
    return isinstance(exc, (ManipQuatError, TypeError))


def _fresh(**kw):
    c = OrientationController(PROG, 4.0, 8.0, **kw)
    c.update(0.0, LAM, OM, 0.01)
    return c


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.integers(0, 3), garbage, st.sampled_from(["raise", "hold"]))
def test_update_garbage_raises_ours_and_leaves_no_trace(slot, junk, mode):
    """Update with garbage in any argument raises ManipQuatError/TypeError (or, in tolerant
    mode, holds and counts), and the next valid call gives exactly what a controller that
    never saw the garbage gives.
    """
    c = _fresh(on_bad_measurement=mode)
    twin = _fresh(on_bad_measurement=mode)
    args = [0.01, LAM, OM, 0.01]
    args[slot] = junk
    t_next = 0.01
    with np.errstate(all="ignore"):
        try:
            c.update(*args)
        except Exception as exc:
            assert _ok(exc), repr(exc)
        else:  # accepted (valid by chance, or held in tolerant mode): the twin sees it too
            twin.update(*args)
            t_next = max(float(args[0]), 0.01) + float(args[3])
        np.testing.assert_array_equal(
            c.update(t_next, LAM, OM, 0.01), twin.update(t_next, LAM, OM, 0.01)
        )
    assert c.n_rejected == twin.n_rejected


@settings(max_examples=120, deadline=None, derandomize=True)
@given(st.integers(0, 5), garbage)
def test_constructors_and_laws_reject_garbage(slot, junk):
    """Constructors and pure functions: garbage gives ManipQuatError or TypeError, never
    another exception (no IndexError, ZeroDivisionError, numpy errors...).
    """
    calls = [
        lambda: OrientationController(PROG, junk, 8.0),
        lambda: OrientationController(PROG, 4.0, 8.0, eps_limit=junk),
        lambda: laws.body_frame(
            program_state=PROG.at(0.0), lam=junk, omega=OM, tensor=1.0, omega0=0.0, k=4.0, l=8.0
        ),
        lambda: error_response(junk, np.zeros(4), 4.0, 8.0, [0.0, 1.0]),
        lambda: SensorModel(gyro_noise=junk),
        lambda: Fault("dropout", junk),
    ]
    try:
        calls[slot]()
    except Exception as exc:
        assert _ok(exc), repr(exc)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.sampled_from(["q0", "dq0", "duration", "dt", "control_dt", "t0"]), garbage)
def test_simulate_rejects_garbage(name, junk):
    """Simulate with a garbage argument raises ManipQuatError or TypeError (or runs, if the
    value happens to be valid), and a controller used by a failed run works afterwards.
    """
    ctrl = OrientationController(ConstantOrientation(LAM), 4.0, 8.0)
    kw = {"q0": LAM, "dq0": None, "duration": 0.05, "dt": 0.01, "mode": "sampled"}
    kw[name] = junk
    try:
        simulate(RigidBody(), ctrl, **kw)
    except Exception as exc:
        assert _ok(exc), repr(exc)
    r = simulate(RigidBody(), ctrl, LAM, None, duration=0.05, dt=0.01)
    assert np.isfinite(r.eps).all()


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1e300, -1e300, 1e-300])
@pytest.mark.parametrize("law", [laws.body_frame, laws.inertial_frame])
def test_huge_and_nonfinite_states_in_laws(bad, law):
    """The checked laws with non-finite, huge or tiny states either raise InvalidValueError
    (naming the state) or return finite values; never inf/NaN and no numpy warning.
    """
    ps = ProgramState(LAM)
    for kw in ({"tensor": bad}, {"omega0": bad}, {"omega": [bad, 0.0, 0.0]}):
        args = {"program_state": ps, "lam": LAM, "omega": OM, "tensor": 1.0, "omega0": 0.0}
        args.update(kw)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                out = law(k=4.0, l=8.0, **args)
            except ManipQuatError:
                continue
        assert np.isfinite(out.eps).all() and math.isfinite(out.omega0_rate)


def test_gate_rejects_exactly_the_bad_samples():
    """MeasurementGate: NaN, zero, attitude jumps beyond the bound and rate jumps are rejected;
    a sign flip and small deviations pass (the flip comes back sign-continuous).
    """
    g = MeasurementGate(max_attitude_jump=0.2, max_rate_jump=5.0)
    near = Q.mul(LAM, Q.from_axis_angle([0, 0, 1], 0.1))
    far = Q.mul(LAM, Q.from_axis_angle([0, 0, 1], 0.3))
    assert g.check(near, OM, LAM, OM)[0]
    ok, lam, _ = g.check(-near, OM, LAM, OM)
    assert ok and lam @ LAM > 0
    for lam_m, om_m in ((far, OM), (LAM, OM + 6.0), (np.full(4, np.nan), OM), (np.zeros(4), OM)):
        assert not g.check(lam_m, om_m, LAM, OM)[0]
