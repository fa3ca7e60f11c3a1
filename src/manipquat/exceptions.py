"""Exception and warning classes of manipquat.

Every error the library raises on bad input is a subclass of
:class:`ManipQuatError`, so ``except manipquat.ManipQuatError`` catches all of
them. Subclasses also derive from the matching builtin (``ValueError``,
``FileNotFoundError``, ...) so that generic handlers keep working, and they
carry the offending value and, where it makes sense, the valid choices.

Warnings derive from :class:`ManipQuatWarning`, so users can silence or
escalate them with one ``warnings`` filter.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = [
    "BadMeasurementError",
    "ConfigError",
    "FrameMismatchError",
    "FrameNotFoundError",
    "InvalidGainError",
    "InvalidJointStateError",
    "InvalidQuaternionError",
    "InvalidTimeError",
    "InvalidValueError",
    "JointLimitWarning",
    "JointNotFoundError",
    "ManipQuatError",
    "ManipQuatWarning",
    "ResultFileError",
    "RobotFileNotFoundError",
    "RobotModelError",
    "ShapeError",
    "SingularConfigurationError",
    "SingularityWarning",
    "UnknownRobotError",
    "VisualizationError",
]


class ManipQuatError(Exception):
    """Root of every error raised by manipquat."""


class ShapeError(ManipQuatError, ValueError):
    """An array has the wrong shape, dtype or contains non-finite values.

    Attributes:
        name: name of the argument.
        expected: the shape that was expected, as text.
        got: the shape that was received.
    """

    def __init__(self, name: str, expected: str, got: Any, detail: str = "") -> None:
        self.name = name
        self.expected = expected
        self.got = got
        msg = f"{name}: expected {expected}, got {got}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class InvalidValueError(ManipQuatError, ValueError):
    """A number or array that is non-finite or outside its valid range."""


class BadMeasurementError(InvalidValueError):
    """Too many consecutive measurements were rejected (or one was, in strict mode).

    Attributes:
        count: number of consecutive rejections when it was raised.
        limit: the allowed number of consecutive rejections.
    """

    def __init__(self, message: str, count: int = 0, limit: int = 0) -> None:
        self.count = count
        self.limit = limit
        super().__init__(message)


class InvalidQuaternionError(ManipQuatError, ValueError):
    """A quaternion is non-finite, zero, or not of shape (..., 4)."""


class InvalidGainError(ManipQuatError, ValueError):
    """Gains k, l that do not give a stable error equation."""


class InvalidTimeError(ManipQuatError, ValueError):
    """A time or time step that is not finite, not positive, or goes backwards."""


class InvalidJointStateError(ManipQuatError, ValueError):
    """Joint positions or velocities of the wrong length or non-finite."""


class RobotModelError(ManipQuatError):
    """A robot description that cannot be loaded or is not usable."""


class FrameNotFoundError(RobotModelError, KeyError):
    """A frame name that is not in the model; the message lists the frames.

    Attributes:
        frame: the requested name.
        choices: the frame names the model has.
    """

    def __init__(self, frame: str, choices: Sequence[str]) -> None:
        self.frame = frame
        self.choices = list(choices)
        super().__init__(frame)

    def __str__(self) -> str:
        return f"frame {self.frame!r} is not in the model; frames are: {', '.join(self.choices)}"


class ConfigError(ManipQuatError, ValueError):
    """A configuration file or command-line option that is not valid."""


class ResultFileError(ConfigError):
    """A result file (``SimResult.save``/``load``) that cannot be written or read as one.

    Attributes:
        path: the file.
        reason: what is wrong with it.
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f"{path!r}: {reason}")


class ManipQuatWarning(UserWarning):
    """Root of every warning issued by manipquat."""


class SingularityWarning(ManipQuatWarning):
    """The manipulator Jacobian is close to singular (e.g. the wrist near cos β = 0)."""


class JointLimitWarning(ManipQuatWarning):
    """A joint position, velocity or acceleration limit binds."""


class SingularConfigurationError(ManipQuatError, ValueError):
    """A configuration at which a formula is undefined (the wrist at cos β = 0).

    Attributes:
        measure: the singularity measure that was too small (e.g. |cos β|).
        threshold: the smallest accepted value.
    """

    def __init__(self, message: str, measure: float, threshold: float) -> None:
        self.measure = measure
        self.threshold = threshold
        super().__init__(message)


class RobotFileNotFoundError(RobotModelError, FileNotFoundError):
    """A robot description file (URDF) that does not exist.

    Attributes:
        path: the path that was looked up.
    """

    def __init__(self, path: str, detail: str = "") -> None:
        self.path = path
        msg = f"robot description not found: {path!r}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class JointNotFoundError(RobotModelError, KeyError):
    """A joint name that is not in the model; the message lists the joints.

    Attributes:
        joint: the requested name.
        choices: the joint names the model has.
    """

    def __init__(self, joint: str, choices: Sequence[str]) -> None:
        self.joint = joint
        self.choices = list(choices)
        super().__init__(joint)

    def __str__(self) -> str:
        return f"joint {self.joint!r} is not in the model; joints are: {', '.join(self.choices)}"


class UnknownRobotError(RobotModelError, KeyError):
    """A robot name that manipquat does not know; the message lists the choices.

    Attributes:
        robot: the requested name.
        choices: the names that are available.
    """

    def __init__(self, robot: str, choices: Sequence[str]) -> None:
        self.robot = robot
        self.choices = list(choices)
        super().__init__(robot)

    def __str__(self) -> str:
        return f"unknown robot {self.robot!r}; available robots are: {', '.join(self.choices)}"


class VisualizationError(ManipQuatError, RuntimeError):
    """The 3-D viewer or a figure cannot be made (meshcat/matplotlib missing, server failed)."""


class FrameMismatchError(ConfigError):
    """A command tagged with one frame was used where another frame was asked for.

    Raised by :meth:`manipquat.Manipulator.joint_accelerations` when ``frame=`` is given and
    the ε passed carries a different frame (a :class:`manipquat.frames.Command`): solving an
    inertial-frame ε as a body-frame one (or the reverse) diverges without any other error.

    Attributes:
        frame: the frame asked for (``"body"`` or ``"inertial"``).
        command_frame: the frame the command carries.
    """

    def __init__(self, frame: str, command_frame: str, where: str = "joint_accelerations") -> None:
        self.frame = frame
        self.command_frame = command_frame
        super().__init__(
            f"{where}: frame={frame!r} but eps is a command in the {command_frame!r} frame; "
            f"pass frame={command_frame!r} or leave frame unset to use the command's own"
        )
