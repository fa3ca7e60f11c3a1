"""The kernel and the reference path share one packed state S (t_last, min |λ|, the inputs of
health/last, a pending recovery...): every observable must match the reference path through
resets, recoveries, rejected calls, setting changes and reads (or no reads) of health/last."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cases import LAM0, OMEGA0, K, L, programs
from manipquat import quaternion as Q
from manipquat.control.controller import OrientationController
from manipquat.exceptions import ConfigError
from manipquat.kernels import _jit
from manipquat.kernels import controller_layout as lay
from manipquat.programs import ConstantOrientation, PlaneEulerTurn, precessing_spin

#: the compiled backend where numba is there; else (MANIPQUAT_DISABLE_NUMBA=1) the same kernel
#: interpreted, so that the interpreted CI run checks the same bookkeeping
BACKEND = "numba" if _jit.HAVE_NUMBA else "python"

TOL = 1e-12
FLOATS = ("deviation", "tensor", "min_tensor", "omega0", "k_eff", "l_eff")
FLAGS = ("t", "saturated", "rejected", "n_saturated", "n_rejected", "n_recoveries",
         "consecutive_rejected", "linear")  # fmt: skip


def _close(a, b, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    np.testing.assert_allclose(a, b, atol=TOL, rtol=0, equal_nan=True, err_msg=what)


def _same(a, b, where=""):
    """Every observable of the fast controller a equals the reference b's."""
    sa, sb = a.state, b.state
    assert (sa.sign, sa.t) == (sb.sign, pytest.approx(sb.t, abs=TOL)), where
    _close([sa.tensor, sa.omega0, a.tensor, a.omega0], [sb.tensor, sb.omega0, sb.tensor,
           sb.omega0], f"state {where}")  # fmt: skip
    _close(sa.lam, sb.lam, f"state.lam {where}")
    ha, hb = a.health, b.health
    for f in FLAGS:
        assert getattr(ha, f) == getattr(hb, f), f"health.{f} {where}"
    _close([getattr(ha, f) for f in FLOATS], [getattr(hb, f) for f in FLOATS], f"health {where}")
    assert a.min_tensor == pytest.approx(b.min_tensor, abs=TOL), where
    la, lb = a.last, b.last
    assert (la is None) == (lb is None), where
    if la is not None:
        _close([*la.eps, la.omega0_rate, la.tensor_rate],
               [*lb.eps, lb.omega0_rate, lb.tensor_rate], f"last {where}")  # fmt: skip
    for x, y in zip(a.initial_error, b.initial_error, strict=True):
        _close(x, y, f"initial_error {where}")
    _close(a.current_states(), b.current_states(), f"current_states {where}")
    da, db = a.describe(), b.describe()
    for key in ("mu0", "dmu0"):
        _close(da.pop(key), db.pop(key), f"describe {where}")
    assert da == db, where
    assert [e[:2] for e in a.events] == [e[:2] for e in b.events], where


def _pair(prog, frame="body", backend=BACKEND, **kw):
    return (OrientationController(prog, K, L, frame=frame, backend=backend, **kw),
            OrientationController(prog, K, L, frame=frame, fast=False, **kw))  # fmt: skip


def _fast_ran(c, backend=BACKEND):
    """The last update() ran on the kernel of ``backend``, on the controller's own S and P: the
    kernel leaves the gate's prediction to be derived on demand (S[PRED_OK] = 0), where the
    reference path stores it."""
    return bool(
        c._engine.S is c.S
        and c._engine.P is c.P
        and c._engine.backend == backend
        and c.S[lay.HOLD] > 0.0
        and c.S[lay.PRED_OK] == 0.0
    )


def _both(pair, t, lam, om, dt, where):
    ea, eb = (c.update(t, lam, om, dt) for c in pair)
    _close(ea, eb, f"ε {where}")
    return eb


def _raises_alike(pair, *args):
    """The call is rejected on both with the same exception type; the state is unchanged."""
    before = [(c.state.t, c.tensor, c.omega0) for c in pair]
    types = []
    for c in pair:
        with pytest.raises(Exception) as ei:  # the type is compared below
            c.update(*args)
        types.append(type(ei.value))
    assert types[0] is types[1], (types, args)
    assert [(c.state.t, c.tensor, c.omega0) for c in pair] == before


def _follow(lam, om, eps, dt, frame):
    om = om + dt * (eps if frame == "body" else Q.rotate(Q.conj(lam), eps))
    return Q.normalize(Q.mul(lam, Q.from_rotvec(om * dt))), om


SCENARIOS = [("euler_turn", "body", BACKEND), ("euler_turn", "inertial", BACKEND),
             ("hold", "inertial", BACKEND), ("precessing_spin", "body", "auto")]  # fmt: skip
