"""Closed-loop simulation: plants, sensors and actuators, one :func:`simulate`, the result.

The fused fast loop (:mod:`~manipquat.sim.fast`), the batch engine
(:mod:`~manipquat.sim.batch`) and gain studies (:mod:`~manipquat.sim.study`) are submodules.
"""

from .plants import ManipulatorPlant, Plant, RigidBody
from .result import SimResult
from .sensors import ActuatorModel, Disturbance, Fault, SensorModel
from .simulate import simulate

__all__ = [
    "ActuatorModel",
    "Disturbance",
    "Fault",
    "ManipulatorPlant",
    "Plant",
    "RigidBody",
    "SensorModel",
    "SimResult",
    "simulate",
]
