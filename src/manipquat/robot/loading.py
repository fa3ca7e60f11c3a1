"""Where robots come from: URDF files, the packaged wrist, example-robot-data, and geometry.

No network at any time: example-robot-data's files are found in its installed distribution.
Every URDF of it has a name (:func:`example_robot_names`): the robots of
:data:`EXAMPLE_ROBOTS` with their known tool frame, home posture and limits, and every other
file under its file name (``kinova``, ``z1``, ``xarm7``, ``so100``, ``talos_left_arm``,
``ur5_joint_limited``, ...), whose end frame is found in the model (:func:`default_end`).
Pinocchio calls: ``pin.buildModelFromUrdf(path)`` for the kinematic model and, on demand,
``pin.buildGeomFromUrdf(model, path, pin.GeometryType.VISUAL | COLLISION, package_dirs=...)``.
"""

from __future__ import annotations

import functools
import importlib.metadata
import importlib.resources
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pinocchio as pin

from ..exceptions import (
    FrameNotFoundError,
    RobotFileNotFoundError,
    RobotModelError,
    UnknownRobotError,
)

__all__ = [
    "EXAMPLE_ROBOTS",
    "default_end",
    "erd_share",
    "example_robot",
    "example_robot_args",
    "example_robot_names",
    "frame_index",
    "load_geometry",
    "load_model",
]


@dataclass(frozen=True)
class _ErdRobot:
    path: str  # relative to cmeel.prefix/share
    frame: str | None  # None: default_end of the model
    locked: tuple[str, ...] | None  # None: the joints that do not move the frame
    reference: Mapping[str, float] | None  # None: 0 clipped into the limits
    accel: float | Mapping[str, float] | None  # None: DEFAULT_ACCEL_LIMIT
    doc: str


_ROBOTS = "example-robot-data/robots"


_UR_HOME = {
    "shoulder_pan_joint": 0.0,
    "shoulder_lift_joint": -math.pi / 2,
    "elbow_joint": math.pi / 2,
    "wrist_1_joint": -math.pi / 2,
    "wrist_2_joint": -math.pi / 2,
    "wrist_3_joint": 0.0,
}
# Not a datasheet figure: URDFs carry no acceleration limits; a round value of
# the order of the UR controllers' default joint acceleration.
_UR_ACCEL = 15.0


def _ur(model: str) -> _ErdRobot:
    return _ErdRobot(
        f"example-robot-data/robots/ur_description/urdf/{model}_robot.urdf",
        "tool0",
        (),
        _UR_HOME,
        _UR_ACCEL,
        f"Universal Robots {model.upper()}, 6 revolute joints",
    )


EXAMPLE_ROBOTS: dict[str, _ErdRobot] = {
    "ur3": _ur("ur3"),
    "ur5": _ur("ur5"),
    "ur10": _ur("ur10"),
    "panda": _ErdRobot(
        "example-robot-data/robots/panda_description/urdf/panda.urdf",
        "panda_hand",
        ("panda_finger_joint1", "panda_finger_joint2"),
        {
            "panda_joint1": 0.0,
            "panda_joint2": -math.pi / 4,
            "panda_joint3": 0.0,
            "panda_joint4": -3 * math.pi / 4,
            "panda_joint5": 0.0,
            "panda_joint6": math.pi / 2,
            "panda_joint7": math.pi / 4,
            "panda_finger_joint1": 0.0,
            "panda_finger_joint2": 0.0,
        },
        # Franka Emika Panda datasheet joint acceleration limits [rad/s²]
        {
            "panda_joint1": 15.0,
            "panda_joint2": 7.5,
            "panda_joint3": 10.0,
            "panda_joint4": 12.5,
            "panda_joint5": 15.0,
            "panda_joint6": 20.0,
            "panda_joint7": 20.0,
        },
        "Franka Emika Panda, 7 revolute joints (fingers locked)",
    ),
    "z1": _ErdRobot(
        f"{_ROBOTS}/z1_description/urdf/z1.urdf",
        "link06",  # the gripper's fixed half (gripperStator) has the same axes
        ("jointGripper",),
        # example-robot-data's "arm_up" (z1.srdf)
        {"joint2": 0.26178, "joint3": -0.26178},
        None,
        "Unitree Z1, 6 revolute joints (gripper jaw locked)",
    ),
    "kinova": _ErdRobot(
        f"{_ROBOTS}/kinova_description/robots/kinova.urdf",
        "j2s6s200_end_effector",
        (),
        # example-robot-data's "arm_up" (kinova.srdf), joint 3 as +3π/2 (its range is
        # 0.33..5.95 rad; the file's −π/2 is the same angle)
        {
            "j2s6s200_joint_1": 1.5707,
            "j2s6s200_joint_2": 2.618,
            "j2s6s200_joint_3": 3 * math.pi / 2,
            "j2s6s200_joint_4": 3.1415,
            "j2s6s200_joint_5": 2.618,
            "j2s6s200_joint_6": 0.0,
        },
        None,
        "Kinova Jaco j2s6s200, 6 revolute joints (three of them continuous)",
    ),
    "xarm7": _ErdRobot(
        f"{_ROBOTS}/xarm_description/urdf/xarm7.urdf",
        "link_eef",
        (),
        {"joint4": math.pi / 2, "joint6": math.pi / 2},  # off the singular zero (straight up)
        None,
        "UFactory xArm7, 7 revolute joints",
    ),
}
"""Robots of example-robot-data with a known tool frame, home posture and limits.

Defaults: frame ``tool0`` (UR) / ``panda_hand`` (Panda) / ``link06`` (z1) /
``j2s6s200_end_effector`` (Kinova) / ``link_eef`` (xArm7); reference ("home") posture UR
(0, −π/2, π/2, −π/2, −π/2, 0), Panda (0, −π/4, 0, −3π/4, 0, π/2, π/4), z1 and Kinova
example-robot-data's "arm_up", xArm7 joints 4 and 6 at π/2; acceleration limits UR 15
rad/s² (a round value; the URDF has none), Panda the datasheet values (15, 7.5, 10, 12.5,
15, 20, 20) rad/s², the others ``DEFAULT_ACCEL_LIMIT``. Panda's two finger joints and z1's
gripper jaw are locked unless ``locked_joints``/``controlled_joints`` say otherwise. Every
other URDF of example-robot-data loads too (:func:`example_robot_names`), with the end frame
of :func:`default_end` and the joints that do not move it locked.
"""


