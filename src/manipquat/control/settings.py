"""The controller's settings: validated once, changed through one call that rebuilds P.

:class:`Settings` is the part of :class:`~manipquat.control.OrientationController` that holds
its settings (as private attributes behind read-only or assignable properties), validates them
(:meth:`Settings.configure`) and rebuilds what depends on them: the parameter array ``P`` the
kernel reads (in place: a fused loop holding it stays current), the closed form that
``health`` evaluates, and, for a new program, the update engine. ``frame``, ``mode`` and
``state_form`` select the algorithm and are fixed after construction.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from .. import _validate as v
from .._validate import FloatArray
from ..exceptions import ConfigError
from ..kernels import controller_layout as lay
from ..paper.laws import Gain
from ..paper.response import validate_gains
from .engine import Engine, build_params
from .gate import MeasurementGate
from .health import ClosedForm

__all__ = ["Settings"]

Frame = Literal["body", "inertial"]

#: the settings :meth:`OrientationController.configure` changes
_SETTINGS = ("program", "k", "l", "sign_rule", "eps_limit", "on_bad_measurement", "gate",
             "recovery", "omega0_limit", "tensor_min", "tensor_max", "max_time_gap",
             "eps_runaway")  # fmt: skip

#: defaults of the runaway and clock guards (docs/robustness.md §4, §6)
TENSOR_MAX = 10.0
MAX_TIME_GAP = 1.0
EPS_RUNAWAY = 1e5


def _bound(x: Any, name: str, lower: float) -> float:
    """A bound > ``lower``; ``math.inf`` disables the guard."""
    if isinstance(x, (bool, str, bytes)):
        raise ConfigError(f"{name}: expected a number > {lower:g} (inf disables), got {x!r}")
    try:
        f = float(x)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name}: expected a number > {lower:g} (inf disables), "
                          f"got {x!r}") from None  # fmt: skip
    if not f > lower:  # NaN too
        raise ConfigError(f"{name}: expected a number > {lower:g} (inf disables), got {f}")
    return f


def _fixed(name: str, doc: str) -> Any:
    """A setting that selects the algorithm itself: readable, fixed after construction."""

    def get(self: Any) -> Any:
        return self.__dict__["_" + name]

    def refuse(self: Any, value: Any) -> None:
        raise ConfigError(
            f"{name} is fixed when an OrientationController is built (it selects the law, "
            "the side of the gains and the meaning of the measurements): build a new one"
        )

    return property(get, refuse, doc=doc)


def _setting(name: str, attr: str, doc: str) -> Any:
    """A setting: reads the value, assignment goes through :meth:`configure`."""

    def get(self: Any) -> Any:
        return self.__dict__[attr]

    def put_(self: Any, value: Any) -> None:
        self.configure(**{name: value})

    return property(get, put_, doc=doc)


class Settings:
    """Settings of the controller, ``configure``, and the parameters and engine built from them.

    The controller provides ``S`` (its packed state: the sign goes into ``P``) and sets the
    fixed settings and the backend before the first :meth:`configure`.
    """

    frame = _fixed("frame", "The law's frame: ``'body'`` or ``'inertial'`` (fixed).")
    mode = _fixed("mode", "``'measured'`` or ``'strapdown'`` (fixed).")
    state_form = _fixed("state_form", "``'tensor'`` or ``'quaternion'`` (fixed).")
    program = _setting("program", "_program", "The program motion.")
    k = _setting("k", "_k", "Damping gain k [1/s] (a float, or a quaternion (4,)).")
    l = _setting("l", "_l", "Stiffness gain l [1/s²] (a float, or a quaternion (4,)).")
    sign_rule = _setting("sign_rule", "_sign_rule", "``'predicted'`` or ``'scal'``.")
    eps_limit = _setting("eps_limit", "_eps_limit", "Bound on |ε| [rad/s²], or None.")
    on_bad_measurement = _setting("on_bad_measurement", "_on_bad", "``'raise'`` or ``'hold'``.")
    gate = _setting("gate", "_gate", "The MeasurementGate of the tolerant mode.")
    recovery = _setting("recovery", "_recovery", "``'reset'`` or ``'off'``.")
    omega0_limit = _setting("omega0_limit", "_omega0_limit", "Runaway threshold on −ω0 [1/s].")
    tensor_min = _setting("tensor_min", "_tensor_min", "Runaway threshold on |λ|.")
    tensor_max = _setting("tensor_max", "_tensor_max",
                          "Runaway threshold on |λ| from above (the stiffness l/|λ| lost).")
    max_time_gap = _setting("max_time_gap", "_max_time_gap",
                            "Largest step t − t_last the clock may take in one update [s].")
    eps_runaway = _setting("eps_runaway", "_eps_runaway",
                           "|ε| above which a command is a runaway [rad/s²].")

    S: FloatArray
    P: FloatArray
    _frame: Frame
    _mode: str
    _state_form: str
    _fast: bool
    _backend: str
    _program: Any
    _k: Gain
    _l: Gain
    _sign_rule: str
    _eps_limit: float | None
    _on_bad: str
    _gate: MeasurementGate
    _recovery: str
    _omega0_limit: float
    _tensor_min: float
    _tensor_max: float
    _max_time_gap: float
    _eps_runaway: float
    #: the update engine (backend chosen at construction), bound to S and P
    _engine: Engine
    #: ``_engine.run`` while the settings let the kernel run updates, else None
    _run: Any
    _closed_form: ClosedForm

    def configure(self, **settings: Any) -> None:
        """Change settings (all validated first: a bad one leaves every setting unchanged).

        Args:
            **settings: any of ``program``, ``k``, ``l``, ``sign_rule``, ``eps_limit``,
                ``on_bad_measurement``, ``gate``, ``recovery``, ``omega0_limit`` (None: the
                default 10 (k/2 + √(l/2)) of the gains), ``tensor_min``, ``tensor_max``,
                ``max_time_gap``, ``eps_runaway``. They take effect at the next update; the
                state (and the program sign) is kept.

        Raises:
            ConfigError: an unknown or fixed name (``frame``, ``mode``, ``state_form``), or a
                bad value; InvalidGainError: bad gains; TypeError: a program without ``at``.
        """
        for name in settings:
            if name in ("frame", "mode", "state_form"):
                setattr(self, name, None)  # raises the ConfigError of a fixed setting
            if name not in _SETTINGS:
                raise ConfigError(f"configure: unknown setting {name!r}; expected one of "
                                  f"{', '.join(_SETTINGS)}")  # fmt: skip
        d = self.__dict__
        new = {n: settings[n] if n in settings else d.get("_" + n) for n in ("program", "k", "l")}
        if "program" in settings:
            v.program_and_frame(new["program"], self._frame)
        side = "left" if self._frame == "body" else "right"
        k, l = validate_gains(new["k"], new["l"], side=side)
        vals: dict[str, Any] = {"_program": new["program"], "_k": k, "_l": l}
        if "sign_rule" in settings:
            if settings["sign_rule"] not in ("predicted", "scal"):
                raise ConfigError(f"sign_rule: expected 'predicted' or 'scal', got "
                                  f"{settings['sign_rule']!r}")  # fmt: skip
            vals["_sign_rule"] = settings["sign_rule"]
        if "eps_limit" in settings:
            e = settings["eps_limit"]
            vals["_eps_limit"] = None if e is None else v.positive_float(e, "eps_limit [rad/s²]")
        if "on_bad_measurement" in settings:
            ob = settings["on_bad_measurement"]
            if ob not in ("raise", "hold"):
                raise ConfigError(f"on_bad_measurement: expected 'raise' or 'hold', got {ob!r}")
            vals["_on_bad"] = ob
        if "gate" in settings:
            g = settings["gate"]
            if g is not None and not isinstance(g, MeasurementGate):
                raise ConfigError(
                    f"gate: expected a MeasurementGate or None, got {type(g).__name__}"
                )
            vals["_gate"] = g if g is not None else MeasurementGate()
        if "recovery" in settings:
            if settings["recovery"] not in ("reset", "off"):
                raise ConfigError(f"recovery: expected 'reset' or 'off', got "
                                  f"{settings['recovery']!r}")  # fmt: skip
            vals["_recovery"] = settings["recovery"]
        cf = ClosedForm(k, l, side)
        if "omega0_limit" in settings:
            w = settings["omega0_limit"]
            vals["_omega0_limit"] = (
                10.0 * (0.5 * cf.ks + math.sqrt(0.5 * cf.ls))
                if w is None
                else v.positive_float(w, "omega0_limit [1/s]")
            )
        if "tensor_min" in settings:
            tmin = v.finite_float(settings["tensor_min"], "tensor_min", ConfigError)
            if not 0.0 < tmin < 1.0:
                raise ConfigError(f"tensor_min: expected a value in (0, 1), got {tmin}")
            vals["_tensor_min"] = tmin
        if "tensor_max" in settings:
            vals["_tensor_max"] = _bound(settings["tensor_max"], "tensor_max", 1.0)
        if "max_time_gap" in settings:
            vals["_max_time_gap"] = _bound(settings["max_time_gap"], "max_time_gap [s]", 0.0)
        if "eps_runaway" in settings:
            vals["_eps_runaway"] = _bound(settings["eps_runaway"], "eps_runaway [rad/s²]", 0.0)
        d.update(vals)
        d["_closed_form"] = cf
        self._rebuild(engine="program" in settings or "_engine" not in d)

    def _rebuild(self, engine: bool) -> None:
        """P from the settings and the sign; the engine if the program changed (or is missing)."""
        cf: ClosedForm = self._closed_form
        active = (
            self._fast
            and isinstance(self._k, float)
            and isinstance(self._l, float)
            and self._mode == "measured"
            and self._state_form == "tensor"
            and self._on_bad == "raise"
            and self._eps_limit is None
        )
        build_params(self.P, k=cf.ks, l=cf.ls, body=self._frame == "body",
                     omega0_limit=self._omega0_limit, tensor_min=self._tensor_min,
                     recovery=self._recovery == "reset", program=self._program,
                     sign=int(self.S[lay.SIGN]), active=active, tensor_max=self._tensor_max,
                     max_time_gap=self._max_time_gap, eps_runaway=self._eps_runaway)  # fmt: skip
        if engine:
            self._engine = Engine(self.S, self.P, self._backend, self._program)
        self._run = self._engine.run if active else None

    def _sign_changed(self) -> None:
        self._rebuild(engine=False)  # the program floats of P carry the sign

    def __getstate__(self) -> dict[str, Any]:
        """Pickle/copy support: the settings and a copy of S (the engine is rebuilt)."""
        d = dict(self.__dict__)
        d["S"], d["P"] = self.S.copy(), self.P.copy()
        del d["_engine"], d["_run"]
        return d

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name, value in (("_tensor_max", TENSOR_MAX), ("_max_time_gap", MAX_TIME_GAP),
                            ("_eps_runaway", EPS_RUNAWAY)):  # fmt: skip
            state.setdefault(name, value)  # a controller pickled before these guards
        self.__dict__.update(state)
        self._rebuild(engine=True)
