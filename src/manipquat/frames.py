"""The two frames of the paper, and a command vector that carries its frame.

``"body"`` is the paper's X (the end link's own axes; Pinocchio ``LOCAL``), ``"inertial"`` is ξ
(the base axes; Pinocchio ``LOCAL_WORLD_ALIGNED``). A controller's ε is a :class:`Command`: a
float64 array of shape (3,) whose :attr:`Command.frame` says in which projections it is given,
so that :meth:`manipquat.Manipulator.joint_accelerations` reads the frame from the command and a
mismatch with an explicit ``frame=`` is an error instead of a silent divergence.

Arithmetic on a Command gives a plain array (the result of ``R @ eps`` is in another frame, and a
tag copied onto it would lie); copies keep the tag.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

__all__ = ["FRAMES", "Command", "Frame", "frame_of"]

Frame = Literal["body", "inertial"]

#: the accepted frame names
FRAMES: tuple[str, str] = ("body", "inertial")


class Command(np.ndarray):
    """A commanded vector (ε [rad/s²]) that knows its frame: ``"body"`` or ``"inertial"``.

    It is an ordinary float64 ndarray of shape (3,) in every other respect. Copies keep the
    frame; the results of arithmetic are plain arrays.
    """

    frame: Frame

    @classmethod
    def _new(cls, values: Any, frame: Frame) -> Command:
        out = np.asarray(values, dtype=np.float64).view(cls)
        out.frame = frame
        return out

    def __array_finalize__(self, obj: Any) -> None:
        # copies and views keep the frame; arithmetic returns plain arrays (__array_wrap__)
        self.frame = getattr(obj, "frame", None)  # type: ignore[assignment]

    def __array_wrap__(self, arr: Any, context: Any = None, return_scalar: bool = False) -> Any:
        out = np.asarray(arr)
        if return_scalar and out.ndim == 0:
            return out[()]
        return out

    def __reduce__(self) -> Any:
        return (Command._new, (np.asarray(self).copy(), self.frame))

    def __repr__(self) -> str:
        return f"Command({np.asarray(self).tolist()!r}, frame={self.frame!r})"


def frame_of(eps: Any) -> Frame | None:
    """The frame a command carries, or None for an untagged vector."""
    f = getattr(eps, "frame", None)
    return f if f in FRAMES else None
