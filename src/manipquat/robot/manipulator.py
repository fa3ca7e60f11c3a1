"""A Pinocchio manipulator seen from its end link: λ, ω, ε and the map ε → q̈.

This is the only module of manipquat that imports :mod:`pinocchio`. It turns a
URDF arm into the quantities of the paper's section 3 for any serial chain: the
orientation λ of a chosen frame X (the "end link") in the base frame ξ, its
angular velocity ω = J q̇ in both projections, the drift J̇ q̇, and, given a
commanded angular acceleration ε, the joint accelerations q̈ solving
J q̈ = ε − J̇ q̇ (the generalization of (3.10)/(3.11)).

Frames: ``_body`` = projections on the end-link axes X = Pinocchio
``ReferenceFrame.LOCAL``; ``_inertial`` = projections on the base axes ξ =
``ReferenceFrame.LOCAL_WORLD_ALIGNED``. Only the angular rows (3:6) of
Pinocchio's 6-D quantities are used. For angular parts LOCAL_WORLD_ALIGNED is
R times LOCAL (R = ``oMf.rotation``), so the inertial versions are computed as
``R @ (LOCAL angular part)``.

Pinocchio calls, exactly:

* Loading: ``pin.buildModelFromUrdf(path)``; ``pin.buildReducedModel(model,
  joint_ids_to_lock, q_reference)`` when joints are locked;
  ``model.existFrame`` / ``model.getFrameId``; ``model.createData()``.
  Geometry (lazy, on first use of :attr:`Manipulator.visual_model` /
  :attr:`Manipulator.collision_model`): ``pin.buildGeomFromUrdf(full_model,
  path, pin.GeometryType.VISUAL | COLLISION, package_dirs=...)``.
* Per :meth:`Manipulator.end_link` (one pass, then cached for the same (q, q̇)),
  compiled backend (numba installed, ``backend="auto"``):

  1. ``pin.computeJointJacobiansTimeVariation(model, data, q, dq)``: joint
     placements ``oMi``, velocities, the WORLD joint Jacobian ``J`` and its time
     variation ``dJ``, read through numpy views of ``data`` (persistent, so
     ``data``'s members must not be reassigned): R = ``oMi[parent].rotation`` R_f
     (R_f: the frame in its parent joint), J_ξ = the angular rows of ``J`` on the
     joints that move the frame, J_X = Rᵀ J_ξ, ω_X = J_X q̇, J̇_X q̇ = Rᵀ (angular
     rows of ``dJ``) q̇, λ from R; ``data.oMf`` is not updated.

  Plain-Python backend (``backend="python"``) and :meth:`Manipulator.end_link_reference`
  style calls:

  1. ``pin.forwardKinematics(model, data, q, dq, 0)``: placements, velocities
     and accelerations at q̈ = 0, so the acceleration is the drift J̇ q̇;
  2. ``pin.updateFramePlacement(model, data, fid)`` → ``oMf``; λ from
     ``oMf.rotation`` (rotation matrix → wxyz, never through Pinocchio's xyzw
     coefficients);
  3. ``pin.computeJointJacobians(model, data)`` (reuses the placements of 1);
  4. ``pin.getFrameJacobian(model, data, fid, ReferenceFrame.LOCAL)[3:]`` → J_X;
  5. ``pin.getFrameVelocity(model, data, fid, ReferenceFrame.LOCAL).angular`` → ω_X;
  6. ``pin.getFrameClassicalAcceleration(model, data, fid,
     ReferenceFrame.LOCAL).angular`` → J̇_X q̇ (for angular parts the classical
     and spatial accelerations coincide).

Coordinates: the controlled joint vector ``q`` has one entry per controlled
joint (``nq == nv``), in joint order of the (reduced) Pinocchio model. Revolute
and prismatic joints are used as is; a continuous joint (Pinocchio nq = 2,
(cos θ, sin θ)) is represented by its unwrapped angle θ and mapped to
(cos θ, sin θ) internally. Other joint types are rejected.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.resources
import logging
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import (
    ConfigError,
    FrameNotFoundError,
    InvalidGainError,
    InvalidJointStateError,
    InvalidValueError,
    JointNotFoundError,
    ManipQuatError,
    RobotFileNotFoundError,
    RobotModelError,
    ShapeError,
    SingularConfigurationError,
    SingularityWarning,
    UnknownRobotError,
)

__all__ = [
    "DEFAULT_ACCEL_LIMIT",
    "DEFAULT_DAMPING",
    "DEFAULT_SINGULARITY_THRESHOLD",
    "EXAMPLE_ROBOTS",
    "EndLinkState",
    "Manipulator",
]

logger = logging.getLogger(__name__)

DEFAULT_ACCEL_LIMIT = 50.0
"""Joint acceleration limit [rad/s² or m/s²] when none is given (URDF has none)."""

DEFAULT_DAMPING = 0.05
"""Largest damping ρ_max of the damped least-squares solve [dimensionless]."""

DEFAULT_SINGULARITY_THRESHOLD = 0.05
"""σ_min of the angular Jacobian below which damping turns on and a warning is issued."""

_LOCAL = pin.ReferenceFrame.LOCAL
_HUGE = 1e300  # Pinocchio's "no limit" is ±DBL_MAX; reported as ±inf

_REVOLUTE = frozenset(
    {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
)
_CONTINUOUS = frozenset(
    {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"}
)
_PRISMATIC = frozenset(
    {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
)

_TWO_PI_3 = 2.0 * math.pi / 3.0
_F64 = np.dtype(np.float64)
_new = object.__new__
_C1 = (8,)  # the strides of a contiguous float64 vector


# ---------------------------------------------------------------------------
# Value type
# ---------------------------------------------------------------------------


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

    @classmethod
    def _lazy(
        cls,
        lam: FloatArray,
        rotation: FloatArray,
        omega_body: FloatArray,
        jac_body: FloatArray,
        drift_body: FloatArray,
    ) -> EndLinkState:
        """Build without checks; the inertial fields and σ_min are computed on first access.

        ``_sym`` = (A00, A01, A02, A11, A12, A22, det A) of A = J_X J_Xᵀ (also
        lazy, see :meth:`_symmetric`), from which :func:`_sigma_min_sym` gives
        ``singularity``. The inertial projections are
        ``rotation @`` the body ones. Hot path of :meth:`Manipulator.end_link`.
        """
        obj = object.__new__(cls)
        d = obj.__dict__
        d["lam"] = lam
        d["rotation"] = rotation
        d["omega_body"] = omega_body
        d["jac_body"] = jac_body
        d["drift_body"] = drift_body
        d["_lazy"] = True
        return obj

    def _symmetric(self) -> tuple[float, float, float, float, float, float, float]:
        """(A00, A01, A02, A11, A12, A22, det A) of A = J_X J_Xᵀ (cached)."""
        d = self.__dict__
        sym = d.get("_sym")
        if sym is None:
            sym = d["_sym"] = _sym_of(self.jac_body)
        return sym

    def __getattr__(self, name: str) -> Any:
        # Only reached for fields a lazy state has not computed yet.
        d = self.__dict__
        if "_lazy" not in d:
            raise AttributeError(name)
        buf = d.get("_buf")  # the packed kinematics of the compiled kernel
        if buf is not None and name in ("rotation", "drift_body", "jac_body"):
            if name == "rotation":
                val: Any = buf[10:19].reshape(3, 3)
            elif name == "drift_body":
                val = buf[7:10]
            else:
                val = buf[19:].reshape(3, -1)
        elif name == "singularity":
            val = _sigma_min_sym(*self._symmetric())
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

    @property
    def n(self) -> int:
        """Number of controlled joints (columns of the Jacobians)."""
        return int(self.jac_body.shape[1])


# ---------------------------------------------------------------------------
# Small scalar kernels (hot path; plain floats are faster than numpy for 3x3)
# ---------------------------------------------------------------------------


_wxyz_from_rows = quat._wxyz_from_rows  # kept for the tests that import it


def _sigma_min_sym(
    a00: float, a01: float, a02: float, a11: float, a12: float, a22: float, det_a: float
) -> float:
    """Square root of the smallest eigenvalue of the symmetric PSD 3x3 matrix A = J Jᵀ.

    Closed-form (trigonometric) eigenvalues λ1 >= λ2 >= λ3; the smallest is then
    refined as det(A) / (λ1 λ2), which keeps its relative accuracy near a
    singularity when ``det_a`` is computed accurately (for square J,
    det A = (det J)²).
    """
    qm = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - qm, a11 - qm, a22 - qm
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1
    if p2 <= 1e-300:
        return math.sqrt(max(qm, 0.0))  # A = qm I
    p = math.sqrt(p2 / 6.0)
    det_b = (
        b00 * (b11 * b22 - a12 * a12)
        - a01 * (a01 * b22 - a12 * a02)
        + a02 * (a01 * a12 - b11 * a02)
    )
    r = min(max(det_b / (2.0 * p * p * p), -1.0), 1.0)
    phi = math.acos(r) / 3.0
    l1 = qm + 2.0 * p * math.cos(phi)
    l3 = qm + 2.0 * p * math.cos(phi + _TWO_PI_3)
    l2 = 3.0 * qm - l1 - l3
    if l2 > 0.0 and l1 > 0.0:
        l3 = min(max(det_a / (l1 * l2), 0.0), l2)
    return math.sqrt(max(l3, 0.0))


def _solve_sym3(
    m00: float,
    m01: float,
    m02: float,
    m11: float,
    m12: float,
    m22: float,
    r0: float,
    r1: float,
    r2: float,
) -> tuple[float, float, float]:
    """Solve M y = r for a symmetric 3x3 M (adjugate / determinant)."""
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    c11 = m00 * m22 - m02 * m02
    c12 = m01 * m02 - m00 * m12
    c22 = m00 * m11 - m01 * m01
    det = m00 * c00 + m01 * c01 + m02 * c02
    if det == 0.0:
        raise _singular_solve_error()
    k = 1.0 / det
    return (
        (c00 * r0 + c01 * r1 + c02 * r2) * k,
        (c01 * r0 + c11 * r1 + c12 * r2) * k,
        (c02 * r0 + c12 * r1 + c22 * r2) * k,
    )


def _singular_solve_error() -> SingularConfigurationError:
    """The error of a damped / redundant solve whose J Jᵀ + ρ² I is singular."""
    return SingularConfigurationError(
        "joint_accelerations: J Jᵀ + ρ² I is singular (σ_min = 0 with damping 0); use damping > 0",
        measure=0.0,
        threshold=0.0,
    )


def _sym_of(jb: FloatArray) -> tuple[float, float, float, float, float, float, float]:
    """(A00, A01, A02, A11, A12, A22, det A) of A = J Jᵀ for a 3 x n J, in plain floats.

    For square J, det A = (det J)² (accurate near a singularity).
    """
    r0, r1, r2 = jb.tolist()
    if len(r0) == 3:
        j00, j01, j02 = r0
        j10, j11, j12 = r1
        j20, j21, j22 = r2
        a00 = j00 * j00 + j01 * j01 + j02 * j02
        a01 = j00 * j10 + j01 * j11 + j02 * j12
        a02 = j00 * j20 + j01 * j21 + j02 * j22
        a11 = j10 * j10 + j11 * j11 + j12 * j12
        a12 = j10 * j20 + j11 * j21 + j12 * j22
        a22 = j20 * j20 + j21 * j21 + j22 * j22
        det_j = (
            j00 * (j11 * j22 - j12 * j21)
            - j01 * (j10 * j22 - j12 * j20)
            + j02 * (j10 * j21 - j11 * j20)
        )
        return a00, a01, a02, a11, a12, a22, det_j * det_j
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = (jb @ jb.T).tolist()
    det_a = (
        a00 * (a11 * a22 - a12 * a12)
        - a01 * (a01 * a22 - a12 * a02)
        + a02 * (a01 * a12 - a11 * a02)
    )
    return a00, a01, a02, a11, a12, a22, det_a


def _kernels(required: bool) -> Any:
    """The compiled kernels (:mod:`manipquat._fast_numba`), or None without numba."""
    try:
        return importlib.import_module("manipquat.kernels.api")
    except ImportError:
        if required:
            raise ConfigError("backend='numba' needs numba (pip install manipquat[fast])") from None
        return None


# ---------------------------------------------------------------------------
# Joint coordinates: controlled angles <-> Pinocchio configuration
# ---------------------------------------------------------------------------


class _Coords:
    """Map between one-number-per-joint coordinates and a Pinocchio ``q``.

    Revolute and prismatic joints: q_pin[idx_q] = x[idx_v]. Continuous joints:
    q_pin[idx_q : idx_q + 2] = (cos x[idx_v], sin x[idx_v]).
    """

    def __init__(self, model: Any) -> None:
        self.nq = int(model.nq)
        self.nv = int(model.nv)
        self.names: list[str] = [str(n) for n in list(model.names)[1:]]
        kinds: list[str] = []
        one_q: list[int] = []
        one_v: list[int] = []
        cont_q: list[int] = []
        cont_v: list[int] = []
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            short = jm.shortname()
            name = self.names[jid - 1]
            if short in _REVOLUTE or short in _PRISMATIC:
                kinds.append("revolute" if short in _REVOLUTE else "prismatic")
                one_q.append(jm.idx_q)
                one_v.append(jm.idx_v)
            elif short in _CONTINUOUS:
                kinds.append("continuous")
                cont_q.append(jm.idx_q)
                cont_v.append(jm.idx_v)
            else:
                raise RobotModelError(
                    f"joint {name!r} has Pinocchio type {short} (nq={jm.nq}, nv={jm.nv}); "
                    "only 1-dof revolute, continuous and prismatic joints are supported "
                    "(lock it with locked_joints=[...] or remove it from the URDF)"
                )
        self.kinds = kinds
        self.one_q = np.array(one_q, dtype=np.intp)
        self.one_v = np.array(one_v, dtype=np.intp)
        self.cont_q = np.array(cont_q, dtype=np.intp)
        self.cont_v = np.array(cont_v, dtype=np.intp)
        self.identity = self.nq == self.nv
        self._buf = np.zeros(self.nq)
        lo = np.asarray(model.lowerPositionLimit, dtype=np.float64)
        hi = np.asarray(model.upperPositionLimit, dtype=np.float64)
        vel = np.asarray(model.velocityLimit, dtype=np.float64)
        self.lower = np.full(self.nv, -np.inf)
        self.upper = np.full(self.nv, np.inf)
        self.lower[self.one_v] = lo[self.one_q]
        self.upper[self.one_v] = hi[self.one_q]
        self.lower[self.lower <= -_HUGE] = -np.inf
        self.upper[self.upper >= _HUGE] = np.inf
        self.velocity = vel.copy()
        self.velocity[self.velocity >= _HUGE] = np.inf

    def to_pin(self, x: FloatArray) -> FloatArray:
        """Pinocchio configuration(s) (..., nq) of coordinates (..., nv) (new array)."""
        if self.identity:
            return np.array(x, dtype=np.float64)
        out = np.zeros((*x.shape[:-1], self.nq))
        out[..., self.one_q] = x[..., self.one_v]
        th = x[..., self.cont_v]
        out[..., self.cont_q] = np.cos(th)
        out[..., self.cont_q + 1] = np.sin(th)
        return out

    def to_pin_fast(self, x: FloatArray) -> FloatArray:
        """Like :meth:`to_pin` for one vector; may return ``x`` itself or a reused buffer."""
        if self.identity:
            return x
        b = self._buf
        b[self.one_q] = x[self.one_v]
        th = x[self.cont_v]
        b[self.cont_q] = np.cos(th)
        b[self.cont_q + 1] = np.sin(th)
        return b


# ---------------------------------------------------------------------------
# Robot sources
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _ErdRobot:
    path: str  # relative to cmeel.prefix/share
    frame: str
    locked: tuple[str, ...]
    reference: Mapping[str, float]
    accel: float | Mapping[str, float]
    doc: str


_UR_HOME = {
    "shoulder_pan_joint": 0.0,
    "shoulder_lift_joint": -math.pi / 2,
    "elbow_joint": math.pi / 2,
    "wrist_1_joint": -math.pi / 2,
    "wrist_2_joint": -math.pi / 2,
    "wrist_3_joint": 0.0,
}
# Not a datasheet figure: URDFs carry no acceleration limits; a round value of
# the order of the UR controllers' default joint acceleration.
_UR_ACCEL = 15.0

EXAMPLE_ROBOTS: dict[str, _ErdRobot] = {
    "ur3": _ErdRobot(
        "example-robot-data/robots/ur_description/urdf/ur3_robot.urdf",
        "tool0",
        (),
        _UR_HOME,
        _UR_ACCEL,
        "Universal Robots UR3, 6 revolute joints",
    ),
    "ur5": _ErdRobot(
        "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
        "tool0",
        (),
        _UR_HOME,
        _UR_ACCEL,
        "Universal Robots UR5, 6 revolute joints",
    ),
    "ur10": _ErdRobot(
        "example-robot-data/robots/ur_description/urdf/ur10_robot.urdf",
        "tool0",
        (),
        _UR_HOME,
        _UR_ACCEL,
        "Universal Robots UR10, 6 revolute joints",
    ),
    "panda": _ErdRobot(
        "example-robot-data/robots/panda_description/urdf/panda.urdf",
        "panda_hand",
        ("panda_finger_joint1", "panda_finger_joint2"),
        {
            "panda_joint1": 0.0,
            "panda_joint2": -math.pi / 4,
            "panda_joint3": 0.0,
            "panda_joint4": -3 * math.pi / 4,
            "panda_joint5": 0.0,
            "panda_joint6": math.pi / 2,
            "panda_joint7": math.pi / 4,
            "panda_finger_joint1": 0.0,
            "panda_finger_joint2": 0.0,
        },
        # Franka Emika Panda datasheet joint acceleration limits [rad/s²]
        {
            "panda_joint1": 15.0,
            "panda_joint2": 7.5,
            "panda_joint3": 10.0,
            "panda_joint4": 12.5,
            "panda_joint5": 15.0,
            "panda_joint6": 20.0,
            "panda_joint7": 20.0,
        },
        "Franka Emika Panda, 7 revolute joints (fingers locked)",
    ),
}
"""Robots of example-robot-data known to :meth:`Manipulator.from_example_robot_data`.

