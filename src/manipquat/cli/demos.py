"""Ready-made closed-loop runs: the demo scenarios behind ``manipquat demo``.

Each scenario pairs a plant (the packaged wrist, a UR5, its wrist, a Panda, or
a free rigid body) with a program motion and an initial orientation error, runs
:func:`manipquat.simulate`, and summarizes the run against the closed-form
prediction of the linear error equation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .. import quaternion as quat
from ..control.controller import OrientationController
from ..exceptions import ConfigError
from ..programs.motions import PlaneEulerTurn, ProgramMotion, precessing_spin
from ..sim.simulate import RigidBody, SimResult, simulate
from ..viz.plots import angle_settling_time

__all__ = [
    "PROGRAMS",
    "ROBOTS",
    "CheckRow",
    "DemoSummary",
    "build_scenario",
    "check_wrist",
    "engine_for",
    "format_check",
    "format_summary",
    "plant_limits",
    "run_demo",
    "summarize",
]

#: Robots the demo knows, with a one-line description.
ROBOTS: dict[str, str] = {
    "wrist": "the paper's 3-revolute wrist (x, y, z axes), packaged URDF",
    "ur5": "UR5 from example-robot-data, all 6 joints, posture held in the null space",
    "ur5-wrist": "UR5 with the first three joints locked: a real wrist, axes not x, y, z",
    "panda": "Franka Panda from example-robot-data, 7 joints (fingers locked), posture held",
    "rigid-body": "a free rigid body (the strapdown problem of section 3)",
}

#: Program motions the demo knows.
PROGRAMS: dict[str, str] = {
    "turn": "rest-to-rest 90° turn about a tilted axis (quintic profile), starting at t = 1 s",
    "spin": "a spin about a body axis that precesses about a base axis (time-varying axis)",
    "hold": "hold the start orientation (pure stabilization)",
}

# A start configuration per robot, chosen away from singularities.
_Q_START: dict[str, list[float]] = {
    "wrist": [0.2, -0.3, 0.4],
    "ur5": [0.0, -1.2, 1.5, -1.6, -1.4, 0.3],
    "ur5-wrist": [-1.6, -1.4, 0.3],
    "panda": [0.0, -0.5, 0.0, -2.2, 0.0, 1.8, 0.8],
}


def _make_plant(robot: str) -> Any:
    if robot == "rigid-body":
        return RigidBody()
    from ..robot.manipulator import Manipulator

    if robot == "wrist":
        return Manipulator.wrist()
    if robot == "ur5":
        return Manipulator.from_example_robot_data("ur5")
    if robot == "ur5-wrist":
        return Manipulator.from_example_robot_data(
            "ur5",
            controlled_joints=["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"],
            reference_q=[0.0, -1.2, 1.5, -1.6, -1.4, 0.3],
        )
    if robot == "panda":
        return Manipulator.from_example_robot_data("panda")
    raise ConfigError(f"unknown robot {robot!r}; choose one of: {', '.join(ROBOTS)}")


def build_scenario(
    robot: str = "wrist",
    program: str = "turn",
    *,
    frame: str = "body",
    k: float | None = None,
    l: float | None = None,
    error_deg: float = 35.0,
    sensor: str = "state",
    plant: Any = None,
) -> tuple[Any, OrientationController, np.ndarray, np.ndarray]:
    """(plant, controller, q0, dq0) of a demo scenario.

    ``plant`` reuses a plant already built for ``robot`` (loading a robot takes time).

    With ``sensor="gyro"`` the controller runs in ``mode="strapdown"`` (it
    integrates λ⁺ by (3.1) from the body gyro; body frame only).

    The program starts at the orientation of the robot's start configuration
    turned by ``error_deg`` about a fixed tilted axis, so the run begins with an
    orientation error of ``error_deg`` degrees.
    """
    if robot not in ROBOTS:
        raise ConfigError(f"unknown robot {robot!r}; choose one of: {', '.join(ROBOTS)}")
    if program not in PROGRAMS:
        raise ConfigError(f"unknown program {program!r}; choose one of: {', '.join(PROGRAMS)}")
    if frame not in ("body", "inertial"):
        raise ConfigError(f"unknown frame {frame!r}; choose one of: body, inertial")
    if sensor not in ("state", "gyro"):
        raise ConfigError(f"unknown sensor {sensor!r}; choose one of: state, gyro")
    if sensor == "gyro" and frame != "body":
        raise ConfigError(
            f"sensor='gyro' needs frame='body' (strapdown (3.1) integrates body rates), "
            f"got frame={frame!r}"
        )
    kk = 4.0 if k is None else k
    ll = 8.0 if l is None else l
    if plant is None:
        plant = _make_plant(robot)
    if robot == "rigid-body":
        q0 = quat.from_axis_angle([0.3, -0.2, 1.0], 0.7)
        dq0 = np.zeros(3)
        lam_start = q0
    else:
        q0 = np.array(_Q_START[robot], dtype=float)
        dq0 = np.zeros(plant.nq)
        lam_start = np.asarray(plant.end_link(q0, dq0).lam)
    offset = quat.from_axis_angle([0.6, -0.3, 0.5], math.radians(error_deg))
    lam_prog0 = quat.mul(offset, lam_start)
    prog: ProgramMotion
    if program == "turn":
        prog = PlaneEulerTurn.about_axis(
            [0.3, 0.5, 1.0], math.radians(90.0), 4.0, start=lam_prog0, t0=1.0
        )
    elif program == "spin":
        prog = precessing_spin(0.6, 0.3, 0.25, lam_const=lam_prog0)
    else:
        prog = PlaneEulerTurn(lam_prog0, lam_prog0, 1.0)
    ctrl = OrientationController(
        prog,
        kk,
        ll,
        frame=frame,  # type: ignore[arg-type]
        mode="strapdown" if sensor == "gyro" else "measured",
    )
    return plant, ctrl, q0, dq0


@dataclass(frozen=True)
class DemoSummary:
    """The figures ``manipquat demo`` prints."""

    settling_predicted: float
    """[s]; NaN when the closed form's error angle is not settled at the end of the run"""
    settling_measured: float
    """[s]; NaN when the error angle is not settled at the end of the run"""
    max_deviation: float
    peak_ddq: float
    """largest norm of q̈ over the run (the Euclidean norm over the joints) [rad/s²]"""
    peak_eps: float
    """largest norm of ε over the run [rad/s²]"""
    final_error_deg: float
    min_singularity: float


