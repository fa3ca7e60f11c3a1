"""numba's disk cache of the kernels: a change of ANY kernel module recompiles every kernel.

numba keys a cached function on its own source file only; a kernel that calls (or inlines) a
kernel of another module then survives a change of that module and returns the old numbers.
``kernels._jit`` stamps the kernels' cache entries with all kernel modules instead. Shown on
two small modules in a temporary folder standing for ``kernels/`` (a subprocess each run, as
two sessions of a user).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from manipquat.kernels import _jit

pytestmark = pytest.mark.skipif(not _jit.HAVE_NUMBA, reason="needs numba")

RUN = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, sys.argv[1])
    from manipquat.kernels import _jit
    if sys.argv[2] == "stamped":
        _jit.KERNELS_DIR = sys.argv[1]   # the folder stands for kernels/
    import caller
    print(caller.f(1.0))
    """
)


def _session(folder, mode):
    r = subprocess.run([sys.executable, "-c", RUN, str(folder), mode], capture_output=True,
                       text=True, timeout=120, cwd=folder)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    return float(r.stdout.split()[-1])


def test_a_changed_callee_module_recompiles_its_callers(tmp_path):
    """A changed callee module gives the next session the new caller, not the cached one.

    f (caller.py) calls g (callee.py), both cached. With numba's own keys (``mode = "numba"``)
    numba 0.68 returns the stale 3.0 after g changed.
    """
    mode = "stamped"
    (tmp_path / "caller.py").write_text(
        "import numba\nfrom callee import g\n\n@numba.njit(cache=True)\n"
        "def f(x):\n    return g(x) + 1.0\n"
    )
    callee = tmp_path / "callee.py"
    callee.write_text("import numba\n\n@numba.njit(cache=True)\ndef g(x):\n    return x * 2.0\n")
    assert _session(tmp_path, mode) == 3.0
    callee.write_text("import numba\n\n@numba.njit(cache=True)\ndef g(x):\n    return x * 5.0\n")
    assert (tmp_path / "__pycache__").is_dir()  # the first session cached both
    assert _session(tmp_path, mode) == 6.0


def test_the_kernels_carry_the_stamp_of_all_kernel_modules(tmp_path):
    """The installed locator stamps a real kernel with sources_stamp() of kernels/, and the stamp
    moves when any one file of a folder changes."""
    from numba.core import caching

    from manipquat.kernels import pose_loop

    assert _jit.STAMPED_CACHE
    impl_cls = getattr(caching, "CompileResultCacheImpl", None) or caching._CompileResultCacheImpl
    locator = impl_cls(pose_loop.pose_control_step.py_func)._locator
    assert locator.get_source_stamp() == _jit.sources_stamp()
    for name in ("a.py", "b.py"):
        (tmp_path / name).write_text("x = 1\n")
    before = _jit.sources_stamp(str(tmp_path))
    (tmp_path / "b.py").write_text("x = 2\n")
    assert _jit.sources_stamp(str(tmp_path)) != before
