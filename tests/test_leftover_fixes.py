"""Robustness leftovers: argument checks of the torque plant, recovery and re-acquisition state,
``recovery="off"`` and user-built models with repeated frame names.

Properties: every bad argument of RigidBodyDynamics, ModelMismatch, Friction, TorqueChannel and
DynamicsPlant is a one-line error of ours naming it; a recovery starts the clock's and the
gate's re-acquisition runs afresh; ``recovery="off"`` never re-initializes the controller on
its own (a long pause and a drifted prediction raise); a model whose frames repeat a joint's
name can have joints locked.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from manipquat import Manipulator, OrientationController
from manipquat.control import MeasurementGate
from manipquat.exceptions import (
    BadMeasurementError,
    ConfigError,
    InvalidTimeError,
    ManipQuatError,
    RobotModelError,
)
from manipquat.programs import ConstantOrientation
from manipquat.quaternion import from_axis_angle
from manipquat.robot.dynamics import RigidBodyDynamics
from manipquat.sim.dynamics import DynamicsPlant, Friction, ModelMismatch, TorqueChannel


@pytest.fixture(scope="module")
def wrist() -> Manipulator:
    return Manipulator.wrist()


def _one_line_error(exc_info: pytest.ExceptionInfo[BaseException], name: str) -> None:
    """The error is ours, on one line, and names the argument."""
    assert isinstance(exc_info.value, ManipQuatError)
    text = str(exc_info.value)
    assert "\n" not in text and name in text, text


# ---------------------------------------------------------------------- argument checks

BAD_DYNAMICS = [
    ("mass_scale", "x"),
    ("mass_scale", "1.0"),
    ("mass_scale", [1.0, "a", 1.0]),
    ("mass_scale", ["1", "1", "1"]),
    ("mass_scale", True),
    ("mass_scale", math.nan),
    ("mass_scale", -1.0),
    ("mass_scale", 0.0),
    ("mass_scale", [1.0, 1.0]),
    ("mass_scale", [[1.0, 1.0, 1.0]]),
    ("mass_scale", [1.0, [1.0, 2.0], 1.0]),
    ("mass_scale", 1 + 2j),
    ("mass_scale", 10**400),
    ("mass_scale", 1e308),
    ("mass_scale", 5e-324),
    ("payload_com", [1e300, 0.0, 0.0]),
    ("payload_mass", 1e308),
    ("payload_mass", "x"),
    ("payload_mass", math.nan),
    ("payload_mass", -1.0),
    ("payload_mass", [1.0, 2.0]),
    ("payload_com", "x"),
    ("payload_com", [0.0, 0.0]),
    ("payload_com", [math.nan, 0.0, 0.0]),
    ("payload_inertia", "x"),
    ("payload_inertia", np.ones((2, 2))),
    ("payload_inertia", np.full((3, 3), math.nan)),
    ("payload_inertia", -np.eye(3)),
    ("payload_inertia", np.triu(np.ones((3, 3)))),
]


@pytest.mark.parametrize(("name", "value"), BAD_DYNAMICS)
def test_rigid_body_dynamics_refuses_each_bad_argument_by_name(wrist, name, value) -> None:
    """Strings, bools, NaN, negative values, wrong shapes and a non-inertia: our error,
    naming the argument (before: mass_scale="x" was numpy's bare ValueError)."""
    kwargs = {"payload_mass": 0.5, name: value}  # a payload, so that com and inertia count
    with pytest.raises(ManipQuatError) as exc_info:
        RigidBodyDynamics(wrist, **kwargs)
    _one_line_error(exc_info, name)


def test_rigid_body_dynamics_takes_good_arguments_and_refuses_a_non_manipulator(wrist) -> None:
    """Integer, numpy and tuple forms of good values still work; the manipulator is checked."""
    dyn = RigidBodyDynamics(wrist, payload_mass=1, payload_com=(0, 0, 0.1),
                            payload_inertia=np.diag([1e-3, 2e-3, 3e-3]),
                            mass_scale=np.array([1, 2, 3]))  # fmt: skip
    assert dyn.describe()["mass_scale"] == [1.0, 2.0, 3.0]
    with pytest.raises(ConfigError) as exc_info:
        RigidBodyDynamics("wrist")
    _one_line_error(exc_info, "manipulator")


BAD_PARTS = [
    (ModelMismatch, "payload_mass", "x"),
    (ModelMismatch, "payload_mass", -0.1),
    (ModelMismatch, "payload_mass", math.inf),
    (ModelMismatch, "payload_com", (0.0, 0.0)),
    (ModelMismatch, "payload_com", "abc"),
    (ModelMismatch, "payload_com", (0.0, math.nan, 0.0)),
    (ModelMismatch, "mass_scale", "x"),
    (ModelMismatch, "mass_scale", 0.0),
    (ModelMismatch, "mass_scale", (1.0, -1.0, 1.0)),
    (ModelMismatch, "mass_scale", (1.0, "2", 1.0)),
    (ModelMismatch, "mass_scale", 1e308),
    (ModelMismatch, "mass_scale", 5e-324),
    (ModelMismatch, "payload_com", (1e300, 0.0, 0.0)),
    (ModelMismatch, "payload_mass", 1e308),
    (Friction, "viscous", "x"),
    (Friction, "viscous", -1.0),
    (Friction, "coulomb", (0.1, math.nan, 0.1)),
    (Friction, "coulomb", [[0.1, 0.1, 0.1]]),
    (Friction, "smoothing", 0.0),
    (Friction, "smoothing", "fast"),
    (TorqueChannel, "delay", "x"),
    (TorqueChannel, "delay", -1e-3),
    (TorqueChannel, "noise", math.nan),
    (TorqueChannel, "resolution", None),
    (TorqueChannel, "seed", -1),
    (TorqueChannel, "seed", 1.5),
]


@pytest.mark.parametrize(("cls", "name", "value"), BAD_PARTS)
def test_plant_parts_refuse_each_bad_argument_by_name(cls, name, value) -> None:
    """ModelMismatch, Friction, TorqueChannel: a bad field is a ConfigError naming it, raised
    where it is written (before: strings reached numpy or the noise generator)."""
    with pytest.raises(ConfigError) as exc_info:
        cls(**{name: value})
    _one_line_error(exc_info, name)


def test_model_mismatch_random_checks_its_arguments() -> None:
    """ModelMismatch.random: n, seed and spread are checked (before: int("x") raised bare)."""
    for kwargs, name in (({"n": "x"}, "n"), ({"n": 3, "seed": -1}, "seed"),
                         ({"n": 3, "spread": "big"}, "spread"), ({"n": 3, "spread": 1.0},
                                                                 "spread"),
                         ({"n": 10**400}, "n"), ({"n": 10**12}, "n")):  # fmt: skip
        with pytest.raises(ConfigError) as exc_info:
            ModelMismatch.random(**kwargs)
        _one_line_error(exc_info, name)
    mm = ModelMismatch.random(3, 0.2, seed=1)
    assert len(mm.mass_scale) == 3 and all(0.8 <= s <= 1.2 for s in mm.mass_scale)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"mismatch": ModelMismatch(mass_scale=(1.0, 1.0))}, "mismatch.mass_scale"),
        ({"friction": Friction(viscous=(0.1, 0.1))}, "friction.viscous"),
        ({"friction": "sticky"}, "friction"),
        ({"torque": 0.01}, "torque"),
        ({"torque_dt": "x"}, "torque_dt"),
        ({"torque_dt": -1e-3}, "torque_dt"),
        ({"torque_dt": math.nan}, "torque_dt"),
        ({"gravity": "no"}, "gravity"),
    ],
)
def test_dynamics_plant_refuses_each_bad_argument_by_name(wrist, kwargs, name) -> None:
    """DynamicsPlant: wrong lengths per joint, wrong types, bad periods, a non-bool gravity
    (before: gravity="no" silently meant True) are one-line errors of ours naming them."""
    with pytest.raises(ManipQuatError) as exc_info:
        DynamicsPlant(wrist, **kwargs)
    _one_line_error(exc_info, name)