def load_model(path: Path) -> Any:
    """``pin.buildModelFromUrdf(path)`` with our errors.

    Raises:
        RobotFileNotFoundError: ``path`` is not a file.
        RobotModelError: Pinocchio cannot build a model from it.
    """
    if not path.is_file():
        raise RobotFileNotFoundError(str(path), "no such file")
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (ValueError, RuntimeError) as exc:
        raise RobotModelError(f"cannot build a Pinocchio model from {str(path)!r}: {exc}") from exc
    _rename_shared_joint_frames(model)
    return model


def _rename_shared_joint_frames(model: Any) -> None:
    """Make the frame names Pinocchio would see twice unique.

    Its reduced-model builder refuses to lock any joint otherwise ("Several frames match the
    filter"). A URDF link attached by a fixed joint of the same name (z1's
    ``gripperStator``): the fixed joint's frame becomes ``<name>_joint`` and the link keeps
    its name. A movable joint named as a link (so100's ``gripper``): the link's frame becomes
    ``<name>_link``, since the joint keeps its name (a locked joint's frame is named after
    the joint).
    """
    frames = model.frames
    names = [str(f.name) for f in frames]
    taken = set(names)
    body = pin.FrameType.BODY
    for i, f in enumerate(frames):
        if names.count(names[i]) < 2:
            continue
        kinds = {g.type for n, g in zip(names, frames, strict=True) if n == names[i]}
        if f.type == pin.FrameType.FIXED_JOINT and body in kinds:
            suffix = "_joint"
        elif f.type == body and pin.FrameType.JOINT in kinds:
            suffix = "_link"
        else:
            continue
        new, k = names[i] + suffix, 2
        while new in taken:
            new, k = f"{names[i]}{suffix}{k}", k + 1
        taken.add(new)
        f.name = new
        model.frames[i] = f


def wrist_model() -> tuple[Any, Path | None]:
    """The packaged paper wrist ``manipquat/data/wrist3r.urdf``: (model, its path or None).

    The path is the file inside the installed package when the package lies on the file
    system (geometry can then be loaded from it), and None for a zipped package (only a
    temporary copy exists, removed after loading).
    """
    res = importlib.resources.files("manipquat").joinpath("data/wrist3r.urdf")
    with importlib.resources.as_file(res) as p:
        model = load_model(Path(p))
    return model, (Path(str(res)) if isinstance(res, Path) else None)


