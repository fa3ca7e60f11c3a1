"""The comparison harness: fairness, the invariance residual, the measures, the report."""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from manipquat import error_response
from manipquat import quaternion as Q
from manipquat.cli.compare import (
    LAWS,
    MAIN_LAWS,
    PEAK_REFERENCE,
    BenchmarkResult,
    Case,
    GyroCorruption,
    HarnessConfig,
    benchmark,
    main,
    matched_gains,
    peak_matched_omega_n,
    render_markdown,
    run_case,
    setup,
    update_markdown,
)
from manipquat.exceptions import ConfigError

#: A short, coarse configuration for the tests (dt = 10 ms, 6 s).
CFG = HarnessConfig(duration=6.0, duration_sensors=6.0, dt=0.01)
#: Shorter still, for the fairness checks (records and noise draws, not responses).
FAIR = HarnessConfig(duration=2.0, duration_sensors=2.0, dt=0.01)


def _runs(case, cfg=CFG, laws=MAIN_LAWS):
    return {law: run_case(law, case, cfg) for law in laws}


@pytest.mark.parametrize(
    "case",
    [
        Case("sensors", 90.0, rate_error=True, sensor="noise", program="varying"),
        Case("wrist", 90.0, plant="wrist", limits=True),
    ],
    ids=["rigid-noise-varying", "wrist-limited"],
)
def test_every_law_gets_the_same_plant_limits_sensors_and_step(case):
    """The recorded harness (plant, limits, q0, q̇0, λ°(0), dt, mode, control period, sensor
    model) is identical for every law, and so is the gyro-noise sequence each law received
    (2-s runs: what is compared does not depend on the duration).
    """
    runs = _runs(case, FAIR)
    ref = json.dumps(runs["chelnokov"].harness, sort_keys=True)
    for law, r in runs.items():
        assert json.dumps(r.harness, sort_keys=True) == ref, law
    h = runs["chelnokov"].harness
    if case.sensor == "noise":
        assert h["simulate"]["mode"] == "sampled" and h["sensor"]["noise_std"] > 0
        draws = [r.noise_draws for r in runs.values()]
        assert draws[0].shape == (round(FAIR.duration_sensors / FAIR.control_dt), 3)
        for d in draws[1:]:
            np.testing.assert_array_equal(d, draws[0])
    if case.limits:
        assert h["limits"]["accel_limit"] == [FAIR.accel_limit_wrist] * 3
        for r in runs.values():  # the limit is really enforced on every law's run
            assert np.abs(r.result.ddq).max() <= FAIR.accel_limit_wrist * (1 + 1e-12)


def test_setup_is_law_blind_and_the_sensor_only_corrupts_the_controller():
    """setup() depends on the case only; the recorded ω is the plant's true rate while the
    controller receives ω + bias + noise.
    """
    case = Case("sensors", 10.0, sensor="noise")
    assert json.dumps(setup(case, CFG).harness) == json.dumps(setup(case, CFG).harness)
    r = run_case("quaternion-feedback", case, CFG)
    np.testing.assert_array_equal(r.result.omega, r.result.dq)  # rigid body: ω_X = q̇

    class Probe:
        frame = "body"

        def __init__(self):
            self.seen = []

        def reset(self, t0, lam, omega=None):
            self.seen.append(np.array(omega))

        def update(self, t, lam, omega, dt):
            self.seen.append(np.array(omega))
            return np.zeros(3)

    p = Probe()
    w = GyroCorruption(p, [0.1, 0.0, 0.0], 0.5, seed=3)
    w.reset(0.0, Q.identity(), np.zeros(3))
    w.update(0.0, Q.identity(), np.ones(3), 0.01)
    np.testing.assert_allclose(p.seen[0], [0.1, 0.0, 0.0])
    expected = 1.0 + np.array([0.1, 0, 0]) + np.random.default_rng(3).normal(0.0, 0.5, 3)
    np.testing.assert_allclose(p.seen[1], expected)


