"""The documented full-pose loop on UR5 against the bare Pinocchio calls it needs (µs per step).

Rows, interleaved round-robin in one run (``benchmarks.run.interleaved``):

* ``pose: bare_pinocchio``: FK with q̇ and q̈ = 0, frame placement, joint Jacobians, the LOCAL
  frame Jacobian, velocity and classical acceleration (6 calls): what a user calls to get the
  tool pose, its LOCAL screw, the 6 x n Jacobian and the drift;
* ``pose: documented loop``: ``s = m.end_link(q, dq); cmd = ctrl.update(t, s.lam, s.pos,
  s.omega_body, s.v_body, dt); m.pose_joint_accelerations(q, dq, cmd)`` with the defaults
  (compiled kernels);
* its parts: ``end_link``, ``end_link+pose_joint_accelerations``, ``PoseController.update``;
* ``pose: FastLoop.step (fused)``: ``FastLoop(m, ctrl).step(t, q, dq, dt)``, the same numbers
  (tests: bit for bit) in one Pinocchio call and one kernel call;
* ``pose: orientation loop``: the documented orientation loop on the same arm, for scale.
* ``pose: PoseWaypoints.at``, ``pose: PoseLine.at``: one program evaluation from Python (a
  controller on a waypoint program makes three per update; the line move is evaluated in the
  kernel), from ``benchmarks/programs.py``.

Run through ``python -m benchmarks.run`` (the rows ``pose: ...`` of the UR5 table), or alone:
``python -m benchmarks.pose``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:
    sys.path.insert(0, str(HERE.parent))


def pose_benchmarks(n: int, interleaved: Callable[..., dict[str, Any]]) -> dict[str, Any]:
    """The pose rows on UR5 (per call, and [steady]: blocks of 50 consecutive calls)."""
    from benchmarks.baselines import bare_calls
    from manipquat import Manipulator, OrientationController
    from manipquat import quaternion as quat
    from manipquat.control.pose import PoseController
    from manipquat.programs.pose import PoseLine
    from manipquat.sim.fast import FastLoop

    m = Manipulator.from_example_robot_data("ur5")
    q0 = m.reference_q + 0.1
    dq0 = np.full(m.nq, 0.2)
    s0 = m.end_link(q0, dq0)
    lam1 = quat.mul(quat.from_axis_angle([0.0, 0.0, 1.0], 0.5), s0.lam)
    prog = PoseLine(s0.lam, s0.pos, lam1, s0.pos + np.array([0.1, 0.05, -0.05]), 2.0)
    ctrl = PoseController(prog, 8.0, 16.0, 10.0, 25.0)
    ctrl.reset(0.0, s0.lam, s0.pos, s0.omega_body, s0.v_body)
    cu = PoseController(prog, 8.0, 16.0, 10.0, 25.0)
    cu.reset(0.0, s0.lam, s0.pos, s0.omega_body, s0.v_body)
    cf = PoseController(prog, 8.0, 16.0, 10.0, 25.0)
    cf.reset(0.0, s0.lam, s0.pos, s0.omega_body, s0.v_body)
    fused = FastLoop(m, cf)
    co = OrientationController(prog.turn, 4.0, 8.0)
    co.reset(0.0, s0.lam, s0.omega_body)
    dt = 1e-3
    rng = np.random.default_rng(0)
    qs = [q0 + 1e-3 * rng.standard_normal(m.nq) for _ in range(512)]
    dqs = [dq0 + 1e-3 * rng.standard_normal(m.nq) for _ in range(512)]
    st = {"i": 0, "t": 0.0, "tu": 0.0, "to": 0.0, "tf": 0.0}
    cmd0 = np.array([0.1, 0.2, 0.3, 0.1, -0.2, 0.1])

    def nxt() -> tuple[Any, Any]:
        i = st["i"] = (st["i"] + 1) & 511
        return qs[i], dqs[i]

    def pose_loop() -> None:  # the documented loop
        q, dq = nxt()
        s = m.end_link(q, dq)
        st["t"] += dt
        cmd = ctrl.update(st["t"], s.lam, s.pos, s.omega_body, s.v_body, dt)
        m.pose_joint_accelerations(q, dq, cmd)

    def fused_step() -> None:  # the same loop, fused
        q, dq = nxt()
        st["tf"] += dt
        fused.step(st["tf"], q, dq, dt)

    def orientation_loop() -> None:  # the documented orientation loop, for scale
        q, dq = nxt()
        s = m.end_link(q, dq)
        st["to"] += dt
        eps = co.update(st["to"], s.lam, s.omega_body, dt)
        m.joint_accelerations(q, dq, eps)

    def end_link() -> None:
        q, dq = nxt()
        m.end_link(q, dq)

    def kin_and_map() -> None:
        q, dq = nxt()
        m.end_link(q, dq)
        m.pose_joint_accelerations(q, dq, cmd0)

    def update() -> None:
        st["tu"] += dt
        cu.update(st["tu"], s0.lam, s0.pos, s0.omega_body, s0.v_body, dt)

    bare = bare_calls(m, m.model.createData(), nxt, classical=True)

    fns = {
        "pose: bare_pinocchio": bare,
        "pose: end_link": end_link,
        "pose: end_link+pose_joint_accelerations": kin_and_map,
        "pose: PoseController.update": update,
        "pose: documented loop": pose_loop,
        "pose: FastLoop.step (fused)": fused_step,
        "pose: orientation loop": orientation_loop,
    }
    from benchmarks.programs import program_fns

    res = interleaved(fns, n)
    programs = program_fns(s0.lam, s0.pos, prefix="pose: ")  # a group of their own
    names = ("pose: PoseWaypoints.at", "pose: PoseLine.at")
    res.update(interleaved({k: programs[k] for k in names}, n))
    steady = {
        k: fns[k]
        for k in ("pose: bare_pinocchio", "pose: documented loop", "pose: FastLoop.step (fused)")
    }
    res.update({f"{k} [steady]": v for k, v in interleaved(steady, 20 * n, block=50).items()})
    return res


def pose_ratios(r: dict[str, Any]) -> dict[str, float]:
    """The pose loop over the bare Pinocchio calls, per call and in steady state."""
    loop, bare = "pose: documented loop", "pose: bare_pinocchio"
    fused = "pose: FastLoop.step (fused)"
    steady = " [steady]"
    return {
        "ur5: pose FastLoop.step / bare Pinocchio (pose)": r[fused]["median_us"]
        / r[bare]["median_us"],
        "ur5: pose FastLoop.step / bare Pinocchio (pose), steady": r[fused + steady]["median_us"]
        / r[bare + steady]["median_us"],
        "ur5: pose loop / bare Pinocchio (pose)": r[loop]["median_us"] / r[bare]["median_us"],
        "ur5: pose loop / bare Pinocchio (pose), steady": r[loop + steady]["median_us"]
        / r[bare + steady]["median_us"],
        "ur5: pose loop / orientation loop": r[loop]["median_us"]
        / r["pose: orientation loop"]["median_us"],
    }


def main() -> int:
    """Print the pose table alone."""
    from benchmarks.run import interleaved

    r = pose_benchmarks(5000, interleaved)
    for k, val in r.items():
        print(f"{k:54} {val['median_us']:9.2f} {val['p99_us']:9.2f}")
    for k, x in pose_ratios(r).items():
        print(f"{k:54} {x:9.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
