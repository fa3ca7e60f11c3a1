"""Where robots come from: URDF files, the packaged wrist, example-robot-data, and geometry.

No network at any time: example-robot-data's files are found in its installed distribution.
Pinocchio calls: ``pin.buildModelFromUrdf(path)`` for the kinematic model and, on demand,
``pin.buildGeomFromUrdf(model, path, pin.GeometryType.VISUAL | COLLISION, package_dirs=...)``.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pinocchio as pin

from ..exceptions import RobotFileNotFoundError, RobotModelError, UnknownRobotError

__all__ = ["EXAMPLE_ROBOTS", "erd_share", "example_robot", "load_geometry", "load_model"]


@dataclass(frozen=True)
class _ErdRobot:
    path: str  # relative to cmeel.prefix/share
    frame: str
    locked: tuple[str, ...]
    reference: Mapping[str, float]
    accel: float | Mapping[str, float]
    doc: str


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
}
"""Robots of example-robot-data known to :meth:`Manipulator.from_example_robot_data`.

Defaults: frame ``tool0`` (UR) / ``panda_hand`` (Panda); reference ("home")
posture UR (0, −π/2, π/2, −π/2, −π/2, 0), Panda (0, −π/4, 0, −3π/4, 0, π/2, π/4);
acceleration limits UR 15 rad/s² (a round value; the URDF has none), Panda the
datasheet values (15, 7.5, 10, 12.5, 15, 20, 20) rad/s². Panda's two finger joints
are locked (at 0) unless ``locked_joints``/``controlled_joints`` say otherwise.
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
        return pin.buildModelFromUrdf(str(path))
    except (ValueError, RuntimeError) as exc:
        raise RobotModelError(f"cannot build a Pinocchio model from {str(path)!r}: {exc}") from exc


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


def example_robot(name: str) -> tuple[str, _ErdRobot, Any, Path, Path]:
    """(key, spec, model, URDF path, share directory) of a robot of :data:`EXAMPLE_ROBOTS`.

    Raises:
        UnknownRobotError: ``name`` (case-insensitive) is not known; the message lists them.
        RobotModelError: example-robot-data is not installed.
    """
    key = str(name).lower()
    if key not in EXAMPLE_ROBOTS:
        raise UnknownRobotError(str(name), sorted(EXAMPLE_ROBOTS))
    spec = EXAMPLE_ROBOTS[key]
    share = erd_share()
    path = share / spec.path
    return key, spec, load_model(path), path, share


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