def test_invariance_residual_chelnokov_at_integrator_precision_others_as_measured():
    """Same μ0, μ0' under the fixed- and the varying-axis program (rigid body, 90° + rate):
    Chelnokov's residual max|θ1 − θ2| is at integrator precision (< 1e-7 rad at dt = 10 ms,
    and it falls ~16x when dt halves: RK4); the TSID-form log-PD's residual is reported as
    measured (> 1e-3 rad: its feedforward lacks −ω×ω_d). Both residuals are reached within
    the first 2 s, so 3-s runs give the figures of 6-s runs.
    """
    res = {}
    for dt in (0.01, 0.005):
        cfg = HarnessConfig(duration=3.0, dt=dt)
        case = Case("angles", 90.0, rate_error=True)
        pair = (case, Case("angles", 90.0, rate_error=True, program="varying"))
        runs = [
            run_case(law, c, cfg, keep_result=False)
            for law in ("chelnokov", "log-pd")
            for c in pair
        ]
        bench = BenchmarkResult(cfg, ("chelnokov", "log-pd"), {}, 0.0, runs)
        res[dt] = {law: bench.invariance(law, case) for law in ("chelnokov", "log-pd")}
    assert res[0.01]["chelnokov"] < 1e-7
    assert 6.0 < res[0.01]["chelnokov"] / res[0.005]["chelnokov"] < 40.0
    assert res[0.005]["log-pd"] > 1e-3


def test_settling_and_overshoot_of_chelnokov_match_the_closed_form():
    """Chelnokov on 90° at rest: θ(t) matches the closed form of (2.2) to 1e-8, the settling
    time equals the same measure on the closed form (to one step), and the overshoot equals
    the analytic one: μ − 1 = (μ0 − 1) f with f_min = −exp(−πζ/√(1−ζ²)), so
    θ_os = 2 atan2(sin(θ0/2)|f_min|, 1 + (1 − cos(θ0/2))|f_min|).
    """
    r = run_case("chelnokov", Case("angles", 90.0), CFG)
    th0 = math.radians(90.0)
    mu0 = Q.from_axis_angle(np.array(CFG.error_axis_rigid), th0)
    k, l = matched_gains("chelnokov", CFG.omega_n, CFG.zeta).values()
    th = Q.angle(error_response(mu0, np.zeros(4), k, l, r.t).mu)
    assert np.abs(r.theta - th).max() < 1e-8
    above = np.nonzero(th > 0.02 * th[0])[0]
    assert abs(r.metrics.settling_s - r.t[above[-1] + 1]) <= CFG.dt + 1e-12
    z = CFG.zeta
    f = math.exp(-math.pi * z / math.sqrt(1 - z * z))
    th_os = 2 * math.atan2(math.sin(th0 / 2) * f, 1 + (1 - math.cos(th0 / 2)) * f)
    assert r.metrics.overshoot_pct == pytest.approx(100 * th_os / th0, abs=0.05)


def test_path_length_exposes_unwinding():
    """90° error with the program quaternion's other sign: the law without the sign rule turns
    the long way (path ≈ 270°), the shortest-path laws and Chelnokov's sign rule do not (< 130°).
    """
    case = Case("angles", 90.0, quat_sign=-1)
    laws = ("chelnokov", "quaternion-feedback", "quaternion-pd-nosign")
    runs = _runs(case, laws=laws)
    assert runs["quaternion-pd-nosign"].metrics.path_deg > 260.0
    for law in laws[:2]:
        assert runs[law].metrics.path_deg < 130.0, law
    # and the +λ° cover gives the nosign law the short way
    assert run_case("quaternion-pd-nosign", Case("angles", 90.0), CFG).metrics.path_deg < 130.0


def test_peak_matching_equalizes_peak_eps():
    """Bisection on ω_n (ζ fixed) makes the geometric law's peak |ε| on the reference
    maneuver equal Chelnokov's (to 1e-4 relative); the bandwidth-matched gains differ.
    18 halvings of [ω_n/16, 16 ω_n] (in log ω_n) leave ~2e-5.
    """
    cfg = HarnessConfig(duration=4.0, dt=0.01)
    target = run_case("chelnokov", PEAK_REFERENCE, cfg).metrics.peak_eps
    base = run_case("geometric-so3", PEAK_REFERENCE, cfg).metrics.peak_eps
    wn = peak_matched_omega_n("geometric-so3", cfg, target=target, iters=18)
    got = run_case("geometric-so3", PEAK_REFERENCE, cfg, omega_n=wn).metrics.peak_eps
    assert abs(got / target - 1.0) < 1e-4
    assert abs(base / target - 1.0) > 0.1 and wn > cfg.omega_n


