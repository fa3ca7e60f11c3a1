"""Which plant ``simulate(system, ..., plant=...)`` runs: kinematic, Pinocchio or MuJoCo."""

from __future__ import annotations

from typing import Any, Literal

from ..exceptions import ConfigError
from .dynamics import DynamicsPlant, TorquePlant

__all__ = ["default_mode", "resolve_plant"]


def resolve_plant(system: Any, plant: Any, engine: str = "reference") -> Any:
    """The plant of ``simulate(system, ..., plant=...)``.

    ``plant`` None or ``"kinematic"``: ``system`` itself (a Manipulator becomes the kinematic
    plant); ``"pinocchio"``: a :class:`DynamicsPlant` of the Manipulator ``system``;
    ``"mujoco"``: a :class:`~manipquat.sim.mujoco.MujocoPlant` built from its URDF; a plant
    object: used as it is (``system`` must then be None).
    """
    if plant is None or (isinstance(plant, str) and plant == "kinematic"):
        if system is None:
            raise TypeError("simulate: give the plant (a Manipulator, a RigidBody or a Plant)")
        out = system
    elif not isinstance(plant, str):
        if system is not None:
            raise ConfigError("simulate: give the plant once (as the first argument, or plant=...)")
        out = plant
    else:
        out = _named_plant(system, plant)
    if engine == "fast" and isinstance(out, TorquePlant):
        raise ConfigError(
            "engine='fast' runs the kinematic plant only: use the reference engine for a "
            "torque-driven plant"
        )
    return out


def _named_plant(system: Any, plant: str) -> Any:
    if plant not in ("pinocchio", "mujoco"):
        raise ConfigError(
            f"plant: expected 'kinematic', 'pinocchio', 'mujoco' or a plant, got {plant!r}"
        )
    if not (hasattr(system, "end_link") and hasattr(system, "torques")):
        raise ConfigError(
            f"plant={plant!r} needs a manipquat.Manipulator, got {type(system).__name__}"
        )
    if plant == "pinocchio":
        return DynamicsPlant(system)
    from .mujoco import MujocoPlant

    return MujocoPlant(system)


def default_mode(plant: Any) -> Literal["continuous", "sampled"]:
    """The mode of ``simulate(..., mode=None)``: sampled for a plant that steps itself."""
    return "sampled" if hasattr(plant, "advance") else "continuous"
