"""One Manipulator in several threads: each thread works on a copy of the per-step state.

A :class:`~manipquat.robot.Manipulator` keeps per-step state: Pinocchio's ``Data`` written by
each pass (and the numpy views the kernels read it through), the sign reference of λ, the
cached :class:`~.state.EndLinkState` of the last (q, q̇), the records ``last_damped`` /
``last_singularity``, the start posture of the episode, the joint-limit reports and the
rigid-body dynamics of ``torques`` (its own ``Data`` and ``last_torque_limited``, built on the
thread's first use). The thread
that builds a manipulator (its *owner*) uses the manipulator's own; any other thread that calls
:meth:`~manipquat.robot.Manipulator.end_link` or
:meth:`~manipquat.robot.Manipulator.joint_accelerations` gets its own copy of that state, made
on its first call (a new ``model.createData()``; the model, the frame and the settings are
shared), so two threads each running their own controller on one manipulator compute what
each would compute alone, bit for bit. Settings changed later (damping, posture, gains)
reach every thread's copy. The owner pays one thread-identity test per call.
"""

from __future__ import annotations

import copy
import threading
import weakref
from typing import Any

import numpy as np

__all__ = ["Threads", "here", "refuse_fused", "write_attr", "write_setting"]

#: the calling thread's identity (the hot path's one test)
ident = threading.get_ident


class Threads:
    """The copies of one manipulator's per-step state, one per thread other than its owner."""

    def __init__(self) -> None:
        self.local = threading.local()
        self.copies: weakref.WeakSet[Any] = weakref.WeakSet()
        self.lock = threading.Lock()


def here(m: Any) -> Any:
    """The manipulator the calling thread works on: ``m`` on its owner thread, else its copy."""
    if ident() == m._owner:
        return m
    th: Threads = m._threads
    c = getattr(th.local, "copy", None)
    if c is None:
        c = _thread_copy(m)
        th.local.copy = c
        with th.lock:
            th.copies.add(c)
    return c


def write_setting(m: Any, index: Any, value: Any) -> None:
    """``M[index] = value`` in ``m``'s settings and in every thread's copy of them."""
    m._M[index] = value
    th: Threads | None = m.__dict__.get("_threads")
    if th is None:
        return
    with th.lock:
        copies = list(th.copies)
    for c in copies:
        c._M[index] = value


def write_attr(m: Any, name: str, value: Any) -> None:
    """``m.<name> = value`` on ``m`` and on every thread's copy (a setting kept as an attribute)."""
    setattr(m, name, value)
    th: Threads | None = m.__dict__.get("_threads")
    if th is None:
        return
    with th.lock:
        copies = list(th.copies)
    for c in copies:
        setattr(c, name, value)


def refuse_fused(m: Any) -> None:
    """Raise for a fused loop run on a thread other than the manipulator's owner.

    Raises:
        ConfigError: always (the fused loops read the manipulator's own ``_W`` and ``_M``).
    """
    from ..exceptions import ConfigError

    raise ConfigError(
        f"{m.name}: the fused loops (FastLoop, simulate(engine='fast')) run on the thread that "
        "built the Manipulator; give each thread its own (copy.deepcopy(manipulator))"
    )


def _thread_copy(m: Any) -> Any:
    """A working copy of ``m`` for the calling thread: shared model and settings, own state."""
    c = object.__new__(type(m))
    d = {k: val for k, val in m.__dict__.items() if k not in _NOT_COPIED}
    c.__dict__.update(d)
    c.data = m.model.createData()
    c._views = None
    c._key_q = c._key_dq = None
    c._state = c._last_state = None
    c._damped = False
    c._warn_armed = True
    c._W = m._W.copy()
    c._W[:4] = (1.0, 0.0, 0.0, 0.0)
    c._M = m._M.copy()
    coords = copy.copy(m._coords)
    coords._buf = np.zeros(coords.nq)
    c._coords = coords
    c._owner = ident()
    c._threads = None  # a copy never hands on: only its thread reaches it
    c._new_episode(None)
    return c


# per-thread or per-owner entries a thread's copy does not take over
_NOT_COPIED = frozenset({"_threads", "_dynamics"})
