"""One source for every kernel: numba compiles it where numba is present; Python runs it as is.

A kernel is a plain scalar function decorated with :func:`kernel`. With numba installed the
decorator returns ``numba.njit(...)`` of it (the compiled backend); without numba it returns the
function itself. :func:`interpreted` gives the plain-Python version of a kernel even when numba
is installed: the same code object, with every kernel it calls replaced by its interpreted
version too. :func:`select` turns a backend name into one of the two, once, at construction.

Interpreted kernels run on Python floats and numpy scalars. Where numba's ``error_model="numpy"``
gives inf or nan (1/0, sqrt of a negative number), Python raises ``ZeroDivisionError`` or
``ValueError``: :func:`guarded` maps those to the kernel's own status code for a non-finite
result, so both backends report the same outcome.
"""

from __future__ import annotations

import functools
import hashlib
import os
import types
from collections.abc import Callable
from typing import Any

import numpy as np

from ..exceptions import ConfigError

#: ``MANIPQUAT_DISABLE_NUMBA=1`` runs every kernel as plain Python and does not import numba
DISABLED: bool = os.environ.get("MANIPQUAT_DISABLE_NUMBA", "") == "1"

numba: Any = None
if not DISABLED:
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a runtime dependency
        numba = None

__all__ = [
    "BACKENDS",
    "HAVE_NUMBA",
    "backend_name",
    "entry_point",
    "guarded",
    "interpreted",
    "kernel",
    "select",
]

#: numba is importable and not switched off by ``MANIPQUAT_DISABLE_NUMBA=1``
HAVE_NUMBA: bool = numba is not None

#: the accepted ``backend=`` values of every class that runs kernels
BACKENDS = ("auto", "numba", "python")

_OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}

#: the folder of the kernel modules: a compiled kernel depends on these files only
KERNELS_DIR = os.path.dirname(os.path.abspath(__file__))


def sources_stamp(folder: str = KERNELS_DIR) -> str:
    """The sha256 of every ``*.py`` file of ``folder`` (names and contents, sorted by name).

    numba's disk cache keys a compiled function on its own source file, but a kernel inlines
    kernels of other modules: a cached one would survive a change of those. The kernels'
    cache entries carry this stamp instead (:func:`_stamp_kernel_caches`), so a change of any
    kernel module recompiles them all.
    """
    h = hashlib.sha256()
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py"):
            h.update(name.encode())
            with open(os.path.join(folder, name), "rb") as f:
                h.update(hashlib.sha256(f.read()).digest())
    return h.hexdigest()


@functools.lru_cache(maxsize=8)
def _stamp_at(folder: str, stats: tuple[tuple[str, int, int], ...]) -> str:
    return sources_stamp(folder)


def _current_stamp() -> str:
    """:func:`sources_stamp` of the kernels, hashed again only when a file's stat changes."""
    stats = tuple(
        (e.name, e.stat().st_mtime_ns, e.stat().st_size)
        for e in sorted(os.scandir(KERNELS_DIR), key=lambda e: e.name)
        if e.name.endswith(".py")
    )
    return _stamp_at(KERNELS_DIR, stats)


def _stamp_kernel_caches() -> bool:
    """Put the kernels' cache locators first in numba's list: the stamp is the kernels' one.

    The same folders as numba's own locators (``NUMBA_CACHE_DIR``, the package's
    ``__pycache__``, the user-wide cache), for the functions of :data:`KERNELS_DIR` only.
    Returns False (numba's own caching, keyed per file) where numba's caching module does not
    have the layout this relies on.
    """
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - numba without its caching module
        return False
    def find(name: str) -> Any:  # numba >= 0.61 names them publicly, earlier ones with a "_"
        return getattr(caching, name, None) or getattr(caching, "_" + name, None)

    impl = find("CacheImpl")
    names = ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")
    bases = [find(n) for n in names]
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list) or any(b is None for b in bases):
        return False  # pragma: no cover - another numba layout

    class _Stamped:
        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if os.path.dirname(os.path.abspath(py_file)) != KERNELS_DIR:
                return None
            return super().from_function(py_func, py_file)  # type: ignore[misc]

        def get_source_stamp(self) -> str:
            return _current_stamp()

    ours = [type(f"Kernels{b.__name__}", (_Stamped, b), {}) for b in bases]
    if not any(getattr(c, "_manipquat", False) for c in classes):
        for c in ours:
            c._manipquat = True  # type: ignore[attr-defined]
        classes[0:0] = ours
    return True


