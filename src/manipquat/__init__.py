"""manipquat: quaternion orientation control of rigid bodies and manipulators.

Implements Yu. N. Chelnokov (1994), "Quaternion solution of kinematic problems
of rigid body orientation control: error equations, correction (stabilization)
laws and algorithms", and generalizes its three-revolute wrist to any URDF arm
through Pinocchio.

The math core (:mod:`~manipquat.quaternion`, :mod:`~manipquat.program`,
:mod:`~manipquat.tracking`, :mod:`~manipquat.laws`, :mod:`~manipquat.response`,
:mod:`~manipquat.controller`, :mod:`~manipquat.wrist`) is pure numpy.
:class:`Manipulator` (the only Pinocchio user) is imported on first access.
"""

from __future__ import annotations

from typing import Any

from . import laws, quaternion
from ._version import __version__
from .controller import ControllerState, OrientationController
from .exceptions import ManipQuatError, ManipQuatWarning
from .program import (
    ConstantOrientation,
    PlaneEulerTurn,
    ProgramMotion,
    ProgramState,
    RotationChain,
    precessing_spin,
)
from .response import (
    ErrorResponse,
    error_response,
    gains_from_frequency,
    gains_from_settling_time,
    settling_time,
)
from .sensors import ActuatorModel, Disturbance, SensorModel
from .simulate import RigidBody, SimResult, simulate

__all__ = [
    "ActuatorModel",
    "ConstantOrientation",
    "ControllerState",
    "Disturbance",
    "EndLinkState",
    "ErrorResponse",
    "ManipQuatError",
    "ManipQuatWarning",
    "Manipulator",
    "OrientationController",
    "PlaneEulerTurn",
    "ProgramMotion",
    "ProgramState",
    "RigidBody",
    "RotationChain",
    "SensorModel",
    "SimResult",
    "__version__",
    "error_response",
    "gains_from_frequency",
    "gains_from_settling_time",
    "laws",
    "precessing_spin",
    "quaternion",
    "settling_time",
    "simulate",
]


def __getattr__(name: str) -> Any:
    if name in ("Manipulator", "EndLinkState"):
        from . import manipulator

        return getattr(manipulator, name)
    raise AttributeError(f"module 'manipquat' has no attribute {name!r}")
