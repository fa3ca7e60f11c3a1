"""``manipquat compare --task pose``: the biquaternion law against the pose laws people use.

Three laws with the same small-signal dynamics per channel (rotation ω_n, ζ; translation
ω_n, ζ), all commanding the screw rate [ε_X, a_X] through the same plant:

* ``biquaternion``: :class:`~manipquat.control.PoseController`, inertial law (error
  M* = Λ̄°∘Λ attached to the tool) with split gains l = 2ω_n², k = 4ζω_n per channel;
* ``decoupled-pd``: :class:`~manipquat.control.pose_alternatives.DecoupledPD`;
* ``se3-log-pd``: :class:`~manipquat.control.pose_alternatives.SE3LogPD` (exact feedforward).

The cases (a free rigid body, and UR5 for the joint accelerations):

* invariance: two programs (a hold, and a line with a turn already under way) from the same
  initial error (M*0, M*0'); the figure is max_t |M*_1(t) − M*_2(t)| (8 components);
* transient shape: max_t |error − its designed linear response| from (M*0, M*0') (the
  biquaternion law's error includes its dual tensor T; the others have T = 1);
* peaks on UR5: peak |q̈|, |ε|, |a| and the settling of |Δr| (2 % of its start), the arm
  kinematic or driven by the computed torque (``dynamics``: Pinocchio or MuJoCo);
* large error: 170° and 1 m: settling times of the angle and of |Δr|, how far the tool
  origin strays from the straight line to the target, peaks;
* noise: a sampled loop at 1 kHz with noisy pose and screw measurements (σ 1 mm, 0.5°,
  0.01 rad/s, 0.01 m/s): RMS of |Δr| and of the angle over the last 2 s, RMS of |a|.
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import dualquat as dq8
from .. import quaternion as quat
from ..exceptions import ConfigError

__all__ = ["LAWS", "PoseCompareConfig", "main", "make_law", "render_markdown", "run_comparison"]

LAWS = ("biquaternion", "decoupled-pd", "se3-log-pd")


@dataclass(frozen=True)
class PoseCompareConfig:
    """Small-signal design of every law: (ω_n [rad/s], ζ) of rotation and translation."""

    omega_rot: float = 2.0
    zeta_rot: float = 0.7
    omega_pos: float = 3.0
    zeta_pos: float = 0.8
    dt: float = 2e-3
    quick: bool = False
    #: the length of the invariance and transient runs [s] (None: 2 s quick, 5 s full)
    short: float | None = None
    #: how UR5 moves in the arm case: "kinematic", "pinocchio" or "mujoco" (simulate's plant)
    dynamics: str = "kinematic"

    def short_runs(self) -> float:
        """The length of the invariance and transient runs [s]."""
        return (2.0 if self.quick else 5.0) if self.short is None else float(self.short)

    @property
    def split_gains(self) -> tuple[float, float, float, float]:
        """(k_rot, l_rot, k_pos, l_pos) of the biquaternion law: x'' + (k/2)x' + (l/2)x = 0."""
        return (4.0 * self.zeta_rot * self.omega_rot, 2.0 * self.omega_rot**2,
                4.0 * self.zeta_pos * self.omega_pos, 2.0 * self.omega_pos**2)  # fmt: skip


def make_law(name: str, program: Any, cfg: PoseCompareConfig) -> Any:
    """The controller ``name`` (one of :data:`LAWS`) on ``program`` with the matched gains."""
    from ..control.pose import PoseController
    from ..control.pose_alternatives import DecoupledPD, SE3LogPD

    f = (cfg.omega_rot, cfg.zeta_rot, cfg.omega_pos, cfg.zeta_pos)
    if name == "biquaternion":
        return PoseController(program, *cfg.split_gains, frame="inertial")
    if name == "decoupled-pd":
        return DecoupledPD.from_frequency(program, *f)
    if name == "se3-log-pd":
        return SE3LogPD.from_frequency(program, *f)
    raise ConfigError(f"unknown pose law {name!r}; choose from: {', '.join(LAWS)}")


# ---------------------------------------------------------------------------
# the cases
# ---------------------------------------------------------------------------


def _start(program: Any, err: Any, delta: Any) -> tuple[Any, Any]:
    """The tool pose Λ°(0)∘E0 and screw W_d + δ that give the error M*0 = E0, M*0' = ½ E0∘δ."""
    ps = program.at(0.0)
    lam = dq8._mul8(ps.dual_quaternion, err)
    w = dq8._sandwich8(dq8._conj8(err), ps.screw) + np.asarray(delta, dtype=float)
    return dq8.to_pose(lam), w


