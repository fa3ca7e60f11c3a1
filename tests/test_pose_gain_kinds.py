"""On an arm, each kind of pose gain keeps the pose error on its closed form.

The split gains are tested on UR5 and Panda in tests/test_pose_sim.py; here UR5 (through its
6 x 6 LOCAL Jacobian and the classical drift) and Panda (6 x 7, posture in the null space) run
the two other kinds, dual-number gains
K = k + s k', L = l + s l' (the dual (2.14)/(2.15) laws) and dual-quaternion gains (the general
form, whose closed form is the matrix exponential), with the body and the inertial law.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipquat import Manipulator, simulate
from manipquat import quaternion as quat
from manipquat.control.pose import PoseController
from manipquat.programs.pose import PoseLine
from pose_cases import K_DQ, L_DQ

Q0 = np.array([0.0, -1.2, 1.5, -1.6, -1.4, 0.3])
ARMS = {"ur5": Q0, "panda": np.array([0.0, -0.5, 0.0, -2.2, 0.0, 1.8, 0.8])}
GAINS = {"dual": {"K": (4.0, 1.2), "L": (8.0, -2.0)}, "dual-quaternion": {"K": K_DQ, "L": L_DQ}}


@pytest.fixture(scope="module")
def ur5():
    return Manipulator.from_example_robot_data("ur5")


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request):
    return Manipulator.from_example_robot_data(request.param)


@pytest.mark.parametrize("frame", ["body", "inertial"])
@pytest.mark.parametrize("kind", sorted(GAINS))
def test_arm_pose_error_follows_the_closed_form_for_each_gain_kind(arm, kind, frame):
    """Max |M − closed form| <= 1e-9 over 1 s, while M itself moves by more than 1e-2."""
    q0 = ARMS[arm.name]
    s = arm.end_link(q0, np.zeros(arm.nq))
    lam0 = quat.mul(quat.from_axis_angle([0.6, -0.3, 0.5], 0.3), s.lam)
    pos0 = s.pos + np.array([0.05, -0.04, 0.03])
    lam1 = quat.mul(quat.from_axis_angle([0.0, 0.2, 1.0], 0.5), lam0)
    prog = PoseLine(lam0, pos0, lam1, pos0 + np.array([0.1, 0.08, -0.05]), 1.0, t0=0.1)
    ctrl = PoseController(prog, frame=frame, **GAINS[kind])
    dq0 = 0.1 * np.random.default_rng(1).standard_normal(arm.nq)
    res = simulate(arm, ctrl, q0, dq0, duration=1.0, dt=2e-3)
    assert res.linear.all() and res.n_damped == 0
    assert res.deviation() <= 1e-9
    assert np.abs(res.predicted - res.predicted[0]).max() > 1e-2


def test_a_pose_run_saves_and_loads_back(ur5, tmp_path):
    """A PoseSimResult written by save() reads back equal, as its own class (the load checks
    know the pose arrays), and a step cap guards the pose loop as it does the others."""
    from manipquat.exceptions import ConfigError
    from manipquat.sim.pose import PoseSimResult

    s = ur5.end_link(Q0, np.zeros(6))
    prog = PoseLine(s.lam, s.pos, s.lam, s.pos + np.array([0.05, 0.0, 0.0]), 2.0)
    res = simulate(ur5, PoseController(prog, 8.0, 16.0, 10.0, 25.0), Q0, duration=0.05, dt=5e-3)
    back = PoseSimResult.load(res.save(tmp_path / "pose.npz"))
    assert isinstance(back, PoseSimResult) and back.equals(res)
    with pytest.raises(ConfigError, match="max_steps"):
        simulate(ur5, PoseController(prog, 8.0, 16.0, 10.0, 25.0), Q0, duration=1.0, dt=1e-3,
                 max_steps=10)
