"""A Pinocchio manipulator seen from its end link: λ, ω, ε and the map ε → q̈.

:class:`Manipulator` turns a URDF arm into the quantities of the paper's section 3 for any
serial chain: the orientation λ of a chosen frame X (the "end link") in the base frame ξ, its
angular velocity ω = J q̇ in both projections, the drift J̇ q̇, and, given a commanded angular
acceleration ε, the joint accelerations q̈ solving J q̈ = ε − J̇ q̇ (the generalization of
(3.10)/(3.11)). It is a façade: the robot (joints, frame, limits) is
:class:`~.model.JointModel`'s, the per-step work :class:`~.engine.ManipulatorEngine`'s (one
Pinocchio pass and the kernels of :mod:`manipquat.kernels.kinematics` and
:mod:`manipquat.kernels.solve`, compiled or interpreted as chosen at construction); here are
the constructors, the solver settings and the numpy references.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import InvalidGainError, InvalidValueError, ManipQuatError
from ..frames import Frame
from . import loading
from . import reference as _ref
from .engine import ManipulatorEngine, is_body_frame
from .loading import EXAMPLE_ROBOTS
from .model import DEFAULT_ACCEL_LIMIT
from .state import EndLinkState

__all__ = [
    "DEFAULT_ACCEL_LIMIT",
    "DEFAULT_DAMPING",
    "DEFAULT_SINGULARITY_THRESHOLD",
    "EXAMPLE_ROBOTS",
    "EndLinkState",
    "Manipulator",
]

logger = logging.getLogger(__name__)

DEFAULT_DAMPING = 0.05
"""Largest damping ρ_max of the damped least-squares solve [dimensionless]."""

DEFAULT_SINGULARITY_THRESHOLD = 0.05
"""σ_min of the angular Jacobian below which damping turns on and a warning is issued."""


class Manipulator(ManipulatorEngine):
    """A serial manipulator whose end-link orientation is controlled.

    Wraps a Pinocchio model (optionally reduced by locking joints) and a frame
    X. The user loop does the Pinocchio work once per step::

        s = m.end_link(q, dq)                 # λ, ω, J, J̇q̇ (cached for this (q, q̇))
        eps = ctrl.update(t, s.lam, s.omega_body, dt)
        ddq = m.joint_accelerations(q, dq, eps)  # solves J q̈ = ε − J̇ q̇ in ε's frame

    Frames: ``_body`` = projections on the end-link axes X = Pinocchio
    ``ReferenceFrame.LOCAL``; ``_inertial`` = projections on the base axes ξ =
    ``ReferenceFrame.LOCAL_WORLD_ALIGNED``. Only the angular rows (3:6) of Pinocchio's
    6-D quantities are used; for them LOCAL_WORLD_ALIGNED is R times LOCAL
    (R = ``oMf.rotation``), so the inertial quantities are R times the body ones.

    Pinocchio calls, exactly:

    * Loading: ``pin.buildModelFromUrdf(path)``; ``pin.buildReducedModel(model,
      joint_ids_to_lock, q_reference)`` when joints are locked;
      ``model.existFrame`` / ``model.getFrameId``; ``model.createData()``.
      Geometry (on first use of :attr:`visual_model` / :attr:`collision_model`):
      ``pin.buildGeomFromUrdf(full_model, path, pin.GeometryType.VISUAL | COLLISION,
      package_dirs=...)``.
    * Per :meth:`end_link` (one pass, then cached for the same (q, q̇)), both backends:
      ``pin.computeJointJacobiansTimeVariation(model, data, q, dq)``: joint placements
      ``oMi``, the WORLD joint Jacobian ``J`` and its time variation ``dJ``, read through
      numpy views of ``data`` (so ``data``'s members must not be reassigned). The kernel
      :func:`~manipquat.kernels.kinematics.end_link` then forms R = ``oMi[parent].rotation``
      R_f (R_f: the frame in its parent joint), J_ξ = the angular rows of ``J`` on the
      joints that move the frame, J_X = Rᵀ J_ξ, ω_X = J_X q̇, J̇_X q̇ = Rᵀ (angular rows of
      ``dJ``) q̇ and λ from R; ``data.oMf`` is not updated.
    * :meth:`end_link_reference` / :meth:`joint_accelerations_reference` (tests): see
      :mod:`manipquat.robot.reference`.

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
    but its members must not be reassigned (the kernels read them through views).

    Args:
        model: a Pinocchio ``Model`` of the whole robot (kept as :attr:`full_model`).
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
        backend: ``"auto"`` (default: ``"numba"`` when numba is installed),
            ``"numba"`` (the kernels compiled) or ``"python"`` (the same kernels
            run as plain Python). Both give the same numbers (tests compare them
            with the numpy reference to 1e-12).

    Attributes:
        full_model: the Pinocchio ``Model`` given (all joints, also the locked ones).
        model: the model the kinematics run on: ``full_model`` itself when no joint is
            locked, else the reduced model of ``pin.buildReducedModel``.
        data: ``model.createData()``, written by each :meth:`end_link` pass.
        joint_names: the controlled joints, in the joint order of :attr:`model`, which is
            the order of q, q̇ and q̈; the locked joints are in ``locked_joint_names`` and
            every joint of the full model in :attr:`full_joint_names`. For the packaged
            wrist ``("alpha_joint", "beta_joint", "gamma_joint")`` (q = (α, β, γ));
            for UR5 with ``controlled_joints=["wrist_1_joint", "wrist_2_joint",
            "wrist_3_joint"]`` those three names, the shoulder and elbow being locked.
        locked_joint_names: the joints held at ``full_reference_q``, in model order.
        frame: the name of the end-link frame X; ``frame_id`` its Pinocchio index.
        urdf_path: the URDF file the model was read from (a :class:`pathlib.Path`), or
            None; it is what :attr:`visual_model` / :attr:`collision_model` load.
            :meth:`from_urdf`: the path given; :meth:`wrist`: the packaged file
            ``manipquat/data/wrist3r.urdf`` inside the installed package (None when the
            package is zipped, so that no geometry can be loaded);
            :meth:`from_example_robot_data`: the file in example-robot-data's share
            directory; ``Manipulator(model, ...)``: the ``urdf_path`` argument. A
            reduced model keeps the path of the full robot's file.
        package_dirs: the directories for ``package://`` URIs of the geometry.
        name: a display name.
        backend: ``"numba"`` or ``"python"``: the kernels' backend, chosen at construction.
        last_damped: whether the last solve used damped least squares (ρ > 0): then
            J q̈ ≠ ε − J̇ q̇ and the error dynamics are not the designed ones.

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
        super().__init__(
            model,
            frame,
            backend=backend,
            locked_joints=locked_joints,
            controlled_joints=controlled_joints,
            reference_q=reference_q,
            accel_limit=accel_limit,
            urdf_path=urdf_path,
            package_dirs=package_dirs,
            name=name,
        )
        # the settings live in the solve kernel's array _M (see ManipulatorEngine)
        self.damping = damping
        self.singularity_threshold = singularity_threshold
        self.posture_kp = posture_kp
        self.posture_kd = posture_kd
        self.posture = self.reference_q if posture is None else posture
        logger.debug(
            "Manipulator %s: frame %s, controlled %s, locked %s, backend %s",
            self.name,
            frame,
            self.joint_names,
            self.locked_joint_names,
            self.backend,
        )

    # ------------------------------------------------------------------ constructors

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
                ``posture_kd``, ``name``, ``backend``).

        Raises:
            RobotFileNotFoundError: ``path`` does not exist.
            RobotModelError: the file is not a valid URDF, or unsupported joints.
            FrameNotFoundError: ``frame`` is not in the model.
        """
        p = Path(path)
        model = loading.load_model(p)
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
        model, path = loading.wrist_model()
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
        key, spec, model, path, share = loading.example_robot(name)
        if locked_joints is None and controlled_joints is None:
            locked_joints = spec.locked
        kwargs.setdefault("name", key)
        return cls(
            model,
            spec.frame if frame is None else frame,
            locked_joints=locked_joints,
            controlled_joints=controlled_joints,
            reference_q=dict(spec.reference) if reference_q is None else reference_q,
            accel_limit=spec.accel if accel_limit is None else accel_limit,
            urdf_path=path,
            package_dirs=[share],
            **kwargs,
        )

    # ------------------------------------------------------------------ solver settings

    @property
    def posture(self) -> FloatArray:
        """Null-space posture target q_posture [rad or m] (redundant arms only)."""
        return self._M[4:].copy()

    @posture.setter
    def posture(self, value: Any) -> None:
        self._M[4:] = self._joint_vector(value, "posture")

    @property
    def posture_kp(self) -> float:
        """Posture stiffness K_p [1/s²] of the null-space term."""
        return float(self._M[2])

    @posture_kp.setter
    def posture_kp(self, value: float) -> None:
        self._M[2] = _nonneg(value, "posture_kp", InvalidGainError)

    @property
    def posture_kd(self) -> float:
        """Posture damping K_d [1/s] of the null-space term."""
        return float(self._M[3])

    @posture_kd.setter
    def posture_kd(self, value: float) -> None:
        self._M[3] = _nonneg(value, "posture_kd", InvalidGainError)

    @property
    def damping(self) -> float:
        """ρ_max: damping of the least-squares solve at σ_min = 0 [dimensionless]."""
        return float(self._M[1])

    @damping.setter
    def damping(self, value: float) -> None:
        self._M[1] = _nonneg(value, "damping", InvalidValueError)

    @property
    def singularity_threshold(self) -> float:
        """σ0: damping turns on, and SingularityWarning fires, below σ_min = σ0."""
        return float(self._M[0])

    @singularity_threshold.setter
    def singularity_threshold(self, value: float) -> None:
        self._M[0] = _nonneg(value, "singularity_threshold", InvalidValueError)

    # ------------------------------------------------------------------ references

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
        return _ref.end_link_reference(self, q, dq, lam_ref)

    def joint_accelerations_reference(
        self, q: Any, dq: Any, eps: Any, frame: Frame | None = None
    ) -> FloatArray:
        """:meth:`joint_accelerations` written with numpy (reference for tests; no warnings).

        b = ε − J̇ q̇ in the chosen frame (resolved as in :meth:`joint_accelerations`); ρ²
        from σ_min (SVD); n = 3: ``np.linalg.solve(J, b)`` (ρ = 0) or Jᵀ (J Jᵀ + ρ² I)⁻¹ b;
        n > 3: z + J⁺ (b − J z) with J⁺ = Jᵀ (J Jᵀ + ρ² I)⁻¹. Sets ``last_damped``.
        """
        body = is_body_frame(eps, frame)
        ddq, self.last_damped = _ref.joint_accelerations_reference(
            self, q, dq, eps, "body" if body else "inertial"
        )
        return ddq


def _nonneg(x: Any, name: str, exc: type[ManipQuatError]) -> float:
    val = v.finite_float(x, name, exc)
    if val < 0.0:
        raise exc(f"{name}: expected a finite value >= 0, got {val}")
    return val
