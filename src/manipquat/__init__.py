"""manipquat: quaternion orientation control of rigid bodies and manipulators.

Implements Yu. N. Chelnokov (1994), "Quaternion solution of kinematic problems
of rigid body orientation control: error equations, correction (stabilization)
laws and algorithms", and generalizes its three-revolute wrist to any URDF arm
through Pinocchio.
"""

from ._version import __version__
from .exceptions import ManipQuatError

__all__ = ["ManipQuatError", "__version__"]
