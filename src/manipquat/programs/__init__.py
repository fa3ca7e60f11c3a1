"""Program (desired) motions: :class:`ProgramState` and the motions that produce it.

A program is any object with ``at(t) -> ProgramState``; the ones here cover the usual cases.
"""

from .motions import (
    AngleProfile,
    ConstantOrientation,
    Linear,
    PlaneEulerTurn,
    ProgramMotion,
    ProgramState,
    RotationChain,
    Sinusoid,
    precessing_spin,
)

__all__ = [
    "AngleProfile",
    "ConstantOrientation",
    "Linear",
    "PlaneEulerTurn",
    "ProgramMotion",
    "ProgramState",
    "RotationChain",
    "Sinusoid",
    "precessing_spin",
]
