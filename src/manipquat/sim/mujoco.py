"""MuJoCo as the plant: the arm's torques go into MuJoCo, the measurements come out of it.

:class:`MujocoPlant` is a torque plant (:class:`~manipquat.sim.dynamics.TorquePlant`) whose
true arm is a MuJoCo model: built from the manipulator's URDF
(:func:`~manipquat.sim._mujoco_model.model_from_urdf`), or the user's own ``mujoco.MjModel``.
Per control step, as a client of MuJoCo writes it:

* the measurement from MuJoCo's data: the body quaternion ``xquat`` (wxyz, body in world: λ
  as it is), the angular velocity from ``mj_objectVelocity`` in local (ω_X) and world (ω_ξ)
  axes, the angular Jacobian from ``mj_jacBody`` (J_X = Rᵀ J_ξ);
* q̈ from the controller through ``joint_accelerations`` (the library's kinematics of the
  measured joint state), and its torque: the library's computed torque
  (``torque_source="pinocchio"``, :meth:`~manipquat.robot.Manipulator.torques`) or MuJoCo's
  inverse dynamics (``"mujoco"``, ``mj_inverse``), scaled to the effort limits;
* ``qfrc_applied`` = τ held over the step, ``mj_step`` (sampled mode), or MuJoCo's forward
  dynamics ``mj_forward`` inside the simulator's RK4 stages (continuous mode).

In sampled mode MuJoCo integrates the arm itself, so its own joint limits (the URDF's, as MuJoCo
constraints) stop a joint; the library's position and velocity limits are still checked and
flagged in ``SimResult.limit_flags``. An actuator lag is not supported (use
:class:`~manipquat.sim.dynamics.TorqueChannel`).

``simulate`` runs a loop of its own for this plant in its default set-up (:mod:`._mujoco_loop`,
the same numbers). :meth:`MujocoPlant.joints` gives MuJoCo's joint state alone, for a loop that
computes the kinematics itself (:class:`~manipquat.sim.fast.FastLoop`).

MuJoCo is optional (``pip install manipquat[mujoco]``); importing this module without it raises
a ConfigError that says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from .._validate import FloatArray
from ..exceptions import ConfigError, InvalidJointStateError, RobotModelError
from ..kernels import kinematics as _kin
from ..kernels._jit import entry_point, select
from .dynamics import Friction, TorqueChannel, TorquePlant
from .plants import Measurement

try:
    import mujoco
except ImportError as _exc:  # pragma: no cover - exercised only without mujoco
    raise ConfigError(
        "MuJoCo is not installed: pip install 'manipquat[mujoco]' (or pip install mujoco)"
    ) from _exc

__all__ = ["MujocoKinematics", "MujocoPlant", "mujoco_model"]

#: MuJoCo's latest warning text. MuJoCo's default warning handler appends its warnings to
#: MUJOCO_LOG.TXT in the current folder; unless the user installed a handler of their own, this
#: module keeps the text here instead, and the plant raises (below) when MuJoCo warns that its
#: state became unstable and reset it.
_LAST_WARNING: list[str] = []


def _keep_warning(msg: str) -> None:
    _LAST_WARNING[:] = [str(msg).strip()]


if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(_keep_warning)

#: the warnings of mj_step's checks, after which MuJoCo resets its data
_UNSTABLE = tuple(
    int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                     mujoco.mjtWarning.mjWARN_BADQACC)
)  # fmt: skip
#: steps between two looks at those warnings (a look costs about 0.5 µs)
_CHECK_EVERY = 32

_RK4 = int(mujoco.mjtIntegrator.mjINT_RK4)
_EULER = int(mujoco.mjtIntegrator.mjINT_EULER)
#: mj_objectVelocity of the body FRAME (xpos, xquat): mjOBJ_BODY would answer in the body's
#: principal-inertia frame, which is the body frame only when the inertia is aligned with it
_BODY = int(mujoco.mjtObj.mjOBJ_XBODY)
_ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def _index(adr: list[int]) -> Any:
    """A slice for consecutive addresses (views, no fancy indexing), else an index array."""
    if adr == list(range(adr[0], adr[0] + len(adr))):
        return slice(adr[0], adr[0] + len(adr))
    return np.array(adr, dtype=np.intp)


def _integrate(model: Any) -> Any:
    """MuJoCo's integrator step after ``mj_forward`` (``mj_step`` = checks, forward, this)."""
    kind = int(model.opt.integrator)
    if kind == _RK4:
        return lambda md, d: mujoco.mj_RungeKutta(md, d, 4)
    return mujoco.mj_Euler if kind == _EULER else mujoco.mj_implicit


