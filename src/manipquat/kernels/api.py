"""Every top-level kernel, by name: an index for readers and tools (nothing imports it lazily).

Each name is the one source of its computation; :func:`~._jit.select` gives its compiled or
interpreted version for a backend.
"""

from ._jit import entry_point
from .batch import run as batch_run
from .controller_layout import S_LEN
from .kinematics import end_link
from .law import controller_update, controller_update_given
from .limits import limits
from .loop import control_step, step
from .rigid import rigid_step
from .solve import joint_accelerations, joint_accelerations3

__all__ = [
    "S_LEN",
    "batch_run",
    "control_step",
    "controller_update",
    "controller_update_given",
    "end_link",
    "entry_point",
    "joint_accelerations",
    "joint_accelerations3",
    "limits",
    "rigid_step",
    "step",
]