def _error_star(run: Any) -> Any:
    """M* = Λ̄°∘Λ⁺ of a run (T = 1: the law-independent error of the tool pose), (N, 8)."""
    lam = dq8._from_pose(run.lam, run.pos)
    prog = dq8._from_pose(run.lam_prog, run.pos_prog)
    m = dq8._mul8(dq8._conj8(prog), lam)
    return m * np.where(m[:, :1] < 0.0, -1.0, 1.0)


def _off_design(run: Any, cfg: PoseCompareConfig) -> float:
    """max_t |error − the designed linear response from (M*0, M*0')| of a run.

    The error is the law's own: for the biquaternion law M* = Λ̄°∘T∘Λ⁺ with its dual tensor
    T (the recorded closed form is that response); for the other laws, which have no T, the
    unit M* against the same split-gain response from (M*0, M*0') (M*0' by a one-sided
    difference, O(h²)).
    """
    from ..paper.pose import pose_error_response_split

    if np.isfinite(run.predicted).all():
        return float(np.abs(run.pose_error - run.predicted).max())
    m = _error_star(run)
    h = float(run.t[1] - run.t[0])
    dm0 = (-3.0 * m[0] + 4.0 * m[1] - m[2]) / (2.0 * h)
    lin = pose_error_response_split(m[0], dm0, *cfg.split_gains, run.t - run.t[0]).M
    return float(np.abs(m - lin).max())


def _settle(t: Any, x: Any, tol: float = 0.02) -> float:
    above = np.nonzero(x > tol * x[0])[0]
    return 0.0 if above.size == 0 else float(t[min(int(above[-1]) + 1, len(t) - 1)] - t[0])


def _body_run(law: str, program: Any, err: Any, delta: Any, cfg: PoseCompareConfig,
              duration: float) -> Any:  # fmt: skip
    from ..sim.plants import RigidBody
    from ..sim.pose import simulate_pose

    pose0, w0 = _start(program, err, delta)
    return simulate_pose(RigidBody(), make_law(law, program, cfg), pose0, w0, duration, cfg.dt)


def _programs() -> tuple[Any, Any]:
    from ..programs.pose import PoseHold, PoseLine

    lam0 = quat.from_axis_angle([0.2, 0.4, 1.0], 0.4)
    hold = PoseHold(lam0, [0.3, -0.1, 0.5])
    moving = PoseLine(quat.from_axis_angle([1.0, 0.0, 0.3], -0.5), [-0.4, 0.2, 0.1],
                      quat.from_axis_angle([0.0, 1.0, 0.2], 1.2), [0.6, 0.5, 0.9], 3.0,
                      t0=-1.0)  # fmt: skip
    return hold, moving


def _error(angle: float, dpos: Any) -> Any:
    """The error pose E0 (a rotation about a tilted axis, then a shift on program axes)."""
    return dq8._from_pose(quat.from_axis_angle([0.6, -0.3, 0.5], angle), np.asarray(dpos))


def case_invariance(cfg: PoseCompareConfig) -> dict[str, float]:
    """max_t |M*_1 − M*_2| for two programs from the same (M*0, M*0')."""
    hold, moving = _programs()
    err, delta = _error(1.0, [0.2, -0.15, 0.1]), np.array([0.2, -0.1, 0.3, 0.1, 0.05, -0.1])
    dur = cfg.short_runs()
    out = {}
    for law in LAWS:
        a = _error_star(_body_run(law, hold, err, delta, cfg, dur))
        b = _error_star(_body_run(law, moving, err, delta, cfg, dur))
        out[law] = float(np.abs(a - b).max())
    return out


def case_transient(cfg: PoseCompareConfig) -> dict[str, float]:
    """How far each law's error leaves the designed linear response (60° and 0.3 m, a hold)."""
    hold, _ = _programs()
    err, delta = _error(math.radians(60.0), [0.2, -0.2, 0.1]), np.zeros(6)
    dur = cfg.short_runs()
    return {law: _off_design(_body_run(law, hold, err, delta, cfg, dur), cfg) for law in LAWS}