#: a program of the same kind, assigned mid-run (the kernels copy the program)
SWAP = {"euler_turn": PlaneEulerTurn.about_axis([1.0, 0.0, 0.2], 1.0, 1.0, start=LAM0, t0=0.5),
        "hold": ConstantOrientation(Q.from_axis_angle([1.0, 0.0, 0.0], 0.7)),
        "precessing_spin": precessing_spin(0.8, 0.5, 0.4)}  # fmt: skip


@pytest.mark.parametrize("read_every", [True, False], ids=["read-every-step", "read-never"])
@pytest.mark.parametrize(("prog", "frame", "backend"), SCENARIOS)
def test_interleaved_calls_match_reference(prog, frame, backend, read_every):
    """400 updates with rejected calls, t as np.float64 / int / np.float32, reset with and
    without ω, a program swap, set_states, recover and an eps_limit stretch in between: the
    kernel (which evaluates the program itself, or is handed it for precessing_spin) and the
    reference agree on ε and every observable, whether health/last are read after every update
    or only at the end."""
    pair = a, b = _pair(programs()[prog], frame, backend)
    lam, om, dt, fast_steps = LAM0.copy(), OMEGA0.copy(), 1 / 250, 0
    for i in range(400):
        t = i / 250
        if i == 40:
            bad = np.array([np.nan, 0.0, 0.0, 0.0])
            for args in [(t, bad, om, dt), (t, lam, np.array([0.0, np.inf, 0.0]), dt),
                         (t - 0.5, lam, om, dt), (t, lam, om, 0.0), (t, lam, om, 2.0),
                         (t, np.zeros(4), om, dt), (t, lam, om, math.nan)]:  # fmt: skip
                _raises_alike(pair, *args)
        if i == 100:
            for c in pair:
                c.reset(t, lam, om)
        if i == 120:
            for c in pair:
                c.program = SWAP[prog]
        if i == 150:  # no ω: the update at t0 re-anchors with its ω
            for c in pair:
                c.reset(t, -lam)
        if i == 200:
            for c in pair:
                c.set_states(t, np.array([0.9, -0.2]), lam)
        if i == 300:
            ra, rb = (c.recover(t, lam, om, "test") for c in pair)
            np.testing.assert_array_equal(ra, rb)
        if i in (340, 360):
            for c in pair:
                c.eps_limit = 0.05 if i == 340 else None
        tt = np.float64(t) if i % 3 == 1 else np.float32(t) if 80 <= i < 85 else t
        tt = 1 if i == 250 else tt
        eps = _both(pair, tt, lam, om, dt, f"step {i}")
        fast_steps += _fast_ran(a)  # "auto" is BACKEND
        if read_every:
            _same(a, b, f"after step {i}")
        lam, om = _follow(lam, om, eps, dt, frame)
    _same(a, b, "end")
    assert b.health.n_saturated > 0 and b.health.n_recoveries == a.health.n_recoveries == 1
    assert fast_steps > 300 and a._engine.native is (prog != "precessing_spin")


@pytest.mark.parametrize(("init", "limit"), [({}, {"omega0_limit": 1.0}), ({}, {"tensor_min": 0.9}),
                                             ({"omega0_limit": 1.0}, {"recovery": "off"})])  # fmt: skip
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_runaway_recovery_matches_reference(frame, init, limit):
    """A plant that does not follow (constant λ, ω while the program turns), the runaway
    limits tightened mid-run right after kernel updates: the kernel flags the runaway in S,
    the reference path recovers at the next update; both recover at the same samples (none
    with recovery="off") with the same states, health and events."""
    prog = PlaneEulerTurn.about_axis([0.2, 0.3, 1.0], 2.0, 1.0, start=LAM0, t0=0.1)
    pair = a, b = _pair(prog, frame, **init)
    lam, om, dt, fast_steps = Q.normalize(Q.mul(LAM0, Q.from_rotvec([0.4, 0, 0]))), OMEGA0, 5e-3, 0
    for i in range(400):
        if i == 40:  # no read since the last update, which ran on the kernel
            assert _fast_ran(a)
            for c in pair:
                for name, value in limit.items():
                    setattr(c, name, value)
        _both(pair, i * dt, lam, om, dt, f"step {i}")
        fast_steps += _fast_ran(a)
        if i % 7 == 3:
            _same(a, b, f"after step {i}")
    _same(a, b, "end")
    off = limit.get("recovery") == "off"
    n = a.health.n_recoveries
    assert n == b.health.n_recoveries == len(b.events) and (n == 0 if off else n > 0)
    assert list(a.events) == list(b.events) and all(e[0] > 40 * dt for e in b.events)
    assert fast_steps > 300


