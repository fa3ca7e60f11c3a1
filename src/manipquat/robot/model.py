"""The robot a Manipulator controls: the reduced Pinocchio model, its joints, frame and limits.

:class:`JointModel` is the part of :class:`~manipquat.robot.Manipulator` that is fixed when it
is built: which joints are controlled (the others locked at a reference configuration with
``pin.buildReducedModel``), the end-link frame X, the joint limits, the configurations of the
reduced and the full model, and the geometry for display. Pinocchio calls:
``pin.buildReducedModel(model, joint_ids_to_lock, q_reference)`` when joints are locked,
``model.existFrame`` / ``model.getFrameId``, ``model.createData()``, and the geometry loaders
of :mod:`.loading`.

A model whose frames repeat a joint's name (Pinocchio then refuses to lock any joint) is
reduced from a copy with the frame names of a loaded URDF (a link named as a joint becomes
``<name>_link``); the end frame is the one its name means in the model given (the link's, as
without locking), under its name in the reduced model. A repetition no rule renames is a
:class:`~manipquat.exceptions.RobotModelError` that names the frames.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import (
    FrameNotFoundError,
    InvalidJointStateError,
    InvalidValueError,
    JointNotFoundError,
    RobotModelError,
)
from .coords import Coords, check_finite, joint_vector, numeric
from .loading import _rename_shared_joint_frames, frame_index, load_geometry

__all__ = ["DEFAULT_ACCEL_LIMIT", "JointModel"]

DEFAULT_ACCEL_LIMIT = 50.0
"""Joint acceleration limit [rad/s² or m/s²] when none is given (URDF has none)."""

_F64 = np.dtype(np.float64)


def _unique_frame_names(model: Any) -> Any:
    """``model``, or a copy of it whose repeated frame names are made unique.

    Pinocchio's reduced-model builder refuses a model in which a frame before a joint's own
    has the joint's name ("Several frames match the filter"). The copy gets the renaming a
    URDF gets when it is loaded (:func:`~manipquat.robot.loading.load_model`: a link named
    as a joint becomes ``<name>_link``, a fixed joint named as its link ``<name>_joint``);
    the model given is not changed.
    """
    names = [str(f.name) for f in model.frames]
    if len(set(names)) == len(names):
        return model
    out = pin.Model(model)
    _rename_shared_joint_frames(out)
    return out


class JointModel:
    """The controlled joints of a Pinocchio model, one end-link frame, limits and postures.

    Arguments: see :class:`~manipquat.robot.Manipulator` (``model``, ``frame``,
    ``locked_joints``, ``controlled_joints``, ``reference_q``, ``accel_limit``,
    ``urdf_path``, ``package_dirs``, ``name``).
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
        urdf_path: str | Path | None = None,
        package_dirs: Sequence[str | Path] | str | Path | None = None,
        name: str | None = None,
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
        self._full = Coords(model)
        full_names = self._full.names

        # which joints are controlled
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
        self._full_ref = self._reference(reference_q)

        # the reduced model
        if self.locked_joint_names:
            unique = _unique_frame_names(model)
            if model.existFrame(frame):  # the frame meant in the model given (frame_index)
                frame = str(unique.frames[frame_index(model, frame)].name)
            self.model = self._reduced(unique)
        else:
            self.model = model
        self.data = self.model.createData()
        self._coords = Coords(self.model)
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

        if not self.model.existFrame(frame):
            raise FrameNotFoundError(frame, [str(f.name) for f in self.model.frames])
        self.frame = frame
        self.frame_id = frame_index(self.model, frame)

        self._lower = self._coords.lower.copy()
        self._upper = self._coords.upper.copy()
        self._velocity = self._coords.velocity.copy()
        self._accel = self._accel_limits(accel_limit)
        self._visual_model: Any = None
        self._collision_model: Any = None

    # ------------------------------------------------------------------ construction helpers

    def _reduced(self, model: Any) -> Any:
        """``pin.buildReducedModel`` of ``model`` with the locked joints at the reference."""
        lock_ids = [int(model.getJointId(n)) for n in self.locked_joint_names]
        try:
            return pin.buildReducedModel(model, lock_ids, self._full.to_pin(self._full_ref))
        except (ValueError, RuntimeError) as exc:
            head = f"{self.name or 'model'}: Pinocchio cannot lock {list(self.locked_joint_names)}"
            names = [str(f.name) for f in model.frames]
            repeated = sorted({n for n in names if names.count(n) > 1})
            if not repeated:
                raise RobotModelError(f"{head}: {exc}") from exc
            kinds = "; ".join(
                f"{n!r}: " + ", ".join(str(f.type) for f in model.frames if f.name == n)
                for n in repeated
            )
            raise RobotModelError(
                f"{head}: frames share a name ({kinds}); give each frame of the model a name of "
                "its own"
            ) from exc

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
        a = np.asarray(reference_q, dtype=np.float64) if numeric(reference_q) else None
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
            if not numeric(accel_limit):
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

    # ------------------------------------------------------------------ properties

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
        return load_geometry(self.full_model, self.urdf_path, kind, self.package_dirs, self.name)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.name!r}, frame={self.frame!r}, "
            f"joints={list(self.joint_names)}, locked={list(self.locked_joint_names)})"
        )

    # ------------------------------------------------------------------ configurations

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
        qa = v.finite_array(q, "q") if numeric(q) else None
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
            a = joint_vector(x, name, self.joint_names)
        check_finite(a, name)
        return a