def case_large(cfg: PoseCompareConfig) -> dict[str, dict[str, float]]:
    """The 170° and 1 m case: settling times, the path's distance from a line, peaks.

    Settling of the angle and of |Δr| (2 %), how far the tool origin leaves the straight line
    to the target, peak |Δr| and the peak accelerations.
    """
    hold, _ = _programs()
    err, delta = _error(math.radians(170.0), [0.6, -0.6, 0.53]), np.zeros(6)
    dur = 4.0 if cfg.quick else 8.0
    out = {}
    for law in LAWS:
        r = _body_run(law, hold, err, delta, cfg, dur)
        dr = np.linalg.norm(r.position_error, axis=1)
        ang = quat.angle(quat._mul(r.lam, quat._conj(r.lam_prog)))
        d0 = r.position_error[0] / dr[0]  # the straight line from r(0) to r° (a hold)
        off = r.position_error - np.outer(r.position_error @ d0, d0)
        out[law] = {
            "settle_angle_s": _settle(r.t, ang),
            "settle_pos_s": _settle(r.t, dr),
            "path_off_line_m": float(np.linalg.norm(off, axis=1).max()),
            "peak_pos_m": float(dr.max()),
            "peak_eps": float(np.linalg.norm(r.eps, axis=1).max()),
            "peak_a": float(np.linalg.norm(r.accel, axis=1).max()),
        }
    return out


def case_arm(cfg: PoseCompareConfig) -> dict[str, dict[str, float]]:
    """UR5 following a pose line from 20° and 8 cm off: peaks of q̈, ε, a; settling of |Δr|."""
    from ..cli.pose_demo import build_pose_scenario
    from ..sim.simulate import simulate

    dur = 3.0 if cfg.quick else 6.0
    out = {}
    for law in LAWS:
        m, ctrl, q0 = build_pose_scenario("ur5")
        c = make_law(law, ctrl.program, cfg)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r: Any = simulate(m, c, q0, None, dur, 2.0 * cfg.dt, plant=_plant(cfg.dynamics))
        dr = np.linalg.norm(r.position_error, axis=1)
        out[law] = {
            "peak_ddq": float(np.abs(r.ddq).max()),
            "peak_eps": float(np.linalg.norm(r.eps, axis=1).max()),
            "peak_a": float(np.linalg.norm(r.accel, axis=1).max()),
            "final_pos_mm": 1e3 * float(dr[-1]),
        }
    return out


def _plant(dynamics: str) -> str | None:
    if dynamics not in ("kinematic", "pinocchio", "mujoco"):
        raise ConfigError(
            f"dynamics: expected 'kinematic', 'pinocchio' or 'mujoco', got {dynamics!r}"
        )
    return None if dynamics == "kinematic" else dynamics


