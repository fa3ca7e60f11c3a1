"""EndLinkState: the orientation kinematics of the end link X at one joint state (q, q̇)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .._validate import FloatArray
from ..exceptions import InvalidValueError, ShapeError
from ..kernels.kinematics import JAC_START

__all__ = ["EndLinkState"]


@dataclass(frozen=True, eq=False)
class EndLinkState:
    """Orientation kinematics of the end link X at one joint state (q, q̇).

    The arrays are fresh for every :meth:`Manipulator.end_link` evaluation; do
    not modify them (the manipulator reuses this state for
    :meth:`Manipulator.joint_accelerations` at the same (q, q̇)).

    Attributes:
        lam: unit orientation quaternion λ+ of X in ξ, (w, x, y, z), shape (4,);
            ``to_matrix(lam) == rotation``. Its sign is kept continuous from one
            call to the next (λ_k · λ_{k−1} >= 0), see :meth:`Manipulator.reset_sign`.
        rotation: R = the frame's rotation in the base, Pinocchio's ``oMf.rotation``
            (body → base), shape (3, 3).
        omega_body: ω_X = J_X q̇, body projections [rad/s], shape (3,). For the
            wrist this is (3.8).
        omega_inertial: ω_ξ = R ω_X [rad/s], shape (3,). Wrist: (3.9).
        jac_body: angular Jacobian J_X (LOCAL rows 3:6), shape (3, n).
        jac_inertial: J_ξ = R J_X (LOCAL_WORLD_ALIGNED rows 3:6), shape (3, n).
        drift_body: J̇_X q̇ [rad/s²], shape (3,): ε_X = J_X q̈ + drift_body.
        drift_inertial: J̇_ξ q̇ = R J̇_X q̇ [rad/s²], shape (3,).
        singularity: σ_min(J), the smallest singular value of the angular
            Jacobian (the same for J_X and J_ξ). 0 at a singularity. For the
            paper's wrist σ_min = sqrt(1 − |sin β|), so σ_min ≈ |cos β|/√2 near
            gimbal lock (and |det J| = |cos β|).
    """

    lam: FloatArray
    rotation: FloatArray
    omega_body: FloatArray
    omega_inertial: FloatArray
    jac_body: FloatArray
    jac_inertial: FloatArray
    drift_body: FloatArray
    drift_inertial: FloatArray
    singularity: float

    def __post_init__(self) -> None:
        expect = {
            "lam": (4,),
            "rotation": (3, 3),
            "omega_body": (3,),
            "omega_inertial": (3,),
            "drift_body": (3,),
            "drift_inertial": (3,),
        }
        for name, shape in expect.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ShapeError(name, f"shape {shape}", got)
        jb, ji = np.shape(self.jac_body), np.shape(self.jac_inertial)
        if len(jb) != 2 or jb[0] != 3 or jb[1] < 1:
            raise ShapeError("jac_body", "shape (3, n)", jb)
        if ji != jb:
            raise ShapeError("jac_inertial", f"the shape of jac_body {jb}", ji)
        if not (math.isfinite(self.singularity) and self.singularity >= 0.0):
            raise InvalidValueError(
                f"singularity: expected a finite value >= 0, got {self.singularity}"
            )

    # A state built by Manipulator.end_link is "packed": its __dict__ holds lam and
    # omega_body (views of the kinematics array), "_buf" (that array, see
    # manipquat.kernels.layout) and "_sigma" (the backend's σ_min kernel). The other fields
    # are computed on first access by __getattr__ and then stored like ordinary fields.

    @classmethod
    def _packed(cls, buf: FloatArray, sigma: Any) -> EndLinkState:
        """A packed state on the kinematics ``buf``, σ_min by ``sigma(buf)`` when read."""
        obj = object.__new__(cls)
        d = obj.__dict__
        d["lam"], d["omega_body"], d["_buf"], d["_sigma"] = buf[:4], buf[4:7], buf, sigma
        return obj

    def __getattr__(self, name: str) -> Any:
        # reached only for the fields a packed state has not computed yet
        d = self.__dict__
        buf = d.get("_buf")
        if buf is None:
            raise AttributeError(name)
        if name == "singularity":  # first: Manipulator.last_singularity reads it every step
            val: Any = d["_sigma"](buf)
        elif name == "rotation":
            val = buf[10:19].reshape(3, 3)
        elif name == "drift_body":
            val = buf[7:10]
        elif name == "jac_body":
            val = buf[JAC_START:].reshape(3, -1)
        elif name == "omega_inertial":
            val = self.rotation @ d["omega_body"]
        elif name == "jac_inertial":
            val = self.rotation @ self.jac_body
        elif name == "drift_inertial":
            val = self.rotation @ self.drift_body
        else:
            raise AttributeError(name)
        d[name] = val
        return val

    def __dir__(self) -> list[str]:
        # the fields a packed state computes on access are listed too (tab completion)
        return sorted({*super().__dir__(), *(f.name for f in fields(self))} - {"_buf", "_sigma"})

    def __reduce__(self) -> Any:
        # packed: a copy of the kinematics array, σ_min computed now (no kernel in a pickle)
        buf = self.__dict__.get("_buf")
        if buf is None:
            return (EndLinkState, tuple(getattr(self, f.name) for f in fields(self)))
        return (_restore, (buf.copy(), float(self.singularity)))

    @property
    def n(self) -> int:
        """Number of controlled joints (columns of the Jacobians)."""
        return int(self.jac_body.shape[1])


def _restore(buf: FloatArray, singularity: float) -> EndLinkState:
    """Unpickle a packed state (its σ_min was computed before pickling)."""
    state = EndLinkState._packed(buf, None)
    state.__dict__["singularity"] = singularity
    return state