def test_dynamics_plant_refuses_a_non_manipulator() -> None:
    """A plant of something that is no Manipulator: our error (before: AttributeError)."""
    with pytest.raises(ConfigError) as exc_info:
        DynamicsPlant("wrist")
    _one_line_error(exc_info, "manipulator")


# ---------------------------------------------------------------------- recovery and the runs

DT = 0.01
LAM0 = from_axis_angle([0.0, 0.0, 1.0], 0.3)  # 0.3 rad from the program: |ε| ≈ 1 rad/s²
OFFSET = from_axis_angle([1.0, 0.0, 0.0], 0.8)  # a sensor now 0.8 rad off, for good
ZERO = np.zeros(3)


def _started(n: int = 5, **kwargs) -> OrientationController:
    """A controller holding the identity, after n accepted updates at t = 0, DT, ..."""
    c = OrientationController(ConstantOrientation(), 4.0, 8.0, **kwargs)
    for k in range(n):
        c.update(k * DT, LAM0, ZERO, DT)
    return c


def _recovering_update(c: OrientationController, t: float, lam) -> None:
    """One update at which the controller recovers (its command is made a runaway by an
    eps_runaway below it for that update only)."""
    c.configure(eps_runaway=1e-6)
    c.update(t, lam, ZERO, DT)
    c.configure(eps_runaway=1e5)
    assert c.last_recovered