def test_matched_gains_are_the_small_signal_formulas():
    """Chelnokov k = 4ζω_n, l = 2ω_n²; K = 2ω_n², C = 2ζω_n; k_R = K_p = ω_n², 2ζω_n."""
    wn, z = 3.0, 0.7
    assert matched_gains("chelnokov", wn, z) == pytest.approx({"k": 8.4, "l": 18.0})
    assert matched_gains("quaternion-feedback", wn, z) == pytest.approx({"K": 18.0, "C": 4.2})
    assert matched_gains("geometric-so3", wn, z) == pytest.approx({"k_R": 9.0, "k_Omega": 4.2})
    assert matched_gains("log-pd", wn, z) == pytest.approx({"K_p": 9.0, "K_d": 4.2})
    with pytest.raises(ConfigError, match=r"unknown law 'pid'.*chelnokov"):
        matched_gains("pid", wn, z)


def test_report_is_regenerated_between_markers(tmp_path):
    """A tiny benchmark renders tables for every law, and update_markdown replaces only the
    generated section, keeping the hand-written text around it.
    """
    cases = [Case("angles", 170.0), Case("angles", 170.0, program="varying")]
    res = benchmark(cases, tuple(LAWS), HarnessConfig(duration=4.0, dt=0.02), peak_matching=False)
    assert len(res.runs) == 2 * len(LAWS)
    text = render_markdown(res)
    for law in MAIN_LAWS:
        assert res.invariance(law, cases[0]) >= 0.0
    assert "Invariance residual" in text and "170°" in text
    md = tmp_path / "comparison.md"
    md.write_text("# Title\n\nhand-written intro\n\n" + text + "\nhand-written conclusion\n")
    update_markdown(md, text.replace("170°", "170 deg"))
    new = md.read_text()
    assert new.startswith("# Title\n\nhand-written intro\n\n")
    assert new.rstrip().endswith("hand-written conclusion")
    assert "170 deg" in new and new.count("BEGIN GENERATED") == 1


def test_main_rejects_bad_options(capsys):
    """Bad options give exit code 2 and a message naming the value."""
    assert main(["--laws", "chelnokov,pid", "--no-write"]) == 2
    assert "pid" in capsys.readouterr().err
    assert main(["--laws", "log-pd", "--no-write"]) == 2
    with pytest.raises(SystemExit) as e:
        main(["--omega-n", "-1", "--no-write"])
    assert e.value.code == 2
    assert "-1" in capsys.readouterr().err


def _one_case(monkeypatch):
    """The quick case set reduced to one short case (the output paths are what is tested)."""
    import manipquat.cli.compare as cmp

    monkeypatch.setattr(cmp, "CASES_QUICK", (cmp.Case("angles", 90.0),))
    return cmp


def test_compare_writes_where_told_and_never_into_the_checkout(tmp_path, monkeypatch, capsys):
    """`manipquat compare` prints its tables and writes its report to a fresh folder (printed) or
    to --out; the current folder and the tracked docs/comparison.md stay untouched; a bad --out
    fails before any run."""
    cmp = _one_case(monkeypatch)
    docs = Path(__file__).resolve().parents[1] / "docs" / "comparison.md"
    before = docs.read_bytes()
    work, fresh_root = tmp_path / "cwd", tmp_path / "tmp"
    work.mkdir()
    fresh_root.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(fresh_root))
    args = ["--quick", "--laws", "chelnokov", "--no-plots", "--jobs", "1"]
    assert cmp.main(args) == 0
    out = capsys.readouterr().out
    assert "BEGIN GENERATED" in out  # the tables are printed
    assert list(work.iterdir()) == []  # nothing in the current folder
    (fresh,) = fresh_root.iterdir()
    assert fresh.name.startswith("manipquat-compare-")
    assert (fresh / "comparison.md").read_text(encoding="utf-8").count("BEGIN GENERATED") == 1
    assert f"wrote {fresh / 'comparison.md'}" in out
    assert cmp.main([*args, "--out", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "comparison.md").is_file()
    assert docs.read_bytes() == before

    def no_run(*a, **k):
        raise AssertionError("the benchmark ran before the output was checked")

    monkeypatch.setattr(cmp, "benchmark", no_run)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert cmp.main([*args, "--out", str(blocker / "sub")]) == 2
    assert cmp.main([*args, "--markdown", str(tmp_path / "nodir" / "r.md")]) == 2
    assert "error" in capsys.readouterr().err
