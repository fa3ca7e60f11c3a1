"""Measure the figures of the README's accuracy table, each against an independent reference.

Usage (from the repository root)::

    python -m benchmarks.accuracy        # ~1 min; prints one line per row of the table

Rows:

* the free rigid body's closed loop integrated by scipy's DOP853 (rtol = atol = 1e-12) with the
  pure laws of :mod:`manipquat.paper.laws`, 3 programs × 2 frames × scalar/quaternion gains, 10 s,
  against the closed form of (2.2)/(2.3) (:func:`manipquat.error_response`);
* :func:`manipquat.simulate` in continuous mode (law inside the RK4 stages), dt = 1 ms, 10 s;
* the stateful controller in a sampled loop (zero-order hold), 10 s, at 1 kHz, 500 Hz and 250 Hz;
* Pinocchio (:class:`manipquat.Manipulator`) against the analytic wrist formulas (3.7)–(3.11) of
  :mod:`manipquat.paper.wrist` at 1000 random states;
* the wrist's closed loop through Pinocchio (the ``manipquat demo`` scenario), 10 s, both laws.
"""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np
from scipy.integrate import solve_ivp

import manipquat as mq
from manipquat import quaternion as Q
from manipquat.paper import laws
from manipquat.programs import RotationChain, Sinusoid, precessing_spin

K, L = 4.0, 8.0
K_QUAT = np.array([4.0, 0.5, -0.3, 0.2])
L_QUAT = np.array([8.0, 1.0, 0.5, -0.5])
LAM0 = Q.from_axis_angle(np.array([1.0, -1.0, 0.5]), np.deg2rad(63.0))
OMEGA0 = np.array([0.3, -0.5, 0.2])
T_END = 10.0


def programs() -> dict[str, object]:
    """The three programs of the tests: a fixed-axis turn and two with time-varying axes."""
    return {
        "euler_turn": mq.PlaneEulerTurn.about_axis([0.2, 0.3, 1.0], 2.0, 3.0, t0=0.5),
        "precessing_spin": precessing_spin(1.3, 0.7, 0.6, tilt_axis=[1.0, 1.0, 0.0]),
        "paper_chain": RotationChain(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [Sinusoid(0.5, 0.7, rate=0.8), Sinusoid(0.4, 1.3, 0.2)],
        ),
    }


def dop853_deviation(program: object, frame: str, k: object, l: object) -> float:
    """max_t |μ − closed form| of the rigid body's loop integrated by DOP853."""
    ps0 = program.at(0.0)  # type: ignore[attr-defined]
    sign = 1.0 if LAM0 @ ps0.lam >= 0 else -1.0
    law = laws.body_frame if frame == "body" else laws.inertial_frame
    om0 = OMEGA0 if frame == "body" else Q.rotate(LAM0, OMEGA0)

    def prog(t: float) -> mq.ProgramState:
        ps = program.at(t)  # type: ignore[attr-defined]
        return ps if sign > 0 else ps.negated()

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        lam, om, ten, w0 = y[:4], y[4:7], y[7], y[8]
        out = law(program_state=prog(t), lam=lam, omega=om, tensor=ten, omega0=w0, k=k, l=l)
        w = Q.pure(om)
        dlam = 0.5 * (Q.mul(lam, w) if frame == "body" else Q.mul(w, lam))
        return np.concatenate((dlam, out.eps, [0.5 * w0 * ten, out.omega0_rate]))

    t = np.linspace(0.0, T_END, 501)
    y0 = np.concatenate((LAM0, om0, [1.0, 0.0]))
    sol = solve_ivp(rhs, (0.0, T_END), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t)
    lam_full = sol.y[7][:, None] * sol.y[:4].T
    lp = np.array([prog(ti).lam for ti in t])
    err = Q.mul(lam_full, Q.conj(lp)) if frame == "body" else Q.mul(Q.conj(lp), lam_full)
    ps = prog(0.0)
    if frame == "body":
        mu0 = Q.mul(LAM0, Q.conj(ps.lam))
        dmu0 = 0.5 * Q.mul(Q.mul(LAM0, Q.pure(om0 - ps.omega_body)), Q.conj(ps.lam))
    else:
        mu0 = Q.mul(Q.conj(ps.lam), LAM0)
        dmu0 = 0.5 * Q.mul(Q.mul(Q.conj(ps.lam), Q.pure(om0 - ps.omega_inertial)), LAM0)
    side = "left" if frame == "body" else "right"
    pred = mq.error_response(mu0, dmu0, k, l, t, side=side)
    return float(np.abs(err - pred.mu).max())


