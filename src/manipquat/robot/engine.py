"""The per-step engine of a Manipulator: one Pinocchio pass, the backend's kernels, the solve.

:class:`ManipulatorEngine` is the part of :class:`~manipquat.robot.Manipulator` that runs at
every control step. The backend (``"numba"``: the kernels compiled; ``"python"``: the same
kernels run as plain Python, :func:`manipquat.kernels._jit.interpreted`) is chosen once, at
construction, by binding the kernel functions; no call tests it again. The packed arrays the
kernels share are the only copy of their data (layouts in :mod:`manipquat.kernels.layout`):

* ``_W`` = [λ sign reference (4), R_f (9), support mask (n)], updated in place by the kernel;
* ``_M`` = the solve's settings [σ0, ρ_max, K_p, K_d, q_posture (n), ...] (the layout of
  :mod:`manipquat.kernels.solve`), written by the Manipulator's settings (:mod:`.posture`);
* the kinematics ``buf`` of each :class:`EndLinkState` (length ``_buf_len``).

The fused loops of :mod:`manipquat.sim.fast` use the same pieces: :meth:`_pinocchio_pass`,
``_W``, ``_M``, ``_buf_len`` and the bound kernels ``_k_end_link``, ``_k_joint_accelerations``.
A thread other than the one that built the manipulator works on its own copy of the per-step
state (:mod:`.threads`).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pinocchio as pin

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import (
    FrameMismatchError,
    InvalidJointStateError,
    InvalidValueError,
    RobotModelError,
    SingularityWarning,
)
from ..frames import Command, Frame, frame_of
from ..kernels import kinematics as _kin
from ..kernels import pose_kinematics as _pk
from ..kernels import solve as _solve
from ..kernels._jit import HAVE_NUMBA, backend_name, entry_point, guarded, select
from ..kernels.layout import BAD_INPUT, DAMPED, NONFINITE_JOINTS, OK, SINGULAR_SOLVE
from ..kernels.status import status_error
from . import posture as _posture
from . import threads as _threads
from .coords import check_finite, joint_vector
from .model import JointModel
from .state import EndLinkState

__all__ = ["ManipulatorEngine"]

_F64 = np.dtype(np.float64)
_new = object.__new__
_C1 = (8,)  # the strides of a contiguous float64 vector
_ident = _threads.ident
_ND = np.ndarray  # (a global name: cheaper in the checks of the hot path)


class ManipulatorEngine(JointModel):
    """The per-step work under :class:`~manipquat.robot.Manipulator` (see it for the maths).

    Args:
        model, frame, **kwargs: as :class:`~.model.JointModel`.
        backend: ``"auto"``, ``"numba"`` or ``"python"`` (see
            :func:`manipquat.kernels._jit.backend_name`).

    Raises:
        ConfigError: unknown ``backend``, or ``"numba"`` without numba.
    """

    def __init__(self, model: Any, frame: str, *, backend: str = "auto", **kwargs: Any) -> None:
        #: ``"numba"`` or ``"python"``: the backend of the kernels, chosen here once
        self.backend = backend_name(backend)
        super().__init__(model, frame, **kwargs)
        n = self._n
        #: the thread that built it, and the other threads' copies of the per-step state
        self._owner = _ident()
        self._threads: _threads.Threads | None = _threads.Threads()
        #: the solve's settings (kernels.solve: σ0, ρ_max, K_p, K_d, posture, limits, ...)
        self._M = _posture.settings(self)
        self._damped = False
        # W = [sign reference of λ (4): the previous λ, or (1, 0, 0, 0) for the canonical
        # w >= 0; R_f of the frame in its parent joint (9, row-major); support mask (n);
        # p_f, the frame's origin in its parent joint (3)]
        fr = self.model.frames[self.frame_id]
        support = np.zeros(n)
        for jid in list(self.model.supports[int(fr.parentJoint)])[1:]:
            support[self.model.joints[jid].idx_v] = 1.0
        self._W = np.concatenate(
            ([1.0, 0.0, 0.0, 0.0], fr.placement.rotation.ravel(), support, fr.placement.translation)
        )
        self._buf_len = _kin.JAC_START + 3 * n  # λ, ω_X, J̇_X q̇, R, J_X (kernels.layout)
        self._pose_len = _pk.pose_len(n)  # r, v_X, classical drift, J_X,lin (pose_kinematics)
        self._key_q: bytes | None = None
        self._key_dq: bytes | None = None
        self._state: EndLinkState | None = None
        self._last_state: EndLinkState | None = None
        self._last_pose = False  # the last solve: the 6 x n pose map (True) or ε's 3 x n one
        self._warn_armed = True
        self._new_episode(None)
        self._select_kernels()

    def _select_kernels(self) -> None:
        """Bind the kernels of :attr:`backend` (compiled or interpreted), once."""
        b = self.backend
        self._k_end_link: Any = guarded(select(_pk.end_link, b), NONFINITE_JOINTS)
        self._k_pose_joint_accelerations: Any = guarded(
            select(_pk.pose_joint_accelerations, b), SINGULAR_SOLVE
        )
        self._k_pose_singularity: Any = select(_pk.pose_singularity, b)
        self._k_joint_accelerations: Any = guarded(
            select(_solve.joint_accelerations, b), SINGULAR_SOLVE
        )
        # σ_min of a packed state, for contiguous float64 buffers (all of an EndLinkState's)
        self._k_singularity: Any = entry_point(select(_kin.singularity, b), np.empty(self._buf_len))
        # the Data views and the entry points (compiled functions for fixed argument
        # types, see kernels._jit.entry_point) are built on first use
        self._views: tuple[Any, FloatArray, FloatArray, FloatArray, FloatArray] | None = None
        self._ep_end_link: Any = None
        self._ep_joint_accelerations: Any = None
        self._ep_pose_joint_accelerations: Any = None  # robot.pose, built on first use

    @property
    def last_singularity(self) -> float:
        """σ_min(J) of the calling thread's last solve (nan before the first).

        J is the 3 x n angular Jacobian after :meth:`joint_accelerations`, the 6 x n LOCAL
        Jacobian after ``pose_joint_accelerations`` or a fused pose step.
        """
        here = _threads.here(self)
        st = here._last_state
        if st is None:
            return math.nan
        if here._last_pose:
            from .pose import pose_singularity

            return pose_singularity(here, st)
        return float(st.singularity)

    @property
    def last_damped(self) -> bool:
        """Whether the calling thread's last solve was damped (ρ > 0): then J q̈ ≠ ε − J̇ q̇."""
        return bool(_threads.here(self)._damped)

    @last_damped.setter
    def last_damped(self, value: bool) -> None:
        _threads.here(self)._damped = bool(value)

    def _new_episode(self, q: Any) -> None:
        """Start an episode on this object (see ``Manipulator.capture_posture``)."""
        _posture.new_episode(self, q)

    # ------------------------------------------------------------------ kinematics

    def reset_sign(self, lam_ref: Any = None) -> None:
        """Choose the sign of λ for the next :meth:`end_link` call.

        By default λ_k is made continuous with the previous call's λ_{k−1}
        (λ_k · λ_{k−1} >= 0). After ``reset_sign()`` the next λ takes the
        canonical sign w >= 0; after ``reset_sign(lam_ref)`` it takes the sign
        with λ · lam_ref >= 0 (e.g. the sign of (3.7) for the wrist).

        Args:
            lam_ref: a non-zero quaternion (w, x, y, z), or None.
        """
        if _ident() != self._owner:
            return _threads.here(self).reset_sign(lam_ref)
        self._lam_ref = None if lam_ref is None else v.quat_exact(lam_ref, "lam_ref")
        self._key_q = self._key_dq = None
        self._state = None

    @property
    def _lam_ref(self) -> tuple[float, float, float, float]:
        """The sign reference of the next λ (the previous λ, or (1, 0, 0, 0))."""
        a, b, c, d = self._W[:4].tolist()
        return a, b, c, d

    @_lam_ref.setter
    def _lam_ref(self, value: Any) -> None:
        self._W[:4] = (1.0, 0.0, 0.0, 0.0) if value is None else value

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
        if _ident() != self._owner:  # another thread: its own copy of the per-step state
            return _threads.here(self).end_link(q, dq)
        if (
            type(q) is _ND
            and type(dq) is _ND
            and q.dtype is _F64
            and dq.dtype is _F64
            and q.shape == self._shape
            and dq.shape == self._shape
        ):  # float64 vectors of the right length (anything else: _state_for converts)
            kq, kdq = q.tobytes(), dq.tobytes()
            state = self._state
            if kq == self._key_q and kdq == self._key_dq and state is not None:
                return state
            # One Pinocchio pass, then the kinematics kernel on views of the Data; the
            # kernel tests finiteness (the pass accepts non-finite revolute angles).
            coords, d = self._coords, self.data
            if coords.identity:
                qp = q
            else:
                check_finite(q, "q")
                qp = coords.to_pin_fast(q)
            pin.computeJointJacobiansTimeVariation(self.model, d, qp, dq)
            views = self._views
            if views is None or views[0] is not d:
                views = self._data_views()
            buf = np.empty(self._buf_len)
            pose = np.empty(self._pose_len)
            code = self._ep_end_link(  # q, q̇ of any strides (_data_views)
                views[1], views[4], views[2], views[3], q, dq, self._W, buf, pose
            )
            if code != OK:
                _not_finite(q, dq)
            # EndLinkState._packed, inlined (hot path: no checks, no copies)
            state = _new(EndLinkState)
            sd = state.__dict__
            sd["lam"], sd["omega_body"], sd["_buf"], sd["_sigma"], sd["_pose"] = (
                buf[:4], buf[4:7], buf, self._k_singularity, pose
            )  # fmt: skip
            self._key_q, self._key_dq, self._state = kq, kdq, state
            return state
        return self._state_for(q, dq)[0]

    def _state_for(self, q: Any, dq: Any) -> tuple[EndLinkState, FloatArray, FloatArray]:
        """(state, q, q̇) with q, q̇ converted to float64 vectors; Pinocchio runs on new values."""
        shape = self._shape
        if not (type(q) is np.ndarray and q.dtype is _F64 and q.shape == shape):
            q = joint_vector(q, "q", self.joint_names)
        if not (type(dq) is np.ndarray and dq.dtype is _F64 and dq.shape == shape):
            dq = joint_vector(dq, "dq", self.joint_names)
        return self.end_link(q, dq), q, dq

    def _data_views(self) -> tuple[Any, FloatArray, FloatArray, FloatArray, FloatArray]:
        """(data, R_i, J, J̇, t_i): numpy views of ``self.data`` that Pinocchio updates in place.

        R_i and t_i are the rotation and translation of the frame's parent joint
        (``data.oMi``), J and J̇ the WORLD joint Jacobians (``data.J``, ``data.dJ``). The
        views do not own their memory: they are kept with the Data they view, and rebuilt
        when :attr:`data` is replaced.
        """
        d = self.data
        jid = int(self.model.frames[self.frame_id].parentJoint)
        views = (d, d.oMi[jid].rotation, d.J, d.dJ, d.oMi[jid].translation)
        # a view has the same memory both times
        again = (d.oMi[jid].rotation, d.J, d.dJ, d.oMi[jid].translation)
        shapes = ((3, 3), (6, self._n), (6, self._n), (3,))
        for a, b, shape in zip(views[1:], again, shapes, strict=True):
            if a.shape != shape or a.ctypes.data != b.ctypes.data:
                raise RobotModelError(
                    "this Pinocchio build returns copies of Data members (oMi, J, dJ); "
                    "manipquat reads them through numpy views"
                )
        z = np.zeros(2 * self._n)[::2]  # q, q̇: 1-d float64 of any strides
        self._ep_end_link = entry_point(
            self._k_end_link,
            views[1],
            views[4],
            views[2],
            views[3],
            z,
            z,
            self._W,
            np.empty(self._buf_len),
            np.empty(self._pose_len),
        )
        self._views = views
        return views

    def _pinocchio_pass(
        self, qa: FloatArray, dqa: FloatArray
    ) -> tuple[Any, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Run the one Pinocchio pass; return (data, R_i, J, J̇, t_i) of :meth:`_data_views`.

        The fused loops hand the views to their kernels; the tuple is the same object from
        step to step until :attr:`data` is replaced.

        ``qa``/``dqa`` must be finite float64 vectors of length n. Does not touch the
        cached state; the kernels take :attr:`_W` for the rest.

        Raises:
            ConfigError: called from a thread other than the one that built the manipulator
                (the fused loops read ``_W`` and ``_M`` of the manipulator itself).
        """
        if _ident() != self._owner:
            _threads.refuse_fused(self)
        coords = self._coords
        d = self.data
        pin.computeJointJacobiansTimeVariation(
            self.model, d, qa if coords.identity else coords.to_pin_fast(qa), dqa
        )
        views = self._views
        if views is None or views[0] is not d:
            views = self._data_views()
        return views

    #: class default for a manipulator pickled before ``_last_pose`` existed
    _last_pose = False

    # pickling / copying: the kernels, the Data views and the entry points are bound again
    # (for the backend, or "python" where numba is missing); _M and _W are the copy's own
    _UNPICKLED = (
        "_k_end_link",
        "_k_joint_accelerations",
        "_k_singularity",
        "_k_pose_joint_accelerations",
        "_k_pose_singularity",
        "_views",
        "_ep_end_link",
        "_ep_joint_accelerations",
        "_ep_pose_joint_accelerations",
        "_threads",
        "_owner",
    )

    def __getstate__(self) -> dict[str, Any]:
        state = {k: v for k, v in self.__dict__.items() if k not in self._UNPICKLED}
        state["_M"], state["_W"] = self._M.copy(), self._W.copy()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._owner = _ident()  # the copy belongs to the thread that made it
        self._threads = _threads.Threads()
        if self.backend == "numba" and not HAVE_NUMBA:
            self.backend = "python"
        self._select_kernels()

    # ------------------------------------------------------------------ the solve

    def joint_accelerations(
        self, q: Any, dq: Any, eps: Any, frame: Frame | None = None
    ) -> FloatArray:
        """Joint accelerations q̈ realizing the angular acceleration ε: J q̈ = ε − J̇ q̇.

        ε's frame: ``"body"``: ε = ε_X (body projections, the law (2.14)/(3.3));
        ``"inertial"``: ε = ε_ξ (base projections, (2.15)/(3.12)). With ``frame=None``
        (default) the frame is the one ε carries (a :class:`~manipquat.frames.Command`,
        as a controller's ``update`` returns), and ``"body"`` for a plain vector. An
        explicit ``frame`` that differs from the command's raises FrameMismatchError.

        See the class docstring for the exact, damped and redundant cases; for the wrist
        away from singularity the result equals (3.10) / (3.11). Reuses the kinematics of
        :meth:`end_link` for the same (q, q̇). Records :attr:`last_singularity` and
        ``last_damped`` (ρ > 0: J q̈ ≠ b), and issues :class:`SingularityWarning` once
        when σ_min drops below ``singularity_threshold`` (re-armed when it rises above
        again). :meth:`joint_accelerations_reference` is the same map written with numpy
        (tests keep both equal). A joint at or beyond a position limit that q̇ or the
        returned q̈ pushes further is reported by one :class:`JointLimitWarning` per joint
        and episode (``capture_posture`` starts one); the first call of an episode takes
        the posture ``"start"`` from q.

        Args:
            q: controlled joint positions, shape (n,) [rad or m].
            dq: controlled joint velocities, shape (n,) [rad/s or m/s].
            eps: commanded angular acceleration ε [rad/s²], shape (3,).
            frame: ``"body"``, ``"inertial"`` or None (ε's own frame, else body).

        Returns:
            q̈, shape (n,) [rad/s² or m/s²] (not clipped to :attr:`accel_limit`).

        Raises:
            InvalidJointStateError: bad q or q̇.
            ShapeError, InvalidValueError: bad ε or ``frame``.
            FrameMismatchError: ``frame`` is not the frame the command ε carries.
            SingularConfigurationError: no solution (J singular with damping off).
        """
        if _ident() != self._owner:  # another thread: its own copy of the per-step state
            return _threads.here(self).joint_accelerations(q, dq, eps, frame)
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
        te = type(eps)
        if (te is np.ndarray or te is Command) and eps.dtype is _F64 and eps.shape == (3,):
            ea = eps if eps.strides == _C1 else eps.copy()
        else:
            ea = v.vec3_exact(eps, "eps")
        if frame is not None:
            body = is_body_frame(eps, frame)
        elif te is np.ndarray:
            body = True  # an untagged vector: body, the documented default
        elif te is Command:
            body = eps.frame != "inertial"
        else:
            body = is_body_frame(eps, None)
        out = np.empty(self._n)
        ep = self._ep_joint_accelerations
        if ep is None:
            ep = self._joint_accelerations_entry()
        buf = s.__dict__["_buf"]
        if qa.strides == _C1 and dqa.strides == _C1:
            code = ep(buf, ea, body, qa, dqa, self._M, out)
        else:
            code = self._k_joint_accelerations(buf, ea, body, qa, dqa, self._M, out)
        self._last_state, self._last_pose = s, False
        if code == OK:
            self._damped = False
            self._warn_armed = True
            return out
        if code <= _solve.PUSHES_LIMIT:  # a joint pushes a position limit: report it once
            _posture.warn_limits(self, qa, dqa, out)
            code += 2  # OK or DAMPED
            if code == OK:
                self._damped = False
                self._warn_armed = True
                return out
        if code == DAMPED:  # σ_min < σ0: damped least squares (ρ > 0 unless ρ_max = 0)
            self._damped = bool(self._M[1] > 0.0)
            if self._warn_armed:
                self._warn_singular(s.singularity)
            return out
        self._damped = False
        if code == BAD_INPUT:
            v.vec3_exact(ea, "eps")  # raises: ε has a non-finite entry
        raise status_error(code, "joint_accelerations", threshold=float(self._M[0]))

    def _joint_accelerations_entry(self) -> Any:
        """The solve kernel for contiguous float64 arrays (built on first use)."""
        n = self._n
        buf, e, z = np.empty(self._buf_len), np.zeros(3), np.zeros(n)
        ep = entry_point(self._k_joint_accelerations, buf, e, True, z, z, self._M, z)
        self._ep_joint_accelerations = ep
        return ep

    def _warn_singular(self, sigma: float) -> None:
        """Issue the SingularityWarning (once until σ_min rises above σ0 again)."""
        self._warn_armed = False
        warnings.warn(
            f"{self.name}: angular Jacobian near singular at frame {self.frame!r}: "
            f"σ_min = {sigma:.3g} < singularity_threshold = {self._M[0]:g}; "
            "joint_accelerations uses damped least squares",
            SingularityWarning,
            stacklevel=3,
        )


def is_body_frame(eps: Any, frame: Any) -> bool:
    """True for a body-frame solve: ``frame``, else the frame ε carries, else body.

    Raises:
        InvalidValueError: ``frame`` is not None, ``"body"`` or ``"inertial"``.
        FrameMismatchError: ``frame`` differs from the frame the command ε carries.
    """
    tag = frame_of(eps)
    if frame is None:
        return tag != "inertial"
    if frame != "body" and frame != "inertial":
        raise InvalidValueError(f"frame: expected 'body', 'inertial' or None, got {frame!r}")
    if tag is not None and tag != frame:
        raise FrameMismatchError(frame, tag)
    return frame == "body"


def _not_finite(q: FloatArray, dq: FloatArray) -> None:
    """Raise for an end_link kernel that did not succeed (a non-finite joint state)."""
    check_finite(q, "q")
    check_finite(dq, "dq")
    raise InvalidJointStateError(
        f"end_link: the kinematics at q = {q.tolist()}, dq = {dq.tolist()} are not finite"
    )
