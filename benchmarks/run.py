"""Run every manipquat benchmark and print one table (and, with --json, write it as JSON).

Usage (from the repository root)::

    python -m benchmarks.run            # all benchmarks, ~3 min
    python -m benchmarks.run --quick    # fewer samples
    python -m benchmarks.run --json out.json

Per-step figures are medians and p99 of single-iteration timings
(``time.perf_counter_ns``). Ratios are measured side by side in the same run:
the compared callables are interleaved round-robin, so machine load affects
both alike. Every figure is stored with the machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:  # `python benchmarks/run.py` from the root
    sys.path.insert(0, str(HERE.parent))

from benchmarks import baselines  # noqa: E402
from benchmarks.pose import pose_benchmarks, pose_ratios  # noqa: E402
from benchmarks.torque import mujoco_rtf, torque_ratios, torque_step_benchmarks  # noqa: E402
from manipquat.cli._args import guarded  # noqa: E402
from manipquat.cli._files import JSON_MARK, check_output  # noqa: E402


def machine() -> dict[str, Any]:
    """Platform, CPU, cores, versions and load average."""
    import pinocchio as pin

    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "loadavg": [round(x, 2) for x in load],
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def interleaved(
    fns: dict[str, Callable[[], Any]], n: int, warm: int = 200, block: int = 1
) -> dict[str, Any]:
    """Time each callable n times, round-robin; returns median/p99 [µs] per name.

    ``block = 1``: every sample is one call, and the other callables run between
    two calls of the same one (caches and branch predictors are cold: a
    pessimistic per-call figure). ``block > 1``: every sample is the mean of
    ``block`` consecutive calls (a loop in steady state, as a 1 kHz controller
    runs it); the callables still alternate block by block, so load drifts
    affect all alike.
    """
    for f in fns.values():
        for _ in range(warm):
            f()
    samples: dict[str, list[float]] = {k: [] for k in fns}
    items = list(fns.items())
    clock = time.perf_counter_ns
    reps = range(block)
    for _ in range(max(1, n // block)):
        for name, f in items:
            t0 = clock()
            for _ in reps:
                f()
            samples[name].append((clock() - t0) / block)
    out = {}
    for name, s in samples.items():
        a = np.sort(np.array(s, dtype=float)) / 1000.0
        out[name] = {
            "median_us": float(np.median(a)),
            "p99_us": float(a[int(0.99 * (len(a) - 1))]),
            "n": len(a),
        }
    return out


# ---------------------------------------------------------------------------
# Per-step benchmarks
# ---------------------------------------------------------------------------


def _robot(name: str, **kw: Any) -> Any:
    from manipquat import Manipulator

    if name == "wrist":
        return Manipulator.wrist(**kw)
    return Manipulator.from_example_robot_data(name, **kw)


def step_benchmarks(name: str, n: int) -> dict[str, Any]:
    """User-loop step, its parts, the proposed controller kernel, and the baselines."""
    import pinocchio as pin

    from manipquat import OrientationController
    from manipquat.programs import PlaneEulerTurn
    from manipquat.sim.fast import FastLoop

    m = _robot(name)
    q0 = m.reference_q + 0.1 if name != "wrist" else np.array([0.3, 0.2, -0.4])
    dq0 = np.full(m.nq, 0.2)
    lam0 = m.end_link(q0, dq0).lam
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 2.0, start=lam0)
    dt = 1e-3
    # A trajectory of distinct states (so no call hits a cache of the previous one).
    rng = np.random.default_rng(0)
    total = 4 * (n + 400)
    qs = [q0 + 1e-3 * rng.standard_normal(m.nq) for _ in range(512)]
    dqs = [dq0 + 1e-3 * rng.standard_normal(m.nq) for _ in range(512)]
    del total

    ctrl = OrientationController(prog, 4.0, 8.0)
    ctrl.reset(0.0, lam0, m.end_link(q0, dq0).omega_body)
    # the same loop without numba (plain-float paths)
    mp = _robot(name, backend="python")
    ctrl2 = OrientationController(prog, 4.0, 8.0, backend="python")
    ctrl2.reset(0.0, lam0, mp.end_link(q0, dq0).omega_body)
    ctrl4 = OrientationController(prog, 4.0, 8.0)
    ctrl4.reset(0.0, lam0, m.end_link(q0, dq0).omega_body)
    loop = FastLoop(m, ctrl4)
    backend = loop.backend
    ctrl5 = OrientationController(prog, 4.0, 8.0, backend="python")
    ctrl5.reset(0.0, lam0, mp.end_link(q0, dq0).omega_body)
    loop_py = FastLoop(mp, ctrl5, backend="python")
    st = {"i": 0, "t": 0.0, "tf": 0.0}

    def nxt() -> tuple[Any, Any]:
        i = st["i"] = (st["i"] + 1) & 511
        return qs[i], dqs[i]

    def next_t() -> float:
        st["tl"] = st.get("tl", 0.0) + dt
        return st["tl"]

    def user_loop() -> None:  # the documented loop, as the README shows it
        q, dq = nxt()
        s = m.end_link(q, dq)
        st["t"] += dt
        eps = ctrl.update(st["t"], s.lam, s.omega_body, dt)
        m.joint_accelerations(q, dq, eps)

    def user_loop_python() -> None:  # the same loop with backend="python" (no numba)
        q, dq = nxt()
        s = mp.end_link(q, dq)
        st["tf"] += dt
        eps = ctrl2.update(st["tf"], s.lam, s.omega_body, dt)
        mp.joint_accelerations(q, dq, eps)

    def kin_and_map() -> None:
        q, dq = nxt()
        m.end_link(q, dq)
        m.joint_accelerations(q, dq, np.array((0.1, 0.2, 0.3)))

    def end_link() -> None:
        q, dq = nxt()
        m.end_link(q, dq)

    md = m.model
    # what a user calls: FK + frame Jacobian + velocity + drift
    bare_pinocchio = baselines.bare_calls(m, m.data, nxt)

    d1 = md.createData()

    def bare_one_pass() -> None:  # the one Pinocchio call end_link makes (numba backend)
        q, dq = nxt()
        pin.computeJointJacobiansTimeVariation(md, d1, q, dq)

    def ctrl_update(**kw: Any) -> Callable[[], Any]:
        c = OrientationController(prog, 4.0, 8.0, **kw)
        c.reset(0.0, lam0, m.end_link(q0, dq0).omega_body)
        tt = {"t": 0.0}

        def call() -> None:
            tt["t"] += dt
            c.update(tt["t"], lam0, dq0[:3], dt)

        return call

    # the monitoring reads of a controller in the middle of a run
    cm = OrientationController(prog, 4.0, 8.0)
    cm.reset(0.0, lam0, m.end_link(q0, dq0).omega_body)
    for i in range(100):
        cm.update(i * dt, lam0, dq0[:3], dt)

    fns: dict[str, Callable[[], Any]] = {
        "bare_pinocchio": bare_pinocchio,
        "bare_pinocchio (one pass)": bare_one_pass,
        "end_link": end_link,
        "end_link+joint_accelerations": kin_and_map,
        f"documented loop ({m.backend})": user_loop,
        "documented loop (python)": user_loop_python,
        f"FastLoop.step (fused, {backend})": lambda: loop.step(next_t(), *nxt(), dt),
        "FastLoop.step (fused, python)": lambda: loop_py.step(next_t(), *nxt(), dt),
    }
    nb = baselines.NumpyStep(m.model, m.frame_id, prog, 4.0, 8.0, q0, dq0)
    fns["numpy baseline step"] = lambda: nb.step(*nxt(), dt)
    if name != "wrist":
        try:
            pk = baselines.PinkStep(m.model, m.frame, q0, lam0)
            fns["pink solve_ik step"] = lambda: pk.step(nxt()[0], dt)
        except ImportError:
            pass
    res = interleaved(fns, n)
    # the step callables again as loops in steady state (blocks of 50 consecutive calls)
    steady = {k: f for k, f in fns.items() if k.startswith(("bare", "documented", "FastLoop"))}
    res.update({f"{k} [steady]": val for k, val in interleaved(steady, 20 * n, block=50).items()})
    # OrientationController.update alone, its three paths side by side
    ctrls = {
        "ctrl.update": ctrl_update(),
        "ctrl.update (python)": ctrl_update(backend="python"),
        "ctrl.update (reference, fast=False)": ctrl_update(fast=False),
        "ctrl.health (one read)": lambda: cm.health,
        "ctrl.error (one read)": lambda: cm.error,
    }
    res.update(interleaved(ctrls, max(n // 4, 500)))
    if name == "ur5":  # the full-pose loop and its bare Pinocchio calls (benchmarks/pose.py)
        res.update(pose_benchmarks(n, interleaved))
    return res


# ---------------------------------------------------------------------------
# Simulation and batch
# ---------------------------------------------------------------------------


def rtf_benchmarks(name: str, repeats: int) -> dict[str, Any]:
    """Real-time factor of a 10 s run at 1 kHz: simulate_fast, and simulate(sampled) for 1 s."""
    from manipquat import OrientationController, simulate
    from manipquat.programs import PlaneEulerTurn
    from manipquat.sim.fast import simulate_fast

    m = _robot(name)
    q0 = m.reference_q + 0.1 if name != "wrist" else np.array([0.3, 0.2, -0.4])
    dq0 = np.full(m.nq, 0.1)
    prog = PlaneEulerTurn.about_axis([0.3, 0.4, 1.0], 1.0, 2.0, start=m.end_link(q0, dq0).lam)

    def run(backend: str) -> float:
        t = time.perf_counter()
        simulate_fast(m, OrientationController(prog, 4.0, 8.0), q0, dq0, duration=10.0, dt=1e-3,
                      backend=backend)  # fmt: skip
        return time.perf_counter() - t

    backends = ["python"]
    try:
        import numba  # noqa: F401

        backends.append("numba")
        simulate_fast(m, OrientationController(prog, 4.0, 8.0), q0, dq0, duration=0.01,
                      backend="numba")  # compile or load the cached kernel  # fmt: skip
    except ImportError:
        pass
    walls: dict[str, list[float]] = {b: [] for b in backends}
    ref = []
    for _ in range(repeats):
        for b in backends:
            walls[b].append(run(b))
        t = time.perf_counter()
        simulate(m, OrientationController(prog, 4.0, 8.0), q0, dq0, duration=1.0, dt=1e-3,
                 mode="sampled")  # fmt: skip
        ref.append((time.perf_counter() - t) * 10.0)
    wr = float(np.median(ref))
    out: dict[str, Any] = {"simulate(sampled) rtf": 10.0 / wr}
    for b in backends:
        w = float(np.median(walls[b]))
        out[f"simulate_fast[{b}] rtf"] = 10.0 / w
        out[f"simulate_fast[{b}] us_per_step"] = w / 10_000 * 1e6
    best = max(out[f"simulate_fast[{b}] rtf"] for b in backends)
    out["simulate_fast rtf"] = best
    out["speedup"] = best * wr / 10.0
    return out


def batch_benchmark(n_bodies: int, steps: int) -> dict[str, Any]:
    """Body-steps per second of BatchEngine.step (RK4 of law (3.3)) at N bodies."""
    from manipquat import quaternion as Q
    from manipquat.sim.batch import BatchEngine, PlaneEulerTurnBatch

    rng = np.random.default_rng(1)
    n = n_bodies
    progs = PlaneEulerTurnBatch(
        Q.normalize(rng.normal(size=(n, 4))),
        rng.normal(size=(n, 3)),
        rng.uniform(0.3, 2.5, n),
        rng.uniform(0.5, 2.0, n),
    )
    eng = BatchEngine(progs, rng.uniform(2, 6, n), rng.uniform(3, 12, n),
                      Q.normalize(rng.normal(size=(n, 4))))  # fmt: skip
    for _ in range(5):
        eng.step(1e-3)
    ts = []
    for _ in range(steps):
        t0 = time.perf_counter_ns()
        eng.step(1e-3)
        ts.append(time.perf_counter_ns() - t0)
    a = np.sort(np.array(ts, dtype=float)) / 1e3
    med = float(np.median(a))
    # the straightforward numpy alternative: a Python loop over bodies with np ops
    nb = baselines.numpy_batch_step_us(progs, eng, 50)
    out = {
        "N": n,
        "numpy step_median_us": med,
        "numpy step_p99_us": float(a[int(0.99 * (len(a) - 1))]),
        "numpy body_steps_per_s": n / (med * 1e-6),
        "per-body numpy loop body_steps_per_s": 1e6 / nb,
    }
    try:
        from manipquat.sim.batch import simulate_batch

        lam0 = Q.normalize(rng.normal(size=(n, 4)))
        simulate_batch(progs, 4.0, 8.0, lam0, duration=0.01, backend="numba")  # compile/load
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            simulate_batch(progs, 4.0, 8.0, lam0, duration=1.0, dt=1e-3, backend="numba")
            walls.append(time.perf_counter() - t0)
        w = float(np.median(walls))
        out["numba simulate_batch 1000 steps wall_s"] = w
        out["numba body_steps_per_s"] = n * 1000 / w
    except Exception as exc:  # numba is optional
        out["numba"] = f"unavailable: {exc}"
    out["body_steps_per_s"] = max(out["numpy body_steps_per_s"],
                                  out.get("numba body_steps_per_s", 0.0))  # fmt: skip
    return out


# ---------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------


def _fmt_table(results: dict[str, Any]) -> str:
    lines = []
    w = 54
    for robot in ("wrist", "ur5"):
        r = results["step"][robot]
        lines.append(f"\n== one control step, {robot} (µs)")
        lines.append(f"{'':{w}} {'median':>9} {'p99':>9}")
        for k, val in r.items():
            lines.append(f"{k:{w}} {val['median_us']:9.2f} {val['p99_us']:9.2f}")
    lines.append("\n== closed-loop simulation, 10 s at 1 kHz")
    for robot in ("wrist", "ur5"):
        r = results["rtf"][robot]
        parts = [f"{k.split(' ')[0]} {v:6.1f}x" for k, v in r.items() if k.endswith("] rtf")]
        lines.append(
            f"{robot:6} RTF " + "   ".join(parts)
            + f"   simulate(sampled) {r['simulate(sampled) rtf']:5.1f}x   "
            f"best speed-up {r['speedup']:5.1f}x"
        )  # fmt: skip
    b = results["batch"]
    lines.append(
        f"\n== batch, N = {b['N']} (RK4 of law (3.3), body-steps/s)\n"
        f"numpy engine: step {b['numpy step_median_us']:.0f} µs (p99 "
        f"{b['numpy step_p99_us']:.0f}) = {b['numpy body_steps_per_s']:.3g}\n"
        f"numba kernel: {b.get('numba body_steps_per_s', float('nan')):.3g}\n"
        f"per-body numpy loop (what a user writes): "
        f"{b['per-body numpy loop body_steps_per_s']:.3g}"
    )
    lines.append("\n== ratios (rows of this run, side by side)")
    for k, val in results["ratios"].items():
        lines.append(f"{k:54} {val:10.4g}")
    return "\n".join(lines)


def _fused(r: dict[str, Any]) -> float:
    return float(next(v["median_us"] for k, v in r.items() if k.startswith("FastLoop.step")))


def _documented(r: dict[str, Any], suffix: str = "") -> float:
    """The documented loop with the default backend (numba if installed)."""
    key = f"documented loop (numba){suffix}"
    return float(r[key if key in r else f"documented loop (python){suffix}"]["median_us"])


def _ratios(res: dict[str, Any]) -> dict[str, float]:
    """The figures the README quotes, each a ratio of two rows measured side by side."""
    out: dict[str, float] = {}
    for robot in ("wrist", "ur5"):
        r = res["step"][robot]
        bare = r["bare_pinocchio"]["median_us"]
        bare_s = r["bare_pinocchio [steady]"]["median_us"]
        out[f"{robot}: documented loop / bare Pinocchio"] = _documented(r) / bare
        out[f"{robot}: documented loop / bare Pinocchio, steady"] = (
            _documented(r, " [steady]") / bare_s
        )
        py = r["documented loop (python)"]["median_us"]
        out[f"{robot}: documented loop (python) / bare Pinocchio"] = py / bare
        out[f"{robot}: FastLoop.step / bare Pinocchio"] = _fused(r) / bare
        out[f"{robot}: numpy baseline / documented loop"] = (
            r["numpy baseline step"]["median_us"] / _documented(r)
        )
        if "pink solve_ik step" in r:
            out[f"{robot}: pink solve_ik / documented loop"] = (
                r["pink solve_ik step"]["median_us"] / _documented(r)
            )
        out[f"{robot}: ctrl.health read / ctrl.update"] = (
            r["ctrl.health (one read)"]["median_us"] / r["ctrl.update"]["median_us"]
        )
        out[f"{robot}: simulate_fast real-time factor"] = res["rtf"][robot]["simulate_fast rtf"]
    if "pose: documented loop" in res["step"]["ur5"]:
        out.update(pose_ratios(res["step"]["ur5"]))
    if "torque" in res:  # the computed-torque step and the MuJoCo loops (benchmarks/torque.py)
        out.update(torque_ratios(res["torque"]["step"], res["torque"]["rtf"]))
    out["batch body-steps/s"] = res["batch"]["body_steps_per_s"]
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run all benchmarks; print the table; write JSON. Returns 0."""
    p = argparse.ArgumentParser(prog="manipquat bench", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer samples")
    p.add_argument(
        "--json",
        default=None,
        help="also write the results as JSON to this path (nothing is written by default)",
    )
    p.add_argument("--force", action="store_true", help="replace a file not written by manipquat")
    ns = p.parse_args(argv)
    dest = _json_output(ns.json, ns.force)
    n = 3000 if ns.quick else 20000
    results: dict[str, Any] = {"machine": machine(), "step": {}, "rtf": {}}
    for robot in ("wrist", "ur5"):
        print(f"step benchmarks: {robot} ...", file=sys.stderr)
        results["step"][robot] = step_benchmarks(robot, n)
    for robot in ("wrist", "ur5"):
        print(f"simulation: {robot} ...", file=sys.stderr)
        results["rtf"][robot] = rtf_benchmarks(robot, 1 if ns.quick else 3)
    print("batch ...", file=sys.stderr)
    results["batch"] = batch_benchmark(10_000, 20 if ns.quick else 100)
    print("torques and MuJoCo ...", file=sys.stderr)
    results["torque"] = {"step": torque_step_benchmarks(n, interleaved),
                         "rtf": mujoco_rtf(1 if ns.quick else 3, interleaved)}  # fmt: skip
    results["ratios"] = _ratios(results)
    results["machine"]["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(results["machine"]))
    print(_fmt_table(results))
    if dest is not None:
        dest.write_text(json.dumps({JSON_MARK: "manipquat bench", **results}, indent=2))
        print(f"\nwritten: {dest}")
    return 0


def _json_output(path: str | None, force: bool) -> Path | None:
    """The ``--json`` file, checked before the minutes of measuring (None: not asked).

    The command line's rules (:func:`manipquat.cli._files.check_output`): the folder can be
    written, and an existing file that manipquat did not write is replaced only with --force.
    """
    return None if path is None else check_output(path, option="--json", force=force)


if __name__ == "__main__":
    raise SystemExit(guarded("manipquat bench", main))