#: the kernels' disk cache is keyed on all kernel modules (False: numba's per-file keys)
STAMPED_CACHE: bool = HAVE_NUMBA and _stamp_kernel_caches()


def kernel(fn: Any = None, *, inline: bool = False, parallel: bool = False) -> Any:
    """Decorator: ``numba.njit`` of ``fn`` with numba, ``fn`` itself without.

    Args:
        fn: the scalar function (plain Python that numba's nopython mode accepts).
        inline: inline it into the compiled kernels that call it (``inline="always"``).
        parallel: compile with ``parallel=True`` (``numba.prange`` loops).
    """

    def wrap(f: Callable[..., Any]) -> Any:
        if not HAVE_NUMBA:
            return f
        opts = dict(_OPTIONS)
        if inline:
            opts["inline"] = "always"
        if parallel:
            opts["parallel"] = True
        return numba.njit(**opts)(f)

    return wrap if fn is None else wrap(fn)


def _is_kernel(obj: Any) -> bool:
    return HAVE_NUMBA and isinstance(obj, numba.core.registry.CPUDispatcher)


_INTERPRETED: dict[Any, Any] = {}


def interpreted(fn: Any) -> Any:
    """The plain-Python version of the kernel ``fn`` (and of every kernel it calls).

    Without numba every kernel already is plain Python and ``fn`` is returned as is.
    """
    if not _is_kernel(fn):
        return fn
    py = fn.py_func
    done = _INTERPRETED.get(py)
    if done is not None:
        return done
    glob = dict(py.__globals__)
    new = types.FunctionType(py.__code__, glob, py.__name__, py.__defaults__, py.__closure__)
    new.__doc__, new.__qualname__ = py.__doc__, py.__qualname__
    _INTERPRETED[py] = new
    for name, value in list(glob.items()):
        if _is_kernel(value):
            glob[name] = interpreted(value)
    return new


def backend_name(backend: str) -> str:
    """``"numba"`` or ``"python"`` for a ``backend=`` argument.

    Raises:
        ConfigError: an unknown name, or ``"numba"`` where numba is not installed.
    """
    if backend not in BACKENDS:
        choices = ", ".join(map(repr, BACKENDS))
        raise ConfigError(f"backend: expected one of {choices}, got {backend!r}")
    if backend == "auto":
        return "numba" if HAVE_NUMBA else "python"
    if backend == "numba" and not HAVE_NUMBA:
        raise ConfigError(
            "backend='numba' needs numba (a dependency of manipquat: pip install numba), "
            "and MANIPQUAT_DISABLE_NUMBA must not be set"
        )
    return backend


def select(fn: Any, backend: str) -> Any:
    """``fn`` compiled (``backend="numba"``) or interpreted (``"python"``); see backend_name."""
    return fn if backend_name(backend) == "numba" else interpreted(fn)


def guarded(fn: Callable[..., Any], code: int) -> Callable[..., Any]:
    """``fn`` returning ``code`` where Python raises on what numba computes as inf or nan.

    For interpreted kernels whose result is a status code (compiled ones are returned as they
    are): ``ZeroDivisionError``, ``OverflowError`` and ``ValueError`` (a math domain error)
    become ``code``, and numpy's floating-point warnings are silenced, as in compiled code.
    """
    if _is_kernel(fn):
        return fn

    @functools.wraps(fn)
    def run(*args: Any) -> Any:
        try:
            with np.errstate(all="ignore"):
                return fn(*args)
        except (ArithmeticError, ValueError):
            return code

    return run


_ENTRY_POINTS: dict[Any, Any] = {}


def entry_point(fn: Any, *samples: Any) -> Any:
    """The compiled function of kernel ``fn`` for the argument types of ``samples``.

    Calling it skips the dispatcher's type resolution (about 1 µs less per documented loop
    step, three calls). It does NOT check its arguments: callers pass exactly these types
    (float64, C-contiguous 1-d where the samples are). An interpreted ``fn`` is returned as is.
    """
    if not _is_kernel(fn):
        return fn
    sig = tuple(numba.typeof(a) for a in samples)
    key = (fn, sig)
    ep = _ENTRY_POINTS.get(key)
    if ep is None:
        ep = _ENTRY_POINTS[key] = fn.compile(sig)
    return ep
