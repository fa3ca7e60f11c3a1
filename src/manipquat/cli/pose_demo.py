"""The full-pose demo behind ``manipquat demo --task pose``: UR5 or Panda following a pose program.

The program starts off the tool's pose by an orientation error (``error_deg`` about a tilted
axis) and a position error (``error_mm``), holds for 1 s, then moves the origin 0.2 m along a
straight line while turning 60° about a tilted axis (:class:`~manipquat.programs.PoseLine`,
quintic, 3 s), or holds the start pose (``program="hold"``).
:class:`~manipquat.control.PoseController` with split gains drives the tool through
:meth:`Manipulator.pose_joint_accelerations` (:func:`manipquat.simulate`, the arm kinematic or
driven by the computed torque through Pinocchio or MuJoCo): by default in the sampled loop at
1/dt (1 kHz), the command held between samples, as ``manipquat demo`` runs orientation;
``mode="continuous"`` (``--mode continuous``) runs the law inside every RK4 stage, the loop the
paper analyses. The summary compares the run with the closed form of its error (the sampled
loop leaves it by O(dt)). The replay (meshcat, live or standalone
HTML) shows the actual and the program frames at their own positions and the paths of both
origins; the plot (:func:`plot_pose`) the error angle and |Δr| against their closed form.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import quaternion as quat
from ..exceptions import ConfigError

__all__ = [
    "DYNAMICS",
    "POSE_PROGRAMS",
    "POSE_ROBOTS",
    "PoseDemoSummary",
    "build_pose_scenario",
    "check_options",
    "closed_form_errors",
    "format_pose_summary",
    "plot_pose",
    "run_pose_demo",
    "write_outputs",
]

#: robots of the pose demo (a full pose needs at least 6 joints) and their start configuration
POSE_ROBOTS: dict[str, list[float]] = {
    "ur5": [0.0, -1.2, 1.5, -1.6, -1.4, 0.3],
    "panda": [0.0, -0.5, 0.0, -2.2, 0.0, 1.8, 0.8],
}

#: default split gains: rotation ω_n = 2 rad/s, ζ = 0.71; translation ω_n = 3 rad/s, ζ = 0.83
DEFAULT_GAINS = (8.0, 8.0, 10.0, 18.0)


#: the pose programs of the demo: ``--program`` name -> what it does
POSE_PROGRAMS: dict[str, str] = {
    "turn": "hold 1 s, then turn 60° about a tilted axis while the origin moves 0.2 m on a "
    "line (quintic, 3 s)",
    "hold": "hold the start pose (pure stabilization)",
}

#: how the arm moves: ``--dynamics`` name -> the plant of :func:`manipquat.simulate`
DYNAMICS = ("kinematic", "pinocchio", "mujoco")


def build_pose_scenario(
    robot: str = "ur5",
    *,
    frame: str = "body",
    gains: tuple[float, float, float, float] | None = None,
    error_deg: float = 20.0,
    error_mm: float = 80.0,
    program: str = "turn",
) -> tuple[Any, Any, np.ndarray]:
    """(manipulator, PoseController, q0) of the pose demo (module docs).

    ``gains`` = (k_rot, l_rot, k_pos, l_pos), default :data:`DEFAULT_GAINS`; ``program`` a
    key of :data:`POSE_PROGRAMS`.
    """
    from ..control.pose import PoseController
    from ..programs.pose import PoseHold, PoseLine
    from ..robot.manipulator import Manipulator

    if robot not in POSE_ROBOTS:
        raise ConfigError(
            f"the pose task needs an arm with at least 6 joints: choose --robot "
            f"{' or '.join(POSE_ROBOTS)}, got {robot!r}"
        )
    if frame not in ("body", "inertial"):
        raise ConfigError(f"unknown frame {frame!r}; choose one of: body, inertial")
    if program not in POSE_PROGRAMS:
        raise ConfigError(
            f"unknown pose program {program!r}; choose one of: {', '.join(POSE_PROGRAMS)}"
        )
    m = Manipulator.from_example_robot_data(robot)
    q0 = np.array(POSE_ROBOTS[robot], dtype=float)
    s = m.end_link(q0, np.zeros(m.nq))
    lam0 = quat.mul(quat.from_axis_angle([0.6, -0.3, 0.5], math.radians(error_deg)), s.lam)
    pos0 = np.asarray(s.pos) + (error_mm * 1e-3) * np.array([0.6, -0.48, 0.64])
    prog: Any
    if program == "hold":
        prog = PoseHold(lam0, pos0)
    else:
        lam1 = quat.mul(quat.from_axis_angle([0.3, 0.5, 1.0], math.radians(60.0)), lam0)
        prog = PoseLine(lam0, pos0, lam1, pos0 + np.array([-0.12, 0.15, 0.06]), 3.0, t0=1.0)
    k_rot, l_rot, k_pos, l_pos = DEFAULT_GAINS if gains is None else gains
    ctrl = PoseController(prog, k_rot, l_rot, k_pos, l_pos, frame=frame)  # type: ignore[arg-type]
    return m, ctrl, q0


@dataclass(frozen=True)
class PoseDemoSummary:
    """The figures ``manipquat demo --task pose`` prints."""

    max_deviation: float
    initial_position_error: float
    final_position_error: float
    peak_position_error: float
    initial_angle_deg: float
    final_angle_deg: float
    peak_ddq: float
    peak_eps: float
    peak_accel: float
    min_singularity: float


def summarize_pose(run: Any) -> PoseDemoSummary:
    """The summary of a pose run (position errors [m], angles [deg], peaks)."""
    dr = np.linalg.norm(run.position_error, axis=1)
    ang = np.rad2deg(quat.angle(run.mu))
    sing = run.pose_singularity[np.isfinite(run.pose_singularity)]
    return PoseDemoSummary(
        max_deviation=run.deviation(),
        initial_position_error=float(dr[0]),
        final_position_error=float(dr[-1]),
        peak_position_error=float(dr.max()),
        initial_angle_deg=float(ang[0]),
        final_angle_deg=float(ang[-1]),
        peak_ddq=float(np.max(np.abs(run.ddq))),
        peak_eps=float(np.max(np.linalg.norm(run.eps, axis=1))),
        peak_accel=float(np.max(np.linalg.norm(run.accel, axis=1))),
        min_singularity=float(sing.min()) if sing.size else math.nan,
    )


def run_pose_demo(
    robot: str = "ur5",
    *,
    frame: str = "body",
    duration: float = 6.0,
    dt: float = 1e-3,
    progress: Callable[[float], None] | None = None,
    error_deg: float = 20.0,
    error_mm: float = 80.0,
    gains: tuple[float, float, float, float] | None = None,
    program: str = "turn",
    dynamics: str = "kinematic",
    mode: str = "sampled",
    control_dt: float | None = None,
) -> tuple[Any, PoseDemoSummary, Any]:
    """Run the pose demo; returns (run, summary, manipulator).

    ``dynamics`` (one of :data:`DYNAMICS`) is :func:`manipquat.simulate`'s ``plant``: the
    commanded q̈ realized exactly, or the computed torque into Pinocchio's dynamics or MuJoCo.
    ``mode``: ``"sampled"`` (the controller every ``control_dt``, default ``dt``, its command
    held) or ``"continuous"`` (the law inside every RK4 stage of step ``dt``).
    """
    from ..sim.simulate import simulate

    if dynamics not in DYNAMICS:
        raise ConfigError(f"unknown dynamics {dynamics!r}; choose one of: {', '.join(DYNAMICS)}")
    if mode not in ("sampled", "continuous"):
        raise ConfigError(f"unknown mode {mode!r}; choose one of: sampled, continuous")
    m, ctrl, q0 = build_pose_scenario(robot, frame=frame, gains=gains, error_deg=error_deg,
                                      error_mm=error_mm, program=program)  # fmt: skip
    run = simulate(m, ctrl, q0, None, duration=duration, dt=dt, progress=progress,
                   plant=None if dynamics == "kinematic" else dynamics,
                   mode=mode, control_dt=control_dt)  # type: ignore[arg-type]  # fmt: skip
    meta = dict(run.meta)
    meta.update(robot=robot, program=f"pose {program}", error_deg=float(error_deg),
                error_mm=float(error_mm), dynamics=dynamics)  # fmt: skip
    run = replace(run, meta=meta)
    return run, summarize_pose(run), m


def format_pose_summary(robot: str, run: Any, s: PoseDemoSummary) -> str:
    """The table printed by ``manipquat demo --task pose``."""
    m = run.meta
    c = m.get("c", [math.nan] * 4)
    w = 60
    moves = {"pinocchio": "computed torque into Pinocchio's dynamics",
             "mujoco": "computed torque into MuJoCo"}.get(m.get("dynamics", ""), "q̈ realized "
                                                          "exactly")  # fmt: skip
    if m.get("mode") == "sampled":
        loop = f"sampled at {1.0 / float(m.get('control_dt') or m['dt']):g} Hz, command held"
        dev = "max |M − closed form| (rad and m; hold: O(control period))"
    else:
        loop, dev = "continuous loop", "max |M − closed form| (8 components, rad and m)"
    rows = [
        f"manipquat demo --task pose: {robot} ({moves}), "
        f"{m.get('program', 'pose turn')}, {m['frame']} law, split gains k_rot = {c[0]:g}, "
        f"l_rot = {c[1]:g}, k_pos = {c[2]:g}, l_pos = {c[3]:g}, "
        f"{run.t[-1] - run.t[0]:.1f} s at dt = {m['dt'] * 1e3:g} ms, {loop}",
        "",
        f"  {'quantity':<{w}}{'value':>14}",
        f"  {'-' * (w + 14)}",
        f"  {dev:<{w}}{s.max_deviation:>14.2e}",
        f"  {'position error |r − r°| at t = 0 [mm]':<{w}}{1e3 * s.initial_position_error:>14.2f}",
        f"  {'position error, largest [mm]':<{w}}{1e3 * s.peak_position_error:>14.2f}",
        f"  {'position error at the end [mm]':<{w}}{1e3 * s.final_position_error:>14.2e}",
        f"  {'orientation error at the start [deg]':<{w}}{s.initial_angle_deg:>14.2f}",
        f"  {'orientation error at the end [deg]':<{w}}{s.final_angle_deg:>14.2e}",
        f"  {'peak |q̈| [rad/s²]':<{w}}{s.peak_ddq:>14.3f}",
        f"  {'peak |ε| [rad/s²]':<{w}}{s.peak_eps:>14.3f}",
        f"  {'peak |a| [m/s²]':<{w}}{s.peak_accel:>14.3f}",
    ]  # fmt: skip
    if math.isfinite(s.min_singularity):
        rows.append(f"  {'min σ_min of the 6 x n Jacobian':<{w}}{s.min_singularity:>14.3f}")
    return "\n".join(rows)


def closed_form_errors(run: Any) -> tuple[np.ndarray, np.ndarray]:
    """The error angle [rad] and |Δr| [m] of the closed form of a pose run, (N,) each.

    The recorded closed form of the law's error (M = T∘Λ⁺∘Λ̄° for the body law, M* = Λ̄°∘T∘Λ⁺
    for the inertial law) gives the tool pose it predicts, Λ⁺ = unit(M)∘Λ° or Λ°∘unit(M*)
    (the dual tensor T is a dual number and drops out), and so its angle from the program
    orientation and its distance from the program origin.
    """
    from .. import dualquat as dq8

    prog = dq8._from_pose(np.asarray(run.lam_prog), np.asarray(run.pos_prog))
    unit = dq8._decompose(np.asarray(run.predicted))[1]
    pose = dq8._mul8(unit, prog) if run.meta["frame"] == "body" else dq8._mul8(prog, unit)
    lam, pos = dq8.to_pose(pose)
    ang = quat.angle(quat._mul(lam, quat._conj(np.asarray(run.lam_prog))))
    return np.asarray(ang), np.linalg.norm(pos - np.asarray(run.pos_prog), axis=1)


def plot_pose(run: Any, path: Path, *, size: tuple[int, int] = (1000, 800)) -> Path:
    """Write the pose plot of ``run`` (PNG of ``size`` pixels); returns the path.

    Two panels against time, log scale: the error angle [deg] and the position error |Δr|
    [mm] of the run (solid) and of the closed form (dashed, :func:`closed_form_errors`).
    """
    from ..viz.plots import _mpl

    plt = _mpl()
    t = np.asarray(run.t) - float(run.t[0])
    ang = np.rad2deg(
        quat.angle(quat._mul(np.asarray(run.lam), quat._conj(np.asarray(run.lam_prog))))
    )
    dr = 1e3 * np.linalg.norm(np.asarray(run.position_error), axis=1)
    ang_cf, dr_cf = closed_form_errors(run)
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(size[0] / 100, size[1] / 100))
    for ax, meas, cf, name, label in (
        (a1, ang, np.rad2deg(ang_cf), "angle", "orientation error θ [deg]"),
        (a2, dr, 1e3 * dr_cf, "position", "position error |r − r°| [mm]"),
    ):
        floor = max(float(np.max(meas)) * 1e-10, 1e-12)  # log scale: exact zeros at the floor
        ax.set_gid(name)
        ax.semilogy(t, np.maximum(meas, floor), color="C0", lw=2.0, label="measured",
                    gid=f"{name}_measured")  # fmt: skip
        ax.semilogy(t, np.maximum(cf, floor), color="k", ls="--", lw=1.0, label="closed form",
                    gid=f"{name}_closed_form")  # fmt: skip
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3, which="both")
    a2.set_xlabel("t [s]")
    a1.set_title(f"manipquat demo --task pose: {run.meta.get('robot', '')}, "
                 f"{run.meta['frame']} law", fontsize=10)  # fmt: skip
    try:
        fig.savefig(path, dpi=100, format="png", metadata={"Software": "manipquat"})
    except OSError as exc:
        raise ConfigError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return Path(path)


def write_outputs(run: Any, plant: Any, outputs: dict[str, Path | None]) -> list[tuple[str, Path]]:
    """Write the run (.npz), its HTML replay and its plot where ``outputs`` says."""
    written: list[tuple[str, Path]] = []
    npz = outputs.get("npz")
    if npz is not None:
        written.append(("run", run.save(npz)))
    html = outputs.get("html")
    if html is not None:
        from .. import viz

        written.append(("HTML replay", viz.export_html(run, plant, html)))
    png = outputs.get("plot")
    if png is not None:
        written.append(("plot", plot_pose(run, png)))
    return written


def check_options(a: Any) -> dict[str, Any]:
    """The pose run's settings from the demo's options; ConfigError for one it does not have.

    ``--k``/``--l`` are the rotation gains k_rot, l_rot, ``--k-pos``/``--l-pos`` the
    translation gains; ``--mode`` is sampled (the default: the controller every ``--dt``, its
    command held) or continuous; ``--program spin`` has no pose meaning.
    """
    mode = a.mode or "sampled"
    if mode not in ("sampled", "continuous"):
        raise ConfigError(f"--mode {mode}: choose sampled or continuous")
    program = a.program or "turn"
    if program not in POSE_PROGRAMS:
        raise ConfigError(
            f"--program {program}: the pose task has no such program; choose "
            f"{' or '.join(POSE_PROGRAMS)} (turn: a 60° turn while the origin moves 0.2 m)"
        )
    d = DEFAULT_GAINS
    gains = tuple(
        d[i] if g is None else float(g) for i, g in enumerate((a.k, a.l, a.k_pos, a.l_pos))
    )
    return {
        "frame": a.frame,
        "gains": gains,
        "error_deg": 20.0 if a.error_deg is None else float(a.error_deg),
        "error_mm": 80.0 if a.error_mm is None else float(a.error_mm),
        "program": program,
        "dynamics": a.dynamics,
        "mode": mode,
    }


def command(
    a: Any,
    *,
    output: Callable[..., Path | None],
    progress: Callable[[str], Callable[[float], None]],
    live: Callable[[Any, Any], None],
    folder_prefix: str,
    check_steps: Callable[[float, float], None] | None = None,
) -> int:
    """``manipquat demo --task pose``: run, print the summary, write and show the replay.

    ``output``, ``progress``, ``live``, ``folder_prefix`` and ``check_steps`` are the command
    line's own (:mod:`manipquat.cli.app`): the output check, the progress bar, the live
    viewer, the prefix of the fresh folder used when no output is given and no display is
    available, and the check of the run's length.
    """
    import importlib.util

    from .. import viz
    from ._files import fresh_folder, in_fresh

    robot = a.robot or "ur5"
    opts = check_options(a)
    duration = float(a.duration)
    if check_steps is not None:
        check_steps(duration, a.dt)
    outputs = {
        "npz": output(a.out, "--out", a.force),
        "html": output(a.html, "--html", a.force),
        "plot": output(a.plot, "--plot", a.force),
    }
    if outputs["plot"] is not None and importlib.util.find_spec("matplotlib") is None:
        raise ConfigError("--plot needs matplotlib: pip install 'manipquat[plot]'")
    want_live = not a.no_browser and viz.display_available()
    base = None
    if not want_live and all(p is None for p in outputs.values()):
        base = fresh_folder(folder_prefix)
        stem = f"{robot}-pose-{opts['program']}-{a.frame}"
        outputs["html"] = base / f"{stem}.html"
        if importlib.util.find_spec("matplotlib") is not None:
            outputs["plot"] = base / f"{stem}.png"

    def work() -> int:
        run, summary, plant = run_pose_demo(
            robot, duration=duration, dt=a.dt,
            progress=progress(f"simulating {robot} (full pose) {duration:g} s"), **opts,
        )  # fmt: skip
        print(format_pose_summary(robot, run, summary))
        print()
        for what, p in write_outputs(run, plant, outputs):
            print(f"wrote {what}: {p.resolve()}")
        if want_live:
            live(run, plant)
        return 0

    return in_fresh(base, work)