def test_np_float32_time_takes_the_reference_path_and_comes_back():
    """A t of type np.float32 runs the reference path; np.float64 and int stay on the compiled
    path, with the same numbers as the reference (one state for both paths)."""
    pair = a, b = _pair(programs()["euler_turn"])
    lam, om = LAM0, OMEGA0
    for t, compiled in [(0.0, False), (np.float64(0.25), True), (np.float32(0.5), False),
                        (1, True), (np.float64(1.25), True), (np.float32(1.5), False),
                        (2, True)]:  # fmt: skip
        _both(pair, t, lam, om, 0.25, f"t = {t!r}")
        assert _fast_ran(a) is compiled, repr(t)
        assert a.health.t == b.health.t == float(t)
    _raises_alike(pair, np.float32(1.0), lam, om, 0.25)  # backwards from the kernel's t_last = 2
    _same(a, b)


def test_switching_to_hold_rejects_and_holds_like_the_reference():
    """on_bad_measurement='hold' assigned right after a kernel update (one compiled step after a
    reference step): the reference path takes over, a jump and a NaN sample are rejected and
    held on both, and the compiled path takes over again once 'raise' is back."""
    pair = a, b = _pair(programs()["euler_turn"])
    lam, om, dt = LAM0.copy(), OMEGA0.copy(), 2e-3
    for i in range(60):
        t = np.float32(i * dt) if i == 49 else i * dt  # step 49 on the reference path
        lam, om = _follow(lam, om, _both(pair, t, lam, om, dt, f"step {i}"), dt, "body")
        assert _fast_ran(a) is (i not in (0, 49)) or i > 50, i
        if i == 50:
            assert _fast_ran(a)
            for c in pair:
                c.on_bad_measurement = "hold"
    jump = Q.mul(lam, Q.from_rotvec([0.0, 1.0, 0.0]))
    for k, sample in enumerate([jump, np.array([np.nan, 0.0, 0.0, 0.0]), lam]):
        _both(pair, (60 + k) * dt, sample, om, dt, f"sample {k}")
        _same(a, b, f"after sample {k}")
    assert b.health.n_rejected == 2 and not b.health.rejected
    for c in pair:
        c.on_bad_measurement = "raise"
    for i in range(63, 70):  # one clean step re-anchors on the reference path, then compiled
        lam, om = _follow(lam, om, _both(pair, i * dt, lam, om, dt, f"step {i}"), dt, "body")
    assert _fast_ran(a)
    _same(a, b, "end")
    assert not _fast_ran(b)  # the reference never runs the kernel


@pytest.mark.parametrize("backend", sorted({BACKEND, "python"}))
def test_switching_to_hold_screens_against_the_last_prediction(backend):
    """on_bad_measurement='hold' switched on mid-run: a NaN sample is replaced by the
    prediction of the LAST update, as on the reference path (not a stale or missing one)."""
    pair = a, b = _pair(programs()["euler_turn"], backend=backend)
    for c in pair:
        c.reset(0.0, LAM0, OMEGA0)
    lam, om, dt = LAM0.copy(), OMEGA0.copy(), 2e-3
    for i in range(50):
        lam, om = _follow(lam, om, _both(pair, i * dt, lam, om, dt, f"step {i}"), dt, "body")
    assert _fast_ran(a, backend)  # python: the same kernel, interpreted
    for c in pair:
        c.on_bad_measurement = "hold"
    _both(pair, 50 * dt, np.array([np.nan, 0.0, 0.0, 0.0]), om, dt, "held sample")
    _same(a, b, "after the held sample")


@pytest.mark.parametrize("name", ["frame", "mode", "state_form"])
def test_the_algorithm_settings_are_fixed_after_construction(name):
    """frame, mode and state_form select the law itself: assigning one raises ConfigError
    (on both paths) instead of leaving the paths on different laws."""
    pair = _pair(PlaneEulerTurn.about_axis([0.2, 0.3, 1.0], 2.0, 1.0, start=LAM0))
    for i in range(5):
        _both(pair, 0.3 + i * 1e-3, LAM0, OMEGA0, 1e-3, f"step {i}")
    for c in pair:
        with pytest.raises(ConfigError, match=name):
            setattr(c, name, getattr(c, name))
    _both(pair, 0.305, LAM0, OMEGA0, 1e-3, "after the refused assignment")


def test_a_controller_pickles_and_copies_with_its_states():
    """Pickle / deepcopy / copy of a controller mid-run (after kernel updates): the copy has its
    own state and engine and continues with exactly the commands of the original."""
    import copy
    import pickle

    a, _ = _pair(programs()["euler_turn"])
    for i in range(50):
        a.update(i * 2e-3, LAM0, OMEGA0, 2e-3)
    assert _fast_ran(a)
    copies = [pickle.loads(pickle.dumps(a)), copy.deepcopy(a), copy.copy(a)]
    for c in copies:
        assert c.S is not a.S and c._engine.S is c.S and c._engine.P is c.P
    for i in range(50, 60):
        ea = a.update(i * 2e-3, LAM0, OMEGA0, 2e-3)
        for c in copies:
            np.testing.assert_allclose(c.update(i * 2e-3, LAM0, OMEGA0, 2e-3), ea, atol=1e-15)
            assert _fast_ran(c) and c.update.__self__ is c
    assert all(c.health.t == a.health.t for c in copies)