class MujocoKinematics(NamedTuple):
    """The end body's orientation kinematics read from MuJoCo's data (frames as EndLinkState)."""

    lam: FloatArray
    omega_body: FloatArray
    omega_inertial: FloatArray
    jac_body: FloatArray
    drift_body: FloatArray


def mujoco_model(manipulator: Any, dt: float = 1e-3) -> Any:
    """The ``mujoco.MjModel`` built from the manipulator's URDF (geometry stripped, RK4, dt)."""
    from ._mujoco_model import model_from_urdf

    return model_from_urdf(manipulator, dt)


class MujocoPlant(TorquePlant):
    """A manipulator simulated by MuJoCo under the torques of the library's controllers.

    Args:
        manipulator: the controller's :class:`~manipquat.robot.Manipulator`.
        model: a ``mujoco.MjModel`` of the same arm, or None to build it from the
            manipulator's URDF (:func:`mujoco_model`; its time step is set to the
            simulation's ``dt`` when a run starts).
        body: the MuJoCo body of the end frame X (default: the manipulator's frame name).
        joints: the MuJoCo joints of the controlled joints, in the manipulator's order
            (default: the same names).
        torque_source: ``"pinocchio"`` (the library's computed torque) or ``"mujoco"``
            (``mj_inverse`` of the MuJoCo model).
        friction: for a generated model, MuJoCo's joint damping (``viscous``) and friction
            loss (``coulomb``); for a user's model, use the model's own and leave it None.
        torque, torque_dt, gravity: see :class:`~manipquat.sim.dynamics.TorquePlant`.

    Attributes:
        fused: ``simulate`` runs its own sampled loop for this plant where the set-up allows
            (:mod:`._mujoco_loop`: about 2.5x faster, the same numbers); False: the general
            loop.

    Raises:
        RobotModelError: the body or a joint is not in the MuJoCo model, or it cannot be built.
        ConfigError: bad options.
    """

    def __init__(
        self,
        manipulator: Any,
        model: Any = None,
        *,
        body: str | None = None,
        joints: Sequence[str] | None = None,
        torque_source: str = "pinocchio",
        friction: Friction | None = None,
        torque: TorqueChannel | None = None,
        torque_dt: float | None = None,
        gravity: bool = True,
    ) -> None:
        super().__init__(manipulator, torque=torque, torque_dt=torque_dt, gravity=gravity)
        if torque_source not in ("pinocchio", "mujoco"):
            raise ConfigError(
                f"torque_source: expected 'pinocchio' or 'mujoco', got {torque_source!r}"
            )
        self.torque_source = torque_source
        m = manipulator
        self._own = model is None
        self._friction_mj = friction
        if model is None:
            from ._mujoco_model import model_from_urdf
            from .dynamics import joint_factors

            b = c = None
            if friction is not None:
                if not isinstance(friction, Friction):
                    raise ConfigError(f"friction: expected a Friction or None, got {friction!r}")
                b = joint_factors(friction.viscous, self.nv, m.joint_names, "friction.viscous")
                c = joint_factors(friction.coulomb, self.nv, m.joint_names, "friction.coulomb")
            model = model_from_urdf(m, 1e-3, b, c)
        elif friction is not None:
            raise ConfigError(
                "friction: a MuJoCo model of your own has its own joint damping and friction "
                "loss; leave friction=None"
            )
        if not isinstance(model, mujoco.MjModel):
            raise ConfigError(f"model: expected a mujoco.MjModel, got {type(model).__name__}")
        self.model = model
        self.data = mujoco.MjData(model)
        bname = m.frame if body is None else body
        self.body_id = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, bname))
        if self.body_id < 0:
            bodies = [model.body(i).name for i in range(model.nbody)]
            raise RobotModelError(
                f"MuJoCo model has no body {bname!r} (the end frame); bodies: {', '.join(bodies)}"
            )
        jn = list(m.joint_names) if joints is None else list(joints)
        if len(jn) != self.nv:
            raise ConfigError(f"joints: expected {self.nv} MuJoCo joint names, got {len(jn)}")
        qadr, vadr = [], []
        for name in jn:
            jid = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name))
            if jid < 0:
                raise RobotModelError(f"MuJoCo model has no joint {name!r}")
            if int(model.jnt_type[jid]) not in _ONE_DOF:
                raise RobotModelError(f"MuJoCo joint {name!r}: only hinge and slide joints")
            qadr.append(int(model.jnt_qposadr[jid]))
            vadr.append(int(model.jnt_dofadr[jid]))
        self._qadr: Any = _index(qadr)
        self._vadr: Any = _index(vadr)
        d = self.data  # views of MuJoCo's arrays (a pybind attribute read costs a few 0.1 µs)
        self._qpos, self._qvel, self._xquat, self._qfrc = d.qpos, d.qvel, d.xquat, d.qfrc_applied
        self._v6 = np.zeros(6)
        # the controlled joints' entries and the end body's quaternion as views (copied in
        # read(): a view's copy is about half the cost of indexing and copying)
        sl = isinstance(self._qadr, slice) and isinstance(self._vadr, slice)
        self._views = (
            (d.qpos[self._qadr], d.qvel[self._vadr], d.xquat[self.body_id], self._v6[:3],
             d.qfrc_applied[self._vadr], d.qacc[self._vadr])
            if sl else None
        )  # fmt: skip
        n = self.nv
        self._sbuf = np.zeros(_kin.JAC_START + 3 * n)  # J_X for the σ_min kernel
        self._sigma = entry_point(
            select(_kin.singularity, getattr(m, "backend", "auto")), self._sbuf
        )
        self._resets = 0  # MuJoCo's count of unstable-state resets seen so far
        self._steps = 0
        self.fused = True  # simulate's own sampled loop where it applies (class docs)
        self._half = False  # mj_step1 ran (read), mj_step2 is due (step)
        self._split = False  # the integrator splits mj_step (read at reset)
        self._jr = np.zeros((3, model.nv))
        self.name = f"{m.name} (MuJoCo)"

    # ------------------------------------------------------------------ MuJoCo's state

    def _set(self, q: FloatArray, dq: FloatArray) -> None:
        self._qpos[self._qadr] = q
        self._qvel[self._vadr] = dq

    def prepare(self, mode: str, dt: float, control_dt: float) -> None:
        """Check the set-up, set MuJoCo's time step to dt (a generated model) and reset."""
        super().prepare(mode, dt, control_dt)
        if getattr(self, "_own", False):
            self.model.opt.timestep = dt
        if hasattr(self, "data"):
            mujoco.mj_resetData(self.model, self.data)

    def measure(self, q: FloatArray, dq: FloatArray) -> Measurement:
        """λ, ω_X, ω_ξ and J_X of the end body from MuJoCo's data at (q, q̇)."""
        k = self.kinematics(q, dq, drift=False)
        jb = k.jac_body
        self._sbuf[_kin.JAC_START :] = jb.ravel()
        sigma = float(self._sigma(self._sbuf))
        return Measurement(k.lam, k.omega_body, k.omega_inertial, sigma, jb)

    def kinematics(self, q: Any, dq: Any, drift: bool = True) -> MujocoKinematics:
        """The end body's λ, ω_X, ω_ξ, J_X and J̇_X q̇ computed by MuJoCo at (q, q̇).

        MuJoCo calls: ``mj_kinematics``, ``mj_comPos``, ``mj_comVel``, ``mj_objectVelocity``
        (``flg_local`` 1 and 0), ``mj_jacBody`` and (``drift``) ``mj_jacDot``.
        """
        q = np.asarray(q, dtype=np.float64)
        dq = np.asarray(dq, dtype=np.float64)
        md, d, b = self.model, self.data, self.body_id
        self._set(q, dq)
        mujoco.mj_kinematics(md, d)
        mujoco.mj_comPos(md, d)
        mujoco.mj_comVel(md, d)
        lam = np.array(d.xquat[b])
        v6 = self._v6
        mujoco.mj_objectVelocity(md, d, _BODY, b, v6, 1)
        om_b = v6[:3].copy()
        mujoco.mj_objectVelocity(md, d, _BODY, b, v6, 0)
        om_i = v6[:3].copy()
        R = d.xmat[b].reshape(3, 3)
        jr = self._jr
        mujoco.mj_jacBody(md, d, None, jr, b)
        jac_b = R.T @ jr[:, self._vadr]
        drift_b = np.full(3, np.nan)
        if drift:
            mujoco.mj_jacDot(md, d, None, jr, d.xpos[b], b)
            drift_b = R.T @ (jr @ d.qvel)
        return MujocoKinematics(lam, om_b, om_i, jac_b, drift_b)

    # ------------------------------------------------------------------ a loop of your own

    def reset(self, q0: Any, dq0: Any = None, dt: float | None = None) -> None:
        """Put MuJoCo's arm at (q0, q̇0) (a loop of your own; ``simulate`` does it itself).

        Args:
            q0: joint positions [rad or m].
            dq0: joint velocities [rad/s or m/s] (None: at rest).
            dt: MuJoCo's time step [s] (default: the model's).
        """
        q, dq = self.initial_state(q0, dq0)
        mujoco.mj_resetData(self.model, self.data)
        self._resets = self._unstable_count()
        self._half = False
        if dt is not None:
            self.model.opt.timestep = float(dt)
        self._split = int(self.model.opt.integrator) != _RK4
        self._set(q, dq)

    def read(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(q, q̇, λ, ω_X) of MuJoCo's current state: what a controller reads at a tick.

        MuJoCo calls: ``mj_objectVelocity`` (local axes), after ``mj_step1`` with an integrator
        that splits the step (Euler, implicit: :meth:`step` then runs ``mj_step2``, and the
        kinematics are computed once per step), else after ``mj_kinematics``, ``mj_comPos``,
        ``mj_comVel`` (RK4). λ is ``xquat`` of the end body. The integrator is the model's at
        the last :meth:`reset`.
        """
        md, d, b = self.model, self.data, self.body_id
        if self._split:
            mujoco.mj_step1(md, d)
            self._half = True
        else:
            mujoco.mj_kinematics(md, d)
            mujoco.mj_comPos(md, d)
            mujoco.mj_comVel(md, d)
        v6 = self._v6
        mujoco.mj_objectVelocity(md, d, _BODY, b, v6, 1)
        vw = self._views
        if vw is not None:
            return vw[0].copy(), vw[1].copy(), vw[2].copy(), vw[3].copy()
        return (
            self._qpos[self._qadr].copy(),
            self._qvel[self._vadr].copy(),
            self._xquat[b].copy(),
            v6[:3].copy(),
        )

    def joints(self) -> tuple[FloatArray, FloatArray]:
        """(q, q̇) of MuJoCo's current state, nothing computed.

        For a loop that computes the kinematics itself from the joint state (e.g.
        :class:`~manipquat.sim.fast.FastLoop`).

        Example (a closed loop at 1 kHz; ``dt`` = the model's time step)::

            loop = FastLoop(m, ctrl)
            for k in range(10_000):
                q, dq = plant.joints()
                plant.step(m.torques(q, dq, loop.step(k * dt, q, dq, dt)))
        """
        vw = self._views
        if vw is not None:
            return vw[0].copy(), vw[1].copy()
        return self._qpos[self._qadr].copy(), self._qvel[self._vadr].copy()

    def step(self, tau: Any) -> None:
        """Apply the joint torque τ (``qfrc_applied``) and advance MuJoCo by one step.

        ``mj_step2`` after a :meth:`read` that ran ``mj_step1``, else ``mj_step``.
        """
        vw = self._views
        if vw is not None:
            vw[4][:] = tau
        else:
            self._qfrc[self._vadr] = tau
        if self._half:
            self._half = False
            mujoco.mj_step2(self.model, self.data)
        else:
            mujoco.mj_step(self.model, self.data)
        self._steps += 1
        if self._steps % _CHECK_EVERY == 0:
            self.check_stable()

    def _unstable_count(self) -> int:
        w = self.data.warning
        return sum(int(w[i].number) for i in _UNSTABLE)

    def check_stable(self) -> None:
        """Raise if MuJoCo found its state unstable and reset it since the last look.

        ``mj_step`` checks q, q̇ and q̈; on a non-finite or huge value it warns and resets its
        data to the model's initial state, and a loop that went on would simulate from there
        without a word. :meth:`step` looks every 32 steps, and every ``simulate`` step does.

        Raises:
            InvalidJointStateError: MuJoCo reset an unstable state (the message gives MuJoCo's).
        """
        n = self._unstable_count()
        if n != self._resets:
            self._resets = n
            why = _LAST_WARNING[0] if _LAST_WARNING else "a non-finite or huge q, q̇ or q̈"
            raise InvalidJointStateError(
                f"{self.name}: MuJoCo's simulation became unstable and MuJoCo reset its state "
                f"({why}); reduce the time step, the gains or the torque limits"
            )

    # ------------------------------------------------------------------ the torque

    def _torque(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> tuple[FloatArray, bool]:
        if self.torque_source == "pinocchio":
            return super()._torque(q, dq, ddq)
        md, d = self.model, self.data
        self._set(q, dq)
        d.qacc[:] = 0.0
        d.qacc[self._vadr] = ddq
        mujoco.mj_inverse(md, d)
        tau = np.array(d.qfrc_inverse[self._vadr])
        if not self.gravity:
            tau -= self._gravity(q)
        return tau, self.m.dynamics.limit(tau)

    def _gravity(self, q: FloatArray) -> FloatArray:
        """MuJoCo's gravity torque at q (``mj_inverse`` at rest with q̈ = 0)."""
        md, d = self.model, self.data
        self._set(q, np.zeros(self.nv))
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        mujoco.mj_inverse(md, d)
        return np.array(d.qfrc_inverse[self._vadr])

    def forward(self, q: FloatArray, dq: FloatArray, tau: FloatArray) -> FloatArray:
        """q̈ of MuJoCo's arm under τ (``mj_forward`` with ``qfrc_applied`` = τ)."""
        md, d = self.model, self.data
        q = np.asarray(q, dtype=np.float64)
        g = None if self.gravity else self._gravity(q)
        self._set(q, np.asarray(dq, dtype=np.float64))
        self._apply(tau, g)
        mujoco.mj_forward(md, d)
        return np.array(d.qacc[self._vadr])

    def _apply(self, tau: FloatArray, g: FloatArray | None) -> None:
        """``qfrc_applied`` = τ (+ the gravity torque g when the drives compensate gravity)."""
        d = self.data
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[self._vadr] = tau if g is None else tau + g

    def advance(self, x: FloatArray, tau: FloatArray, t: float, h: float) -> FloatArray:
        """One ``mj_step`` of length h from the joint state x = (q, q̇) under the torque τ."""
        n = self.nq
        if x.shape[0] != 2 * n:
            raise ConfigError("MujocoPlant: an actuator lag is not supported (use TorqueChannel)")
        md, d = self.model, self.data
        self.check_timestep(h)
        g = None if self.gravity else self._gravity(x[:n])
        self._set(x[:n], x[n:])
        self._apply(tau, g)
        mujoco.mj_step(md, d)
        self.check_stable()
        out = np.empty(2 * n)
        out[:n] = d.qpos[self._qadr]
        out[n:] = d.qvel[self._vadr]
        return out

    def fused_loop(
        self, controller: Any, mode: str, ratio: int, sensor: str, models: tuple[Any, ...]
    ) -> Any:
        """The sampled loop simulate runs for this plant (:mod:`._mujoco_loop`), or None."""
        from ._mujoco_loop import fused_loop

        mj = mujoco
        calls = (mj.mj_kinematics, mj.mj_comPos, mj.mj_comVel, mj.mj_objectVelocity,
                 mj.mj_forward, _integrate(self.model), _BODY)  # fmt: skip
        return fused_loop(self, MujocoPlant, calls, controller, mode, ratio, sensor, models)

    def check_timestep(self, h: float) -> None:
        """Raise ConfigError unless MuJoCo's time step is the simulation's step h [s]."""
        ts = self.model.opt.timestep
        if abs(ts - h) > 1e-12 * h:
            raise ConfigError(
                f"MujocoPlant: the MuJoCo model's timestep {ts} s differs from "
                f"dt = {h} s; set model.opt.timestep = dt"
            )

    def describe(self) -> dict[str, Any]:
        """The plant's set-up, JSON-friendly."""
        out = super().describe()
        out.update(
            engine="mujoco",
            mujoco=mujoco.__version__,
            torque_source=self.torque_source,
            integrator=mujoco.mjtIntegrator(int(self.model.opt.integrator)).name,
            generated_model=self._own,
        )
        if self._friction_mj is not None:
            from dataclasses import asdict

            out["friction"] = asdict(self._friction_mj)
        return out
