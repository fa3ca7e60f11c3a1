"""Input checks shared by the public API (internal).

Each helper converts its argument to a float64 array or float and raises a
:class:`~manipquat.exceptions.ManipQuatError` subclass that names the argument
and what was expected. ``TypeError`` is left to Python for values that are not
numbers at all only where numpy itself cannot convert them. numpy arrays of
other dtypes (complex, bool, string, object, datetime) are refused with a
:class:`~manipquat.exceptions.ShapeError` instead of being cast silently.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import (
    ConfigError,
    InvalidGainError,
    InvalidQuaternionError,
    InvalidTimeError,
    InvalidValueError,
    ManipQuatError,
    ShapeError,
)

FloatArray = NDArray[np.float64]


_REAL_KINDS = "fiu"  # numpy dtype kinds accepted as real numbers (float, signed, unsigned)

#: the range of a factor on a link's mass (robot.dynamics, sim.dynamics): a model off by more
#: than 1000x either way is no model of the arm
MIN_MASS_SCALE, MAX_MASS_SCALE = 1e-3, 1e3
#: the largest payload [kg] (10 t: beyond any arm's; larger values are unit errors) and the
#: farthest its centre of mass may sit from the end frame [m]
MAX_PAYLOAD, MAX_PAYLOAD_OFFSET = 1e4, 100.0


def _to_float_array(x: Any, name: str) -> FloatArray:
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{name}: expected an array of numbers, got {type(x).__name__}")
    if isinstance(x, (np.ndarray, np.generic)) and x.dtype.kind not in _REAL_KINDS:
        raise ShapeError(name, "real numbers (a float or integer dtype)", f"dtype {x.dtype}")
    try:
        a = np.asarray(x, dtype=np.float64)
    except OverflowError:  # a Python int beyond the float range (10**400)
        raise InvalidValueError(
            f"{name}: expected finite numbers, got a value beyond the float range "
            "(|x| > 1.8e308)"
        ) from None
    except (TypeError, ValueError) as exc:
        raise ShapeError(name, "an array of real numbers", type(x).__name__, str(exc)) from None
    return a


def finite_array(x: Any, name: str, shape_tail: tuple[int, ...] | None = None) -> FloatArray:
    """Float64 array of finite values whose trailing dimensions are ``shape_tail``."""
    a = _to_float_array(x, name)
    if shape_tail is not None:
        n = len(shape_tail)
        if a.ndim < n or a.shape[a.ndim - n :] != shape_tail:
            tail = ", ".join(str(s) for s in shape_tail)
            raise ShapeError(name, f"shape (..., {tail})", a.shape)
    if not np.isfinite(a).all():
        raise InvalidValueError(
            f"{name}: expected finite values, got {np.array2string(a, threshold=12)}"
        )
    return a


def quat(x: Any, name: str = "q", nonzero: bool = True) -> FloatArray:
    """A finite (..., 4) quaternion array; optionally reject zero quaternions."""
    a = _to_float_array(x, name)
    if a.ndim < 1 or a.shape[-1] != 4:
        raise InvalidQuaternionError(f"{name}: expected shape (..., 4) (w, x, y, z), got {a.shape}")
    if not np.isfinite(a).all():
        raise InvalidQuaternionError(f"{name}: quaternion has non-finite components: {a}")
    if nonzero:
        with np.errstate(over="ignore"):
            n2 = np.einsum("...i,...i->...", a, a)
        if np.any(n2 < 1e-300):
            raise InvalidQuaternionError(f"{name}: zero quaternion has no inverse or attitude: {a}")
        if np.any(n2 > _QUAT_NORM2_MAX):
            raise InvalidQuaternionError(
                f"{name}: quaternion too large to normalize (|q| must be < 1e150): {a}"
            )
    return a


_QUAT_NORM2_MAX = 1e300  # |q|² above this overflows products and normalization


def vec3(x: Any, name: str) -> FloatArray:
    """A finite array of shape (..., 3)."""
    return finite_array(x, name, (3,))


def vec3_exact(x: Any, name: str) -> FloatArray:
    """A finite array of shape exactly (3,)."""
    a = _to_float_array(x, name)
    if a.shape != (3,):
        raise ShapeError(name, "shape (3,)", a.shape)
    if not np.isfinite(a).all():
        raise InvalidValueError(f"{name}: expected finite values, got {a.tolist()}")
    return a


def quat_exact(x: Any, name: str) -> FloatArray:
    """A finite non-zero quaternion of shape exactly (4,) with |q| < 1e150 (hot path)."""
    a = _to_float_array(x, name)
    if a.shape != (4,):
        raise InvalidQuaternionError(f"{name}: expected shape (4,) (w, x, y, z), got {a.shape}")
    w, x1, y, z = a.tolist()
    n2 = w * w + x1 * x1 + y * y + z * z  # Python floats: inf/nan without warnings
    if not math.isfinite(n2):
        if not np.isfinite(a).all():
            raise InvalidQuaternionError(f"{name}: quaternion has non-finite components: {a}")
        raise InvalidQuaternionError(
            f"{name}: quaternion too large to normalize (|q| must be < 1e150): {a}"
        )
    if n2 < 1e-300:
        raise InvalidQuaternionError(f"{name}: zero quaternion has no inverse or attitude: {a}")
    if n2 > _QUAT_NORM2_MAX:
        raise InvalidQuaternionError(
            f"{name}: quaternion too large to normalize (|q| must be < 1e150): {a}"
        )
    return a


def finite_float(x: Any, name: str, exc: type[ManipQuatError] = InvalidValueError) -> float:
    """A finite real scalar; non-finite values raise ``exc``."""
    if isinstance(x, (bool, np.bool_, str, bytes)):
        raise TypeError(f"{name}: expected a real number, got {type(x).__name__}")
    if isinstance(x, np.ndarray) and x.size != 1:
        raise ShapeError(name, "a scalar", x.shape)
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected a real number, got {type(x).__name__}") from None
    except OverflowError:  # e.g. an int beyond the float range
        raise exc(f"{name}: expected a finite number, got a value beyond the float range") from None
    if not math.isfinite(v):
        raise exc(f"{name}: expected a finite number, got {v}")
    return v


def time(x: Any, name: str = "t") -> float:
    """A finite time [s]."""
    return finite_float(x, name, InvalidTimeError)


def positive_time(x: Any, name: str = "dt") -> float:
    """A finite, strictly positive duration [s]."""
    v = time(x, name)
    if not v > 0.0:
        raise InvalidTimeError(f"{name}: expected a positive duration [s], got {v}")
    return v


def positive_float(x: Any, name: str) -> float:
    """A finite, strictly positive real number (a gain)."""
    v = finite_float(x, name, InvalidGainError)
    if not v > 0.0:
        raise InvalidGainError(f"{name}: expected {name} > 0 for a stable error equation, got {v}")
    return v


def program_and_frame(program: Any, frame: Any) -> None:
    """Check a program motion (anything with ``.at``) and a law frame ("body" | "inertial")."""
    if not callable(getattr(program, "at", None)):
        raise TypeError(
            f"program: expected an object with .at(t) -> ProgramState, got {type(program).__name__}"
        )
    if frame not in ("body", "inertial"):
        raise ConfigError(f"frame: expected 'body' or 'inertial', got {frame!r}")
