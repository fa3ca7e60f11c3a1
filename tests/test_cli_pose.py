"""The pose and dynamics options of the command line keep their promises.

``manipquat demo --task pose`` honours the options that mean something for a pose run (it runs
the sampled loop at 1/dt by default, the continuous one with --mode continuous) and refuses the
others in one line (exit 2); ``manipquat compare --task pose`` takes --dynamics
and follows the command line's output rules; the orientation demo says when a run has not
settled. References: the options themselves (gains, initial errors, the plant named in the
saved run), the run's own pose (for the plot's closed form), the files on disk.
"""

from __future__ import annotations

import json
import math
import tempfile
from dataclasses import replace

import numpy as np
import pytest

from manipquat import quaternion as quat
from manipquat.cli import app, compare, compare_pose, pose_demo
from manipquat.sim.pose import PoseSimResult

QUICK = ["--no-browser", "--duration", "0.2", "--dt", "0.004"]


def _pose_demo(tmp_path, *extra):
    npz = tmp_path / "run.npz"
    code = app.main(["demo", "--task", "pose", *QUICK, "--out", str(npz), *extra])
    return code, npz


# ---------------------------------------------------------------------------
# demo --task pose
# ---------------------------------------------------------------------------


def test_pose_demo_honours_gains_errors_and_program(tmp_path, capsys):
    """--k/--l are the rotation gains, --k-pos/--l-pos the translation gains; --error-deg,
    --error-mm and --program hold reach the run (the saved run says so, and it starts with
    those errors)."""
    code, npz = _pose_demo(tmp_path, "--k", "2", "--l", "3", "--k-pos", "5", "--l-pos", "6",
                           "--error-deg", "10", "--error-mm", "30", "--program", "hold",
                           "--mode", "continuous")  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert "k_rot = 2, l_rot = 3, k_pos = 5, l_pos = 6" in out
    run = PoseSimResult.load(npz)
    np.testing.assert_allclose(run.meta["c"][:4], [2.0, 3.0, 5.0, 6.0])
    assert math.degrees(quat.angle(quat.mul(run.lam[0], quat.conj(run.lam_prog[0])))) == (
        pytest.approx(10.0, abs=1e-9)
    )
    assert np.linalg.norm(run.position_error[0]) == pytest.approx(0.030, abs=1e-12)
    np.testing.assert_allclose(run.pos_prog, np.repeat(run.pos_prog[:1], len(run.t), 0))  # hold
    # the default run has other gains and starts 20° and 80 mm off
    code, npz = _pose_demo(tmp_path, "--force")
    d = PoseSimResult.load(npz)
    np.testing.assert_allclose(d.meta["c"][:4], pose_demo.DEFAULT_GAINS)
    assert np.linalg.norm(d.position_error[0]) == pytest.approx(0.080, abs=1e-12)


@pytest.mark.parametrize("dynamics, plant", [("pinocchio", "ur5 (dynamics)"),
                                             ("mujoco", "ur5 (MuJoCo)")])  # fmt: skip
def test_pose_demo_honours_dynamics(tmp_path, capsys, dynamics, plant):
    """--dynamics drives the arm through the computed torque: the saved run names the plant
    (the kinematic run names plain "ur5"), and the error still follows its closed form."""
    if dynamics == "mujoco":
        pytest.importorskip("mujoco")
    code, npz = _pose_demo(tmp_path, "--dynamics", dynamics, "--mode", "continuous")
    out = capsys.readouterr().out
    assert code == 0
    run = PoseSimResult.load(npz)
    assert run.meta["plant"] == plant and run.meta["dynamics"] == dynamics
    assert "computed torque" in out.splitlines()[0]
    assert run.deviation() < 1e-8
    code, npz = _pose_demo(tmp_path, "--force")
    assert PoseSimResult.load(npz).meta["plant"] == "ur5"


