"""The package's structure stays true: layers, where the heavy dependencies live, the front door.

Every module of ``src/manipquat`` is parsed with :mod:`ast` (nothing is imported to check the
layers), so the checks see lazy imports inside functions and ``importlib.import_module`` string
literals as well as the imports at the top of a file. The layer check itself is tested on small
synthetic packages in ``tmp_path``: it must catch an upward import and a cycle, and pass a clean
tree. docs/architecture.md describes the layers these tests enforce.
"""

from __future__ import annotations

import ast
import functools
import json
import re
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

import manipquat

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PKG = "manipquat"

#: the layers, bottom to top: a module may import its own layer and the layers below it
LAYERS = ("base", "kernels", "programs", "paper", "robot", "control", "sim", "viz", "cli")
#: the top-level modules of the base layer (``manipquat/__init__.py`` is the front door, exempt)
BASE_MODULES = frozenset(
    {"_version", "exceptions", "_validate", "_compat", "quaternion", "frames", "dualquat"}
)

#: third-party package -> the layers allowed to import it (``lazy``: only inside functions)
HEAVY: dict[str, tuple[tuple[str, ...], bool]] = {
    "pinocchio": (("robot",), False),
    "numba": (("kernels",), False),
    "meshcat": (("viz", "cli"), True),
    "matplotlib": (("viz", "cli"), True),
    "mujoco": (("sim",), False),
}
#: third-party package -> the only modules (name prefixes) that may import it
HEAVY_MODULES: dict[str, tuple[str, ...]] = {
    "mujoco": ("manipquat.sim.mujoco", "manipquat.sim._mujoco_"),
}

#: (module, third-party package) pairs that break the rule today, each with the way out; the
#: strict xfail below turns into a failure once the import is gone, so the entry gets deleted
KNOWN_EXCEPTIONS: dict[tuple[str, str], str] = {
    ("manipquat.viz.scene", "pinocchio"): (
        "viz/scene.py builds pinocchio.visualize.MeshcatVisualizer itself; "
        "a robot/ function should build it"
    ),
    ("manipquat.sim.study", "matplotlib"): (
        "sim/study.py draws its figure; the drawing belongs in viz/plots.py"
    ),
}

MAX_MODULE_LINES = 800


# ---------------------------------------------------------------------------
# Reading the package
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Import:
    """One import statement (or import_module literal) found in a module."""

    module: str  #: the importing module, dotted
    target: str  #: the imported module (dotted), or the top-level name for third-party imports
    line: int
    lazy: bool  #: inside a function body


