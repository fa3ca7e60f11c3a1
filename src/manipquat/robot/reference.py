"""The plain references of Manipulator.end_link and joint_accelerations (numpy, for tests).

They use other Pinocchio calls than the kernels (frame velocities and accelerations in both
frames), :func:`manipquat.quaternion.from_matrix` for λ, numpy's SVD for σ_min and
``numpy.linalg`` for the solve, so that a test comparing the two checks the kernels against
an independent computation. Only the damping schedule ρ²(σ) is shared (a definition, not a
computation: :func:`manipquat.kernels.solve.damping_rho2`). Pinocchio calls:
``forwardKinematics(model, data, q, q̇, 0)``, ``updateFramePlacements``,
``computeJointJacobians``, ``getFrameJacobian``, ``getFrameVelocity`` and
``getFrameClassicalAcceleration`` in ``LOCAL`` and ``LOCAL_WORLD_ALIGNED``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from .. import _validate as v
from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import InvalidValueError
from ..kernels._jit import interpreted
from ..kernels.solve import damping_rho2
from .state import EndLinkState

_LOCAL = pin.ReferenceFrame.LOCAL
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_rho2 = interpreted(damping_rho2)


def end_link_reference(m: Any, q: Any, dq: Any, lam_ref: Any = None) -> EndLinkState:
    """:meth:`Manipulator.end_link` of ``m`` written plainly (no caching, no sign state)."""
    qa = m._joint_vector(q, "q")
    dqa = m._joint_vector(dq, "dq")
    model = m.model
    d = model.createData()
    fid = m.frame_id
    pin.forwardKinematics(model, d, m._coords.to_pin(qa), dqa, np.zeros(m.nq))
    pin.updateFramePlacements(model, d)
    pin.computeJointJacobians(model, d)
    rot = np.array(d.oMf[fid].rotation)
    lam = quat.from_matrix(rot)
    if lam_ref is not None and float(lam @ np.asarray(lam_ref, dtype=float)) < 0.0:
        lam = -lam
    jb = np.array(pin.getFrameJacobian(model, d, fid, _LOCAL)[3:])
    return EndLinkState(
        lam=lam,
        rotation=rot,
        omega_body=np.array(pin.getFrameVelocity(model, d, fid, _LOCAL).angular),
        omega_inertial=np.array(pin.getFrameVelocity(model, d, fid, _LWA).angular),
        jac_body=jb,
        jac_inertial=np.array(pin.getFrameJacobian(model, d, fid, _LWA)[3:]),
        drift_body=np.array(pin.getFrameClassicalAcceleration(model, d, fid, _LOCAL).angular),
        drift_inertial=np.array(pin.getFrameClassicalAcceleration(model, d, fid, _LWA).angular),
        singularity=float(np.linalg.svd(jb, compute_uv=False).min()),
        pos=np.array(d.oMf[fid].translation),
        v_body=np.array(pin.getFrameVelocity(model, d, fid, _LOCAL).linear),
        v_inertial=np.array(pin.getFrameVelocity(model, d, fid, _LWA).linear),
        jac_linear_body=np.array(pin.getFrameJacobian(model, d, fid, _LOCAL)[:3]),
        drift_linear_body=np.array(pin.getFrameClassicalAcceleration(model, d, fid, _LOCAL).linear),
    )


def joint_accelerations_reference(
    m: Any, q: Any, dq: Any, eps: Any, frame: str = "body"
) -> tuple[FloatArray, bool]:
    """(q̈, damped) of :meth:`Manipulator.joint_accelerations` for ``m``, with numpy.

    b = ε − J̇ q̇ in the chosen frame; ρ² from σ_min (SVD); n = 3:
    ``np.linalg.solve(J, b)`` (ρ = 0) or Jᵀ (J Jᵀ + ρ² I)⁻¹ b; n > 3:
    z + J⁺ (b − J z) with J⁺ = Jᵀ (J Jᵀ + ρ² I)⁻¹ and z of :func:`null_space_target`.
    """
    s = end_link_reference(m, q, dq)
    qa = m._joint_vector(q, "q")
    dqa = m._joint_vector(dq, "dq")
    e = v.vec3_exact(eps, "eps")
    if frame == "body":
        jac, b = s.jac_body, e - s.drift_body
    elif frame == "inertial":
        jac, b = s.jac_inertial, e - s.drift_inertial
    else:
        raise InvalidValueError(f"frame: expected 'body' or 'inertial', got {frame!r}")
    rho2 = float(_rho2(s.singularity, m.singularity_threshold, m.damping))
    if m.nq == 3 and rho2 == 0.0:
        return np.asarray(np.linalg.solve(jac, b), dtype=np.float64), False
    pinv = jac.T @ np.linalg.inv(jac @ jac.T + rho2 * np.eye(3))
    if m.nq == 3:
        return pinv @ b, rho2 > 0.0
    z = null_space_target(m, qa, dqa)
    return z + pinv @ (b - jac @ z), rho2 > 0.0


def null_space_target(m: Any, qa: FloatArray, dqa: FloatArray) -> FloatArray:
    """The null-space target z of the redundant solve, from the public settings (numpy).

    z = −K_p (q − q_posture) − K_d q̇ (the posture "start" not yet taken: q_posture = q),
    and inside the outer ``limit_margin`` h of a joint's finite range [q_lo, q_hi] the
    limit term −K_l d / max(1 − d/(q_hi − e), 0.05) − 2√K_l q̇_out with e = q_hi − h (q_hi −
    q_lo), d = q − e, q̇_out = max(q̇, 0) (at the lower limit the mirror image).
    """
    pending = m.posture_mode == "start" and not m.posture_taken
    posture = qa if pending else m.posture
    z = -m.posture_kp * (qa - posture) - m.posture_kd * dqa
    lo, hi, h, kl = m.lower, m.upper, m.limit_margin, m.limit_kp
    damp = 2.0 * np.sqrt(kl)
    for j in range(m.nq):
        width = hi[j] - lo[j]
        if not (np.isfinite(width) and h > 0.0):
            continue
        top, bottom = hi[j] - h * width, lo[j] + h * width
        if qa[j] > top:
            d = qa[j] - top
            z[j] -= kl * d / max(1.0 - d / (hi[j] - top), 0.05) + damp * max(dqa[j], 0.0)
        elif qa[j] < bottom:
            d = qa[j] - bottom
            z[j] -= kl * d / max(1.0 - d / (lo[j] - bottom), 0.05) + damp * min(dqa[j], 0.0)
    return z
