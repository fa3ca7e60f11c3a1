"""Every arm of the installed example-robot-data loads by name, with a sensible end frame.

The names are the installed files' (nothing is downloaded); an unknown name lists them, an
unknown frame lists the frames; the known robots keep their names and defaults.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manipquat import Manipulator
from manipquat.exceptions import FrameNotFoundError, RobotModelError, UnknownRobotError
from manipquat.robot.loading import EXAMPLE_ROBOTS, default_end, erd_share

ROBOTS = erd_share() / "example-robot-data" / "robots"


def test_every_installed_urdf_has_a_name():
    """One name per URDF file under example-robot-data/robots (the known robots under their
    own names), so that z1, kinova, xarm7, so100, ... all load by name."""
    names = Manipulator.example_robot_names()
    assert names == sorted(names) and len(set(names)) == len(names)
    assert set(EXAMPLE_ROBOTS) <= set(names)
    assert {"z1", "kinova", "xarm7", "so100", "talos_left_arm", "ur5_joint_limited"} <= set(names)
    files = list(ROBOTS.glob("*/**/*.urdf"))
    # ur3.urdf has no robot name (Pinocchio rejects it); "ur3" is the known ur3_robot.urdf
    assert len(names) == len(files) - 1


@pytest.mark.parametrize(
    ("name", "frame", "nq", "locked"),
    [
        ("z1", "link06", 6, ("jointGripper",)),
        ("kinova", "j2s6s200_end_effector", 6, ()),
        ("xarm7", "link_eef", 7, ()),
        ("so100", "gripper_link", 5, ("gripper",)),
        ("so101", "gripper_frame_link", 5, ("gripper",)),
        ("talos_left_arm", "wrist_left_ft_tool_link", 6, ("gripper_left_joint",)),
        ("panda_collision", "panda_hand_tcp", 7, ("panda_finger_joint1", "panda_finger_joint2")),
    ],
)
def test_arms_load_by_name_with_their_end_frame(name, frame, nq, locked):
    """The robot's own tool frame, or the last link of the serial chain (a gripper branch
    locked: Panda's fingers); the frame is the one Pinocchio's model has by that name."""
    m = Manipulator.from_example_robot_data(name)
    assert (m.frame, m.nq, m.locked_joint_names) == (frame, nq, locked)
    assert m.urdf_path is not None and m.urdf_path.is_file()
    s = m.end_link(m.reference_q, np.zeros(m.nq))
    d = m.model.createData()
    pin.framesForwardKinematics(m.model, d, m._coords.to_pin(m.reference_q))
    np.testing.assert_allclose(s.rotation, d.oMf[m.frame_id].rotation, atol=1e-12)


@pytest.mark.parametrize("name", ["z1", "kinova", "xarm7"])
def test_new_known_robots_have_a_regular_home(name):
    """The home postures given for z1, Kinova and xArm7 are inside the limits and regular."""
    m = Manipulator.from_example_robot_data(name)
    q = m.reference_q
    assert ((m.lower <= q) & (q <= m.upper)).all()
    assert m.end_link(q, np.zeros(m.nq)).singularity > 0.5


def test_unknown_names_and_frames_list_the_choices():
    """An unknown name lists every available name; an unknown frame lists the model's frames;
    a robot with no single chain (a quadruped) asks for the frame and names candidates."""
    with pytest.raises(UnknownRobotError) as exc:
        Manipulator.from_example_robot_data("iiwa14")
    assert "z1" in str(exc.value) and "kinova" in str(exc.value)
    assert exc.value.choices == Manipulator.example_robot_names()
    with pytest.raises(FrameNotFoundError) as fexc:
        Manipulator.from_example_robot_data("z1", frame="tool0")
    assert "gripperStator" in str(fexc.value) and "link06" in fexc.value.choices
    assert len(set(fexc.value.choices)) == len(fexc.value.choices)  # each frame name once
    with pytest.raises(RobotModelError, match="frame=") as rexc:
        Manipulator.from_example_robot_data("solo12")
    assert "FL_FOOT" in str(rexc.value) and str(rexc.value).startswith("solo12:")
    with pytest.raises(RobotModelError, match=r"^iris_simple: .*no joints") as iexc:
        Manipulator.from_example_robot_data("iris_simple")
    assert not str(iexc.value).rstrip().endswith(":")
    leg = Manipulator.from_example_robot_data("solo12", frame="FL_FOOT")
    assert leg.nq == 3 and len(leg.locked_joint_names) == 9  # the other legs locked


@pytest.mark.parametrize(
    ("name", "frame", "arm"),
    [
        ("b1_z1", "gripperStator", [f"joint{i}" for i in range(1, 7)]),
        ("anymal_kinova", "j2s6s200_end_effector", [f"j2s6s200_joint_{i}" for i in range(1, 7)]),
    ],
)
def test_an_arm_on_a_legged_base_locks_the_legs_and_ends_at_its_tool(name, frame, arm):
    """An arm on a quadruped: the legs and the gripper are locked, the end is the arm's tool
    frame (before: b1_z1 raised Pinocchio's "Several frames match the filter" while locking
    the legs, and anymal_kinova ended at a finger tip where kinova has its end effector)."""
    m = Manipulator.from_example_robot_data(name)
    assert (m.frame, list(m.joint_names)) == (frame, arm)
    assert m.model.frames[m.frame_id].type == pin.FrameType.BODY


def _joint(name, parent, child, kind="revolute", axis="0 0 1"):
    lim = '<limit lower="-1" upper="1" effort="1" velocity="1"/>' if kind != "fixed" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><axis xyz="{axis}"/>{lim}</joint>')  # fmt: skip


def _three_joint_arm(folder, more_links, more_joints):
    """A URDF: base b, revolute j1 (z), j2 (y), j3 (x) to link l3, then the given extras."""
    links = "".join(f'<link name="{n}"/>' for n in ("b", "l1", "l2", "l3", *more_links))
    joints = (_joint("j1", "b", "l1") + _joint("j2", "l1", "l2", axis="0 1 0")
              + _joint("j3", "l2", "l3", axis="1 0 0"))  # fmt: skip
    joints += "".join(_joint(*j) for j in more_joints)
    path = folder / "arm.urdf"
    path.write_text(f'<robot name="arm">{links}{joints}</robot>')
    return path


def test_a_link_and_a_joint_of_one_name_can_be_locked(tmp_path):
    """A fixed joint named as its link, and a movable joint named as another link, give
    Pinocchio two frames of one name, which its reduced model refused to lock ("Several frames
    match"); from_urdf gives each frame a name of its own and locking works."""
    extra = (("fix", "l3", "grip", "fixed"), ("tcp", "grip", "tcp", "fixed"),
             ("grip", "l3", "jaw", "prismatic"))  # fmt: skip
    path = _three_joint_arm(tmp_path, ("jaw", "grip", "tcp"), extra)
    raw = pin.buildModelFromUrdf(str(path))
    for name in ("tcp", "grip"):
        assert [str(f.name) for f in raw.frames].count(name) == 2
    with pytest.raises((RuntimeError, ValueError), match="Several frames"):  # Pinocchio alone
        pin.buildReducedModel(raw, [raw.getJointId("grip")], pin.neutral(raw))
    m = Manipulator.from_urdf(path, "tcp", locked_joints=["grip"])
    assert m.nq == 3 and m.locked_joint_names == ("grip",)
    assert m.model.frames[m.frame_id].type == pin.FrameType.BODY
    names = [str(f.name) for f in m.full_model.frames]
    assert len(set(names)) == len(names) and "grip_link" in names and "tcp_joint" in names
    assert default_end(m.full_model) == "tcp"  # the jaw is no arm joint; the tool is preferred


def test_default_end_of_a_hand_written_chain(tmp_path):
    """default_end: a 3-joint chain with a 2-finger branch ends at the last link before the
    branch; a frame whose name a fixed joint and its link share is the link's."""
    extra = (("tip", "l3", "tip", "fixed"), ("a", "l3", "f1", "prismatic"),
             ("c", "l3", "f2", "prismatic"))  # fmt: skip
    path = _three_joint_arm(tmp_path, ("f1", "f2", "tip"), extra)
    model = pin.buildModelFromUrdf(str(path))
    assert default_end(model) == "tip"
    m = Manipulator.from_urdf(path, "tip", locked_joints=["a", "c"])
    assert m.model.frames[m.frame_id].type == pin.FrameType.BODY
    assert m.nq == 3
