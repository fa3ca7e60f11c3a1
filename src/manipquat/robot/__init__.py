"""The robot layer: the only code that calls Pinocchio.

:class:`Manipulator` turns a URDF arm into the paper's end-link quantities (λ, ω, J, J̇q̇) and
maps a commanded ε to joint accelerations.
"""

from .manipulator import (
    DEFAULT_ACCEL_LIMIT,
    DEFAULT_DAMPING,
    DEFAULT_SINGULARITY_THRESHOLD,
    EXAMPLE_ROBOTS,
    EndLinkState,
    Manipulator,
)

__all__ = [
    "DEFAULT_ACCEL_LIMIT",
    "DEFAULT_DAMPING",
    "DEFAULT_SINGULARITY_THRESHOLD",
    "EXAMPLE_ROBOTS",
    "EndLinkState",
    "Manipulator",
]
