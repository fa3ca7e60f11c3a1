"""The manipulator's side of full-pose control: the screw-rate map to q̈ and the Pinocchio layer.

* :func:`pose_joint_accelerations`: q̈ from the commanded screw rate [ε_X; a_X] of a pose
  law (``PoseController.update``), through the 6 x n LOCAL Jacobian with the CLASSICAL drift,
  J q̈ = [ε_X − J̇_X q̇ ; a_X + ω_X × v_X − (Rᵀ r'')_{q̈=0}] (BIQUATERNION.md §4.1, §8.4);
  the kernel :func:`manipquat.kernels.pose_kinematics.pose_joint_accelerations`, compiled
  or interpreted as the manipulator's backend, on the kinematics
  :meth:`Manipulator.end_link` computed for the same (q, q̇).
* :func:`pose_joint_accelerations_reference`: the same map with numpy and other Pinocchio
  calls (``getFrameJacobian(LOCAL)``, ``getFrameAcceleration(LOCAL)``: the *spatial* drift
  J̇ q̇, so that J q̈ = [ε_X; a_X] − J̇ q̇ with no ω × v term), the tests' reference.
* Conversions between Pinocchio's ``SE3`` / ``Motion`` (stored linear, angular) and the dual
  quaternions and screws of :mod:`manipquat.dualquat` (stored real, dual: angular, linear).

Redundancy, singularities and limits are handled as in the orientation solve: for n > 6 the
null-space posture term of the manipulator's settings; below σ_min(J) = σ0
(``singularity_threshold``, now of the 6 x n J in SI units: rad and m) damped least squares
with the same schedule ρ²(σ), ``last_damped`` set and one :class:`SingularityWarning`; the
joint limits are enforced by the plant (:class:`manipquat.sim.plants.ManipulatorPlant`).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pinocchio as pin

from .. import _validate as v
from .. import dualquat as dq8
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import RobotModelError, ShapeError, SingularityWarning
from ..kernels._jit import entry_point, interpreted
from ..kernels.layout import BAD_INPUT, DAMPED, OK
from ..kernels.solve import PUSHES_LIMIT, damping_rho2
from ..kernels.status import status_error
from . import posture as _posture
from . import reference as _ref
from . import threads as _threads

__all__ = [
    "dual_quaternion_to_se3",
    "motion_to_screw",
    "pose_joint_accelerations",
    "pose_joint_accelerations_reference",
    "pose_singularity",
    "screw_to_motion",
    "se3_to_dual_quaternion",
]

_F64 = np.dtype(np.float64)
_ND = np.ndarray  # (a global name: cheaper in the checks of the hot path)
_LOCAL = pin.ReferenceFrame.LOCAL
_ident = _threads.ident
_rho2 = interpreted(damping_rho2)


# ---------------------------------------------------------------------------
# Pinocchio <-> dual quaternions and screws (the one place of the storage orders)
# ---------------------------------------------------------------------------


def se3_to_dual_quaternion(placement: Any, lam_ref: Any = None) -> FloatArray:
    """Λ = λ + s ½ r∘λ (8,) of a Pinocchio ``SE3`` (``oMf``: frame in the base).

    Args:
        placement: a ``pinocchio.SE3``.
        lam_ref: optional quaternion (wxyz); the sign of λ is chosen with λ · lam_ref >= 0
            (default: w >= 0). The dual part follows the real part's sign.
    """
    lam = quat.from_matrix(np.asarray(placement.rotation))
    if lam_ref is not None and float(lam @ v.quat(lam_ref, "lam_ref")) < 0.0:
        lam = -lam
    return dq8.from_pose(lam, np.asarray(placement.translation))


def dual_quaternion_to_se3(p: Any) -> Any:
    """The Pinocchio ``SE3`` of a dual quaternion (its unit part's pose; ±Λ give the same)."""
    lam, pos = dq8.to_pose(p)
    return pin.SE3(quat.to_matrix(lam), np.asarray(pos, dtype=np.float64))


def motion_to_screw(motion: Any) -> FloatArray:
    """The screw ω + s v (6,) = [angular, linear] of a Pinocchio ``Motion`` (linear, angular)."""
    return np.concatenate((np.asarray(motion.angular), np.asarray(motion.linear)))


def screw_to_motion(w: Any) -> Any:
    """The Pinocchio ``Motion`` (linear, angular) of a screw [angular, linear] (6,)."""
    a = v.finite_array(w, "w", (6,))
    if a.shape != (6,):
        raise ShapeError("w", "shape (6,)", a.shape)
    return pin.Motion(a[3:].copy(), a[:3].copy())


# ---------------------------------------------------------------------------
# the map [ε_X; a_X] -> q̈
# ---------------------------------------------------------------------------


def _command(cmd: Any) -> FloatArray:
    """``cmd`` as a float64 (6,) vector (any strides; the kernel tests finiteness)."""
    if type(cmd) is _ND and cmd.dtype is _F64 and cmd.shape == (6,):
        return cmd
    a = v.finite_array(cmd, "cmd", (6,))
    if a.shape != (6,):
        raise ShapeError("cmd", "shape (6,) = [eps_body (3), a_body (3)]", a.shape)
    return np.ascontiguousarray(a, dtype=np.float64)


def _full_pose(m: Any) -> None:
    if m.nq < 6:
        raise RobotModelError(
            f"{m.name}: a full pose needs at least 6 controlled joints, got {m.nq} "
            f"({', '.join(m.joint_names)}); control the orientation only "
            "(joint_accelerations) or control more joints"
        )


def pose_joint_accelerations(m: Any, q: Any, dq: Any, cmd: Any) -> FloatArray:
    """Q̈ realizing the commanded screw rate ``cmd`` = [ε_X, a_X] of the tool frame.

    See :meth:`manipquat.robot.Manipulator.pose_joint_accelerations`.
    """
    if _ident() != m._owner:  # another thread: its own copy of the per-step state
        m = _threads.here(m)
    n = m._n
    if n < 6:
        _full_pose(m)
    s = m._state
    if (
        type(q) is _ND
        and type(dq) is _ND
        and q.dtype is _F64
        and dq.dtype is _F64
        and q.shape == dq.shape == (n,)
        and s is not None
        and q.tobytes() == m._key_q
        and dq.tobytes() == m._key_dq
    ):  # the state end_link just computed (the documented loop, inlined)
        qa, dqa = q, dq
    else:
        s, qa, dqa = m._state_for(q, dq)
    if type(cmd) is _ND and cmd.dtype is _F64 and cmd.shape == (6,):
        c = cmd  # the controller's output (_command, inlined)
    else:
        c = _command(cmd)
    out = np.empty(n)
    d = s.__dict__
    ep = m._ep_pose_joint_accelerations
    if ep is None:  # the compiled function for these argument types (built on first use)
        z, za = np.zeros(n), np.zeros(2 * n)[::2]  # cmd, q, q̇: 1-d float64 of any strides
        ep = m._ep_pose_joint_accelerations = entry_point(
            m._k_pose_joint_accelerations, d["_buf"], d["_pose"], za[:6], za, za, m._M, z
        )
    code = ep(d["_buf"], d["_pose"], c, qa, dqa, m._M, out)
    m._last_state, m._last_pose = s, True
    if code == OK:
        m._damped = False
        m._warn_armed = True
        return out
    return solve_status(m, d["_buf"], d["_pose"], qa, dqa, c, out, code)


def solve_status(m: Any, buf: FloatArray, pose: FloatArray, qa: FloatArray, dqa: FloatArray,
                 c: FloatArray, out: FloatArray, code: int,
                 stacklevel: int = 4) -> FloatArray:  # fmt: skip
    """``out`` for a solve kernel status other than OK: warn, flag, or raise.

    The rest of :func:`pose_joint_accelerations` (and of the fused pose step,
    :class:`manipquat.sim.fast.PoseFastLoop`): ``buf``/``pose`` the packed kinematics the
    solve used.
    """
    if code <= PUSHES_LIMIT:  # a joint pushes a position limit: reported once, as for ε
        _posture.warn_limits(m, qa, dqa, out)
        code += OK - PUSHES_LIMIT  # OK or DAMPED
    if code == OK:
        m._damped = False
        m._warn_armed = True
        return out
    if code == DAMPED:
        m._damped = bool(m._M[1] > 0.0)
        if m._warn_armed:
            m._warn_armed = False
            warnings.warn(
                f"{m.name}: frame Jacobian near singular at frame {m.frame!r}: "
                f"σ_min(J) = {float(m._k_pose_singularity(buf, pose)):.3g} < "
                f"singularity_threshold = "
                f"{m._M[0]:g}; pose_joint_accelerations uses damped least squares",
                SingularityWarning,
                stacklevel=stacklevel,
            )
        return out
    m._damped = False
    if code == BAD_INPUT:
        v.finite_array(c, "cmd", (6,))  # raises: a non-finite entry
    raise status_error(code, "pose_joint_accelerations", threshold=float(m._M[0]))


def pose_singularity(m: Any, state: Any) -> float:
    """σ_min of the 6 x n LOCAL frame Jacobian [ω; v] of an :class:`EndLinkState` of ``m``."""
    d = state.__dict__
    if "_pose" in d and "_buf" in d:
        return float(m._k_pose_singularity(d["_buf"], d["_pose"]))
    jac = np.vstack((state.jac_body, state.jac_linear_body))
    return float(np.linalg.svd(jac, compute_uv=False)[-1]) if jac.shape[1] >= 6 else 0.0


def pose_joint_accelerations_reference(
    m: Any, q: Any, dq: Any, cmd: Any
) -> tuple[FloatArray, bool]:
    """(q̈, damped) of :func:`pose_joint_accelerations` with numpy and the SPATIAL drift.

    Pinocchio: ``forwardKinematics(q, q̇, 0)``, ``updateFramePlacements``,
    ``computeJointJacobians``, ``getFrameJacobian(LOCAL)`` and ``getFrameAcceleration(LOCAL)``
    (= J̇ q̇, the spatial drift, which pairs with a_X = d/dt v_X directly); σ_min by SVD;
    J⁺ = Jᵀ (J Jᵀ + ρ² I)⁻¹; n > 6: z + J⁺ (b − J z) with z of
    :func:`manipquat.robot.reference.null_space_target` (posture and joint-limit terms).
    """
    _full_pose(m)
    qa = m._joint_vector(q, "q")
    dqa = m._joint_vector(dq, "dq")
    c = _command(cmd)
    model, fid = m.model, m.frame_id
    d = model.createData()
    pin.forwardKinematics(model, d, m._coords.to_pin(qa), dqa, np.zeros(m.nq))
    pin.updateFramePlacements(model, d)
    pin.computeJointJacobians(model, d)
    j6 = np.array(pin.getFrameJacobian(model, d, fid, _LOCAL))
    jac = np.vstack((j6[3:], j6[:3]))  # rows (angular, linear): the screw's order
    drift = motion_to_screw(pin.getFrameAcceleration(model, d, fid, _LOCAL))
    b = c - drift
    sig = float(np.linalg.svd(jac, compute_uv=False)[-1])
    rho2 = float(_rho2(sig, m.singularity_threshold, m.damping))
    pinv = jac.T @ np.linalg.inv(jac @ jac.T + rho2 * np.eye(6))
    if m.nq == 6:
        if rho2 == 0.0:
            return np.asarray(np.linalg.solve(jac, b), dtype=np.float64), False
        return pinv @ b, True
    z = _ref.null_space_target(m, qa, dqa)  # the orientation reference's null-space target
    return z + pinv @ (b - jac @ z), rho2 > 0.0
