"""Without numba the whole library runs the same kernels as plain Python, to the same numbers.

CI installs numba, so this runs the documented loop in a fresh interpreter with
``MANIPQUAT_DISABLE_NUMBA=1`` (numba is then not even imported) and compares it with the compiled
run of this process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from manipquat.kernels._jit import HAVE_NUMBA

LOOP = """
import json, sys
import numpy as np
import manipquat as mq

manip = mq.Manipulator.from_example_robot_data("ur5")
q, dq = manip.reference_q + 0.1, np.zeros(manip.nq)
program = mq.PlaneEulerTurn.about_axis([0.3, 0.5, 1.0], 1.5, 1.0, start=manip.end_link(q, dq).lam)
ctrl = mq.OrientationController(program, k=4.0, l=8.0, frame=sys.argv[1])
t, dt, eps_all = 0.0, 1e-3, []
for _ in range(300):
    s = manip.end_link(q, dq)
    om = s.omega_body if ctrl.frame == "body" else s.omega_inertial
    eps = ctrl.update(t, s.lam, om, dt)
    ddq = manip.joint_accelerations(q, dq, eps)
    eps_all.append(eps.tolist())
    q, dq, t = q + dq * dt + 0.5 * ddq * dt**2, dq + ddq * dt, t + dt
print(json.dumps({"q": q.tolist(), "eps": eps_all, "backends": [manip.backend, ctrl._engine.backend],
                  "numba_imported": "numba" in sys.modules, "health": ctrl.health.deviation}))
"""


def _run(frame: str, disable: bool) -> dict:
    env = dict(os.environ)
    env.pop("MANIPQUAT_DISABLE_NUMBA", None)
    if disable:
        env["MANIPQUAT_DISABLE_NUMBA"] = "1"
    out = subprocess.run(
        [sys.executable, "-c", LOOP, frame], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba for the compiled side of the comparison")
@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_documented_loop_without_numba_equals_the_compiled_loop(frame):
    """UR5, 300 steps of end_link → update → joint_accelerations: the interpreted kernels (numba
    switched off, not imported) give the compiled run's ε and q to 1e-12, and the error follows
    the closed form in both."""
    py = _run(frame, disable=True)
    nb = _run(frame, disable=False)
    assert py["backends"] == ["python", "python"] and not py["numba_imported"]
    assert nb["backends"] == ["numba", "numba"]
    assert np.abs(np.array(py["eps"]) - np.array(nb["eps"])).max() <= 1e-12
    assert np.abs(np.array(py["q"]) - np.array(nb["q"])).max() <= 1e-12
    assert py["health"] < 1e-3 and nb["health"] < 1e-3