def _noisy_run(law: str, cfg: PoseCompareConfig, seed: int) -> dict[str, float]:
    """A sampled loop (1 kHz, held command, exact rigid-body motion) with noisy measurements."""
    hold, _ = _programs()
    ctrl = make_law(law, hold, cfg)
    rng = np.random.default_rng(seed)
    h = 1e-3
    n = 3000 if cfg.quick else 6000
    (lam, pos), w = _start(hold, _error(0.2, [0.02, 0.0, -0.01]), np.zeros(6))
    x = dq8._from_pose(lam, pos)
    dr, ang, acc = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        lam_u, p = dq8.to_pose(x)
        noise = rng.standard_normal(12)
        lam_m = quat.normalize(quat.mul(quat.from_rotvec(math.radians(0.5) * noise[:3]), lam_u))
        cmd = ctrl.update(i * h, lam_m, p + 1e-3 * noise[3:6], w[:3] + 0.01 * noise[6:9],
                          w[3:] + 0.01 * noise[9:12], h)  # fmt: skip
        for _ in range(2):  # two RK4 substeps of 2Λ' = Λ∘W under the held command
            hs = 0.5 * h

            def f(xx: Any, ww: Any) -> Any:
                return 0.5 * dq8._mul8(xx, dq8._screw8(ww))

            k1 = f(x, w)
            k2 = f(x + 0.5 * hs * k1, w + 0.5 * hs * cmd)
            k3 = f(x + 0.5 * hs * k2, w + 0.5 * hs * cmd)
            k4 = f(x + hs * k3, w + hs * cmd)
            x = x + (hs / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            w = w + hs * cmd
        x = dq8._decompose(x)[1]
        ps = hold.at(i * h)
        lam_u, p = dq8.to_pose(x)
        dr[i] = float(np.linalg.norm(p - ps.pos))
        ang[i] = float(quat.angle(quat.mul(lam_u, quat.conj(ps.lam))))
        acc[i] = float(np.linalg.norm(cmd[3:]))
    tail = slice(n - 2000, n)
    return {"rms_pos_mm": 1e3 * float(np.sqrt(np.mean(dr[tail] ** 2))),
            "rms_angle_deg": math.degrees(float(np.sqrt(np.mean(ang[tail] ** 2)))),
            "rms_a": float(np.sqrt(np.mean(acc[tail] ** 2)))}  # fmt: skip


def case_noise(cfg: PoseCompareConfig) -> dict[str, dict[str, float]]:
    """The noisy sampled loop of every law (seed 0)."""
    return {law: _noisy_run(law, cfg, 0) for law in LAWS}


@dataclass
class PoseComparison:
    """All figures of one comparison."""

    cfg: PoseCompareConfig
    invariance: dict[str, float] = field(default_factory=dict)
    transient: dict[str, float] = field(default_factory=dict)
    arm: dict[str, dict[str, float]] = field(default_factory=dict)
    large: dict[str, dict[str, float]] = field(default_factory=dict)
    noise: dict[str, dict[str, float]] = field(default_factory=dict)
    elapsed_s: float = 0.0


def run_comparison(
    cfg: PoseCompareConfig, progress: Callable[[str], None] | None = None
) -> PoseComparison:
    """Run every case; ``progress`` receives the name of each case as it starts."""
    t0 = time.monotonic()
    res = PoseComparison(cfg)
    for name, fn in (("invariance", case_invariance), ("transient", case_transient),
                     ("arm", case_arm), ("large", case_large), ("noise", case_noise)):  # fmt: skip
        if progress is not None:
            progress(name)
        setattr(res, name, fn(cfg))
    res.elapsed_s = time.monotonic() - t0
    return res


def render_markdown(res: PoseComparison) -> str:
    """The report: one table per case, every figure measured in this run."""
    c = res.cfg
    out = [
        "# Full pose: the biquaternion law against a decoupled PD and an SE(3) log-PD",
        "",
        f"Matched small-signal design: rotation ω_n = {c.omega_rot:g} rad/s, ζ = {c.zeta_rot:g}; "
        f"translation ω_n = {c.omega_pos:g} rad/s, ζ = {c.zeta_pos:g} (biquaternion split gains "
        f"k_rot, l_rot, k_pos, l_pos = {', '.join(f'{g:g}' for g in c.split_gains)}). "
        f"Continuous time, RK4 at dt = {c.dt:g} s unless said. M* = Λ̄°∘Λ (8 components, rad "
        "and m).",
        "",
        "| law | invariance: max \\|M*₁ − M*₂\\| | transient: max \\|error − linear\\| |",
        "|---|---|---|",
    ]
    for law in LAWS:
        out.append(f"| {law} | {res.invariance[law]:.2e} | {res.transient[law]:.2e} |")
    arm = {
        "kinematic": "q̈ realized exactly",
        "pinocchio": "computed torque into Pinocchio's dynamics",
        "mujoco": "computed torque into MuJoCo",
    }.get(c.dynamics, c.dynamics)
    out += ["", f"UR5, 20° and 8 cm off a moving pose line ({arm}):", "",
            "| law | peak \\|q̈\\| [rad/s²] | peak \\|ε\\| [rad/s²] | peak \\|a\\| [m/s²] | "
            "\\|Δr\\| at the end [mm] |", "|---|---|---|---|---|"]  # fmt: skip
    for law in LAWS:
        a = res.arm[law]
        out.append(f"| {law} | {a['peak_ddq']:.3f} | {a['peak_eps']:.3f} | {a['peak_a']:.3f} | "
                   f"{a['final_pos_mm']:.2e} |")  # fmt: skip
    out += ["", "Large error (170°, 1 m), free rigid body:", "",
            "| law | angle settles [s] | \\|Δr\\| settles [s] | off the straight line [m] | "
            "peak \\|Δr\\| [m] | peak \\|ε\\| [rad/s²] | peak \\|a\\| [m/s²] |",
            "|---|---|---|---|---|---|---|"]  # fmt: skip
    for law in LAWS:
        g = res.large[law]
        out.append(f"| {law} | {g['settle_angle_s']:.2f} | {g['settle_pos_s']:.2f} | "
                   f"{g['path_off_line_m']:.3f} | {g['peak_pos_m']:.3f} | {g['peak_eps']:.2f} | "
                   f"{g['peak_a']:.2f} |")  # fmt: skip
    out += ["", "Noise (sampled at 1 kHz; σ = 1 mm, 0.5°, 0.01 rad/s, 0.01 m/s), RMS over the "
            "last 2 s:", "", "| law | \\|Δr\\| [mm] | angle [deg] | \\|a\\| [m/s²] |",
            "|---|---|---|---|"]  # fmt: skip
    for law in LAWS:
        z = res.noise[law]
        out.append(f"| {law} | {z['rms_pos_mm']:.3f} | {z['rms_angle_deg']:.3f} | "
                   f"{z['rms_a']:.3f} |")  # fmt: skip
    out += ["", f"({res.elapsed_s:.0f} s)"]
    return "\n".join(out)


REPORT_NAME = "pose-comparison.md"
"""The report's file name in the ``--out`` folder (or the fresh folder)."""


def main(argv: Sequence[str] | None = None) -> int:
    """``manipquat compare --task pose``: run the cases, print the tables, write the report.

    Outputs follow the command line's rules (:mod:`manipquat.cli._files`), checked before any
    run: the report goes to ``--out DIR``/pose-comparison.md or to a fresh folder (printed),
    ``--json FILE`` also writes the figures, ``--no-write`` writes nothing; an existing file
    that manipquat did not write is replaced only with ``--force``.
    """
    from ._args import Parser, number
    from ._files import JSON_MARK, MARKDOWN_MARK, check_output, in_fresh, report_file

    ap = Parser(
        prog="manipquat compare --task pose",
        description="Compare the biquaternion pose law with a decoupled PD and an SE(3) log-PD "
        "(matched small-signal dynamics), print the tables and write the report (to --out DIR "
        f"or a fresh folder, as {REPORT_NAME}).",
    )
    ap.add_argument("--quick", action="store_true", help="shorter runs (about 30 s)")
    ap.add_argument("--omega-rot", type=number(0.0), default=2.0, help="rotation ω_n [rad/s]")
    ap.add_argument("--zeta-rot", type=number(0.0), default=0.7, help="rotation ζ")
    ap.add_argument("--omega-pos", type=number(0.0), default=3.0, help="translation ω_n [rad/s]")
    ap.add_argument("--zeta-pos", type=number(0.0), default=0.8, help="translation ζ")
    ap.add_argument(
        "--dynamics",
        default="kinematic",
        choices=["kinematic", "pinocchio", "mujoco"],
        help="how UR5 moves in the arm case: q̈ realized exactly (default), or the computed "
        "torque into Pinocchio's dynamics or MuJoCo (the other cases are a free rigid body)",
    )
    ap.add_argument(
        "--out", default=None, metavar="DIR",
        help=f"folder for {REPORT_NAME} (default: a fresh folder, printed)",
    )  # fmt: skip
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the figures as JSON")
    ap.add_argument("--no-write", action="store_true", help="print the tables, write nothing")
    ap.add_argument("--force", action="store_true", help="replace files not written by manipquat")
    a = ap.parse_args(argv)
    prog = "manipquat compare"
    try:
        if a.no_write and (a.out is not None or a.json is not None):
            raise ConfigError("--no-write writes nothing: give it without --out and --json")
        md: Path | None = None
        base: Path | None = None
        js = None if a.json is None else check_output(a.json, option="--json", force=a.force)
        if not a.no_write:
            md, base = report_file(a.out, REPORT_NAME, prefix="manipquat-compare-pose-",
                                   force=a.force)  # fmt: skip
            if js is not None and js.resolve() == md.resolve():
                raise ConfigError(f"--json {a.json!r} is the report itself; give another file")
    except ConfigError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    cfg = PoseCompareConfig(a.omega_rot, a.zeta_rot, a.omega_pos, a.zeta_pos, quick=a.quick,
                            dynamics=a.dynamics)  # fmt: skip

    def work() -> int:
        res = run_comparison(cfg, lambda name: print(f"  case: {name}", file=sys.stderr,
                                                     flush=True))  # fmt: skip
        text = render_markdown(res)
        print(text)
        if md is not None:
            md.write_text(f"{MARKDOWN_MARK} compare --task pose -->\n{text}\n", encoding="utf-8")
            print(f"wrote the report: {md.resolve()}")
        if js is not None:
            data: dict[str, Any] = {JSON_MARK: "manipquat compare --task pose",
                                    "config": asdict(cfg)}  # fmt: skip
            data.update((k, getattr(res, k)) for k in ("invariance", "transient", "arm", "large",
                                                       "noise"))  # fmt: skip
            js.write_text(json.dumps(data, indent=1), encoding="utf-8")
            print(f"wrote the figures: {js.resolve()}")
        return 0

    return in_fresh(base, work)


if __name__ == "__main__":
    raise SystemExit(main())
