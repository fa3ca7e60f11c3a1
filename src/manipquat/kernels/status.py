"""What a kernel's error status means, as one of our exceptions: the one table.

The kernels return the codes of :mod:`.layout`; the Python side that called them raises
``status_error(code, where)``. Success codes (OK, DAMPED, RECOVERY_DUE) are not errors.
"""

from __future__ import annotations

from ..exceptions import (
    InvalidJointStateError,
    InvalidValueError,
    ManipQuatError,
    SingularConfigurationError,
)
from .layout import BAD_INPUT, NONFINITE_JOINTS, NONFINITE_STATE, SINGULAR_JACOBIAN, SINGULAR_SOLVE

__all__ = ["ERRORS", "status_error"]

#: code -> (exception class, what went wrong)
ERRORS: dict[int, tuple[type[ManipQuatError], str]] = {
    BAD_INPUT: (InvalidValueError, "an input outside the kernel's domain (not finite, too large)"),
    NONFINITE_STATE: (
        InvalidValueError,
        "the controller's command or state became non-finite (or |λ| <= 0)",
    ),
    SINGULAR_JACOBIAN: (
        SingularConfigurationError,
        "det J = 0 with damping off; use a singularity_threshold > 0",
    ),
    NONFINITE_JOINTS: (
        InvalidJointStateError,
        "the plant's state (joints, or a rigid body's λ and ω) is not finite",
    ),
    SINGULAR_SOLVE: (
        SingularConfigurationError,
        "J Jᵀ + ρ² I is singular (σ_min = 0 with damping 0); use damping > 0",
    ),
}


def status_error(code: int, where: str, *, threshold: float = 0.0) -> ManipQuatError:
    """The exception for the error status ``code`` of a kernel called at ``where``.

    Args:
        code: a positive status code of :mod:`.layout`.
        where: what was running (e.g. ``"simulate_fast at t = 0.25 s"``), starts the message.
        threshold: σ0 of the solve, stored in a :class:`SingularConfigurationError`.
    """
    entry = ERRORS.get(int(code))
    if entry is None:
        return ManipQuatError(f"{where}: kernel status {int(code)}")
    cls, what = entry
    if cls is SingularConfigurationError:
        return SingularConfigurationError(f"{where}: {what}", measure=0.0, threshold=threshold)
    return cls(f"{where}: {what}")