def summarize(run: SimResult) -> DemoSummary:
    """Settling time (2 % of the initial error angle) predicted vs measured, and peaks.

    A settling time is NaN when the angle is still outside the 2 % band at the end of the run
    (it has not settled within the run).

    Both peaks are the largest Euclidean norm over the run: |q̈| over the joints (for a rigid
    body its angular acceleration ω_X', whose norm is |ε|), and |ε|.
    """
    pred = run.predicted_error()
    ang_pred = quat.angle(pred)
    ang = quat.angle(run.error)
    sing = run.singularity[np.isfinite(run.singularity)]
    return DemoSummary(
        settling_predicted=_settled_within(run.t, ang_pred),
        settling_measured=_settled_within(run.t, ang),
        max_deviation=run.deviation(),
        peak_ddq=float(np.max(np.linalg.norm(run.ddq, axis=1))),
        peak_eps=float(np.max(np.linalg.norm(run.eps, axis=1))),
        final_error_deg=float(np.rad2deg(ang[-1])),
        min_singularity=float(sing.min()) if sing.size else math.nan,
    )


def _settled_within(t: Any, ang: Any, tol: float = 0.02) -> float:
    """:func:`angle_settling_time`, or NaN when the last angle is still outside the band."""
    ang = np.asarray(ang, dtype=float)
    if ang[-1] > tol * ang[0]:
        return math.nan
    return angle_settling_time(t, ang, tol)


