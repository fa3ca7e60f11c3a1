"""Benchmarks of the torque path: one computed-torque step, and a MuJoCo closed loop.

* ``computed-torque step``: the documented loop plus ``Manipulator.torques`` on UR5
  (``s = m.end_link(q, dq); eps = ctrl.update(...); tau = m.torques(q, dq,
  m.joint_accelerations(q, dq, eps))``) against the bare Pinocchio calls it needs (the six
  calls of ``bare_pinocchio`` and ``pin.rnea``), interleaved in the same run; and the same step
  through the fused kernel (``FastLoop.step``, then ``torques``).
* ``MuJoCo loop``: 10 s at 1 kHz of the loop a user writes around MuJoCo (``MujocoPlant.read``,
  ``ctrl.update``, ``joint_accelerations``, ``torques``, ``MujocoPlant.step``: MuJoCo's RK4
  step, the integrator of the generated model and of the tests' accuracy figures, and Euler),
  the same loop on the joint state (``MujocoPlant.joints``, ``FastLoop.step``, ``torques``,
  ``step``, RK4) and ``simulate(..., plant="mujoco")`` over 10 s, as real-time factors: the
  median over the repeats of the wall-clock time, and of the process's CPU time (which leaves
  out what other processes on a loaded machine took). Skipped without MuJoCo.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:  # `python benchmarks/torque.py` as well as `-m`
    sys.path.insert(0, str(HERE.parent))


def torque_step_benchmarks(n: int, interleaved: Callable[..., dict[str, Any]]) -> dict[str, Any]:
    """The computed-torque step on UR5 and the bare Pinocchio calls it needs, side by side."""
    import pinocchio as pin

    from benchmarks.baselines import bare_calls
    from manipquat import Manipulator, OrientationController
    from manipquat.programs import PlaneEulerTurn
    from manipquat.sim.fast import FastLoop

    m = Manipulator.from_example_robot_data("ur5")
    q0, dq0, dt = m.reference_q + 0.1, np.full(m.nq, 0.2), 1e-3
    lam0 = m.end_link(q0, dq0).lam
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 2.0, start=lam0)
    ctrl = OrientationController(prog, 4.0, 8.0)
    ctrl.reset(0.0, lam0, m.end_link(q0, dq0).omega_body)
    rng = np.random.default_rng(0)
    qs = [q0 + 1e-3 * rng.standard_normal(m.nq) for _ in range(512)]
    dqs = [dq0 + 1e-3 * rng.standard_normal(m.nq) for _ in range(512)]
    st = {"i": 0, "t": 0.0}
    md, d, d2 = m.model, m.model.createData(), m.model.createData()
    ddq = np.full(m.nq, 0.3)

    def nxt() -> tuple[Any, Any]:
        i = st["i"] = (st["i"] + 1) & 511
        return qs[i], dqs[i]

    def torque_step() -> None:
        q, dq = nxt()
        s = m.end_link(q, dq)
        st["t"] += dt
        eps = ctrl.update(st["t"], s.lam, s.omega_body, dt)
        m.torques(q, dq, m.joint_accelerations(q, dq, eps))

    ctrl2 = OrientationController(prog, 4.0, 8.0)
    ctrl2.reset(0.0, lam0, m.end_link(q0, dq0).omega_body)
    loop = FastLoop(m, ctrl2)
    st2 = {"t": 0.0}

    def fused_step() -> None:  # the same step through the fused kernel, then torques
        q, dq = nxt()
        st2["t"] += dt
        m.torques(q, dq, loop.step(st2["t"], q, dq, dt))

    bare = bare_calls(m, d, nxt, rnea_at=ddq)  # bare_pinocchio's six calls and the RNEA

    def torques_only() -> None:
        q, dq = nxt()
        m.torques(q, dq, ddq)

    def rnea_only() -> None:
        q, dq = nxt()
        pin.rnea(md, d2, q, dq, ddq)

    fns = {
        "torque: computed-torque step (documented loop + torques)": torque_step,
        "torque: fused step (FastLoop.step + torques)": fused_step,
        "torque: bare Pinocchio (6 calls + rnea)": bare,
        "torque: Manipulator.torques": torques_only,
        "torque: pin.rnea": rnea_only,
    }
    return interleaved(fns, n)


def mujoco_rtf(repeats: int, interleaved_fn: Callable[..., dict[str, Any]]) -> dict[str, Any]:
    """Real-time factors of MuJoCo closed loops, 10 s at 1 kHz, and one step's cost.

    The step is timed as the other rows: the median of blocks of 50 consecutive steps.
    """
    try:
        import mujoco
    except ImportError:
        return {"mujoco": "not installed"}
    from manipquat import Manipulator, OrientationController, simulate
    from manipquat.programs import PlaneEulerTurn
    from manipquat.sim.mujoco import MujocoPlant

    m = Manipulator.from_example_robot_data("ur5")
    q0, dq0, dt = m.reference_q + 0.1, np.full(m.nq, 0.1), 1e-3
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 2.0, start=m.end_link(q0, dq0).lam)
    plant = MujocoPlant(m)

    def client(integrator: Any, make: Callable[..., Callable[[], None]]) -> None:
        plant.model.opt.integrator = integrator  # before reset: read() and step() follow it
        plant.reset(q0, dq0, dt=dt)
        ctrl = OrientationController(prog, 4.0, 8.0)
        ctrl.reset(0.0, *plant.read()[2:])
        plant.reset(q0, dq0, dt=dt)  # read() may have run half a step (mj_step1)
        one = make(m, plant, ctrl, dt)
        for _ in range(10_000):
            one()

    rk4, euler = mujoco.mjtIntegrator.mjINT_RK4, mujoco.mjtIntegrator.mjINT_EULER
    out: dict[str, Any] = {}
    # one step of the same loop, timed as the other rows (medians of blocks of 50 steps)
    for name, integ, make in (("Euler", euler, _loop_step), ("RK4", rk4, _loop_step),
                              ("RK4, FastLoop", rk4, _fused_step)):  # fmt: skip
        plant.model.opt.integrator = integ
        plant.reset(q0, dq0, dt=dt)
        ctrl = OrientationController(prog, 4.0, 8.0)
        ctrl.reset(0.0, *plant.read()[2:])
        plant.reset(q0, dq0, dt=dt)
        one = make(m, plant, ctrl, dt)
        med = interleaved_fn({f"MuJoCo loop step ({name})": one}, 5000, block=50)
        out.update(med)
        out[f"MuJoCo loop ({name}) steady rtf"] = (
            1e3 / med[f"MuJoCo loop step ({name})"]["median_us"]
        )
    walls: dict[str, list[tuple[float, float]]] = {k: [] for k in _WALL}
    for _ in range(repeats):
        walls["rk4"].append(_timed(lambda: client(rk4, _loop_step)))
        walls["euler"].append(_timed(lambda: client(euler, _loop_step)))
        walls["fused"].append(_timed(lambda: client(rk4, _fused_step)))
        walls["simulate"].append(_timed(lambda: simulate(
            m, OrientationController(prog, 4.0, 8.0), q0, dq0, duration=10.0, dt=dt,
            plant="mujoco")))  # fmt: skip
    plant.model.opt.integrator = rk4
    for k, name in _WALL.items():  # medians of wall-clock and CPU time over the repeats
        out[f"{name} rtf"] = 10.0 / float(np.median([w for w, _ in walls[k]]))
        out[f"{name} cpu rtf"] = 10.0 / float(np.median([c for _, c in walls[k]]))
    return out


#: the 10-s closed loops: key -> row name
_WALL = {
    "rk4": "MuJoCo loop 10 s (RK4)",
    "euler": "MuJoCo loop 10 s (Euler)",
    "fused": "MuJoCo loop 10 s (RK4, FastLoop + torques)",
    "simulate": "simulate(plant='mujoco') 10 s",
}


def _timed(fn: Callable[[], Any]) -> tuple[float, float]:
    """(wall-clock, CPU time) of one call [s]: the CPU time leaves out what other processes took."""
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def _fused_step(m: Any, plant: Any, ctrl: Any, dt: float) -> Callable[[], None]:
    """One step of the loop on the joint state: FastLoop (kinematics, update, q̈), torques, step."""
    from manipquat.sim.fast import FastLoop

    loop = FastLoop(m, ctrl)
    tk = {"k": 0}

    def one() -> None:
        tk["k"] += 1
        q, dq = plant.joints()
        plant.step(m.torques(q, dq, loop.step(tk["k"] * dt, q, dq, dt)))

    return one


def _loop_step(m: Any, plant: Any, ctrl: Any, dt: float) -> Callable[[], None]:
    """One step of the loop a user writes around MuJoCo (read, update, torques, step)."""
    tk = {"k": 0}

    def one() -> None:
        tk["k"] += 1
        q, dq, lam, om = plant.read()
        eps = ctrl.update(tk["k"] * dt, lam, om, dt)
        plant.step(m.torques(q, dq, m.joint_accelerations(q, dq, eps)))

    return one


def torque_ratios(step: dict[str, Any], rtf: dict[str, Any]) -> dict[str, float]:
    """The figures quoted for the torque path (rows of the same run)."""
    a = step["torque: computed-torque step (documented loop + torques)"]["median_us"]
    b = step["torque: bare Pinocchio (6 calls + rnea)"]["median_us"]
    f = step["torque: fused step (FastLoop.step + torques)"]["median_us"]
    out = {
        "ur5: computed-torque step / bare Pinocchio (+ rnea)": a / b,
        "ur5: fused computed-torque step / bare Pinocchio (+ rnea)": f / b,
    }
    for k, val in rtf.items():
        if k.endswith("rtf"):
            out[f"ur5: {k}"] = float(val)
        elif isinstance(val, dict):
            out[f"ur5: {k} [µs]"] = float(val["median_us"])
    return out


def main() -> int:
    """Run the torque benchmarks alone and print them (``python -m benchmarks.torque``)."""
    import json
    import os

    from benchmarks.run import interleaved

    step = torque_step_benchmarks(20000, interleaved)
    rtf = mujoco_rtf(3, interleaved)
    for k, val in step.items():
        print(f"{k:60} {val['median_us']:9.2f} {val['p99_us']:9.2f}")
    for k, val in torque_ratios(step, rtf).items():
        print(f"{k:60} {val:9.3g}")
    print(json.dumps({"loadavg": [round(x, 2) for x in os.getloadavg()]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
