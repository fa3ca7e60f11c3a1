"""Controllers: Chelnokov's orientation controller and the laws people use instead.

:class:`OrientationController` wraps the pure laws of :mod:`manipquat.paper.laws`; its
measurement gate is :class:`MeasurementGate`. :mod:`~manipquat.control.alternatives` holds the
usual laws (quaternion feedback, geometric SO(3), log-PD) behind the same protocol.
"""

from . import alternatives
from .controller import (
    ControllerHealth,
    ControllerState,
    OrientationController,
    choose_sign,
    initial_error,
)
from .gate import MeasurementGate

__all__ = [
    "ControllerHealth",
    "ControllerState",
    "MeasurementGate",
    "OrientationController",
    "alternatives",
    "choose_sign",
    "initial_error",
]