Defaults: frame ``tool0`` (UR) / ``panda_hand`` (Panda); reference ("home")
posture UR (0, −π/2, π/2, −π/2, −π/2, 0), Panda (0, −π/4, 0, −3π/4, 0, π/2, π/4);
acceleration limits UR 15 rad/s² (a round value; the URDF has none), Panda the
datasheet values (15, 7.5, 10, 12.5, 15, 20, 20) rad/s². Panda's two finger joints
are locked (at 0) unless ``locked_joints``/``controlled_joints`` say otherwise.
"""


def _erd_share() -> Path:
    """The ``cmeel.prefix/share`` directory of the installed example-robot-data."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise RobotModelError(
            "example-robot-data is not installed (pip install example-robot-data)"
        ) from None
    return Path(str(dist.locate_file("cmeel.prefix/share")))


def _load_model(path: Path) -> Any:
    if not path.is_file():
        raise RobotFileNotFoundError(str(path), "no such file")
    try:
        return pin.buildModelFromUrdf(str(path))
    except (ValueError, RuntimeError) as exc:
        raise RobotModelError(f"cannot build a Pinocchio model from {str(path)!r}: {exc}") from exc


# ---------------------------------------------------------------------------
# Manipulator
# ---------------------------------------------------------------------------


class Manipulator:
    """A serial manipulator whose end-link orientation is controlled.

    Wraps a Pinocchio model (optionally reduced by locking joints) and a frame
    X. The user loop does the Pinocchio work once per step::

        s = m.end_link(q, dq)                 # λ, ω, J, J̇q̇ (cached for this (q, q̇))
        eps = ctrl.update(t, s.lam, s.omega_body, dt)
        ddq = m.joint_accelerations(q, dq, eps)  # solves J q̈ = ε − J̇ q̇

    Solving J q̈ = b = ε − J̇ q̇ (``joint_accelerations``), with J the 3 x n
    angular Jacobian and σ = σ_min(J):

    * n = 3 and σ >= σ0: the exact solution q̈ = J⁻¹ b (closed-form 3x3
      adjugate). For the wrist this is (3.10) / (3.11).
    * σ < σ0 (near a singularity): damped least squares
      q̈ = Jᵀ (J Jᵀ + ρ² I)⁻¹ b with ρ² = ρ_max² (1 − (σ/σ0)²)², which turns on
      smoothly (C¹) at σ = σ0 and keeps q̈ bounded: |q̈| <= g |b| with
      g = max_σ σ/(σ² + ρ²(σ)), e.g. g = 1.07/σ0 for the defaults ρ_max = σ0.
      σ0 = ``singularity_threshold``, ρ_max = ``damping``.
    * n > 3 (redundant): the minimum-norm (or damped) task solution plus a
      null-space posture term,
      q̈ = z + J⁺ (b − J z), z = −K_p (q − q_posture) − K_d q̇, J⁺ = Jᵀ (J Jᵀ + ρ² I)⁻¹,
      i.e. q̈ = J⁺ b + (I − J⁺ J) z. Without damping J q̈ = b exactly, so the
      posture term does not disturb the orientation task.

    The inertial-frame solve uses J_ξ = R J_X, J̇_ξ q̇ = R J̇_X q̇, so it is the
    body solve with b_X = Rᵀ ε_ξ − J̇_X q̇ (identical solutions, same σ).

    The Pinocchio ``model`` and the frame are read when the manipulator is built
    (limits, coordinates, the frame's placement): build a new Manipulator after
    changing them. :attr:`data` may be replaced by a new ``model.createData()``,
    but its members must not be reassigned (the compiled backend reads them
    through views).

    Args:
        model: a Pinocchio ``Model`` of the whole robot (kept as
            :attr:`full_model`).
        frame: name of the end-link frame X (a link or any frame of the model).
        locked_joints: joint names to lock at ``reference_q`` (Pinocchio
            ``buildReducedModel``). Mutually exclusive with ``controlled_joints``.
        controlled_joints: joint names to keep; all others are locked.
        reference_q: configuration of the FULL model, one value per joint
            [rad or m] (continuous joints as angles), or a mapping
            ``{joint name: value}`` (missing joints: 0 clipped into the
            limits). Locked joints stay there; the controlled part is the
            default posture.
        accel_limit: joint acceleration limits [rad/s² or m/s²] for the
            controlled joints: a scalar, a sequence of length n, or a mapping
            ``{joint name: value}`` (missing: ``DEFAULT_ACCEL_LIMIT``). Values
            > 0; ``inf`` allowed. Only exposed, not enforced here.
        damping: ρ_max >= 0 of the damped least-squares solve [dimensionless].
        singularity_threshold: σ0 >= 0: damping onset and the level below which
            ``SingularityWarning`` is issued.
        posture: null-space posture target q_posture (controlled joints),
            default the controlled part of ``reference_q``. Used only if n > 3.
        posture_kp: K_p >= 0 [1/s²] of the posture term.
        posture_kd: K_d >= 0 [1/s] of the posture term.
        urdf_path: the URDF the model came from (needed for geometry).
        package_dirs: directories to resolve ``package://`` mesh URIs.
        name: a display name.
        backend: ``"auto"`` (default: compiled with numba when it is installed,
            ``pip install manipquat[fast]``), ``"numba"`` (required) or
            ``"python"`` (plain floats). Both give the same numbers (tests
            compare them with the numpy reference to 1e-12).

    Raises:
        RobotModelError: unsupported joint type, fewer than 3 controlled joints.
        JointNotFoundError: a locked/controlled/reference joint name is unknown.
        FrameNotFoundError: ``frame`` is not in the model (message lists frames).
        InvalidJointStateError: bad ``reference_q`` or ``posture``.
        InvalidValueError, InvalidGainError: bad limits, damping or gains.
        ConfigError: unknown ``backend``, or ``"numba"`` without numba.
    """

    def __init__(
        self,
        model: Any,
        frame: str,
        *,
        locked_joints: Sequence[str] | None = None,
        controlled_joints: Sequence[str] | None = None,
        reference_q: Any = None,
        accel_limit: Any = None,
        damping: float = DEFAULT_DAMPING,
        singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD,
        posture: Any = None,
        posture_kp: float = 25.0,
        posture_kd: float = 10.0,
        urdf_path: str | Path | None = None,
        package_dirs: Sequence[str | Path] | str | Path | None = None,
        name: str | None = None,
        backend: Literal["auto", "numba", "python"] = "auto",
    ) -> None:
        if not isinstance(model, pin.Model):
            raise RobotModelError(f"model: expected a pinocchio.Model, got {type(model).__name__}")
        if not isinstance(frame, str):
            raise InvalidValueError(f"frame: expected a frame name (str), got {frame!r}")
        self.full_model = model
        self.urdf_path = None if urdf_path is None else Path(urdf_path)
        if package_dirs is None:
            self.package_dirs: list[str] = []
        elif isinstance(package_dirs, (str, Path)):
            self.package_dirs = [str(package_dirs)]
        else:
            self.package_dirs = [str(p) for p in package_dirs]
        self.name = name if name is not None else str(model.name)
        self._full = _Coords(model)
        full_names = self._full.names

        # --- which joints are controlled --------------------------------
        if locked_joints is not None and controlled_joints is not None:
            raise InvalidValueError(
                "give either locked_joints or controlled_joints, not both "
                f"(got locked_joints={list(locked_joints)}, "
                f"controlled_joints={list(controlled_joints)})"
            )
        if controlled_joints is not None:
            keep = self._check_names(controlled_joints)
            locked = [n for n in full_names if n not in keep]
        else:
            locked = self._check_names(locked_joints or ())
        self.locked_joint_names: tuple[str, ...] = tuple(n for n in full_names if n in locked)

        # --- reference configuration (full model) -----------------------
        self._full_ref = self._reference(reference_q)

        # --- reduced model -----------------------------------------------
        if self.locked_joint_names:
            lock_ids = [int(model.getJointId(n)) for n in self.locked_joint_names]
            self.model = pin.buildReducedModel(model, lock_ids, self._full.to_pin(self._full_ref))
        else:
            self.model = model
        self.data = self.model.createData()
        self._coords = _Coords(self.model)
        self._n = self._coords.nv
        if self._n < 3:
            raise RobotModelError(
                f"orientation control needs at least 3 controlled joints, got {self._n} "
                f"({', '.join(self._coords.names) or 'none'})"
            )
        self._shape = (self._n,)
        self.joint_names: tuple[str, ...] = tuple(self._coords.names)
        # index of each controlled joint in the full coordinates
        self._ctrl_in_full = np.array(
            [model.joints[model.getJointId(n)].idx_v for n in self.joint_names], dtype=np.intp
        )

        # --- frame ---------------------------------------------------------
        if not self.model.existFrame(frame):
            raise FrameNotFoundError(frame, [str(f.name) for f in self.model.frames])
        self.frame = frame
        self.frame_id = int(self.model.getFrameId(frame))

        # --- limits ----------------------------------------------------------
        self._lower = self._coords.lower.copy()
        self._upper = self._coords.upper.copy()
        self._velocity = self._coords.velocity.copy()
        self._accel = self._accel_limits(accel_limit)

        # --- solver settings ------------------------------------------------
        # (σ0, ρ_max, K_p, K_d, q_posture (n)) for the compiled kernel
        self._M = np.zeros(4 + self._n)
        self.damping = damping
        self.singularity_threshold = singularity_threshold
        self.posture_kp = posture_kp
        self.posture_kd = posture_kd
        self._posture = (
            self.reference_q if posture is None else self._joint_vector(posture, "posture").copy()
        )
        self._posture_list: list[float] = self._posture.tolist()
        self._M[4:] = self._posture

        # --- per-step state ---------------------------------------------------
        #: whether the last joint_accelerations (or _reference) solve used damped least
        #: squares (ρ > 0): then J q̈ ≠ ε − J̇ q̇ and the error dynamics are not the designed ones
        self.last_damped = False
        self._zero_v = np.zeros(self._n)
        # W = [sign reference of λ (4): the previous λ, or (1, 0, 0, 0) for the canonical
        # w >= 0; R_f of the frame in its parent joint (9, row-major); support mask (n)]
        fr = self.model.frames[self.frame_id]
        support = np.zeros(self._n)
        for jid in list(self.model.supports[int(fr.parentJoint)])[1:]:
            support[self.model.joints[jid].idx_v] = 1.0
        self._W = np.concatenate(([1.0, 0.0, 0.0, 0.0], fr.placement.rotation.ravel(), support))
        self._buf_len = 19 + 3 * self._n  # λ, ω_X, J̇_X q̇, R, J_X (see _fast_numba.end_link)
        self._views: tuple[Any, FloatArray, FloatArray, FloatArray] | None = None
        self._key_q: bytes | None = None
        self._key_dq: bytes | None = None
        self._state: EndLinkState | None = None
        self._last_state: EndLinkState | None = None
        self._warn_armed = True
        self._visual_model: Any = None
        self._collision_model: Any = None
        if backend not in ("auto", "numba", "python"):
            raise ConfigError(f"backend: expected 'auto', 'numba' or 'python', got {backend!r}")
        self._kernel: Any = None if backend == "python" else _kernels(backend == "numba")
        #: ``"numba"`` (the per-step work around Pinocchio is compiled) or ``"python"``
        self.backend = "numba" if self._kernel is not None else "python"
        self._k_end_link: Any = None
        self._ep_end_link: Any = None  # entry points (see _fast_numba.entry_point), built on use
        self._ep_joint_accelerations: Any = None
        if self._kernel is not None:
            self._k_end_link = self._kernel.end_link
            self._k_joint_accelerations = self._kernel.joint_accelerations
        logger.debug(
            "Manipulator %s: frame %s, controlled %s, locked %s",
            self.name,
            frame,
            self.joint_names,
            self.locked_joint_names,
        )

    # ------------------------------------------------------------------
    # Constructors
    # ------------------------------------------------------------------

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        frame: str,
        package_dirs: Sequence[str | Path] | str | Path | None = None,
        **kwargs: Any,
    ) -> Manipulator:
        """Load a URDF file (``pin.buildModelFromUrdf``).

        Args:
            path: the URDF file.
            frame: name of the end-link frame X.
            package_dirs: directories for ``package://`` URIs (geometry only).
            **kwargs: keyword arguments of :class:`Manipulator` (``locked_joints``,
                ``controlled_joints``, ``reference_q``, ``accel_limit``, ``damping``,
                ``singularity_threshold``, ``posture``, ``posture_kp``,
                ``posture_kd``, ``name``).

        Raises:
            RobotFileNotFoundError: ``path`` does not exist.
            RobotModelError: the file is not a valid URDF, or unsupported joints.
            FrameNotFoundError: ``frame`` is not in the model.
        """
        p = Path(path)
        model = _load_model(p)
        kwargs.setdefault("name", str(model.name) or p.stem)
        return cls(model, frame, urdf_path=p, package_dirs=package_dirs, **kwargs)

    @classmethod
    def wrist(cls, frame: str = "end_link", **kwargs: Any) -> Manipulator:
        """The paper's three-revolute wrist (packaged ``data/wrist3r.urdf``).

        Joints ``alpha_joint`` (about x), ``beta_joint`` (y), ``gamma_joint`` (z),
        q = (α, β, γ), so that the end link follows (3.7)–(3.11). Limits: α, γ
        ±π, β ±2.5 rad (reaches the gimbal lock β = ±π/2), 6 rad/s; acceleration
        limit ``DEFAULT_ACCEL_LIMIT`` unless ``accel_limit`` is given. Frames
        ``end_link`` and ``tool`` (same orientation).

        Args:
            frame: the end-link frame, ``"end_link"`` (default) or ``"tool"``.
            **kwargs: keyword arguments of :class:`Manipulator`.
        """
        res = importlib.resources.files("manipquat").joinpath("data/wrist3r.urdf")
        with importlib.resources.as_file(res) as p:
            model = _load_model(Path(p))
        # A package on the file system gives a real path (needed for geometry);
        # a zipped one only a temporary file.
        path = Path(str(res)) if isinstance(res, Path) else None
        kwargs.setdefault("name", "wrist3r")
        return cls(model, frame, urdf_path=path, **kwargs)

    @classmethod
    def from_example_robot_data(
        cls,
        name: str,
        frame: str | None = None,
        *,
        locked_joints: Sequence[str] | None = None,
        controlled_joints: Sequence[str] | None = None,
        reference_q: Any = None,
        accel_limit: Any = None,
        **kwargs: Any,
    ) -> Manipulator:
        """A robot of the installed example-robot-data (files only, no network).

        Known names: see :data:`EXAMPLE_ROBOTS` (``ur3``, ``ur5``, ``ur10``,
        ``panda``). The files are found under
        ``importlib.metadata.distribution("example-robot-data")
        .locate_file("cmeel.prefix/share")``, which is also the package
        directory for meshes. Example, UR5 wrist only::

            Manipulator.from_example_robot_data(
                "ur5", controlled_joints=["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"])

        Args:
            name: robot name (case-insensitive).
            frame: end-link frame; default ``tool0`` (UR) or ``panda_hand``.
            locked_joints: joints to lock; default: the robot's (Panda fingers).
            controlled_joints: joints to keep (all others locked).
            reference_q: full-model configuration or ``{joint: value}``; default
                the robot's home posture (see :data:`EXAMPLE_ROBOTS`).
            accel_limit: default: the robot's (see :data:`EXAMPLE_ROBOTS`).
            **kwargs: other keyword arguments of :class:`Manipulator`.

        Raises:
            UnknownRobotError: ``name`` is not known (the message lists the names).
            RobotModelError: example-robot-data is not installed.
        """
        key = str(name).lower()
        if key not in EXAMPLE_ROBOTS:
            raise UnknownRobotError(str(name), sorted(EXAMPLE_ROBOTS))
        spec = EXAMPLE_ROBOTS[key]
        share = _erd_share()
        path = share / spec.path
        model = _load_model(path)
        if locked_joints is None and controlled_joints is None:
            locked_joints = spec.locked
        if reference_q is None:
            reference_q = dict(spec.reference)
        if accel_limit is None:
            accel_limit = spec.accel
        kwargs.setdefault("name", key)
        return cls(
            model,
            spec.frame if frame is None else frame,
            locked_joints=locked_joints,
            controlled_joints=controlled_joints,
            reference_q=reference_q,
            accel_limit=accel_limit,
            urdf_path=path,
            package_dirs=[share],
            **kwargs,
        )

    # ------------------------------------------------------------------
    # Construction helpers
    # ------------------------------------------------------------------

    def _check_names(self, names: Sequence[str]) -> list[str]:
        if isinstance(names, str):
            names = [names]
        out = []
        for n in names:
            if n not in self._full.names:
                raise JointNotFoundError(str(n), self._full.names)
            out.append(str(n))
        return out

    def _reference(self, reference_q: Any) -> FloatArray:
        full = self._full
        default = np.clip(np.zeros(full.nv), full.lower, full.upper)
        if reference_q is None:
            return default
        if isinstance(reference_q, Mapping):
            out = default.copy()
            for n, val in reference_q.items():
                if n not in full.names:
                    raise JointNotFoundError(str(n), full.names)
                x = v.finite_float(val, f"reference_q[{n!r}]", InvalidJointStateError)
                out[full.names.index(n)] = x
            return out
        a = np.asarray(reference_q, dtype=np.float64) if _numeric(reference_q) else None
        if a is None or a.shape != (full.nv,):
            raise InvalidJointStateError(
                f"reference_q: expected {full.nv} values (one per joint of the full model: "
                f"{', '.join(full.names)}), got {np.shape(reference_q)}"
            )
        if not np.isfinite(a).all():
            raise InvalidJointStateError(f"reference_q: expected finite values, got {a.tolist()}")
        return a.copy()

    def _accel_limits(self, accel_limit: Any) -> FloatArray:
        n = self._n
        if accel_limit is None:
            out = np.full(n, DEFAULT_ACCEL_LIMIT)
        elif isinstance(accel_limit, Mapping):
            out = np.full(n, DEFAULT_ACCEL_LIMIT)
            for jn, val in accel_limit.items():
                if jn in self.joint_names:
                    out[self.joint_names.index(jn)] = float(val)
                elif jn not in self._full.names:
                    raise JointNotFoundError(str(jn), self._full.names)
        else:
            if not _numeric(accel_limit):
                raise InvalidValueError(
                    f"accel_limit: expected a number or {n} numbers, got {accel_limit!r}"
                )
            a = np.asarray(accel_limit, dtype=np.float64)
            if a.ndim == 0:
                out = np.full(n, float(a))
            elif a.shape == (n,):
                out = a.copy()
            else:
                raise InvalidValueError(
                    f"accel_limit: expected a scalar or {n} values (one per controlled joint: "
                    f"{', '.join(self.joint_names)}), got shape {a.shape}"
                )
        if np.isnan(out).any() or not (out > 0.0).all():
            raise InvalidValueError(
                f"accel_limit: expected values > 0 (inf allowed) [rad/s²], got {out.tolist()}"
            )
        return out

    # ------------------------------------------------------------------
    # Properties
    # ------------------------------------------------------------------

    @property
    def nq(self) -> int:
        """Number of controlled joints n (= nv; continuous joints count once)."""
        return self._n

    @property
    def lower(self) -> FloatArray:
        """Lower position limits of the controlled joints [rad or m] (−inf: none)."""
        return self._lower.copy()

    @property
    def upper(self) -> FloatArray:
        """Upper position limits of the controlled joints [rad or m] (inf: none)."""
        return self._upper.copy()

    @property
    def velocity_limit(self) -> FloatArray:
        """Velocity limits of the controlled joints [rad/s or m/s], from the URDF."""
        return self._velocity.copy()

    @property
    def accel_limit(self) -> FloatArray:
        """Acceleration limits of the controlled joints [rad/s² or m/s²] (not enforced here)."""
        return self._accel.copy()

    @property
    def reference_q(self) -> FloatArray:
        """The controlled part of the reference ("home") configuration [rad or m]."""
        return self._full_ref[self._ctrl_in_full].copy()

    @property
    def full_reference_q(self) -> FloatArray:
        """The reference configuration of the full model, one value per joint."""
        return self._full_ref.copy()

    @property
    def full_joint_names(self) -> tuple[str, ...]:
        """Joint names of the full model (controlled and locked)."""
        return tuple(self._full.names)

    @property
    def posture(self) -> FloatArray:
        """Null-space posture target q_posture [rad or m] (redundant arms only)."""
        return self._posture.copy()

    @posture.setter
    def posture(self, value: Any) -> None:
        self._posture = self._joint_vector(value, "posture").copy()
        self._posture_list = self._posture.tolist()
        self._M[4:] = self._posture

    @property
    def posture_kp(self) -> float:
        """Posture stiffness K_p [1/s²] of the null-space term."""
        return self._kp

    @posture_kp.setter
    def posture_kp(self, value: float) -> None:
        self._kp = _nonneg(value, "posture_kp", InvalidGainError)
        self._M[2] = self._kp

    @property
    def posture_kd(self) -> float:
        """Posture damping K_d [1/s] of the null-space term."""
        return self._kd

    @posture_kd.setter
    def posture_kd(self, value: float) -> None:
        self._kd = _nonneg(value, "posture_kd", InvalidGainError)
        self._M[3] = self._kd

    @property
    def damping(self) -> float:
        """ρ_max: damping of the least-squares solve at σ_min = 0 [dimensionless]."""
        return self._rho_max

    @damping.setter
    def damping(self, value: float) -> None:
        self._rho_max = _nonneg(value, "damping", InvalidValueError)
        self._M[1] = self._rho_max

    @property
    def singularity_threshold(self) -> float:
        """σ0: damping turns on, and SingularityWarning fires, below σ_min = σ0."""
        return self._sigma0

    @singularity_threshold.setter
    def singularity_threshold(self, value: float) -> None:
        self._sigma0 = _nonneg(value, "singularity_threshold", InvalidValueError)
        self._M[0] = self._sigma0

    @property
    def last_singularity(self) -> float:
        """σ_min(J) of the last :meth:`joint_accelerations` call (nan before any)."""
        st = self._last_state
        return math.nan if st is None else float(st.singularity)

    @property
    def visual_model(self) -> Any:
        """Pinocchio visual ``GeometryModel`` of the FULL model (loaded on first use).

        Pair it with :attr:`full_model` and :meth:`full_configuration`.
        """
        if self._visual_model is None:
            self._visual_model = self._load_geometry(pin.GeometryType.VISUAL)
        return self._visual_model

    @property
    def collision_model(self) -> Any:
        """Pinocchio collision ``GeometryModel`` of the FULL model (loaded on first use)."""
        if self._collision_model is None:
            self._collision_model = self._load_geometry(pin.GeometryType.COLLISION)
        return self._collision_model

    def load_geometry(self) -> tuple[Any, Any]:
        """Load (once) and return the visual and collision models of the full model.

        Raises:
            RobotModelError: no URDF path is known, or a mesh cannot be loaded.
        """
        return self.visual_model, self.collision_model

    def _load_geometry(self, kind: Any) -> Any:
        if self.urdf_path is None:
            raise RobotModelError(
                f"{self.name}: no URDF path known, so no geometry can be loaded "
                "(build the Manipulator with from_urdf / wrist / from_example_robot_data)"
            )
        try:
            return pin.buildGeomFromUrdf(
                self.full_model, str(self.urdf_path), kind, package_dirs=self.package_dirs
            )
        except (ValueError, RuntimeError, OSError) as exc:
            raise RobotModelError(
                f"cannot load geometry of {str(self.urdf_path)!r} "
                f"(package_dirs={self.package_dirs}): {exc}"
            ) from exc

    def __repr__(self) -> str:
        return (
            f"Manipulator({self.name!r}, frame={self.frame!r}, joints={list(self.joint_names)}, "
            f"locked={list(self.locked_joint_names)})"
        )

    # ------------------------------------------------------------------
    # Configurations
    # ------------------------------------------------------------------

    def neutral(self) -> FloatArray:
        """Pinocchio's neutral configuration (zeros), clipped into the joint limits.

        Note that it can be singular for orientation (UR5 wrist_2 = 0); the
        :attr:`reference_q` posture is a safer start.
        """
        return np.clip(np.zeros(self._n), self._lower, self._upper)

    def full_configuration(self, q: Any) -> FloatArray:
        """Pinocchio configuration of the FULL model for controlled joints ``q``.

        Locked joints take their reference values; continuous joints become
        (cos θ, sin θ). Use with :attr:`full_model` and the geometry models,
        e.g. for visualization.

        Args:
            q: controlled joint values, shape (..., n) [rad or m].

        Returns:
            Pinocchio ``q`` of the full model, shape (..., full_model.nq).
        """
        qa = v.finite_array(q, "q") if _numeric(q) else None
        if qa is None or qa.ndim < 1 or qa.shape[-1] != self._n:
            raise InvalidJointStateError(
                f"q: expected shape (..., {self._n}) (controlled joints "
                f"{', '.join(self.joint_names)}), got {np.shape(q)}"
            )
        full = np.broadcast_to(self._full_ref, (*qa.shape[:-1], self._full.nv)).copy()
        full[..., self._ctrl_in_full] = qa
        return self._full.to_pin(full)

    def _joint_vector(self, x: Any, name: str) -> FloatArray:
        """A float64 vector of shape (n,) with finite entries (InvalidJointStateError)."""
        if type(x) is np.ndarray and x.dtype is _F64 and x.shape == self._shape:
            a = x
        else:
            a = self._joint_vector_convert(x, name)
        _check_finite(a, name)
        return a

    def _joint_vector_convert(self, x: Any, name: str) -> FloatArray:
        if isinstance(x, (str, bytes)) or (
            isinstance(x, (np.ndarray, np.generic)) and x.dtype.kind not in "fiu"
        ):
            what = type(x).__name__ if isinstance(x, (str, bytes)) else f"dtype {x.dtype}"
            raise InvalidJointStateError(
                f"{name}: expected {self._n} real numbers (joints "
                f"{', '.join(self.joint_names)}), got {what}"
            )
        try:
            a = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidJointStateError(
                f"{name}: expected {self._n} real numbers (joints "
                f"{', '.join(self.joint_names)}), got {type(x).__name__}"
            ) from None
        if a.shape != self._shape:
            raise InvalidJointStateError(
                f"{name}: expected shape ({self._n},) (joints {', '.join(self.joint_names)}), "
                f"got shape {a.shape}"
            )
        return a

    # ------------------------------------------------------------------
    # Kinematics
    # ------------------------------------------------------------------

    def reset_sign(self, lam_ref: Any = None) -> None:
        """Choose the sign of λ for the next :meth:`end_link` call.

        By default λ_k is made continuous with the previous call's λ_{k−1}
        (λ_k · λ_{k−1} >= 0). After ``reset_sign()`` the next λ takes the
        canonical sign w >= 0; after ``reset_sign(lam_ref)`` it takes the sign
        with λ · lam_ref >= 0 (e.g. the sign of (3.7) for the wrist).

        Args:
            lam_ref: a non-zero quaternion (w, x, y, z), or None.
        """
        self._lam_ref = None if lam_ref is None else v.quat_exact(lam_ref, "lam_ref")
        self._key_q = self._key_dq = None
        self._state = None

    def end_link(self, q: Any, dq: Any) -> EndLinkState:
        """Orientation kinematics of the end link at (q, q̇).

        A second call with the same values of q and q̇ returns the cached state
        without Pinocchio work (and without touching the sign reference).

        Args:
            q: controlled joint positions, shape (n,) [rad or m].
            dq: controlled joint velocities, shape (n,) [rad/s or m/s].

        Returns:
            The :class:`EndLinkState`.

        Raises:
            InvalidJointStateError: wrong length or non-finite values.
        """
        if (
            type(q) is np.ndarray
            and type(dq) is np.ndarray
            and q.dtype is _F64
            and dq.dtype is _F64
            and q.shape == self._shape
            and dq.shape == self._shape
        ):  # float64 vectors of the right length (anything else: _state_for converts)
            kq, kdq = q.tobytes(), dq.tobytes()
            state = self._state
            if kq == self._key_q and kdq == self._key_dq and state is not None:
                return state
            kernel = self._k_end_link
            if kernel is None:
                return self._compute(q, dq, kq, kdq)
            # Compiled: one Pinocchio pass, computeJointJacobiansTimeVariation (joint
            # placements, velocities, WORLD J and J̇), then one compiled call reading them
            # through views of the Data (_fast_numba.end_link). It tests finiteness after
            # the pass, which takes non-finite revolute angles.
            coords, d = self._coords, self.data
            if coords.identity:
                qp = q
            else:
                _check_finite(q, "q")
                qp = coords.to_pin_fast(q)
            pin.computeJointJacobiansTimeVariation(self.model, d, qp, dq)
            views = self._views
            if views is None or views[0] is not d:
                views = self._data_views()
            buf = np.empty(self._buf_len)
            if q.strides == _C1 and dq.strides == _C1:  # the entry point's types
                code = self._ep_end_link(views[1], views[2], views[3], q, dq, self._W, buf)
            else:
                code = kernel(views[1], views[2], views[3], q, dq, self._W, buf)
            if code >= 0:
                _check_finite(q, "q")  # only reached with a non-finite entry
                _check_finite(dq, "dq")
            # A lazy state on the packed kinematics (hot path: no checks, no copies):
            # lam and omega_body are views of buf now, the other fields on access.
            state = _new(EndLinkState)
            sd = state.__dict__
            sd["lam"], sd["omega_body"], sd["_buf"], sd["_lazy"] = buf[:4], buf[4:7], buf, True
            self._key_q, self._key_dq, self._state = kq, kdq, state
            return state
        return self._state_for(q, dq)[0]

    @property
    def _lam_ref(self) -> tuple[float, float, float, float]:
        """The sign reference of the next λ (the previous λ, or (1, 0, 0, 0))."""
        a, b, c, d = self._W[:4].tolist()
        return a, b, c, d

    @_lam_ref.setter
    def _lam_ref(self, value: Any) -> None:
        self._W[:4] = (1.0, 0.0, 0.0, 0.0) if value is None else value

    def _state_for(self, q: Any, dq: Any) -> tuple[EndLinkState, FloatArray, FloatArray]:
        """(state, q, q̇) with q, q̇ validated; Pinocchio runs only on new values."""
        shape = self._shape
        if type(q) is np.ndarray and q.dtype is _F64 and q.shape == shape:
            qa = q
        else:
            qa = self._joint_vector_convert(q, "q")
        if type(dq) is np.ndarray and dq.dtype is _F64 and dq.shape == shape:
            dqa = dq
        else:
            dqa = self._joint_vector_convert(dq, "dq")
        if self._k_end_link is not None:
            return self.end_link(qa, dqa), qa, dqa  # the compiled pass (or the cached state)
        kq, kdq = qa.tobytes(), dqa.tobytes()
        if kq == self._key_q and kdq == self._key_dq:
            state = self._state
            if state is not None:
                return state, qa, dqa  # same values as a validated, computed state
        return self._compute(qa, dqa, kq, kdq), qa, dqa

    def _compute(self, qa: FloatArray, dqa: FloatArray, kq: bytes, kdq: bytes) -> EndLinkState:
        """The plain-Python pass (backend="python"; the compiled one is in :meth:`end_link`).

        Six Pinocchio calls (FK with a = 0, the frame placement, J, the frame velocity
        and acceleration in LOCAL), λ in plain floats; the inertial parts and σ_min
        are lazy (see :class:`EndLinkState`).
        """
        # One finiteness test for both vectors (a sum of finite values is finite unless
        # it overflows; then the exact per-vector checks decide).
        if not math.isfinite(sum(qa.tolist()) + sum(dqa.tolist())):
            _check_finite(qa, "q")
            _check_finite(dqa, "dq")
        coords = self._coords
        m, d, fid = self.model, self.data, self.frame_id
        qp = qa if coords.identity else coords.to_pin_fast(qa)
        pin.forwardKinematics(m, d, qp, dqa, self._zero_v)
        rot = pin.updateFramePlacement(m, d, fid).rotation
        pin.computeJointJacobians(m, d)
        jb = pin.getFrameJacobian(m, d, fid, _LOCAL)[3:]
        wb = pin.getFrameVelocity(m, d, fid, _LOCAL).angular
        # Spatial and classical accelerations have the same angular part (J̇ q̇).
        ab = pin.getFrameAcceleration(m, d, fid, _LOCAL).angular
        # λ from the rotation matrix, sign continuous with the reference.
        w, x, y, z = quat._wxyz_from_rows(*rot.tolist())
        r0, r1, r2, r3 = self._W[:4].tolist()
        if w * r0 + x * r1 + y * r2 + z * r3 < 0.0:
            w, x, y, z = -w, -x, -y, -z
        self._W[:4] = lam = np.array((w, x, y, z))
        state = EndLinkState._lazy(lam, rot, wb, jb, ab)
        self._key_q, self._key_dq, self._state = kq, kdq, state
        return state

    def _data_views(self) -> tuple[Any, FloatArray, FloatArray, FloatArray]:
        """(data, R_i, J, J̇): numpy views of ``self.data`` that Pinocchio updates in place.

        R_i is the rotation of the frame's parent joint (``data.oMi``), J and J̇
        the WORLD joint Jacobians (``data.J``, ``data.dJ``). The views do not
        own their memory: they are kept with the Data they view, and rebuilt
        when :attr:`data` is replaced.
        """
        d = self.data
        jid = int(self.model.frames[self.frame_id].parentJoint)
        views = (d, d.oMi[jid].rotation, d.J, d.dJ)
        again = (d.oMi[jid].rotation, d.J, d.dJ)  # a view has the same memory both times
        for a, b, shape in zip(views[1:], again, ((3, 3), (6, self._n), (6, self._n)), strict=True):
            if a.shape != shape or a.ctypes.data != b.ctypes.data:
                raise RobotModelError(
                    "this Pinocchio build returns copies of Data members; use backend='python'"
                )
        kernel = self._kernel
        if kernel is not None:
            # the compiled end_link for exactly these views and contiguous float64 q, q̇
            z = np.zeros(self._n)
            self._ep_end_link = kernel.entry_point(
                kernel.end_link, *views[1:], z, z, self._W, np.empty(self._buf_len)
            )
        self._views = views
        return views

    # pickling / copying: the compiled kernels, the Data views and the entry points are
    # rebuilt on use; the arrays the kernels read (_M, _W) are the copy's own
    _UNPICKLED = ("_kernel", "_k_end_link", "_k_joint_accelerations", "_views",
                  "_ep_end_link", "_ep_joint_accelerations")  # fmt: skip

    def __getstate__(self) -> dict[str, Any]:
        state = {k: v for k, v in self.__dict__.items() if k not in self._UNPICKLED}
        state["_M"], state["_W"] = self._M.copy(), self._W.copy()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        for k in self._UNPICKLED:
            self.__dict__[k] = None
        if self.backend == "numba":
            self._kernel = _kernels(False)
            if self._kernel is None:  # unpickled where numba is missing
                self.backend = "python"
            else:
                self._k_end_link = self._kernel.end_link
                self._k_joint_accelerations = self._kernel.joint_accelerations

    def _pinocchio_pass(self, qa: FloatArray, dqa: FloatArray) -> tuple[Any, Any, Any]:
        """Run the one Pinocchio pass; return the Data views (R_i, J, J̇) (compiled loops).

        ``qa``/``dqa`` must be finite float64 vectors of length n. Does not touch
        the cached state; the kernels take :attr:`_W` for the rest.
        """
        coords = self._coords
        d = self.data
        pin.computeJointJacobiansTimeVariation(
            self.model, d, qa if coords.identity else coords.to_pin_fast(qa), dqa
        )
        views = self._views
        if views is None or views[0] is not d:
            views = self._data_views()
        return views[1], views[2], views[3]

    def _damping2(self, sigma: float) -> float:
        """ρ² = ρ_max² (1 − (σ/σ0)²)² for σ < σ0, else 0 (C¹ at σ0)."""
        s0 = self._sigma0
        if sigma >= s0:
            return 0.0
        t = 1.0 - (sigma / s0) ** 2
        return self._rho_max * self._rho_max * t * t

    def _rho2(self, s: EndLinkState, tr: float, det_a: float) -> float:
        """ρ² for the state ``s`` (warns once below σ0); σ_min is computed only if needed.

        Cheap exact test first (tr = tr A, det_a = det A, A = J Jᵀ): λ_min(A) >=
        det A / (λ1 λ2) >= 4 det A / tr(A)², so 4 det A >= σ0² tr(A)² proves
        σ_min >= σ0 (no damping) without eigenvalues.
        """
        self._last_state = s
        s0 = self._sigma0
        if 4.0 * det_a >= s0 * s0 * tr * tr:
            self._warn_armed = True
            return 0.0
        sigma = s.singularity
        if sigma < s0:
            if self._warn_armed:
                self._warn_singular(sigma, stacklevel=4)
            return self._damping2(sigma)
        self._warn_armed = True
        return 0.0

    def _joint_accelerations_entry(self) -> Any:
        """The compiled solve for contiguous float64 arrays (built on first use)."""
        k, n = self._kernel, self._n
        buf, e, z = np.empty(self._buf_len), np.zeros(3), np.zeros(n)
        if n == 3:
            ep = k.entry_point(k.joint_accelerations3, buf, e, True, self._M, z)
        else:
            ep = k.entry_point(k.joint_accelerations, buf, e, True, z, z, self._M, z)
        self._ep_joint_accelerations = ep
        return ep

    def _warn_singular(self, sigma: float, stacklevel: int) -> None:
        """Issue the SingularityWarning (once until σ_min rises above σ0 again)."""
        self._warn_armed = False
        warnings.warn(
            f"{self.name}: angular Jacobian near singular at frame {self.frame!r}: "
            f"σ_min = {sigma:.3g} < singularity_threshold = {self._sigma0:g}; "
            "joint_accelerations uses damped least squares",
            SingularityWarning,
            stacklevel=stacklevel + 1,
        )

    def _singular_error(self, det_j_zero: bool) -> None:
        """Raise SingularConfigurationError (the solve has no solution without damping)."""
        if det_j_zero:
            raise SingularConfigurationError(
                "joint_accelerations: det J = 0 with damping off "
                f"(singularity_threshold = {self._sigma0:g}); use a threshold > 0",
                measure=0.0,
                threshold=self._sigma0,
            )
        raise _singular_solve_error()

    def joint_accelerations(
        self,
        q: Any,
        dq: Any,
        eps: Any,
        frame: Literal["body", "inertial"] = "body",
    ) -> FloatArray:
        """Joint accelerations q̈ realizing the angular acceleration ε: J q̈ = ε − J̇ q̇.

        ``frame="body"``: ε = ε_X (body projections, the law (2.14)/(3.3));
        ``frame="inertial"``: ε = ε_ξ (base projections, (2.15)/(3.12)). See the
        class docstring for the exact, damped and redundant cases; for the wrist
        away from singularity the result equals (3.10) / (3.11). Reuses the
        kinematics of :meth:`end_link` for the same (q, q̇). Records
        :attr:`last_singularity` and ``last_damped`` (ρ > 0: J q̈ ≠ b), and issues
        :class:`SingularityWarning` once
        when σ_min drops below ``singularity_threshold`` (re-armed when it
        rises above again). :meth:`joint_accelerations_reference` is the same
        map written with numpy (tests keep both equal).

        Args:
            q: controlled joint positions, shape (n,) [rad or m].
            dq: controlled joint velocities, shape (n,) [rad/s or m/s].
            eps: commanded angular acceleration ε [rad/s²], shape (3,).
            frame: ``"body"`` or ``"inertial"``.

        Returns:
            q̈, shape (n,) [rad/s² or m/s²] (not clipped to :attr:`accel_limit`).

        Raises:
            InvalidJointStateError: bad q or q̇.
            ShapeError, InvalidValueError: bad ε or ``frame``.
        """
        shape = self._shape
        if (
            type(q) is np.ndarray
            and type(dq) is np.ndarray
            and q.dtype is _F64
            and dq.dtype is _F64
            and q.shape == shape
            and dq.shape == shape
            and q.tobytes() == self._key_q
            and dq.tobytes() == self._key_dq
            and self._state is not None
        ):  # the state end_link just computed (the common case of _state_for, inlined)
            s, qa, dqa = self._state, q, dq
        else:
            s, qa, dqa = self._state_for(q, dq)
        if self._kernel is not None:
            if type(eps) is np.ndarray and eps.dtype is _F64 and eps.shape == (3,):
                ea = eps
            else:
                ea = v.vec3_exact(eps, "eps")
            if frame == "body":
                body = True
            elif frame == "inertial":
                body = False
            else:
                raise InvalidValueError(f"frame: expected 'body' or 'inertial', got {frame!r}")
            out = np.empty(self._n)
            ep = self._ep_joint_accelerations
            if ep is None:
                ep = self._joint_accelerations_entry()
            if ea.strides != _C1:
                ea = ea.copy()  # the entry point takes contiguous ε (q, q̇: as in end_link)
            if self._n == 3:
                code = ep(s.__dict__["_buf"], ea, body, self._M, out)
            elif qa.strides == _C1 and dqa.strides == _C1:
                code = ep(s.__dict__["_buf"], ea, body, qa, dqa, self._M, out)
            else:
                code = self._k_joint_accelerations(
                    s.__dict__["_buf"], ea, body, qa, dqa, self._M, out
                )
            self._last_state = s
            if code == -1:  # σ_min >= σ0: exact solution
                self.last_damped = False
                self._warn_armed = True
                return out
            if code == -2:  # σ_min < σ0: damped least squares (ρ > 0 unless ρ_max = 0)
                self.last_damped = self._rho_max > 0.0
                if self._warn_armed:
                    self._warn_singular(s.singularity, stacklevel=2)
                return out
            if code == 1:
                v.vec3_exact(ea, "eps")  # raises: ε has a non-finite entry
            self.last_damped = False
            self._singular_error(code == 3)
        if type(eps) is np.ndarray and eps.dtype is _F64 and eps.shape == (3,):
            e0, e1, e2 = eps.tolist()
            if not math.isfinite(e0 + e1 + e2):
                v.vec3_exact(eps, "eps")
        else:
            e0, e1, e2 = v.vec3_exact(eps, "eps").tolist()
        if frame == "inertial":
            # b_X = Rᵀ ε_ξ − J̇_X q̇ (J_ξ = R J_X, J̇_ξ q̇ = R J̇_X q̇)
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = s.rotation.tolist()
            e0, e1, e2 = (
                r00 * e0 + r10 * e1 + r20 * e2,
                r01 * e0 + r11 * e1 + r21 * e2,
                r02 * e0 + r12 * e1 + r22 * e2,
            )
        elif frame != "body":
            raise InvalidValueError(f"frame: expected 'body' or 'inertial', got {frame!r}")
        return np.array(self._solve(s, qa, dqa, e0, e1, e2))

    def _solve(
        self, s: EndLinkState, qa: FloatArray, dqa: FloatArray, e0: float, e1: float, e2: float
    ) -> list[float]:
        """Q̈ (a list) for b = ε_X − J̇_X q̇ at state ``s``; plain floats throughout."""
        d0, d1, d2 = s.drift_body.tolist()
        b0, b1, b2 = e0 - d0, e1 - d1, e2 - d2
        jr0, jr1, jr2 = s.jac_body.tolist()
        if self._n == 3:
            (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = jr0, jr1, jr2
            c00 = j11 * j22 - j12 * j21
            c01 = j12 * j20 - j10 * j22
            c02 = j10 * j21 - j11 * j20
            det_j = j00 * c00 + j01 * c01 + j02 * c02
            tr = (
                j00 * j00 + j01 * j01 + j02 * j02
                + j10 * j10 + j11 * j11 + j12 * j12
                + j20 * j20 + j21 * j21 + j22 * j22
            )  # fmt: skip
            rho2 = self._rho2(s, tr, det_j * det_j)
            self.last_damped = rho2 > 0.0
            if rho2 == 0.0:
                # q̈ = J⁻¹ b = adj(J) b / det J  (for the wrist: (3.10) / (3.11))
                if det_j == 0.0:
                    self._singular_error(True)
                k = 1.0 / det_j
                return [
                    (c00 * b0 + (j02 * j21 - j01 * j22) * b1 + (j01 * j12 - j02 * j11) * b2) * k,
                    (c01 * b0 + (j00 * j22 - j02 * j20) * b1 + (j02 * j10 - j00 * j12) * b2) * k,
                    (c02 * b0 + (j01 * j20 - j00 * j21) * b1 + (j00 * j11 - j01 * j10) * b2) * k,
                ]
            # damped: q̈ = Jᵀ (J Jᵀ + ρ² I)⁻¹ b
            a00, a01, a02, a11, a12, a22, _ = s._symmetric()
            y0, y1, y2 = _solve_sym3(a00 + rho2, a01, a02, a11 + rho2, a12, a22 + rho2, b0, b1, b2)
            return [
                j00 * y0 + j10 * y1 + j20 * y2,
                j01 * y0 + j11 * y1 + j21 * y2,
                j02 * y0 + j12 * y1 + j22 * y2,
            ]
        # Redundant: q̈ = z + J⁺ (b − J z), z = −K_p (q − q_posture) − K_d q̇
        a00, a01, a02, a11, a12, a22, det_a = s._symmetric()
        rho2 = self._rho2(s, a00 + a11 + a22, det_a)
        self.last_damped = rho2 > 0.0
        kp, kd = self._kp, self._kd
        z: list[float] = []
        jz0 = jz1 = jz2 = 0.0
        for qi, pi, vi, c0, c1, c2 in zip(
            qa.tolist(), self._posture_list, dqa.tolist(), jr0, jr1, jr2, strict=True
        ):
            zi = -kp * (qi - pi) - kd * vi
            z.append(zi)
            jz0 += c0 * zi
            jz1 += c1 * zi
            jz2 += c2 * zi
        y0, y1, y2 = _solve_sym3(
            a00 + rho2, a01, a02, a11 + rho2, a12, a22 + rho2, b0 - jz0, b1 - jz1, b2 - jz2
        )
        return [
            zi + c0 * y0 + c1 * y1 + c2 * y2
            for zi, c0, c1, c2 in zip(z, jr0, jr1, jr2, strict=True)
        ]

    # ------------------------------------------------------------------
    # Reference implementation (clear, slow; the fast paths are tested against it)
    # ------------------------------------------------------------------

    def end_link_reference(self, q: Any, dq: Any, lam_ref: Any = None) -> EndLinkState:
        """:meth:`end_link` written plainly (reference for tests; no caching, no sign state).

        Pinocchio calls: ``forwardKinematics(q, q̇, 0)``, ``updateFramePlacements``,
        ``computeJointJacobians``, ``getFrameJacobian`` in ``LOCAL`` and
        ``LOCAL_WORLD_ALIGNED``, ``getFrameVelocity`` and
        ``getFrameClassicalAcceleration`` in both frames. λ from
        :func:`manipquat.quaternion.from_matrix` (sign: λ·``lam_ref`` >= 0, default
        w >= 0); σ_min from ``numpy.linalg.svd``. Does not touch the cached state
        or the sign reference of :meth:`end_link`.
        """
        qa = self._joint_vector(q, "q")
        dqa = self._joint_vector(dq, "dq")
        m = self.model
        d = m.createData()
        fid = self.frame_id
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        pin.forwardKinematics(m, d, self._coords.to_pin(qa), dqa, np.zeros(self._n))
        pin.updateFramePlacements(m, d)
        pin.computeJointJacobians(m, d)
        rot = np.array(d.oMf[fid].rotation)
        lam = quat.from_matrix(rot)
        if lam_ref is not None and float(lam @ np.asarray(lam_ref, dtype=float)) < 0.0:
            lam = -lam
        jb = np.array(pin.getFrameJacobian(m, d, fid, _LOCAL)[3:])
        return EndLinkState(
            lam=lam,
            rotation=rot,
            omega_body=np.array(pin.getFrameVelocity(m, d, fid, _LOCAL).angular),
            omega_inertial=np.array(pin.getFrameVelocity(m, d, fid, lwa).angular),
            jac_body=jb,
            jac_inertial=np.array(pin.getFrameJacobian(m, d, fid, lwa)[3:]),
            drift_body=np.array(pin.getFrameClassicalAcceleration(m, d, fid, _LOCAL).angular),
            drift_inertial=np.array(pin.getFrameClassicalAcceleration(m, d, fid, lwa).angular),
            singularity=float(np.linalg.svd(jb, compute_uv=False).min()),
        )

    def joint_accelerations_reference(
        self, q: Any, dq: Any, eps: Any, frame: Literal["body", "inertial"] = "body"
    ) -> FloatArray:
        """:meth:`joint_accelerations` written with numpy (reference for tests; no warnings).

        b = ε − J̇ q̇ in the chosen frame; ρ² from σ_min (SVD); n = 3:
        ``np.linalg.solve(J, b)`` (ρ = 0) or Jᵀ (J Jᵀ + ρ² I)⁻¹ b; n > 3:
        z + J⁺ (b − J z) with J⁺ = Jᵀ (J Jᵀ + ρ² I)⁻¹.
        """
        s = self.end_link_reference(q, dq)
        qa = self._joint_vector(q, "q")
        dqa = self._joint_vector(dq, "dq")
        e = v.vec3_exact(eps, "eps")
        if frame == "body":
            jac, b = s.jac_body, e - s.drift_body
        elif frame == "inertial":
            jac, b = s.jac_inertial, e - s.drift_inertial
        else:
            raise InvalidValueError(f"frame: expected 'body' or 'inertial', got {frame!r}")
        rho2 = self._damping2(s.singularity)
        self.last_damped = rho2 > 0.0
        if self._n == 3 and rho2 == 0.0:
            sol: FloatArray = np.asarray(np.linalg.solve(jac, b), dtype=np.float64)
            return sol
        pinv = jac.T @ np.linalg.inv(jac @ jac.T + rho2 * np.eye(3))
        if self._n == 3:
            damped: FloatArray = pinv @ b
            return damped
        z = -self._kp * (qa - self._posture) - self._kd * dqa
        out: FloatArray = z + pinv @ (b - jac @ z)
        return out


def _check_finite(a: FloatArray, name: str) -> None:
    """Raise InvalidJointStateError if ``a`` (a float64 vector) has a non-finite entry."""
    # Fast path: a sum of finite numbers is finite unless it overflows.
    if not math.isfinite(sum(a.tolist())) and not np.isfinite(a).all():
        raise InvalidJointStateError(f"{name}: expected finite values, got {a.tolist()}")


def _numeric(x: Any) -> bool:
    """True if ``x`` converts to a float array (no strings)."""
    if isinstance(x, (str, bytes)):
        return False
    try:
        np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return True


def _nonneg(x: Any, name: str, exc: type[ManipQuatError]) -> float:
    val = v.finite_float(x, name, exc)
    if val < 0.0:
        raise exc(f"{name}: expected a finite value >= 0, got {val}")
    return val
