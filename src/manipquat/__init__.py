"""manipquat: quaternion orientation control of rigid bodies and manipulators.

Implements Yu. N. Chelnokov (1994), "Quaternion solution of kinematic problems
of rigid body orientation control: error equations, correction (stabilization)
laws and algorithms", and generalizes its three-revolute wrist to any URDF arm
through Pinocchio.

The front door holds the names of the everyday loop; everything else has its home in a
subpackage (imports point down only):

* :mod:`manipquat.quaternion`: Hamilton algebra on ``(..., 4)`` wxyz arrays;
* :mod:`manipquat.programs`: program motions and :class:`ProgramState`;
* :mod:`manipquat.paper`: the paper's formulas in numpy (tracking, laws, response, wrist);
* :mod:`manipquat.kernels`: the compiled kernels (numba);
* :mod:`manipquat.robot`: :class:`Manipulator` (the only Pinocchio user);
* :mod:`manipquat.control`: :class:`OrientationController`, the gate, the alternative laws;
* :mod:`manipquat.sim`: :func:`simulate`, plants, sensors, :class:`SimResult`, fast and batch
  engines;
* :mod:`manipquat.viz`, :mod:`manipquat.cli`: meshcat, plots, the command line.

Names that lived here before the subpackages (``manipquat.SensorModel``,
``manipquat.settling_time``, ``manipquat.wrist``, ...) still resolve, lazily.
"""

from __future__ import annotations

import importlib
from typing import Any

from . import _compat, quaternion
from ._version import __version__
from .control.controller import OrientationController
from .exceptions import ManipQuatError
from .paper import wrist
from .paper.response import error_response, gains_from_frequency
from .programs import PlaneEulerTurn, ProgramState
from .sim import RigidBody, SimResult, simulate

__all__ = [
    "ManipQuatError",
    "Manipulator",
    "OrientationController",
    "PlaneEulerTurn",
    "PoseController",
    "PoseState",
    "ProgramState",
    "RigidBody",
    "SimResult",
    "__version__",
    "error_response",
    "gains_from_frequency",
    "quaternion",
    "simulate",
    "wrist",
]

#: name -> (module, attribute or None for the module itself): resolved on first access
_LAZY: dict[str, tuple[str, str | None]] = {
    "Manipulator": ("manipquat.robot.manipulator", "Manipulator"),
    "PoseController": ("manipquat.control.pose", "PoseController"),
    "PoseState": ("manipquat.programs.pose", "PoseState"),
    "EndLinkState": ("manipquat.robot.manipulator", "EndLinkState"),
    "ActuatorModel": ("manipquat.sim.sensors", "ActuatorModel"),
    "Disturbance": ("manipquat.sim.sensors", "Disturbance"),
    "SensorModel": ("manipquat.sim.sensors", "SensorModel"),
    "ConstantOrientation": ("manipquat.programs", "ConstantOrientation"),
    "ProgramMotion": ("manipquat.programs", "ProgramMotion"),
    "RotationChain": ("manipquat.programs", "RotationChain"),
    "precessing_spin": ("manipquat.programs", "precessing_spin"),
    "ControllerState": ("manipquat.control.controller", "ControllerState"),
    "ErrorResponse": ("manipquat.paper.response", "ErrorResponse"),
    "gains_from_settling_time": ("manipquat.paper.response", "gains_from_settling_time"),
    "settling_time": ("manipquat.paper.response", "settling_time"),
    "ManipQuatWarning": ("manipquat.exceptions", "ManipQuatWarning"),
    **{name: (module, None) for name, module in _compat.MOVED.items()},
}


def __getattr__(name: str) -> Any:
    target = _LAZY.get(name)
    if target is None:
        raise AttributeError(f"module 'manipquat' has no attribute {name!r}")
    module = importlib.import_module(target[0])
    value = module if target[1] is None else getattr(module, target[1])
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
