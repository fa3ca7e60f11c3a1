"""The robot layer: the only code that calls Pinocchio.

:class:`Manipulator` turns a URDF arm into the paper's end-link quantities (λ, ω, J, J̇q̇) and
maps a commanded ε to joint accelerations. Its modules, one concept each:

* :mod:`.manipulator`: the façade (constructors, solver settings, the numpy references);
* :mod:`.engine`: the per-step work (one Pinocchio pass, the kernels of the backend chosen at
  construction, the cached :class:`EndLinkState`, the solve);
* :mod:`.model`: the controlled joints, the frame, limits and configurations;
* :mod:`.coords`: joint coordinates <-> Pinocchio ``q``; :mod:`.loading`: URDF files, the
  packaged wrist, example-robot-data, geometry; :mod:`.state`: :class:`EndLinkState`;
  :mod:`.reference`: the plain numpy references the tests compare the kernels with.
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
