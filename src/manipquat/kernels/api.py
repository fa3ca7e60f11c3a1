"""Every top-level kernel, by name (the module the consumers load lazily)."""

from ._jit import entry_point
from .kinematics import end_link
from .law import S_LEN, controller_update
from .loop import control_step, step
from .solve import joint_accelerations, joint_accelerations3

__all__ = [
    "S_LEN",
    "control_step",
    "controller_update",
    "end_link",
    "entry_point",
    "joint_accelerations",
    "joint_accelerations3",
    "step",
]