def test_a_recovery_restarts_the_gate_reacquisition_run() -> None:
    """Rejected samples from before a recovery do not count towards re-acquiring after it:
    with reacquire_after = 3, two offset samples rejected, a recovery at the second, the gate
    re-acquires at the third offset sample after the recovery (before: at the first, on two
    samples rejected against the prediction the recovery replaced)."""
    gate = MeasurementGate(max_attitude_jump=0.2, reacquire_after=3)
    c = _started(on_bad_measurement="hold", gate=gate)
    t = 5 * DT
    c.update(t, OFFSET, ZERO, DT)
    assert c.last_rejected
    _recovering_update(c, t + DT, OFFSET)
    assert c.last_rejected  # the recovery ran on the prediction
    after = [t + k * DT for k in (2, 3, 4)]
    for tk in after:
        c.update(tk, OFFSET, ZERO, DT)
    reacquired = [e[0] for e in c.events if e[1] == "reacquired"]
    assert reacquired == [after[2]]
    assert c.n_recoveries == 2


@pytest.mark.parametrize("fast", [True, False])
def test_a_recovery_restarts_the_clock_reacquisition_run(fast) -> None:
    """Far samples from before a recovery do not re-acquire the clock after it: t = 5.0 and
    5.1 rejected (max_time_gap 1 s), a recovering update at the last time again, then 5.2 is
    rejected too (before: it re-acquired the clock as the third of a run begun before the
    recovery); three new far samples re-acquire."""
    c = _started(fast=fast)
    for t in (5.0, 5.1):
        with pytest.raises(InvalidTimeError, match="max_time_gap"):
            c.update(t, LAM0, ZERO, DT)
    _recovering_update(c, 4 * DT, LAM0)
    for t in (5.2, 5.3):
        with pytest.raises(InvalidTimeError, match="max_time_gap"):
            c.update(t, LAM0, ZERO, DT)
    c.update(5.4, LAM0, ZERO, DT)
    assert c.last_recovered and "clock" in c.events[-1][2] and c.n_recoveries == 2


@pytest.mark.parametrize("fast", [True, False])
def test_recovery_off_does_not_reacquire_the_clock(fast) -> None:
    """recovery="off": every sample after a pause beyond max_time_gap raises and leaves the
    state as it was (before: the third re-initialized the controller, a recovery); reset
    starts it on the new clock."""
    c = _started(recovery="off", fast=fast)
    S = c.S.copy()
    for t in (3.0, 3.001, 3.002, 3.003):
        with pytest.raises(InvalidTimeError, match="recovery='off'"):
            c.update(t, LAM0, ZERO, DT)
    assert np.array_equal(c.S, S, equal_nan=True) and c.n_recoveries == 0
    c.reset(3.004, LAM0)
    c.update(3.004, LAM0, ZERO, DT)
    assert c.health.t == 3.004