def erd_share() -> Path:
    """The ``cmeel.prefix/share`` directory of the installed example-robot-data.

    Raises:
        RobotModelError: example-robot-data is not installed.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise RobotModelError(
            "example-robot-data is not installed (pip install example-robot-data)"
        ) from None
    return Path(str(dist.locate_file("cmeel.prefix/share")))


def example_robot_names() -> list[str]:
    """The names :meth:`Manipulator.from_example_robot_data` accepts, sorted.

    The keys of :data:`EXAMPLE_ROBOTS`, and one name per other URDF file of the installed
    example-robot-data: the file name without ``.urdf`` and a ``_robot`` ending, lower
    case, ``-`` as ``_`` (a name two folders share is prefixed with its folder's).

    Raises:
        RobotModelError: example-robot-data is not installed.
    """
    return sorted(_catalogue(erd_share()))


@functools.lru_cache(maxsize=4)
def _catalogue(share: Path) -> dict[str, _ErdRobot]:
    found: dict[str, list[Path]] = {}
    robots = share / _ROBOTS
    known = {spec.path for spec in EXAMPLE_ROBOTS.values()}
    for path in sorted(robots.glob("*/**/*.urdf")):
        if str(path.relative_to(share)) in known:
            continue
        stem = path.stem.lower().replace("-", "_").removesuffix("_robot")
        found.setdefault(stem, []).append(path)
    out: dict[str, _ErdRobot] = dict(EXAMPLE_ROBOTS)
    for stem, paths in found.items():
        for path in paths:
            folder = path.relative_to(robots).parts[0].removesuffix("_description")
            key = stem if len(paths) == 1 else f"{folder.lower()}_{stem}"
            if key in out:
                continue
            rel = str(path.relative_to(share))
            out[key] = _ErdRobot(rel, None, None, None, None, f"{folder}: {path.name}")
    return out


def example_robot(name: str) -> tuple[str, _ErdRobot, Any, Path, Path]:
    """(key, spec, model, URDF path, share directory) of a robot of :func:`example_robot_names`.

    Raises:
        UnknownRobotError: ``name`` (case-insensitive) is not known; the message lists them.
        RobotModelError: example-robot-data is not installed, or the file is not a model.
    """
    key = str(name).lower().replace("-", "_")
    share = erd_share()
    robots = _catalogue(share)
    if key not in robots:
        raise UnknownRobotError(str(name), sorted(robots))
    spec = robots[key]
    path = share / spec.path
    return key, spec, load_model(path), path, share


def example_robot_args(
    name: str,
    frame: str | None,
    locked_joints: Any,
    controlled_joints: Any,
    reference_q: Any,
    accel_limit: Any,
) -> tuple[Any, str, dict[str, Any]]:
    """(model, frame, keyword arguments of Manipulator) for a robot of example-robot-data.

    Defaults where the arguments are None: the robot's (:data:`EXAMPLE_ROBOTS`), or for the
    other files the frame of :func:`default_end` and the joints that do not move the frame
    locked.

    Raises:
        UnknownRobotError: ``name`` is not known (the message lists the names).
        FrameNotFoundError: ``frame`` is not in the model (the message lists the frames).
        RobotModelError: example-robot-data is not installed, or no default end frame.
    """
    key, spec, model, path, share = example_robot(name)
    if frame is None:
        frame = spec.frame if spec.frame is not None else default_end(model, key)
    if not model.existFrame(frame):
        raise FrameNotFoundError(frame, [str(f.name) for f in model.frames])
    if locked_joints is None and controlled_joints is None:
        if spec.locked is not None:
            locked_joints = spec.locked
        else:
            controlled_joints = moving_joints(model, frame_index(model, frame))
    if reference_q is None and spec.reference is not None:
        reference_q = dict(spec.reference)
    kwargs = {
        "locked_joints": locked_joints,
        "controlled_joints": controlled_joints,
        "reference_q": reference_q,
        "accel_limit": spec.accel if accel_limit is None else accel_limit,
        "urdf_path": path,
        "package_dirs": [share],
        "name": key,
    }
    return model, frame, kwargs


def default_end(model: Any, name: str | None = None) -> str:
    """The end frame of the arm in ``model``: the last link of its serial chain.

    From the base, the chain runs while each joint carries exactly one next joint; with at
    least 3 joints on it, and fewer joints beyond it than on it, the end is the last link
    (``BODY`` frame) its last joint carries, so that a gripper or a hand that branches off
    (Panda's fingers) is not part of it. Otherwise (a tree from the base: legs, two arms)
    it is the last link of the deepest chain, when only one chain is the deepest. A chain
    that ends in a gripper jaw (a last joint or its link named ``*gripper*``, ``*jaw*`` or
    ``*finger*``: so100) ends before it, at the link the jaw's joint hangs from (the jaw is
    then locked). Of the links a joint carries, one named ``*end_effector*``, ``*tool*``,
    ``*tcp*``, ``*eef*`` or ``*ee*`` is preferred, and a finger's link is the last choice.

    Args:
        model: the Pinocchio model.
        name: the robot's name in the error message (default ``model.name``).

    Raises:
        RobotModelError: no such chain (the message lists the candidate end frames).
    """
    who = model.name if name is None else name
    children: dict[int, list[int]] = {i: [] for i in range(model.njoints)}
    for i in range(1, model.njoints):
        children[int(model.parents[i])].append(i)
    chain, j = [], 0
    while len(children[j]) == 1:
        j = children[j][0]
        chain.append(j)
    if len(chain) >= 3 and model.njoints - 1 - len(chain) < len(chain):
        if len(chain) >= 4 and _is_jaw(model, chain[-1]):
            return _last_link(model, chain[-2])
        return _last_link(model, chain[-1])
    leaves = [i for i in range(1, model.njoints) if not children[i]]
    depth = {i: len(list(model.supports[i])) - 1 for i in leaves}
    deepest = max(depth.values(), default=0)
    ends = [i for i in leaves if depth[i] == deepest]
    if len(ends) == 1 and deepest >= 3:
        end = ends[0]
        if deepest >= 4 and _is_jaw(model, end):
            end = int(model.parents[end])
        return _last_link(model, end)
    if model.njoints <= 1:
        raise RobotModelError(f"{who}: the model has no joints, so no arm to control")
    raise RobotModelError(
        f"{who}: no single serial chain of 3 or more joints from the base; "
        "choose the end frame with frame=..., e.g. one of: "
        + ", ".join(_last_link(model, i) for i in (ends or leaves))
    )


_JAW = re.compile(r"gripper|jaw|finger", re.IGNORECASE)
_TOOL = re.compile(r"end_?effector|tool|tcp|eef|(^|_)ee($|_)", re.IGNORECASE)
_FINGER = re.compile(r"finger|jaw", re.IGNORECASE)


def _is_jaw(model: Any, joint: int) -> bool:
    """Whether ``joint`` moves a gripper jaw (its name, or the names of all links it carries)."""
    if _JAW.search(str(model.names[joint])):
        return True
    links = [str(f.name) for f in model.frames
             if int(f.parentJoint) == joint and f.type == pin.FrameType.BODY]  # fmt: skip
    return bool(links) and all(_FINGER.search(n) for n in links)


def frame_index(model: Any, frame: str) -> int:
    """The index of the frame named ``frame`` (``model.getFrameId``).

    A URDF link attached by a fixed joint of the same name gives two frames of that name
    (the joint's and the link's, at the same place): the link's (``BODY``) is taken.
    """
    ids = [i for i, f in enumerate(model.frames) if f.name == frame]
    if len(ids) > 1:
        body = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
        return body[0] if body else ids[-1]
    return int(model.getFrameId(frame))


def _last_link(model: Any, joint: int) -> str:
    """The end link ``joint`` carries.

    The last BODY frame named like a tool, else the last that is not a finger's, else the
    last (else the joint's own frame).
    """
    names = [
        str(f.name)
        for f in model.frames
        if int(f.parentJoint) == joint and f.type == pin.FrameType.BODY
    ]
    tools = [n for n in names if _TOOL.search(n)]
    others = [n for n in names if not _FINGER.search(n)]
    for pick in (tools, others, names):
        if pick:
            return pick[-1]
    return str(model.names[joint])


def moving_joints(model: Any, frame_id: int) -> list[str]:
    """The joints of ``model`` that move the frame ``frame_id`` (its parent's supports)."""
    support = list(model.supports[int(model.frames[frame_id].parentJoint)])[1:]
    return [str(model.names[j]) for j in support]


def load_geometry(
    full_model: Any, urdf_path: Path | None, kind: Any, package_dirs: list[str], name: str
) -> Any:
    """``pin.buildGeomFromUrdf`` of the FULL model, ``kind`` = ``pin.GeometryType.*``.

    Raises:
        RobotModelError: no URDF path is known, or a mesh cannot be loaded.
    """
    if urdf_path is None:
        raise RobotModelError(
            f"{name}: no URDF path known, so no geometry can be loaded "
            "(build the Manipulator with from_urdf / wrist / from_example_robot_data)"
        )
    try:
        return pin.buildGeomFromUrdf(full_model, str(urdf_path), kind, package_dirs=package_dirs)
    except (ValueError, RuntimeError, OSError) as exc:
        raise RobotModelError(
            f"cannot load geometry of {str(urdf_path)!r} (package_dirs={package_dirs}): {exc}"
        ) from exc
