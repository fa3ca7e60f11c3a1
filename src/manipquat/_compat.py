"""The module paths of the flat layout (before the subpackages), kept importable.

``import manipquat.controller`` or ``from manipquat.program import PlaneEulerTurn`` still work:
a finder on ``sys.meta_path`` answers the old dotted name with the module at its new home (the
same module object, so ``isinstance`` checks and monkeypatching see one class) and issues a
:class:`DeprecationWarning` naming the new path. ``manipquat.simulate`` is the function
:func:`manipquat.simulate`; its module is ``manipquat.sim.simulate``.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType
from typing import Any

#: old module name (in manipquat) -> its new home
MOVED: dict[str, str] = {
    "alternatives": "manipquat.control.alternatives",
    "batch": "manipquat.sim.batch",
    "compare": "manipquat.cli.compare",
    "controller": "manipquat.control.controller",
    "demos": "manipquat.cli.demos",
    "fastsim": "manipquat.sim.fast",
    "laws": "manipquat.paper.laws",
    "manipulator": "manipquat.robot.manipulator",
    "plots": "manipquat.viz.plots",
    "program": "manipquat.programs",
    "wrist": "manipquat.paper.wrist",
    "response": "manipquat.paper.response",
    "sensors": "manipquat.sim.sensors",
    "study": "manipquat.sim.study",
    "tracking": "manipquat.paper.tracking",
}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, new: str) -> None:
        self.new = new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        warnings.warn(
            f"{spec.name} moved to {self.new}; import it from there",
            DeprecationWarning,
            stacklevel=2,
        )
        return importlib.import_module(self.new)

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the module at the new home is already executed."""


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        prefix, _, leaf = fullname.partition(".")
        if prefix != "manipquat" or leaf not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(MOVED[leaf]))


if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
    sys.meta_path.append(_AliasFinder())
