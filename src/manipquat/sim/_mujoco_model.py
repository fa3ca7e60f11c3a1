"""The MuJoCo model of a manipulator, built from the same URDF as its Pinocchio model.

The URDF's geometry is stripped (MuJoCo cannot read most URDF meshes, and the plant needs only
the inertias: without geometry there are no contacts either); fixed joints stay separate bodies
(``fusestatic="false"``) so that every link, the end frame's among them, exists as a body; the
inertias are the URDF's (``inertiafromgeom="false"``, no balancing). The joints the
:class:`~manipquat.robot.Manipulator` locks are removed, their child bodies placed at the
locked values. Joint damping, friction loss and armature are set from the plant's friction (zero
by default, as Pinocchio's rigid-body dynamics have none), gravity is the Pinocchio model's, and
the integrator is RK4 with the simulation step ``dt``. Contacts, sensors and actuators are
switched off (there are none; the torque is applied as ``qfrc_applied``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from .. import quaternion as quat
from ..exceptions import RobotModelError

__all__ = ["model_from_urdf"]


def _stripped_urdf(path: Path) -> str:
    """The URDF text without geometry, with MuJoCo's compiler settings."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotModelError(f"{path}: cannot read the URDF for MuJoCo ({exc})") from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for e in root.findall("mujoco"):
        root.remove(e)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        fusestatic="false",
        inertiafromgeom="false",
        discardvisual="true",
        balanceinertia="false",
        angle="radian",
    )
    return ET.tostring(root, encoding="unicode")


def model_from_urdf(
    manipulator: Any,
    dt: float,
    damping: Any = None,
    frictionloss: Any = None,
) -> Any:
    """A compiled ``mujoco.MjModel`` of the manipulator's URDF (module docs).

    Args:
        manipulator: the :class:`~manipquat.robot.Manipulator` (its URDF, locked joints at
            their reference values, gravity).
        dt: the time step [s] of MuJoCo's integrator.
        damping: viscous joint damping [N m s/rad] per controlled joint, or None.
        frictionloss: Coulomb friction [N m] per controlled joint, or None.

    Raises:
        RobotModelError: no URDF, or MuJoCo refuses it.
    """
    import mujoco

    m = manipulator
    if m.urdf_path is None:
        raise RobotModelError(
            f"{m.name}: no URDF file is known, so no MuJoCo model can be built from it; "
            "build one yourself and pass it as MujocoPlant(manipulator, model=...)"
        )
    try:
        spec = mujoco.MjSpec.from_string(_stripped_urdf(Path(m.urdf_path)))
    except Exception as exc:  # MuJoCo's own error type
        raise RobotModelError(f"{m.urdf_path}: MuJoCo cannot load the URDF ({exc})") from None
    full_q = m.full_reference_q
    names = list(m.full_joint_names)
    for jn in m.locked_joint_names:
        _lock(spec, jn, float(full_q[names.index(jn)]))
    for i, jn in enumerate(m.joint_names):
        j = spec.joint(jn)
        if j is None:
            raise RobotModelError(f"{m.urdf_path}: MuJoCo has no joint {jn!r}")
        j.damping = [0.0 if damping is None else float(damping[i]), 0.0, 0.0]  # linear term
        j.frictionloss = 0.0 if frictionloss is None else float(frictionloss[i])
        j.armature = 0.0
    spec.option.timestep = float(dt)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = np.asarray(m.model.gravity.linear, dtype=float)
    # no geometry, sensors or actuators (the torque goes in as qfrc_applied): MuJoCo skips
    # those stages (the same physics, about 7 % less time per RK4 step)
    dis = mujoco.mjtDisableBit
    spec.option.disableflags = int(dis.mjDSBL_CONTACT | dis.mjDSBL_SENSOR | dis.mjDSBL_ACTUATION)
    try:
        return spec.compile()
    except Exception as exc:
        raise RobotModelError(f"{m.urdf_path}: MuJoCo cannot compile the model ({exc})") from None


def _lock(spec: Any, name: str, value: float) -> None:
    """Remove joint ``name``, placing its body where the joint at ``value`` puts it."""
    import mujoco

    j = spec.joint(name)
    if j is None:
        return  # a fixed joint in MuJoCo already
    body = j.parent
    R = quat._matrix1(np.asarray(body.quat, dtype=float))
    axis = np.asarray(j.axis, dtype=float)
    axis = axis / math.sqrt(float(axis @ axis))
    pos = np.asarray(body.pos, dtype=float)
    if j.type == mujoco.mjtJoint.mjJNT_HINGE:
        turn = np.concatenate(([math.cos(0.5 * value)], math.sin(0.5 * value) * axis))
        p = np.asarray(j.pos, dtype=float)
        body.pos = pos + R @ (p - quat._matrix1(turn) @ p)
        body.quat = quat._mul1(np.asarray(body.quat, dtype=float), turn)
    elif j.type == mujoco.mjtJoint.mjJNT_SLIDE:
        body.pos = pos + R @ (axis * value)
    else:
        raise RobotModelError(f"joint {name!r}: MuJoCo joint type {j.type} cannot be locked")
    for e in list(spec.equalities):  # e.g. a URDF mimic joint's constraint (Panda's fingers)
        if name in (e.name1, e.name2):
            spec.delete(e)
    spec.delete(j)