def run_demo(
    robot: str = "wrist",
    program: str = "turn",
    *,
    frame: str = "body",
    k: float | None = None,
    l: float | None = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    progress: Callable[[float], None] | None = None,
    error_deg: float = 35.0,
    mode: str = "sampled",
    control_dt: float | None = None,
    sensor: str = "state",
    engine: str = "auto",
    plant: Any = None,
    dynamics: str | None = None,
) -> tuple[SimResult, DemoSummary, Any]:
    """Run a demo scenario; returns (run, summary, plant).

    The default is what ``manipquat demo`` runs: the sampled 1 kHz loop on the fused engine.

    ``run.meta`` also holds ``robot`` (the demo name), ``program`` and ``limits``
    (:func:`plant_limits`), so a saved run can be plotted with its limits.

    Args:
        robot: a key of :data:`ROBOTS`.
        program: a key of :data:`PROGRAMS`.
        frame: ``"body"`` (law (2.14), μ linear) or ``"inertial"`` (law (2.15), μ* linear).
        k: gain k [1/s] (default 4).
        l: gain l [1/s²] (default 8).
        duration: simulated time [s].
        dt: integration step [s].
        progress: callback receiving the fraction done in [0, 1].
        error_deg: initial orientation error [deg].
        mode: ``"sampled"`` (a real loop: the controller every ``control_dt``, its command
            held) or ``"continuous"`` (the law inside every RK4 stage: the loop the paper
            analyses, which follows the closed form to the integrator's accuracy); see
            :func:`manipquat.simulate`.
        control_dt: controller period in sampled mode [s] (default ``dt``).
        sensor: ``"state"`` or ``"gyro"``.
        engine: ``"auto"`` (:func:`engine_for`), ``"fast"`` or ``"reference"``.
        plant: a plant already built for ``robot``, to reuse.
        dynamics: how the arm moves: ``"kinematic"`` or None (q̈ realized exactly),
            ``"pinocchio"`` (the computed torque into Pinocchio's dynamics) or ``"mujoco"``
            (the torque into MuJoCo); see :func:`manipquat.simulate`'s ``plant``.
    """
    plant, ctrl, q0, dq0 = build_scenario(
        robot, program, frame=frame, k=k, l=l, error_deg=error_deg, sensor=sensor, plant=plant
    )
    torque = dynamics not in (None, "kinematic")
    if engine == "auto":
        engine = "reference" if torque else engine_for(mode, sensor, control_dt, dt)
    run = simulate(
        plant,
        ctrl,
        q0,
        dq0,
        duration=duration,
        dt=dt,
        mode=mode,  # type: ignore[arg-type]
        control_dt=control_dt,
        sensor=sensor,  # type: ignore[arg-type]
        progress=progress,
        engine=engine,  # type: ignore[arg-type]
        plant=dynamics if torque else None,
    )
    meta = dict(run.meta)
    meta.update(
        robot=robot,
        program=program,
        error_deg=float(error_deg),
        limits=plant_limits(plant),
        engine=engine,
    )
    run = replace(run, meta=meta)
    return run, summarize(run), plant


def engine_for(mode: str, sensor: str, control_dt: float | None, dt: float) -> str:
    """The engine of a run: ``"fast"`` (the fused loop) where it applies, else ``"reference"``.

    The fused engine runs the sampled loop with the state sensor at the controller rate
    (``control_dt`` = ``dt``); it gives the reference's numbers (tests, 1e-12 away from
    joint limits) many times faster.
    """
    same_rate = control_dt is None or abs(float(control_dt) - float(dt)) <= 1e-12 * float(dt)
    return "fast" if mode == "sampled" and sensor == "state" and same_rate else "reference"


