"""Joint torques of a manipulator: M(q) q̈ + h(q, q̇) = τ, through Pinocchio.

The paper's control is an acceleration; an arm (or a physics simulator) takes joint torques.
:class:`RigidBodyDynamics` holds the rigid-body dynamics of a manipulator's (reduced) model and
gives the computed torque τ = M(q) q̈ + h(q, q̇) (h = C(q, q̇) q̇ + g(q), the Coriolis,
centrifugal and gravity terms), the gravity torque g(q), the joint-space inertia M(q) and the
forward dynamics q̈ = M⁻¹ (τ − h). A copy of the model can be perturbed (a payload on the end
link, scaled link masses): the "true" arm of a simulation with model mismatch.

Pinocchio calls, exactly (on the model's own ``Data``, not the kinematics' one):
``pin.rnea(model, data, q, q̇, q̈)`` (the computed torque),
``pin.computeGeneralizedGravity(model, data, q)`` (g),
``pin.crba(model, data, q)`` (M, upper triangle filled by symmetry),
``pin.nonLinearEffects(model, data, q, q̇)`` (h) and ``pin.aba(model, data, q, q̇, τ)``
(forward dynamics). A perturbed model is ``pin.Model(model)`` with changed ``inertias``.

Effort limits are the URDF's ``<limit effort=...>`` (Pinocchio's ``model.effortLimit``); 0 or
none means no limit. A torque beyond them is scaled down as a whole, its direction kept, so that
every |τ_j| <= τ_max,j, exactly as an acceleration beyond ``accel_limit`` is (the kernel
:func:`manipquat.kernels.limits.limits`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidValueError
from ..kernels import limits as _kl
from ..kernels._jit import entry_point, select
from .coords import check_finite, joint_vector, numeric
from .model import JointModel

__all__ = ["RigidBodyDynamics", "effort_limits"]

_HUGE = 1e300
_ACC = _kl.ACCELERATION
_F64 = np.dtype(np.float64)
_ND = np.ndarray
_rnea = pin.rnea  # one module-level name: the hot path skips the attribute lookup


def effort_limits(model: Any) -> FloatArray:
    """The effort limits τ_max of a Pinocchio model [N m or N] (inf where the URDF has none)."""
    e = np.array(model.effortLimit, dtype=np.float64)
    e[(e <= 0.0) | (e >= _HUGE) | ~np.isfinite(e)] = np.inf
    return e


def _shown(x: Any) -> str:
    """``repr(x)`` on one line, at most 60 characters (for error messages)."""
    r = " ".join(repr(x).split())
    return r if len(r) <= 60 else r[:57] + "..."


MIN_MASS_SCALE, MAX_MASS_SCALE = v.MIN_MASS_SCALE, v.MAX_MASS_SCALE
MAX_PAYLOAD, MAX_PAYLOAD_OFFSET = v.MAX_PAYLOAD, v.MAX_PAYLOAD_OFFSET


def _mass_scale(x: Any, names: tuple[str, ...]) -> FloatArray:
    """``mass_scale`` as one factor per controlled joint, each in (0, MAX_MASS_SCALE]."""
    n = len(names)
    try:
        real = (
            not isinstance(x, (bool, np.bool_))
            and numeric(x)
            and np.asarray(x).dtype.kind in "fiu"  # no strings of digits, bools or objects
        )
        a = np.asarray(x, dtype=np.float64) if real else np.empty(0)
    except (OverflowError, ValueError):  # an int beyond the float range, a ragged list
        a = np.empty(0)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not ((a >= MIN_MASS_SCALE) & (a <= MAX_MASS_SCALE)).all():
        raise InvalidValueError(
            f"mass_scale: expected a factor in [{MIN_MASS_SCALE:g}, {MAX_MASS_SCALE:g}] or {n} "
            f"factors (one per controlled joint: {', '.join(names)}), got {_shown(x)}"
        )
    return a


def _inertia(x: Any) -> FloatArray:
    """``payload_inertia``: a finite, symmetric, positive semi-definite 3 x 3 matrix [kg m²]."""
    a = v._to_float_array(x, "payload_inertia")
    if a.shape != (3, 3):
        raise InvalidValueError(
            f"payload_inertia: expected a 3x3 matrix [kg m²], got shape {a.shape}"
        )
    if not np.isfinite(a).all():
        raise InvalidValueError(f"payload_inertia: expected finite values, got {a.tolist()}")
    size = float(np.abs(a).max())
    if np.abs(a - a.T).max() > 1e-12 * size or np.linalg.eigvalsh(a).min() < -1e-12 * size:
        raise InvalidValueError(
            "payload_inertia: expected a symmetric positive semi-definite matrix (an "
            f"inertia about the centre of mass) [kg m²], got {a.tolist()}"
        )
    return a


class RigidBodyDynamics:
    """The joint-space dynamics M(q) q̈ + h(q, q̇) = τ of a manipulator's model.

    Args:
        manipulator: the :class:`~manipquat.robot.Manipulator` (its reduced model, joints,
            end frame and backend are used; the locked joints are part of the links they
            carry).
        payload_mass: a point-like payload [kg] rigidly attached to the end frame X.
        payload_com: its centre of mass in the end frame X [m], shape (3,).
        payload_inertia: its rotational inertia about its centre of mass, in X axes
            [kg m²], shape (3, 3) (default zero: a point mass).
        mass_scale: a factor on the mass and rotational inertia of the body each controlled
            joint moves (a uniform density change), a scalar or one value per controlled
            joint, each > 0 (e.g. 0.8 to 1.2 for ±20 %).

    Raises:
        ConfigError: ``manipulator`` is not a :class:`~manipquat.robot.Manipulator`.
        InvalidValueError, ShapeError: a perturbation that is not a number (a string, a
            bool), non-finite, negative, of the wrong shape, or an inertia that is not
            symmetric positive semi-definite; the message names the argument.

    Attributes:
        model: the Pinocchio model the dynamics run on (the manipulator's own model when
            nothing is perturbed, else a perturbed copy).
        data: its ``Data`` (separate from the kinematics' ``Data``).
        effort_limit: the effort limits τ_max of the controlled joints (n,) [N m or N].
        last_limited: whether the last :meth:`torques` call with ``limit=True`` scaled τ.
    """

    def __init__(
        self,
        manipulator: Any,
        *,
        payload_mass: float = 0.0,
        payload_com: Any = None,
        payload_inertia: Any = None,
        mass_scale: Any = 1.0,
    ) -> None:
        if not isinstance(manipulator, JointModel):
            raise ConfigError(
                f"manipulator: expected a manipquat.Manipulator, got {type(manipulator).__name__}"
            )
        m = manipulator
        base = m.model
        n = int(m.nq)
        self._n = n
        self._shape = (n,)
        self._names: tuple[str, ...] = tuple(m.joint_names)
        self._coords = m._coords
        self._ident = bool(m._coords.identity)
        try:  # the checks of _validate leave a string or a bool to TypeError: ours here
            mass = v.finite_float(payload_mass, "payload_mass", InvalidValueError)
            com = np.zeros(3) if payload_com is None else v.vec3_exact(payload_com, "payload_com")
            rot = np.zeros((3, 3)) if payload_inertia is None else _inertia(payload_inertia)
        except TypeError as exc:
            raise InvalidValueError(str(exc)) from None
        if not 0.0 <= mass <= MAX_PAYLOAD:
            raise InvalidValueError(
                f"payload_mass: expected a mass in [0, {MAX_PAYLOAD:g}] kg, got {mass}"
            )
        if not float(np.abs(com).max()) <= MAX_PAYLOAD_OFFSET:
            raise InvalidValueError(
                f"payload_com: expected coordinates within ±{MAX_PAYLOAD_OFFSET:g} m of the end "
                f"frame, got {com.tolist()}"
            )
        scale = _mass_scale(mass_scale, self._names)
        perturbed = mass > 0.0 or not np.all(scale == 1.0)
        self.model = pin.Model(base) if perturbed else base
        md = self.model
        if not np.all(scale == 1.0):
            for jid in range(1, md.njoints):
                s = float(scale[md.joints[jid].idx_v])
                ii = md.inertias[jid]
                md.inertias[jid] = pin.Inertia(s * ii.mass, ii.lever, s * ii.inertia)
        if mass > 0.0:
            fr = md.frames[m.frame_id]
            load = fr.placement.act(pin.Inertia(mass, com, rot))
            jid = int(fr.parentJoint)
            md.inertias[jid] = md.inertias[jid] + load
        self.data = md.createData()
        self.effort_limit = effort_limits(md)
        self.last_limited = False
        self._payload = (mass, None if payload_com is None else com.tolist())
        self._scale = scale
        # the limits kernel scales a vector so that every |x_j| <= x_max,j: L = [τ_max, no
        # velocity, position or outward limit]
        inf = np.full(n, np.inf)
        self._L = np.concatenate([self.effort_limit, inf, -inf, inf])
        self._backend = getattr(m, "backend", "auto")
        self._limited_any = bool(np.isfinite(self.effort_limit).any())
        self._zero = np.zeros(n)
        self._bind()

    def _bind(self) -> None:
        """Bind the limits kernel of the backend, and its entry point for float64 vectors."""
        try:
            self._limits = select(_kl.limits, self._backend)
        except ConfigError:  # numba missing where a pickled copy is loaded
            self._limits = select(_kl.limits, "python")
        z = self._zero
        self._ep = entry_point(self._limits, z, z, np.empty(self._n), self._L)

    def __getstate__(self) -> dict[str, Any]:
        return {k: val for k, val in self.__dict__.items() if k not in ("_limits", "_ep")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind()

    def describe(self) -> dict[str, Any]:
        """The perturbation of the model, JSON-friendly."""
        return {
            "payload_mass": self._payload[0],
            "payload_com": self._payload[1],
            "mass_scale": self._scale.tolist(),
        }

    # ------------------------------------------------------------------ conversions

    def _vec(self, x: Any, name: str) -> FloatArray:
        if not (type(x) is np.ndarray and x.dtype is _F64 and x.shape == (self._n,)):
            x = joint_vector(x, name, self._names)
        check_finite(x, name)
        return x

    def _q(self, q: Any) -> FloatArray:
        qa = self._vec(q, "q")
        c = self._coords
        return qa if c.identity else c.to_pin(qa)

    # ------------------------------------------------------------------ the dynamics

    def torques(
        self, q: Any, dq: Any, ddq: Any, gravity: bool = True, limit: bool = True
    ) -> FloatArray:
        """Computed torque τ = M(q) q̈ + h(q, q̇) (``pin.rnea``).

        Args:
            q: joint positions (n,) [rad or m].
            dq: joint velocities (n,) [rad/s or m/s].
            ddq: joint accelerations (n,) [rad/s² or m/s²].
            gravity: include the gravity torque g(q) (False: τ = M q̈ + C q̇, for an arm
                whose drives compensate gravity themselves).
            limit: scale τ down, direction kept, to the effort limits; sets
                :attr:`last_limited`.

        Returns:
            τ (n,) [N m or N].
        """
        sh = self._shape
        if not (
            type(q) is _ND
            and type(dq) is _ND
            and type(ddq) is _ND
            and q.dtype is dq.dtype is ddq.dtype is _F64
            and q.shape == dq.shape == ddq.shape == sh
        ):  # anything but float64 vectors of length n (the hot path skips this)
            names = self._names
            q, dq, ddq = (
                joint_vector(x, w, names) for x, w in ((q, "q"), (dq, "dq"), (ddq, "ddq"))
            )
        qp = q if self._ident else self._coords.to_pin_fast(q)
        tau = _rnea(self.model, self.data, qp, dq, ddq)
        if not math.isfinite(sum(tau.tolist())):  # one test of the result instead of three
            check_finite(q, "q")
            check_finite(dq, "dq")
            check_finite(ddq, "ddq")
            raise InvalidValueError(
                "torques: τ overflows the float range (finite but huge q̇ or q̈)"
            )
        if not gravity:
            tau -= pin.computeGeneralizedGravity(self.model, self.data, qp)
        if limit:
            self.last_limited = self._limited_any and bool(
                self._ep(self._zero, self._zero, tau, self._L) & _ACC
            )
        return tau

    def limit(self, tau: FloatArray) -> bool:
        """Scale ``tau`` in place so that every |τ_j| <= τ_max,j; True when it was scaled."""
        if not self._limited_any:
            return False
        a = np.ascontiguousarray(tau, dtype=np.float64)
        bits = self._limits(self._zero, self._zero, a, self._L)
        if a is not tau:
            tau[...] = a
        return bool(bits & _ACC)

    def gravity_torques(self, q: Any) -> FloatArray:
        """g(q): the torque that holds the arm still at q (``pin.computeGeneralizedGravity``)."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, self._q(q)))

    def nonlinear_effects(self, q: Any, dq: Any) -> FloatArray:
        """h(q, q̇) = C(q, q̇) q̇ + g(q) (``pin.nonLinearEffects``) [N m or N]."""
        return np.array(
            pin.nonLinearEffects(self.model, self.data, self._q(q), self._vec(dq, "dq"))
        )

    def mass_matrix(self, q: Any) -> FloatArray:
        """M(q), the joint-space inertia (``pin.crba``, made symmetric) [kg m² or kg]."""
        M = np.array(pin.crba(self.model, self.data, self._q(q)))
        iu = np.triu_indices(self._n, 1)
        M[(iu[1], iu[0])] = M[iu]
        return M

    def forward(self, q: Any, dq: Any, tau: Any) -> FloatArray:
        """q̈ = M(q)⁻¹ (τ − h(q, q̇)): the forward dynamics (``pin.aba``) [rad/s² or m/s²]."""
        return np.array(
            pin.aba(
                self.model,
                self.data,
                self._q(q),
                self._vec(dq, "dq"),
                self._vec(tau, "tau"),
            )
        )