def test_pose_demo_runs_the_sampled_loop_by_default(tmp_path, capsys):
    """Without --mode the demo runs the controller every --dt with its command held: the saved
    run says so, the first line says "sampled at 250 Hz", and its deviation from the closed form
    is first order in dt (halving dt halves it, within 2 ± 0.3); --mode continuous follows the
    closed form to 1e-9 and says "continuous loop"."""
    dev = []
    for dt in ("0.004", "0.002"):
        code = app.main(["demo", "--task", "pose", "--no-browser", "--duration", "0.2", "--dt",
                         dt, "--out", str(tmp_path / "run.npz"), "--force"])  # fmt: skip
        first = capsys.readouterr().out.splitlines()[0]
        assert code == 0
        run = PoseSimResult.load(tmp_path / "run.npz")
        assert run.meta["mode"] == "sampled" and run.meta["control_dt"] == pytest.approx(float(dt))
        assert f"sampled at {1.0 / float(dt):g} Hz, command held" in first
        dev.append(run.deviation())
    assert dev[0] / dev[1] == pytest.approx(2.0, abs=0.3)
    code, npz = _pose_demo(tmp_path, "--mode", "continuous", "--force")
    assert code == 0 and "continuous loop" in capsys.readouterr().out.splitlines()[0]
    cont = PoseSimResult.load(npz)
    assert cont.meta["mode"] == "continuous" and cont.deviation() < 1e-9 < dev[0]


@pytest.mark.parametrize(
    "args, words",
    [
        (["--program", "spin"], "choose turn or hold"),
    ],
)
def test_pose_demo_refuses_options_without_a_pose_meaning(tmp_path, capsys, args, words):
    """One line on stderr, exit 2, and no file written."""
    code, npz = _pose_demo(tmp_path, *args)
    err = capsys.readouterr().err
    assert code == 2
    assert words in err and len(err.strip().splitlines()) == 1
    assert not npz.exists()


def test_translation_gains_are_refused_by_the_orientation_demo(tmp_path, capsys):
    code = app.main(["demo", *QUICK, "--k-pos", "3", "--out", str(tmp_path / "r.npz")])
    err = capsys.readouterr().err
    assert code == 2 and "--task pose" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_pose_plot_draws_the_run_against_its_closed_form(tmp_path):
    """The plot's curves are the run's error angle and |Δr|, and their closed form; that
    closed form, taken from the recorded error itself instead, gives back the run's pose."""
    pytest.importorskip("matplotlib")
    run, _, _ = pose_demo.run_pose_demo(
        "ur5", frame="inertial", duration=0.4, dt=4e-3, mode="continuous"
    )
    ang = quat.angle(quat.mul(run.lam, quat.conj(run.lam_prog)))
    dr = np.linalg.norm(run.position_error, axis=1)
    same = replace(run, predicted=run.pose_error)
    a_back, d_back = pose_demo.closed_form_errors(same)
    np.testing.assert_allclose(a_back, ang, atol=1e-12)
    np.testing.assert_allclose(d_back, dr, atol=1e-12)
    a_cf, d_cf = pose_demo.closed_form_errors(run)
    np.testing.assert_allclose(a_cf, ang, atol=1e-9)
    np.testing.assert_allclose(d_cf, dr, atol=1e-9)

    png = tmp_path / "pose.png"
    code = app.main(["demo", "--task", "pose", *QUICK, "--plot", str(png)])
    assert code == 0
    assert png.read_bytes().startswith(b"\x89PNG")
    from manipquat.cli._files import is_ours

    assert is_ours(png)


# ---------------------------------------------------------------------------
# compare --task pose
# ---------------------------------------------------------------------------


def _fake_comparison(cfg):
    """A comparison with made-up figures (the output rules are under test, not the cases)."""
    res = compare_pose.PoseComparison(cfg)
    for law in compare_pose.LAWS:
        res.invariance[law] = res.transient[law] = 1.0
        res.arm[law] = dict.fromkeys(("peak_ddq", "peak_eps", "peak_a", "final_pos_mm"), 1.0)
        res.large[law] = dict.fromkeys(("settle_angle_s", "settle_pos_s", "path_off_line_m",
                                        "peak_pos_m", "peak_eps", "peak_a"), 1.0)  # fmt: skip
        res.noise[law] = dict.fromkeys(("rms_pos_mm", "rms_angle_deg", "rms_a"), 1.0)
    return res


@pytest.fixture
def fake_runs(monkeypatch):
    """Replace the cases by :func:`_fake_comparison`; records the configs it was run with."""
    seen = []

    def fake(cfg, progress=None):
        seen.append(cfg)
        return _fake_comparison(cfg)

    monkeypatch.setattr(compare_pose, "run_comparison", fake)
    return seen


def _compare(*args):
    return app.main(["compare", "--task", "pose", *args])


