"""The command line's contract: option types worded for the user, one-line errors and warnings.

Every sub-command reports a bad option, a bad file or any other
:class:`~manipquat.exceptions.ManipQuatError` as one line ``manipquat <command>: error: ...``
on stderr with exit status 2, and a warning as one line ``manipquat <command>: warning: ...``
(no file path, no source line).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, NoReturn, TextIO

from ..exceptions import ManipQuatError

__all__ = [
    "Parser",
    "count",
    "guarded",
    "number",
    "numbers",
    "phase",
    "positive",
    "seeds",
]


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (try '{self.prog} --help')\n")


def _float(s: str) -> float:
    try:
        x = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {s!r}")
    return x


def number(lo: float | None = None, *, strict: bool = True) -> Callable[[str], float]:
    """An option type: a finite number, above ``lo`` (``strict``) or at least ``lo``."""

    def conv(s: str) -> float:
        x = _float(s)
        if lo is not None and (x <= lo if strict else x < lo):
            raise argparse.ArgumentTypeError(
                f"expected a number {'>' if strict else '>='} {lo:g}, got {s!r}"
            )
        return x

    return conv


def positive(_name: str = "") -> Callable[[str], float]:
    """An option type: a finite number > 0 (``_name`` is kept for older callers)."""
    return number(0.0)


def numbers(lo: float | None = None, *, strict: bool = True) -> Callable[[str], tuple[float, ...]]:
    """An option type: comma-separated finite numbers, each above ``lo`` (or at least)."""
    one = number(lo, strict=strict)

    def conv(s: str) -> tuple[float, ...]:
        parts = [x.strip() for x in s.split(",") if x.strip()]
        if not parts:
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {s!r}")
        out = []
        for x in parts:
            try:
                out.append(one(x))
            except argparse.ArgumentTypeError as exc:
                raise argparse.ArgumentTypeError(f"{exc} in {s!r}") from None
        return tuple(out)

    return conv


def count(lo: int = 1) -> Callable[[str], int]:
    """An option type: a whole number >= ``lo``."""

    def conv(s: str) -> int:
        try:
            n = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {s!r}") from None
        if n < lo:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {lo}, got {s!r}")
        return n

    return conv


def seeds(s: str) -> tuple[int, ...]:
    """An option type: seeds as ``0:8`` (0 to 7) or ``1,2,3`` or both, each >= 0."""
    out: list[int] = []
    try:
        for part in (x.strip() for x in s.split(",")):
            if ":" in part:
                a, b = part.split(":")
                lo, hi = int(a), int(b)
                if hi - lo > 1_000_000:
                    raise argparse.ArgumentTypeError(f"{part!r} is more than a million seeds")
                out.extend(range(lo, hi))
            elif part:
                out.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected seeds as 0:8 or 1,2,3 (whole numbers), got {s!r}"
        ) from None
    if not out or min(out) < 0:
        raise argparse.ArgumentTypeError(f"expected at least one seed, each >= 0, got {s!r}")
    return tuple(out)


def _one_line(exc: object) -> str:
    return " ".join(str(exc).split())


def guarded(prog: str, run: Callable[[], Any]) -> int:
    """Run a sub-command under the error contract; returns its exit status.

    Our errors are one line ``<prog>: error: ...`` with status 2, warnings one line
    ``<prog>: warning: ...``, Ctrl-C prints ``<prog>: interrupted`` with status 130, and a
    reader that closes the pipe (``| head``) ends the command quietly with status 141.
    """

    def show(message: Any, category: Any, *_: Any, **__: Any) -> None:
        print(f"{prog}: warning: {_one_line(message)}", file=sys.stderr)

    with warnings.catch_warnings(), _log_as_warnings(prog):
        warnings.showwarning = show
        try:
            return int(run())
        except SystemExit as exc:
            return int(exc.code) if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        except ManipQuatError as exc:
            print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"{prog}: interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError:  # the reader left (`manipquat ... | head`): stop quietly
            _silence_stdout()
            return 141  # 128 + SIGPIPE, what a shell reports for a command cut off by a pipe


class _OneLineLog(logging.Handler):
    """The library's log warnings as the command's one-line warnings (the first few shown)."""

    def __init__(self, prog: str, shown: int) -> None:
        super().__init__(logging.WARNING)
        self.prog, self.shown, self.count = prog, shown, 0

    def emit(self, record: logging.LogRecord) -> None:
        self.count += 1
        if self.count <= self.shown:
            print(f"{self.prog}: warning: {_one_line(record.getMessage())}", file=sys.stderr)


#: how many of the library's log warnings a command shows (then one summary line)
LOG_WARNINGS_SHOWN = 3


@contextmanager
def _log_as_warnings(prog: str) -> Iterator[None]:
    """The ``manipquat`` logger's warnings as one-line warnings of ``prog`` in the block.

    A controller recovery and the like read ``<prog>: warning: ...``; a long series shows
    its first :data:`LOG_WARNINGS_SHOWN` and ends with one summary line.
    """
    logger = logging.getLogger("manipquat")
    handler = _OneLineLog(prog, LOG_WARNINGS_SHOWN)
    propagate = logger.propagate
    logger.addHandler(handler)
    logger.propagate = False  # no bare lines from Python's last-resort handler
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate
        if handler.count > handler.shown:
            more = handler.count - handler.shown
            print(
                f"{prog}: warning: ... and {more} more like these ({handler.count} in all)",
                file=sys.stderr,
            )


def _silence_stdout() -> None:
    """Point stdout at the null device, so the flush at exit cannot raise again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout is not a real file (a test's capture)
        pass


@contextmanager
def phase(label: str, stream: TextIO | None = None, delay: float = 1.0) -> Iterator[None]:
    """Say ``label...`` on stderr once the block has run ``delay`` [s], and its time at the end.

    A block that finishes sooner prints nothing.
    """
    import threading

    out = sys.stderr if stream is None else stream
    t0 = time.monotonic()
    shown = threading.Event()
    lock = threading.Lock()

    def announce() -> None:
        with lock:
            if not done:
                out.write(f"{label}...\n")
                out.flush()
                shown.set()

    done = False
    timer = threading.Timer(delay, announce)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        with lock:
            done = True
        timer.cancel()
        if shown.is_set():
            out.write(f"{label}: done in {time.monotonic() - t0:.1f} s\n")
            out.flush()