def wrist_formulas(n: int = 1000) -> float:
    """Max difference of λ, J, ω, J̇q̇ and q̈ (3.7)–(3.11), both frames: Pinocchio vs the formulas."""
    wrist = mq.wrist
    m = mq.Manipulator.wrist()
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(n):
        q = rng.uniform(-1.2, 1.2, 3)
        dq = rng.normal(size=3)
        eps = rng.normal(size=3)
        s = m.end_link(q, dq)
        lam = wrist.orientation(q)
        lam = lam if float(lam @ s.lam) >= 0 else -lam
        d = [
            np.abs(lam - s.lam).max(),
            np.abs(wrist.omega_body(q, dq) - s.omega_body).max(),
            np.abs(wrist.omega_inertial(q, dq) - s.omega_inertial).max(),
            np.abs(wrist.jac_body(q) - s.jac_body).max(),
            np.abs(wrist.jac_inertial(q) - s.jac_inertial).max(),
            np.abs(wrist.drift_body(q, dq) - s.drift_body).max(),
            np.abs(wrist.drift_inertial(q, dq) - s.drift_inertial).max(),
            np.abs(
                wrist.ddq_from_eps_body(q, dq, eps) - m.joint_accelerations(q, dq, eps, "body")
            ).max(),
            np.abs(
                wrist.ddq_from_eps_inertial(q, dq, eps)
                - m.joint_accelerations(q, dq, eps, "inertial")
            ).max(),
        ]
        worst = max(worst, *d)
    return worst


def main() -> int:
    """Print every row."""
    rows: list[tuple[str, str]] = []
    devs = [
        dop853_deviation(p, frame, k, l)
        for name, p in programs().items()
        for frame in ("body", "inertial")
        for gains, (k, l) in (("scalar", (K, L)), ("quaternion", (K_QUAT, L_QUAT)))
        if not (gains == "quaternion" and name == "euler_turn")
    ]
    rows.append(("rigid body, DOP853 rtol 1e-12, 10 cases, 10 s", f"{max(devs):.1e}"))
    prog = programs()["paper_chain"]
    for frame in ("body", "inertial"):
        r = mq.simulate(mq.RigidBody(), mq.OrientationController(prog, K, L, frame=frame), LAM0,
                        OMEGA0, duration=T_END, dt=1e-3)  # fmt: skip
        rows.append((f"simulate() continuous, dt = 1 ms, 10 s, {frame}", f"{r.deviation():.1e}"))
    for hz in (1000, 500, 250):
        cdt = 1.0 / hz
        figs = []
        for frame in ("body", "inertial"):
            r = mq.simulate(mq.RigidBody(), mq.OrientationController(prog, K, L, frame=frame),
                            LAM0, OMEGA0, duration=T_END, dt=cdt / 4, mode="sampled",
                            control_dt=cdt)  # fmt: skip
            figs.append(f"{r.deviation():.1e}")
        rows.append((f"sampled loop (ZOH) at {hz} Hz, 10 s, body / inertial", " / ".join(figs)))
    rows.append(("Pinocchio vs the wrist formulas, 1000 states", f"{wrist_formulas():.1e}"))
    from manipquat.cli.demos import build_scenario

    figs = []
    for frame in ("body", "inertial"):
        plant, ctrl, q0, dq0 = build_scenario("wrist", "turn", frame=frame)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = mq.simulate(plant, ctrl, q0, dq0, duration=10.0, dt=1e-3)
        figs.append(f"{r.deviation():.1e}")
    rows.append(("wrist closed loop through Pinocchio, 10 s, body / inertial", " / ".join(figs)))
    w = max(len(a) for a, _ in rows)
    for a, b in rows:
        print(f"{a:{w}}  {b}")
    return 0 if all(math.isfinite(float(x)) for _, b in rows for x in b.split(" / ")) else 1


if __name__ == "__main__":
    sys.exit(main())