def test_compare_pose_takes_dynamics_into_the_arm_case(monkeypatch, fake_runs, tmp_path):
    """--dynamics mujoco is accepted and reaches the config; the arm case hands it to
    simulate as its plant (recorded by a wrapper of the real simulate)."""
    assert _compare("--dynamics", "mujoco", "--no-write") == 0
    assert fake_runs[-1].dynamics == "mujoco"

    import importlib

    sim = importlib.import_module("manipquat.sim.simulate")

    plants = []
    real = sim.simulate

    def spy(*a, **kw):
        plants.append(kw.get("plant"))
        return real(*a, **kw)

    monkeypatch.setattr(sim, "simulate", spy)
    cfg = compare_pose.PoseCompareConfig(quick=True, dt=1e-2, dynamics="pinocchio")
    arm = compare_pose.case_arm(cfg)
    assert plants == ["pinocchio"] * len(compare_pose.LAWS)
    assert all(math.isfinite(v) for fig in arm.values() for v in fig.values())


def test_compare_pose_writes_into_the_out_folder(fake_runs, tmp_path, capsys):
    """--out names a folder: an existing one gets the report, "x/" becomes the folder x; a
    second run replaces its own report and JSON."""
    assert _compare("--out", str(tmp_path), "--json", str(tmp_path / "f.json")) == 0
    report = tmp_path / compare_pose.REPORT_NAME
    assert "# Full pose" in report.read_text(encoding="utf-8")
    data = json.loads((tmp_path / "f.json").read_text(encoding="utf-8"))
    assert data["invariance"]["biquaternion"] == 1.0
    assert _compare("--out", str(tmp_path), "--json", str(tmp_path / "f.json")) == 0  # ours
    new = tmp_path / "x"
    assert _compare("--out", f"{new}/") == 0
    assert new.is_dir() and (new / compare_pose.REPORT_NAME).is_file()
    assert f"wrote the report: {new / compare_pose.REPORT_NAME}" in capsys.readouterr().out


@pytest.mark.parametrize("what", ["out-is-a-file", "foreign-report", "foreign-json"])
def test_compare_pose_checks_outputs_before_the_work(fake_runs, tmp_path, capsys, what):
    """A file as --out, or a file manipquat did not write: one line, exit 2, no run, the
    user's file untouched; --force replaces a foreign file."""
    mine = tmp_path / ("x" if what == "out-is-a-file" else
                       compare_pose.REPORT_NAME if what == "foreign-report" else "f.json")  # fmt: skip
    mine.write_text("my notes\n", encoding="utf-8")
    args = ["--json", str(mine)] if what == "foreign-json" else []
    args += ["--out", str(mine if what == "out-is-a-file" else tmp_path)]
    assert _compare(*args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "manipquat compare: error:" in err
    assert fake_runs == []
    assert mine.read_text(encoding="utf-8") == "my notes\n"
    if what != "out-is-a-file":
        assert _compare(*args, "--force") == 0
        assert mine.read_text(encoding="utf-8") != "my notes\n"


def test_compare_pose_default_is_a_fresh_folder(fake_runs, tmp_path, monkeypatch, capsys):
    """Without --out: a fresh folder (printed); --no-write writes nothing; a failing run
    leaves no empty folder behind."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    assert _compare() == 0
    (made,) = tmp_path.iterdir()
    assert made.name.startswith("manipquat-compare-pose-")
    assert str(made / compare_pose.REPORT_NAME) in capsys.readouterr().out
    assert _compare("--no-write") == 0
    assert list(tmp_path.iterdir()) == [made]

    def broken(cfg, progress=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(compare_pose, "run_comparison", broken)
    assert _compare() == 130
    assert list(tmp_path.iterdir()) == [made]


def test_compare_help_promises_what_the_pose_task_accepts(fake_runs, capsys):
    """Every option of the top-level compare --help that the pose task shares is accepted."""
    with pytest.raises(SystemExit):
        compare.main(["--help"])
    top = capsys.readouterr().out
    assert "--no-write" in top and "--dynamics" in top
    assert _compare("--no-write", "--dynamics", "pinocchio") == 0


# ---------------------------------------------------------------------------
# the orientation demo's settling time
# ---------------------------------------------------------------------------


def test_orientation_demo_says_when_it_has_not_settled(capsys):
    """A 2 s wrist run that is still 5° off says "not settled within 2 s", not "2.000"; a
    run long enough to settle prints a time inside the run."""
    from manipquat.cli import demos

    run, s, _ = demos.run_demo("wrist", duration=2.0)
    assert s.final_error_deg > 0.02 * 35.0  # outside the 2 % band at the end
    text = demos.format_summary("wrist", run, s)
    assert text.count("not settled within 2 s") == 2 and "2.000" not in text
    run, s, _ = demos.run_demo("wrist", duration=8.0)
    assert 0.0 < s.settling_measured < 8.0
    assert f"{s.settling_measured:.3f}" in demos.format_summary("wrist", run, s)
