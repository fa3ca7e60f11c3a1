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
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import InvalidGainError, InvalidValueError, ManipQuatError
from ..frames import Frame
from . import loading
from . import pose as _pose
from . import posture as _posture
from . import reference as _ref
from . import threads as _threads
from .dynamics import RigidBodyDynamics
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
      :func:`~manipquat.kernels.pose_kinematics.end_link` then forms R = ``oMi[parent].rotation``
      R_f (R_f: the frame in its parent joint), J_ξ = the angular rows of ``J`` on the
      joints that move the frame, J_X = Rᵀ J_ξ, ω_X = J_X q̇, J̇_X q̇ = Rᵀ (angular rows of
      ``dJ``) q̇ and λ from R, and the pose part: r = ``oMi[parent].translation`` + R_i p_f,
      the LOCAL linear rows J_X,lin, v_X and the classical linear drift
      (:mod:`manipquat.kernels.pose_kinematics`); ``data.oMf`` is not updated.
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
      posture term does not disturb the orientation task. The default posture is
      ``"start"``: the configuration the arm starts in, taken from q at the first
      :meth:`joint_accelerations` call (``simulate``: from ``q0``); :meth:`capture_posture`
      takes it again. Inside the margin ``limit_margin`` of a position limit z also
      pushes the joint back (K_l = ``limit_kp``, critically damped; :mod:`.posture`).

    Position limits: the solve returns q̈ as computed (a plant enforces limits, as
    ``simulate`` does); a joint at or beyond a limit that q̇ or q̈ pushes further is
    reported by one :class:`~manipquat.exceptions.JointLimitWarning` per joint and episode.

    Threads: one Manipulator may serve several threads. The thread that builds it uses its
    own per-step state (Pinocchio ``data``, the cached state, the sign of λ, the start
    posture, ``last_damped``); every other thread gets its own copy on its first call
    (:mod:`.threads`), so each thread's results are those it would get alone. Settings
    changed later reach every thread. The fused loops (``FastLoop``,
    ``simulate(engine="fast")``) run only on the building thread: elsewhere use a
    ``copy.deepcopy`` of the manipulator.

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
        posture: null-space posture target q_posture (used only if n > 3):
            ``"start"`` (default: the configuration at the first solve of an episode,
            see :meth:`capture_posture`), ``"reference"`` (the controlled part of
            ``reference_q``) or n joint values [rad or m].
        posture_kp: K_p >= 0 [1/s²] of the posture term.
        posture_kd: K_d >= 0 [1/s] of the posture term.
        limit_margin: h in [0, 0.5): the limit term acts in the outer h of each joint's
            range (0: off). Used only if n > 3.
        limit_kp: K_l >= 0 [1/s²] of the limit term (damping 2√K_l).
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
        data: ``model.createData()``, written by each :meth:`end_link` pass of the thread
            that built the manipulator (another thread writes its own, see Threads).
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

    #: "start" or "fixed" (the posture setter writes it on every thread's copy)
    _posture_mode: str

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
        limit_margin: float = _posture.DEFAULT_LIMIT_MARGIN,
        limit_kp: float = _posture.DEFAULT_LIMIT_KP,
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
        self.limit_margin = limit_margin
        self.limit_kp = limit_kp
        self.posture = "start" if posture is None else posture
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
        """Any arm of the installed example-robot-data, by name (files only, no network).

        Names: :meth:`example_robot_names` (``ur3``, ``ur5``, ``ur10``, ``panda``, ``z1``,
        ``kinova``, ``xarm7``, ``so100``, ``talos_left_arm``, ... one per URDF file; an
        unknown name raises UnknownRobotError, which lists them). The robots of
        :data:`EXAMPLE_ROBOTS` come with their tool frame, home posture and limits; any
        other file ends at the last link of its serial chain
        (:func:`~manipquat.robot.loading.default_end`), with the joints that do not move
        that frame locked. The files are found under
        ``importlib.metadata.distribution("example-robot-data")
        .locate_file("cmeel.prefix/share")``, which is also the package
        directory for meshes. Example, UR5 wrist only::

            Manipulator.from_example_robot_data(
                "ur5", controlled_joints=["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"])

        Args:
            name: robot name (case-insensitive).
            frame: end-link frame; default: the robot's (``tool0`` for UR, ``panda_hand``,
                ...), else the end of its serial chain.
            locked_joints: joints to lock; default: the robot's (Panda fingers), else the
                joints that do not move the frame.
            controlled_joints: joints to keep (all others locked).
            reference_q: full-model configuration or ``{joint: value}``; default
                the robot's home posture (see :data:`EXAMPLE_ROBOTS`), else 0 clipped into
                the limits.
            accel_limit: default: the robot's (see :data:`EXAMPLE_ROBOTS`).
            **kwargs: other keyword arguments of :class:`Manipulator`.

        Raises:
            UnknownRobotError: ``name`` is not known (the message lists the names).
            FrameNotFoundError: ``frame`` is not in the model (the message lists the frames).
            RobotModelError: example-robot-data is not installed, or the file has no single
                serial chain to end at (pass ``frame``).
        """
        model, end, args = loading.example_robot_args(
            name, frame, locked_joints, controlled_joints, reference_q, accel_limit
        )
        args["name"] = kwargs.pop("name", args["name"])
        return cls(model, end, **args, **kwargs)

    @staticmethod
    def example_robot_names() -> list[str]:
        """The robot names :meth:`from_example_robot_data` accepts (installed files), sorted."""
        return loading.example_robot_names()

    # ------------------------------------------------------------------ solver settings

    @property
    def posture(self) -> FloatArray:
        """Null-space posture target q_posture [rad or m] (redundant arms only).

        Set it to ``"start"`` (the default: the configuration at the first solve of each
        episode, :meth:`capture_posture`), ``"reference"`` (:attr:`reference_q`) or n joint
        values. Read, it is the posture in force on the calling thread (with ``"start"``
        before the first solve: :attr:`reference_q`); :attr:`posture_mode` says which.
        """
        return _threads.here(self)._M[4 : 4 + self._n].copy()

    @posture.setter
    def posture(self, value: Any) -> None:
        off = _posture.Offsets(self._n)
        if isinstance(value, str) and value == "start":
            _threads.write_attr(self, "_posture_mode", "start")
            _threads.write_setting(self, off.capture, 1.0)  # each thread: at its next solve
            return
        if isinstance(value, str) and value == "reference":
            target = self.reference_q
        elif isinstance(value, str):
            raise InvalidValueError(
                f"posture: expected 'start', 'reference' or {self._n} joint values, got {value!r}"
            )
        else:
            target = self._joint_vector(value, "posture")
        _threads.write_attr(self, "_posture_mode", "fixed")
        _threads.write_setting(self, off.posture, target)
        _threads.write_setting(self, off.capture, 0.0)

    @property
    def posture_mode(self) -> str:
        """``"start"`` (the posture is taken at the start of each episode) or ``"fixed"``."""
        return str(self._posture_mode)

    @property
    def posture_taken(self) -> bool:
        """False while the posture ``"start"`` waits for the first solve of the episode."""
        return bool(_threads.here(self)._M[4 + self._n] == 0.0)

    def capture_posture(self, q: Any = None) -> None:
        """Start a new episode on the calling thread.

        The joint-limit reports are re-armed (each joint is reported again, once), and with
        the posture ``"start"`` the posture becomes ``q`` now, or, with ``q=None``, the q of
        the next :meth:`joint_accelerations` call. ``simulate`` calls it with ``q0``. A fixed
        posture is kept.

        Args:
            q: controlled joint positions (n,) [rad or m], or None.

        Raises:
            InvalidJointStateError: bad ``q``.
        """
        _threads.here(self)._new_episode(q)

    @property
    def limit_margin(self) -> float:
        """h: the limit term acts in the outer fraction h of each joint's range (0: off)."""
        return float(self._limit_margin)

    @limit_margin.setter
    def limit_margin(self, value: float) -> None:
        h = _posture.check_margin(value)
        off = _posture.Offsets(self._n)
        lo, hi = _posture.limit_edges(self._lower, self._upper, h)
        self._limit_margin = h
        _threads.write_setting(self, off.edge_lo, lo)
        _threads.write_setting(self, off.edge_hi, hi)

    @property
    def limit_kp(self) -> float:
        """K_l [1/s²]: stiffness of the limit term (its damping is 2√K_l [1/s])."""
        return float(self._M[4 + self._n + 1])

    @limit_kp.setter
    def limit_kp(self, value: float) -> None:
        k = _nonneg(value, "limit_kp", InvalidGainError)
        off = _posture.Offsets(self._n)
        _threads.write_setting(self, off.kl, k)
        _threads.write_setting(self, off.dl, 2.0 * math.sqrt(k))

    @property
    def posture_kp(self) -> float:
        """Posture stiffness K_p [1/s²] of the null-space term."""
        return float(self._M[2])

    @posture_kp.setter
    def posture_kp(self, value: float) -> None:
        _threads.write_setting(self, 2, _nonneg(value, "posture_kp", InvalidGainError))

    @property
    def posture_kd(self) -> float:
        """Posture damping K_d [1/s] of the null-space term."""
        return float(self._M[3])

    @posture_kd.setter
    def posture_kd(self, value: float) -> None:
        _threads.write_setting(self, 3, _nonneg(value, "posture_kd", InvalidGainError))

    @property
    def damping(self) -> float:
        """ρ_max: damping of the least-squares solve at σ_min = 0 [dimensionless]."""
        return float(self._M[1])

    @damping.setter
    def damping(self, value: float) -> None:
        _threads.write_setting(self, 1, _nonneg(value, "damping", InvalidValueError))

    @property
    def singularity_threshold(self) -> float:
        """σ0: damping turns on, and SingularityWarning fires, below σ_min = σ0."""
        return float(self._M[0])

    @singularity_threshold.setter
    def singularity_threshold(self, value: float) -> None:
        _threads.write_setting(self, 0, _nonneg(value, "singularity_threshold", InvalidValueError))

    def __repr__(self) -> str:
        text = super().__repr__()
        if self._n <= 3:
            return text
        if self._posture_mode == "start":
            return f"{text[:-1]}, posture='start')"
        return f"{text[:-1]}, posture={[round(x, 6) for x in self.posture.tolist()]})"

    # ------------------------------------------------------------------ torques

    @property
    def dynamics(self) -> RigidBodyDynamics:
        """The rigid-body dynamics of :attr:`model` (:mod:`.dynamics`), built on first use.

        Each thread has its own (its own Pinocchio ``Data`` and ``last_limited``, see
        :mod:`.threads`); the model is shared.
        """
        m = _threads.here(self)
        dyn = m.__dict__.get("_dynamics")
        if dyn is None:
            dyn = m.__dict__["_dynamics"] = RigidBodyDynamics(m)
        return dyn

    @property
    def effort_limit(self) -> FloatArray:
        """Effort limits τ_max of the controlled joints, from the URDF [N m or N] (inf: none)."""
        return self.dynamics.effort_limit.copy()

    @property
    def last_torque_limited(self) -> bool:
        """Whether the last :meth:`torques` call scaled τ down to the effort limits."""
        return self.dynamics.last_limited

    def torques(
        self, q: Any, dq: Any, ddq: Any, *, gravity: bool = True, limit: bool = True
    ) -> FloatArray:
        """Computed torque τ = M(q) q̈ + h(q, q̇) realizing the joint accelerations q̈.

        One ``pin.rnea`` call on a ``Data`` of its own (the kinematics' cache is untouched;
        each thread has its own).
        With ``limit=True`` a τ beyond :attr:`effort_limit` is scaled down as a whole, its
        direction kept (as an acceleration beyond ``accel_limit`` is), and
        :attr:`last_torque_limited` says so. The torque loop of a torque-controlled arm::

            s = m.end_link(q, dq)
            eps = ctrl.update(t, s.lam, s.omega_body, dt)
            tau = m.torques(q, dq, m.joint_accelerations(q, dq, eps))

        Args:
            q: joint positions (n,) [rad or m].
            dq: joint velocities (n,) [rad/s or m/s].
            ddq: joint accelerations (n,) [rad/s² or m/s²], e.g. from joint_accelerations.
            gravity: include the gravity torque g(q) (False: the drives compensate gravity).
            limit: scale to the effort limits (False: the raw computed torque).

        Returns:
            τ (n,) [N m or N].
        """
        if _threads.ident() != self._owner:  # another thread: its own dynamics (threads.py)
            return _threads.here(self).torques(q, dq, ddq, gravity=gravity, limit=limit)
        dyn = self.__dict__.get("_dynamics") or self.dynamics
        return dyn.torques(q, dq, ddq, gravity, limit)  # positional: the hot path of a torque loop

    def gravity_torques(self, q: Any) -> FloatArray:
        """g(q): the joint torques that hold the arm at rest at q [N m or N]."""
        return self.dynamics.gravity_torques(q)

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

    # ------------------------------------------------------------------ full pose

    def pose_joint_accelerations(self, q: Any, dq: Any, cmd: Any) -> FloatArray:
        """Joint accelerations q̈ realizing the commanded screw rate of the end link.

        ``cmd`` = [ε_X (3), a_X (3)] is what ``PoseController.update`` returns: the angular
        acceleration on tool axes and a_X = d/dt v_X, the derivative of the tool-axis
        components of the origin velocity (Pinocchio's LOCAL *spatial* acceleration). The
        inertial acceleration of the origin on tool axes is a_X + ω_X × v_X (LOCAL
        *classical*), so the solve is, with J the 6 x n LOCAL Jacobian in rows (angular,
        linear) and the classical drift of :attr:`EndLinkState.drift_linear_body`:

            J q̈ = [ε_X − J̇_X q̇ ; a_X + ω_X × v_X − drift_linear_body]

        (BIQUATERNION.md §4.1; dropping ω_X × v_X loses the exact error dynamics).
        n = 6 away from singularity: J q̈ = b exactly. n > 6 (Panda): the minimum-norm
        solution plus the null-space posture term of :attr:`posture`, :attr:`posture_kp`,
        :attr:`posture_kd`. σ_min(J) < ``singularity_threshold``: damped least squares as
        in :meth:`joint_accelerations` (``last_damped``, one SingularityWarning). Reuses
        the kinematics of :meth:`end_link` for the same (q, q̇); one kernel call
        (compiled or interpreted, :attr:`backend`).

        Args:
            q: controlled joint positions, shape (n,) [rad or m].
            dq: controlled joint velocities, shape (n,) [rad/s or m/s].
            cmd: [ε_X [rad/s²], a_X [m/s²]], shape (6,).

        Returns:
            q̈, shape (n,) (not clipped to :attr:`accel_limit`).

        Raises:
            RobotModelError: fewer than 6 controlled joints (no full pose).
            InvalidJointStateError: bad q or q̇.
            ShapeError, InvalidValueError: ``cmd`` not 6 finite numbers.
            SingularConfigurationError: no solution (J singular with damping off).
        """
        return _pose.pose_joint_accelerations(self, q, dq, cmd)  # it finds the thread's copy

    def pose_joint_accelerations_reference(self, q: Any, dq: Any, cmd: Any) -> FloatArray:
        """:meth:`pose_joint_accelerations` with numpy and the SPATIAL drift (tests' reference).

        See :func:`manipquat.robot.pose.pose_joint_accelerations_reference`. Sets
        ``last_damped``.
        """
        ddq, self.last_damped = _pose.pose_joint_accelerations_reference(self, q, dq, cmd)
        return ddq


def _nonneg(x: Any, name: str, exc: type[ManipQuatError]) -> float:
    val = v.finite_float(x, name, exc)
    if val < 0.0:
        raise exc(f"{name}: expected a finite value >= 0, got {val}")
    return val