def plant_limits(plant: Any) -> dict[str, list[float]]:
    """Joint limits of a plant as JSON-friendly lists (empty for a rigid body).

    Keys ``lower``, ``upper`` [rad or m], ``velocity`` [rad/s], ``accel``
    [rad/s²]; ``inf`` is written as ``None``.
    """
    if not hasattr(plant, "accel_limit"):
        return {}

    def lst(x: Any) -> list[Any]:
        return [float(a) if math.isfinite(a) else None for a in np.asarray(x, dtype=float)]

    return {
        "lower": lst(plant.lower),
        "upper": lst(plant.upper),
        "velocity": lst(plant.velocity_limit),
        "accel": lst(plant.accel_limit),
    }


@dataclass(frozen=True)
class CheckRow:
    """One line of the Pinocchio-vs-analytic-wrist comparison."""

    quantity: str
    equation: str
    max_deviation: float
    tolerance: float

    @property
    def ok(self) -> bool:
        """Whether the deviation is within the tolerance (NaN fails)."""
        return bool(self.max_deviation <= self.tolerance)


def check_wrist(samples: int = 200, seed: int = 0, tol: float = 1e-9) -> list[CheckRow]:
    """Compare Pinocchio on the packaged wrist with the analytic formulas (3.7)–(3.11).

    Random states: α, γ uniform in (−π, π), β uniform in (−1.2, 1.2) rad (away
    from the gimbal lock cos β = 0), rates and ε uniform in (−2, 2).

    Args:
        samples: number of random states.
        seed: seed of the random generator.
        tol: absolute tolerance on each max deviation.

    Returns:
        One :class:`CheckRow` per quantity (λ up to sign, ω, J, J̇q̇, q̈ from ε).
    """
    from ..paper import wrist
    from ..robot.manipulator import Manipulator

    if int(samples) < 1:
        raise ConfigError(f"samples: expected a count >= 1, got {samples}")
    rng = np.random.default_rng(seed)
    m = Manipulator.wrist()
    n = int(samples)
    q = np.column_stack(
        (rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.2, 1.2, n), rng.uniform(-np.pi, np.pi, n))
    )
    dq = rng.uniform(-2.0, 2.0, (n, 3))
    eps = rng.uniform(-2.0, 2.0, (n, 3))
    dev: dict[str, float] = {}

    def upd(key: str, a: Any, b: Any) -> None:
        d = float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
        dev[key] = max(dev.get(key, 0.0), d)

    for i in range(n):
        m.reset_sign()
        s = m.end_link(q[i], dq[i])
        lam_a = wrist.orientation(q[i])
        sign = 1.0 if float(np.dot(lam_a, s.lam)) >= 0 else -1.0
        upd("lam", s.lam, sign * lam_a)
        upd("omega_body", s.omega_body, wrist.omega_body(q[i], dq[i]))
        upd("omega_inertial", s.omega_inertial, wrist.omega_inertial(q[i], dq[i]))
        upd("jac_body", s.jac_body, wrist.jac_body(q[i]))
        upd("jac_inertial", s.jac_inertial, wrist.jac_inertial(q[i]))
        upd("drift_body", s.drift_body, wrist.drift_body(q[i], dq[i]))
        upd("drift_inertial", s.drift_inertial, wrist.drift_inertial(q[i], dq[i]))
        upd(
            "ddq_body",
            m.joint_accelerations(q[i], dq[i], eps[i], frame="body"),
            wrist.ddq_from_eps_body(q[i], dq[i], eps[i]),
        )
        upd(
            "ddq_inertial",
            m.joint_accelerations(q[i], dq[i], eps[i], frame="inertial"),
            wrist.ddq_from_eps_inertial(q[i], dq[i], eps[i]),
        )
    labels = [
        ("lam", "λ (±), end-link orientation", "(3.7)"),
        ("omega_body", "ω_X = J_X q̇", "(3.8)"),
        ("omega_inertial", "ω_ξ = J_ξ q̇", "(3.9)"),
        ("jac_body", "J_X", "(3.8)"),
        ("jac_inertial", "J_ξ", "(3.9)"),
        ("drift_body", "J̇_X q̇", "(3.8)'"),
        ("drift_inertial", "J̇_ξ q̇", "(3.9)'"),
        ("ddq_body", "q̈ from ε_X", "(3.10)"),
        ("ddq_inertial", "q̈ from ε_ξ", "(3.11)"),
    ]
    return [CheckRow(f"{name}  [{key}]", eq, dev[key], float(tol)) for key, name, eq in labels]


