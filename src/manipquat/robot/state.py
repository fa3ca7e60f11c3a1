"""EndLinkState: the kinematics of the end link X (orientation and pose) at one joint state."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .._validate import FloatArray
from ..exceptions import InvalidValueError, ShapeError
from ..kernels.kinematics import JAC_START
from ..kernels.pose_kinematics import DRIFT, JAC, POS, VEL

__all__ = ["EndLinkState"]


class _ListsFields(type):
    """``dir(EndLinkState)`` lists every field.

    Most fields have no class attributes to list (the lazy fields of a packed state must
    reach ``__getattr__``; the pose fields are descriptors), so the metaclass says them.
    """

    def __dir__(cls) -> list[str]:
        return sorted({*super().__dir__(), *(f.name for f in fields(cls))})  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class EndLinkState(metaclass=_ListsFields):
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
        pos: r, the frame origin on base axes [m], Pinocchio ``oMf.translation``, (3,).
        v_body: v_X = Rᵀ dr/dt, the velocity of the frame ORIGIN on frame axes [m/s],
            Pinocchio ``getFrameVelocity(LOCAL).linear``, (3,). Together with
            ``omega_body`` the LOCAL velocity screw W_X = ω_X + s v_X.
        v_inertial: dr/dt = R v_X [m/s], (3,) (``LOCAL_WORLD_ALIGNED`` linear velocity).
        jac_linear_body: J_X,lin, the linear rows (0:3) of the LOCAL frame Jacobian,
            v_X = J_X,lin q̇, shape (3, n).
        drift_linear_body: Rᵀ r'' at q̈ = 0 [m/s²], (3,): the CLASSICAL linear drift,
            Pinocchio ``getFrameClassicalAcceleration(LOCAL).linear`` at q̈ = 0, so that
            Rᵀ r'' = J_X,lin q̈ + drift_linear_body. (The LOCAL *spatial* acceleration
            d/dt v_X is Rᵀ r'' − ω_X × v_X.)

        The pose fields are None in a state built by hand without them.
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
    pos: FloatArray | None = None
    v_body: FloatArray | None = None
    v_inertial: FloatArray | None = None
    jac_linear_body: FloatArray | None = None
    drift_linear_body: FloatArray | None = None

    def __post_init__(self) -> None:
        expect = {
            "lam": (4,),
            "rotation": (3, 3),
            "omega_body": (3,),
            "omega_inertial": (3,),
            "drift_body": (3,),
            "drift_inertial": (3,),
        }
        for name in _POSE_FIELDS:
            if getattr(self, name) is not None and name != "jac_linear_body":
                expect[name] = (3,)
        for name, shape in expect.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ShapeError(name, f"shape {shape}", got)
        jb, ji = np.shape(self.jac_body), np.shape(self.jac_inertial)
        if len(jb) != 2 or jb[0] != 3 or jb[1] < 1:
            raise ShapeError("jac_body", "shape (3, n)", jb)
        if ji != jb:
            raise ShapeError("jac_inertial", f"the shape of jac_body {jb}", ji)
        jl = self.jac_linear_body
        if jl is not None and np.shape(jl) != jb:
            raise ShapeError("jac_linear_body", f"the shape of jac_body {jb}", np.shape(jl))
        if not (math.isfinite(self.singularity) and self.singularity >= 0.0):
            raise InvalidValueError(
                f"singularity: expected a finite value >= 0, got {self.singularity}"
            )

    # A state built by Manipulator.end_link is "packed": its __dict__ holds lam and
    # omega_body (views of the kinematics array), "_buf" (that array, see
    # manipquat.kernels.layout), "_pose" (the pose array of manipquat.kernels.pose_kinematics)
    # and "_sigma" (the backend's σ_min kernel). The other fields are computed on first
    # access (by __getattr__; the pose fields by their class descriptors, _PoseField) and
    # then stored like ordinary fields.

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
        hidden = {"_buf", "_sigma", "_pose"}
        return sorted({*super().__dir__(), *(f.name for f in fields(self))} - hidden)

    def __reduce__(self) -> Any:
        # packed: a copy of the kinematics array, σ_min computed now (no kernel in a pickle)
        buf = self.__dict__.get("_buf")
        if buf is None:
            return (EndLinkState, tuple(getattr(self, f.name) for f in fields(self)))
        pose = self.__dict__.get("_pose")
        pose = None if pose is None else pose.copy()
        return (_restore, (buf.copy(), float(self.singularity), pose))

    @property
    def n(self) -> int:
        """Number of controlled joints (columns of the Jacobians)."""
        return int(self.jac_body.shape[1])


def _restore(buf: FloatArray, singularity: float, pose: Any = None) -> EndLinkState:
    """Unpickle a packed state (its σ_min was computed before pickling)."""
    state = EndLinkState._packed(buf, None)
    state.__dict__["singularity"] = singularity
    if pose is not None:
        state.__dict__["_pose"] = pose
    return state


class _PoseField:
    """A pose field of a packed state, read from its ``_pose`` array (kernels.pose_kinematics).

    A non-data descriptor on the class: a state built with its fields keeps them in its
    ``__dict__``, which takes precedence, so only a packed state that has not read the field
    yet reaches ``__get__`` (cheaper than a failed lookup and ``__getattr__``: the documented
    pose loop reads ``pos`` and ``v_body`` every step, so they are read together). None for a
    state without ``_pose``.
    """

    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, cls: Any = None) -> Any:
        if obj is None:
            return self
        d = obj.__dict__
        pose = d.get("_pose")
        name = self.name
        if pose is None:
            d[name] = None
        elif name == "pos" or name == "v_body":
            d["pos"], d["v_body"] = pose[POS : POS + 3], pose[VEL : VEL + 3]
        elif name == "v_inertial":
            d[name] = obj.rotation @ pose[VEL : VEL + 3]
        elif name == "drift_linear_body":
            d[name] = pose[DRIFT : DRIFT + 3]
        else:  # jac_linear_body
            d[name] = pose[JAC:].reshape(3, -1)
        return d[name]


#: the pose fields (defaults None); a packed state reads them from its "_pose" array
_POSE_FIELDS = ("pos", "v_body", "v_inertial", "jac_linear_body", "drift_linear_body")
for _name in _POSE_FIELDS:
    setattr(EndLinkState, _name, _PoseField(_name))  # in place of the dataclass default None