def module_files(src: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` of the package under ``src``."""
    out: dict[str, Path] = {}
    for path in sorted((src / PKG).rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def is_package(path: Path) -> bool:
    """The file is a package's ``__init__.py``."""
    return path.name == "__init__.py"


class _Collector(ast.NodeVisitor):
    """Every import of one module, with a flag for imports inside function bodies."""

    def __init__(self, module: str, package: str, known: set[str]) -> None:
        self.module, self.package, self.known = module, package, known
        self.depth = 0
        self.found: list[Import] = []

    def _add(self, target: str, node: ast.stmt | ast.expr) -> None:
        self.found.append(Import(self.module, target, node.lineno, self.depth > 0))

    def _resolve(self, name: str, level: int, package: str | None = None) -> str:
        if level == 0:
            return name
        base = (self.package if package is None else package).split(".")
        base = base[: len(base) - (level - 1)]
        return ".".join(base + ([name] if name else []))

    def _function_body(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function_body

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name, node)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = self._resolve(node.module or "", node.level)
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            # ``from pkg import sub`` imports the submodule; ``from pkg import name`` the package
            self._add(sub if sub in self.known else base, node)

    def visit_Call(self, node: ast.Call) -> None:
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
        if (
            name == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            text = node.args[0].value
            level = len(text) - len(text.lstrip("."))
            # the anchor of a relative name: a literal ``package`` argument, else this module's
            given = node.args[1:2] or [k.value for k in node.keywords if k.arg == "package"]
            value = given[0].value if given and isinstance(given[0], ast.Constant) else None
            anchor = value if isinstance(value, str) else None
            self._add(self._resolve(text[level:], level, anchor), node)
        self.generic_visit(node)


@functools.cache
def collect_imports(src: Path) -> tuple[dict[str, Path], list[Import]]:
    """The modules of the package under ``src`` and every import they make (parsed once)."""
    files = module_files(src)
    known = set(files)
    found: list[Import] = []
    for module, path in files.items():
        package = module if is_package(path) else module.rpartition(".")[0]
        collector = _Collector(module, package, known)
        collector.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        found.extend(collector.found)
    return files, found


def layer_of(module: str) -> str | None:
    """The layer of a dotted module name of the package (None: the front door or unassigned)."""
    parts = module.split(".")
    if parts[0] != PKG or len(parts) == 1:
        return None
    if parts[1] in BASE_MODULES and len(parts) == 2:
        return "base"
    if parts[1] in LAYERS[1:]:
        return parts[1]
    return None


def unassigned_modules(src: Path) -> list[str]:
    """Modules of the package (other than the front door) that belong to no layer."""
    return [m for m in module_files(src) if m != PKG and layer_of(m) is None]


def upward_imports(src: Path) -> list[str]:
    """Every import that points to a higher layer or to the front door, as readable lines."""
    files, found = collect_imports(src)
    bad = []
    for imp in found:
        if imp.module == PKG or not (imp.target == PKG or imp.target.startswith(PKG + ".")):
            continue
        where = f"{files[imp.module].relative_to(src)}:{imp.line}"
        if imp.target == PKG:
            bad.append(f"{where} imports the front door {PKG} (import from the subpackage)")
            continue
        mine, theirs = layer_of(imp.module), layer_of(imp.target)
        if mine is None or theirs is None:
            continue  # reported by test_every_module_has_a_layer
        if LAYERS.index(theirs) > LAYERS.index(mine):
            kind = "lazily " if imp.lazy else ""
            bad.append(f"{where} ({mine}) {kind}imports {imp.target} ({theirs})")
    return bad


def import_cycles(src: Path) -> list[list[str]]:
    """The import cycles among the package's modules (strongly connected components > 1).

    The front door is left out: it imports everything by design and nothing imports it
    (test_imports_point_down). A module importing itself counts as a cycle of one.
    """
    files, found = collect_imports(src)
    graph: dict[str, set[str]] = {m: set() for m in files if m != PKG}
    for imp in found:
        if imp.module in graph and imp.target in graph:
            graph[imp.module].add(imp.target)
    # Tarjan's strongly connected components, iterative
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    cycles: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work: list[tuple[str, Iterator[str]]] = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    m = stack.pop()
                    on_stack.discard(m)
                    component.append(m)
                    if m == node:
                        break
                if len(component) > 1 or node in graph[node]:
                    cycles.append(sorted(component))
    return cycles


def third_party_imports(src: Path) -> list[Import]:
    """The imports of ``HEAVY`` packages, target = the top-level package name."""
    _, found = collect_imports(src)
    out = []
    for imp in found:
        top = imp.target.partition(".")[0]
        if top in HEAVY:
            out.append(Import(imp.module, top, imp.line, imp.lazy))
    return out


def heavy_violations(src: Path) -> list[tuple[str, str, str]]:
    """(module, package, readable line) for every import of a heavy package out of its place."""
    files = module_files(src)
    bad = []
    for imp in third_party_imports(src):
        allowed, lazy_only = HEAVY[imp.target]
        layer = layer_of(imp.module)
        where = f"{files[imp.module].relative_to(src)}:{imp.line}"
        if layer not in allowed:
            bad.append((imp.module, imp.target, f"{where} imports {imp.target} (only {allowed})"))
        elif lazy_only and not imp.lazy:
            bad.append((imp.module, imp.target, f"{where} imports {imp.target} at module level"))
        elif not imp.module.startswith(HEAVY_MODULES.get(imp.target, ("",))):
            only = HEAVY_MODULES[imp.target]
            bad.append((imp.module, imp.target, f"{where} imports {imp.target} (only {only})"))
    return bad


# ---------------------------------------------------------------------------
# The layers
# ---------------------------------------------------------------------------


def test_every_module_has_a_layer():
    """Every module of the package sits in one of the layers (a new top-level module is added
    to BASE_MODULES or moved into a subpackage deliberately, not by accident).
    """
    assert unassigned_modules(SRC) == []


def test_imports_point_down():
    """No module imports a higher layer or the front door: module-level, function-level,
    relative, absolute and importlib.import_module literals alike.
    """
    assert upward_imports(SRC) == []


def test_no_import_cycles():
    """The import graph of the package (lazy imports included) has no cycle."""
    assert import_cycles(SRC) == []


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    """A synthetic package under ``tmp_path/src`` with the given files (path -> source)."""
    src = tmp_path / "src"
    base = {
        "manipquat/__init__.py": "from .sim import run\n",
        "manipquat/quaternion.py": "import math\n",
        "manipquat/paper/__init__.py": "",
        "manipquat/paper/laws.py": "from ..quaternion import math\n",
        "manipquat/paper/wrist.py": "from . import laws\n",
        "manipquat/sim/__init__.py": "from .core import run\n",
        "manipquat/sim/core.py": (
            "from ..paper import laws\n"
            "def run():\n"
            "    import importlib\n"
            "    return importlib.import_module('manipquat.paper.wrist')\n"
        ),
    }
    for rel, text in {**base, **files}.items():
        path = src / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return src


def test_the_checks_pass_a_clean_tree(tmp_path):
    """Control for the next test: the synthetic tree without a planted fault passes every check."""
    src = _tree(tmp_path, {})
    assert unassigned_modules(src) == []
    assert upward_imports(src) == []
    assert import_cycles(src) == []
    assert heavy_violations(src) == []


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from ..sim import run\n", "paper/laws.py:1 (paper) imports manipquat.sim (sim)"),
        ("import manipquat.sim.core\n", "imports manipquat.sim.core (sim)"),
        ("def f():\n    from ..sim.core import run\n", "paper/laws.py:2 (paper) lazily imports"),
        (
            "import importlib\ndef f():\n    return importlib.import_module('manipquat.sim.core')\n",
            "lazily imports manipquat.sim.core (sim)",
        ),
        (
            "from importlib import import_module\nimport_module('.sim', 'manipquat')\n",
            "paper/laws.py:2 (paper) imports manipquat.sim (sim)",
        ),
        ("from .. import sim\n", "imports manipquat.sim (sim)"),
        ("from manipquat import run\n", "imports the front door"),
    ],
)
def test_the_layer_check_catches_an_upward_import(tmp_path, source, expected):
    """An upward import planted in paper/laws.py, in each form, is reported with file and line."""
    src = _tree(tmp_path, {"manipquat/paper/laws.py": source})
    bad = upward_imports(src)
    assert len(bad) == 1 and expected in bad[0], bad


def test_the_cycle_check_catches_a_lazy_cycle(tmp_path):
    """A cycle within one layer closed by a lazy import (laws -> wrist -> laws) is reported."""
    src = _tree(tmp_path, {"manipquat/paper/laws.py": "def f():\n    from . import wrist\n"})
    assert upward_imports(src) == []
    assert import_cycles(src) == [["manipquat.paper.laws", "manipquat.paper.wrist"]]


def test_the_checks_catch_an_unassigned_module_and_a_misplaced_dependency(tmp_path):
    """A new top-level module is reported as unassigned; numba outside kernels/, pinocchio
    outside robot/, a module-level matplotlib import in viz/ and mujoco outside sim/mujoco*.py
    are reported.
    """
    src = _tree(
        tmp_path,
        {
            "manipquat/helpers.py": "",
            "manipquat/paper/laws.py": "import numba\ndef f():\n    import pinocchio as pin\n",
            "manipquat/viz/__init__.py": "import matplotlib.pyplot as plt\n",
            "manipquat/sim/simulate.py": "def f():\n    import mujoco\n",
            "manipquat/sim/mujoco.py": "import mujoco\n",
        },
    )
    assert unassigned_modules(src) == ["manipquat.helpers"]
    bad = {(m, p) for m, p, _ in heavy_violations(src)}
    assert bad == {
        ("manipquat.paper.laws", "numba"),
        ("manipquat.paper.laws", "pinocchio"),
        ("manipquat.viz", "matplotlib"),
        ("manipquat.sim.simulate", "mujoco"),
    }


# ---------------------------------------------------------------------------
# Where the heavy dependencies live
# ---------------------------------------------------------------------------


def test_heavy_dependencies_stay_in_their_layer():
    """Only robot/ imports pinocchio, only kernels/ imports numba, only sim/mujoco*.py imports
    mujoco, and meshcat and matplotlib are imported only inside functions of viz/ and cli/
    (apart from KNOWN_EXCEPTIONS).
    """
    bad = [line for m, p, line in heavy_violations(SRC) if (m, p) not in KNOWN_EXCEPTIONS]
    assert bad == []


def test_the_heavy_imports_are_found():
    """Control: the scan sees the imports that must exist (pinocchio in robot/, numba in
    kernels/), so an empty violation list above is not an empty scan.
    """
    found = {(layer_of(i.module), i.target) for i in third_party_imports(SRC)}
    assert ("robot", "pinocchio") in found
    assert ("kernels", "numba") in found


@pytest.mark.parametrize(
    "key",
    [
        pytest.param(k, marks=pytest.mark.xfail(reason=r, strict=True))
        for k, r in KNOWN_EXCEPTIONS.items()
    ],
    ids=[f"{m}-{p}" for m, p in KNOWN_EXCEPTIONS],
)
def test_known_exception_is_gone(key):
    """Each known exception still exists (xfail); once fixed this passes, fails as strict, and
    its KNOWN_EXCEPTIONS entry is to be deleted.
    """
    assert key not in {(m, p) for m, p, _ in heavy_violations(SRC)}


# ---------------------------------------------------------------------------
# The front door
# ---------------------------------------------------------------------------

#: the names ``manipquat`` exported before the subpackages, and where each lives now
OLD_FRONT_DOOR: dict[str, tuple[str, str | None]] = {
    "ActuatorModel": ("manipquat.sim", "ActuatorModel"),
    "ConstantOrientation": ("manipquat.programs", "ConstantOrientation"),
    "ControllerState": ("manipquat.control", "ControllerState"),
    "Disturbance": ("manipquat.sim", "Disturbance"),
    "EndLinkState": ("manipquat.robot", "EndLinkState"),
    "ErrorResponse": ("manipquat.paper.response", "ErrorResponse"),
    "ManipQuatError": ("manipquat.exceptions", "ManipQuatError"),
    "ManipQuatWarning": ("manipquat.exceptions", "ManipQuatWarning"),
    "Manipulator": ("manipquat.robot", "Manipulator"),
    "OrientationController": ("manipquat.control", "OrientationController"),
    "PlaneEulerTurn": ("manipquat.programs", "PlaneEulerTurn"),
    "ProgramMotion": ("manipquat.programs", "ProgramMotion"),
    "ProgramState": ("manipquat.programs", "ProgramState"),
    "RigidBody": ("manipquat.sim", "RigidBody"),
    "RotationChain": ("manipquat.programs", "RotationChain"),
    "SensorModel": ("manipquat.sim", "SensorModel"),
    "SimResult": ("manipquat.sim", "SimResult"),
    "__version__": ("manipquat._version", "__version__"),
    "error_response": ("manipquat.paper.response", "error_response"),
    "gains_from_frequency": ("manipquat.paper.response", "gains_from_frequency"),
    "gains_from_settling_time": ("manipquat.paper.response", "gains_from_settling_time"),
    "laws": ("manipquat.paper.laws", None),
    "precessing_spin": ("manipquat.programs", "precessing_spin"),
    "quaternion": ("manipquat.quaternion", None),
    "settling_time": ("manipquat.paper.response", "settling_time"),
    "simulate": ("manipquat.sim", "simulate"),
}

#: the modules of the flat layout; each still imports, with a DeprecationWarning
OLD_MODULES = (
    "alternatives",
    "batch",
    "compare",
    "controller",
    "demos",
    "fastsim",
    "laws",
    "manipulator",
    "plots",
    "program",
    "response",
    "sensors",
    "study",
    "tracking",
    "wrist",
)

_FRESH = textwrap.dedent(
    """
    import json, sys, warnings
    import manipquat as mq
    heavy = sorted(m for m in ("pinocchio", "numba", "meshcat", "matplotlib", "mujoco")
                   if m in sys.modules)
    wrist = mq.wrist.orientation([0.0, 0.0, 0.0]).tolist()
    from manipquat import _compat
    old = {}
    for name in sys.argv[1:]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            import importlib
            mod = importlib.import_module("manipquat." + name)
        home = _compat.MOVED.get(name)
        old[name] = {
            "home": home,
            "same": home is not None and mod is sys.modules[home],
            "warned": [str(w.message) for w in caught if w.category is DeprecationWarning],
        }
    print(json.dumps({"heavy": heavy, "wrist": wrist, "old": old}))
    """
)


@pytest.fixture(scope="module")
def fresh() -> dict:
    """What a fresh interpreter sees after ``import manipquat as mq`` (one subprocess)."""
    out = subprocess.run(
        [sys.executable, "-c", _FRESH, *OLD_MODULES],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_manipquat_is_light(fresh):
    """``import manipquat`` loads neither pinocchio, numba, meshcat, matplotlib nor mujoco."""
    assert fresh["heavy"] == []


def test_wrist_is_an_attribute_of_the_front_door(fresh):
    """``import manipquat as mq; mq.wrist.orientation(...)`` works in a fresh interpreter."""
    assert fresh["wrist"] == [1.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("name", OLD_MODULES)
def test_old_module_paths_import_with_a_warning(fresh, name):
    """``import manipquat.<old>`` gives the module at its new home and a DeprecationWarning
    that names the new home.
    """
    got = fresh["old"][name]
    assert got["home"] is not None, f"manipquat.{name} is not aliased in _compat.MOVED"
    assert got["same"]
    assert len(got["warned"]) == 1 and got["home"] in got["warned"][0]


def test_front_door_is_small_and_resolves():
    """``__all__`` has at most 15 names, sorted, without duplicates, and each resolves."""
    names = manipquat.__all__
    assert len(names) <= 15
    assert len(set(names)) == len(names)
    assert list(names) == sorted(names)
    for name in names:
        assert getattr(manipquat, name) is not None


@pytest.mark.parametrize("name", sorted(OLD_FRONT_DOOR))
def test_old_front_door_names_resolve_to_their_new_home(name):
    """Every name of the old front door still resolves from ``manipquat`` and is the very
    object at its new home (one class, not a copy).
    """
    import importlib

    module, attr = OLD_FRONT_DOOR[name]
    home = importlib.import_module(module)
    expected = home if attr is None else getattr(home, attr)
    assert getattr(manipquat, name) is expected
    assert name in dir(manipquat)
    namespace: dict[str, object] = {}
    exec(f"from manipquat import {name} as got", namespace)
    assert namespace["got"] is expected


def test_unknown_front_door_name_raises_attribute_error():
    """Control: a name that never existed raises AttributeError (the lazy lookup is not a
    catch-all).
    """
    with pytest.raises(AttributeError, match="no_such_name"):
        _ = manipquat.no_such_name


# ---------------------------------------------------------------------------
# Sizes and references
# ---------------------------------------------------------------------------


#: modules allowed over MAX_MODULE_LINES, with the reason (the test fails once one is short enough)
LONG_MODULES = {
    # the comparison tool behind `manipquat compare` (harness + report writer), not library code
    "manipquat/cli/compare.py": "split the report writer from the harness",
}


def test_no_module_is_too_long():
    """No module of the package exceeds MAX_MODULE_LINES lines (a guard against regrowth), except
    the ones listed in LONG_MODULES, each of which must still need its place on the list."""
    sizes = {
        p.relative_to(SRC).as_posix(): len(p.read_text(encoding="utf-8").splitlines())
        for p in module_files(SRC).values()
    }
    long = {p: n for p, n in sizes.items() if n > MAX_MODULE_LINES}
    assert set(long) == set(LONG_MODULES), long


#: a reference to the verified formula sheet kept outside the repository (built from pieces so
#: this file does not match itself)
_OUTSIDE = re.compile("EQUATIONS" + r"(\.md|\s*§)" + "|" + "shared" + "/paper")
_SCANNED = ("src", "docs", "README.md", "examples", "tests", "benchmarks")


def _repository_text_files() -> Iterator[Path]:
    for entry in _SCANNED:
        path = ROOT / entry
        files = [path] if path.is_file() else sorted(path.rglob("*"))
        for f in files:
            if (
                not f.is_file()
                or "__pycache__" in f.parts
                or any(".egg-info" in p for p in f.parts)
            ):
                continue
            yield f


def test_no_reference_outside_the_repository():
    """No file of the repository (src, docs, README.md, examples, tests, benchmarks) points to
    the formula sheet outside it: docs/equations.md stands on its own.
    """
    hits = []
    for f in _repository_text_files():
        try:
            text = f.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # images and other binary files
        for n, line in enumerate(text.splitlines(), 1):
            if _OUTSIDE.search(line):
                hits.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()}")
    assert hits == []


def test_the_reference_scan_sees_the_docs():
    """Control: the scan reads docs/equations.md and would match the forms it forbids."""
    assert ROOT / "docs" / "equations.md" in set(_repository_text_files())
    for text in ("see " + "EQUATIONS" + ".md", "EQUATIONS" + " §5", "/work/" + "shared" + "/paper"):
        assert _OUTSIDE.search(text)
    assert not _OUTSIDE.search("docs/equations.md §5")