def format_check(rows: list[CheckRow], samples: int) -> str:
    """The table printed by ``manipquat check``."""
    out = [
        f"Pinocchio vs the analytic wrist formulas, {samples} random states",
        "",
        f"  {'quantity':<42}{'eq.':<8}{'max |Δ|':>11}{'tol':>10}  ok",
        f"  {'-' * 75}",
    ]
    for r in rows:
        out.append(
            f"  {r.quantity:<42}{r.equation:<8}{r.max_deviation:>11.2e}{r.tolerance:>10.0e}"
            f"  {'yes' if r.ok else 'NO'}"
        )
    bad = [r for r in rows if not r.ok]
    out.append("")
    out.append("all agree" if not bad else f"{len(bad)} of {len(rows)} quantities disagree")
    return "\n".join(out)


def format_summary(
    robot: str, run: SimResult, s: DemoSummary, *, title: str = "manipquat demo"
) -> str:
    """The short table printed by ``manipquat demo`` (``title`` starts its first line)."""
    m = run.meta
    rigid = robot == "rigid-body"
    # the settling rows are for the error angle (2 % of its initial value), not the
    # |μ − 1| criterion of manipquat.settling_time
    W = 64
    ts_pred = "error-angle settling time (2 %), predicted by the closed form [s]"
    ts_meas = "error-angle settling time (2 %), measured [s]"
    if m.get("mode") == "sampled":
        cdt = float(m.get("control_dt") or m["dt"])
        loop = f"sampled at {1.0 / cdt:g} Hz, command held"
        dev = "max |error − closed form of (2.2)/(2.3)| (hold: O(control period))"
    else:
        loop = "continuous loop (law inside each RK4 stage)"
        dev = "max |error − closed form of (2.2)/(2.3)|"
    ddq = (
        "peak |ω_X'|, the body's angular acceleration [rad/s²]"
        if rigid
        else "peak |q̈|, norm over the joints [rad/s²]"
    )
    settle = (_seconds(s.settling_predicted, run), _seconds(s.settling_measured, run))
    V = max(14, *(len(x) + 2 for x in settle))  # the value column: "not settled within ..."
    rows = [
        f"{title}: {robot}, {m['frame']} law, k = {m['k']}, l = {m['l']}, "
        f"{run.t[-1] - run.t[0]:.1f} s at dt = {m['dt'] * 1e3:g} ms, {loop}",
        "",
        f"  {'quantity':<{W}}{'value':>{V}}",
        f"  {'-' * (W + V)}",
        f"  {ts_pred:<{W}}{settle[0]:>{V}}",
        f"  {ts_meas:<{W}}{settle[1]:>{V}}",
        f"  {dev:<{W}}{s.max_deviation:>{V}.2e}",
        f"  {ddq:<{W}}{s.peak_ddq:>{V}.3f}",
        f"  {'peak |ε|, the commanded angular acceleration [rad/s²]':<{W}}{s.peak_eps:>{V}.3f}",
        f"  {'final orientation error [deg]':<{W}}{s.final_error_deg:>{V}.2e}",
    ]
    if math.isfinite(s.min_singularity):
        rows.append(f"  {'min singularity measure σ_min(J)':<{W}}{s.min_singularity:>{V}.3f}")
    return "\n".join(rows)


def _seconds(ts: float, run: SimResult) -> str:
    """A settling time for the table, or that it has not settled within the run."""
    if math.isfinite(ts):
        return f"{ts:.3f}"
    return f"not settled within {float(run.t[-1] - run.t[0]):g} s"
