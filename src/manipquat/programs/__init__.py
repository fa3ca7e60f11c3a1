"""Program (desired) motions: :class:`ProgramState` and the motions that produce it.

A program is any object with ``at(t) -> ProgramState`` (orientation) or ``at(t) -> PoseState``
(full pose, :mod:`.pose`); the ones here cover the usual cases.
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
from .pose import PoseHold, PoseLine, PoseProgram, PoseSamples, PoseState, PoseWaypoints

__all__ = [
    "AngleProfile",
    "ConstantOrientation",
    "Linear",
    "PlaneEulerTurn",
    "PoseHold",
    "PoseLine",
    "PoseProgram",
    "PoseSamples",
    "PoseState",
    "PoseWaypoints",
    "ProgramMotion",
    "ProgramState",
    "RotationChain",
    "Sinusoid",
    "precessing_spin",
]