def test_recovery_off_raises_where_the_gate_would_reacquire() -> None:
    """recovery="off", tolerant mode: offset samples are held until reacquire_after of them
    agree, then each further agreeing one raises BadMeasurementError and nothing is
    re-initialized (before: the gate re-acquired, a recovery); a sample that agrees with the
    prediction is accepted again."""
    gate = MeasurementGate(max_attitude_jump=0.2, reacquire_after=3)
    c = _started(recovery="off", on_bad_measurement="hold", gate=gate)
    t = 5 * DT
    for k in range(2):
        c.update(t + k * DT, OFFSET, ZERO, DT)
        assert c.last_rejected
    for k in (2, 3):
        with pytest.raises(BadMeasurementError, match="recovery='off'") as exc_info:
            c.update(t + k * DT, OFFSET, ZERO, DT)
        assert exc_info.value.count == k + 1 and exc_info.value.limit == 3
    assert c.n_recoveries == 0 and c.n_rejected == 2
    c.update(t + 4 * DT, LAM0, ZERO, DT)
    assert not c.last_rejected and not c.last_recovered


# ---------------------------------------------------------------------- repeated frame names


def _chain(extra_kind=None) -> pin.Model:
    """Four revolute joints j0..j3 (x, y, z, x) with links link0..link3 and a tool frame; with
    ``extra_kind`` a frame of that type named "j2" on link1, before j2's own frame."""
    m = pin.Model()
    parent = 0
    for i, axis in enumerate("XYZX"):
        jid = m.addJoint(parent, getattr(pin, f"JointModelR{axis}")(),
                         pin.SE3(np.eye(3), np.array([0.0, 0.02, 0.1])), f"j{i}",
                         np.full(1, 10.0), np.full(1, 5.0), np.full(1, -3.0), np.full(1, 3.0))  # fmt: skip
        m.appendBodyToJoint(jid, pin.Inertia.FromBox(1.0, 0.05, 0.05, 0.1), pin.SE3.Identity())
        m.addJointFrame(jid, -1)
        m.addBodyFrame(f"link{i}", jid, pin.SE3.Identity(), -1)
        if i == 1 and extra_kind is not None:
            m.addFrame(
                pin.Frame("j2", jid, m.getFrameId(f"link{i}"), pin.SE3.Identity(), extra_kind)
            )
        parent = jid
    m.addFrame(pin.Frame("tool", parent, m.getFrameId("link3"), pin.SE3(np.eye(3), np.array(
        [0.0, 0.0, 0.05])), pin.FrameType.OP_FRAME))  # fmt: skip
    return m


def test_a_link_named_as_a_joint_can_be_locked_in_a_model_built_by_hand() -> None:
    """A link frame "j2" (on j1) and the joint j2: Pinocchio alone refuses to lock any joint;
    Manipulator(model, ...) locks j0 on a renamed copy (the model given is untouched), with
    the kinematics of the unlocked arm at the reference, for the tool and for "j2" (the link,
    as without locking: it does not turn with j2)."""
    model = _chain(pin.FrameType.BODY)
    names = [str(f.name) for f in model.frames]
    with pytest.raises((RuntimeError, ValueError), match="Several frames"):
        pin.buildReducedModel(model, [1], pin.neutral(model))
    q = np.array([0.4, -0.3, 0.7])
    full_q = np.concatenate(([0.0], q))
    for frame in ("tool", "j2"):
        locked = Manipulator(model, frame, locked_joints=["j0"])
        free = Manipulator(model, frame)
        assert locked.joint_names == ("j1", "j2", "j3") and locked.full_model is model
        lam, lam_free = locked.end_link(q, 0 * q).lam, free.end_link(full_q, 0 * full_q).lam
        assert np.allclose(lam, lam_free, atol=1e-12)
    assert locked.frame == "j2_link"
    assert [str(f.name) for f in model.frames] == names


def test_a_repeated_frame_name_that_cannot_be_renamed_is_named_in_the_error() -> None:
    """An operational frame "j2" before the joint j2 (no rule renames it): locking raises our
    RobotModelError naming the frame and the types that share the name."""
    model = _chain(pin.FrameType.OP_FRAME)
    with pytest.raises(RobotModelError, match="frames share a name") as exc_info:
        Manipulator(model, "tool", locked_joints=["j0"])
    assert "'j2': " in str(exc_info.value) and "OP_FRAME" in str(exc_info.value)
    assert Manipulator(model, "tool").nq == 4  # without locking it loads
