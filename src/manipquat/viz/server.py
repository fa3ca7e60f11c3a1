"""A live meshcat server that is local, quiet and never outlives its owner.

meshcat 0.3.2's own ``Visualizer()`` starts a server whose web port listens on
every interface, leaves the server's stdout/stderr pipes unread (the server
blocks once they fill up) and orphans the server when its parent is killed by
SIGTERM/SIGKILL (see ``platform.md``). :class:`MeshcatServer` starts the same
server through :mod:`manipquat.viz._serve` instead, which

* binds both the ZMQ and the HTTP/websocket ports to 127.0.0.1;
* redirects its own output to ``os.devnull`` once it has printed its URLs;
* exits by itself when its parent process disappears;

and the parent side stops it on :meth:`MeshcatServer.stop`, at interpreter exit
(``atexit``), on Ctrl-C (``KeyboardInterrupt`` unwinds through ``with``) and on
SIGTERM (a handler stops the server, then lets the previous SIGTERM
disposition run).

Never call meshcat's ``vis.wait()`` or ``get_image()`` with no browser
connected: both stall the server for every client.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import logging
import os
import selectors
import signal
import subprocess
import sys
import threading
import time
import warnings
import weakref
from types import FrameType
from typing import Any

from ..exceptions import VisualizationError

__all__ = ["MeshcatServer", "display_available"]

logger = logging.getLogger(__name__)

HOST = "127.0.0.1"

_LIVE: weakref.WeakSet[MeshcatServer] = weakref.WeakSet()
_PREV_SIGTERM: Any = None
_SIGTERM_INSTALLED = False


def display_available() -> bool:
    """Whether a browser window can be opened: DISPLAY/WAYLAND_DISPLAY set, or macOS/Windows."""
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _stop_all() -> None:
    for srv in list(_LIVE):
        srv.stop()


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    _stop_all()
    prev = _PREV_SIGTERM
    if callable(prev):
        prev(signum, frame)
    elif prev == signal.SIG_IGN:
        return
    else:  # SIG_DFL (or unknown): die by SIGTERM as the process would have
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)


def _install_sigterm() -> None:
    global _PREV_SIGTERM, _SIGTERM_INSTALLED
    if _SIGTERM_INSTALLED or threading.current_thread() is not threading.main_thread():
        return
    _PREV_SIGTERM = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, _on_sigterm)
    _SIGTERM_INSTALLED = True


atexit.register(_stop_all)


class MeshcatServer:
    """A meshcat 0.3.2 server subprocess on 127.0.0.1, stopped with its owner.

    Use as a context manager::

        with MeshcatServer() as srv:
            vis = srv.visualizer()       # a meshcat.Visualizer connected to it
            print(srv.web_url)           # http://127.0.0.1:7000/static/
            ...

    Args:
        start_timeout: how long to wait for the server's URLs [s].

    Attributes:
        zmq_url: the server's ZMQ endpoint (``tcp://127.0.0.1:<port>``), after start.
        web_url: the viewer page (``http://127.0.0.1:<port>/static/``), after start.
        pid: the server's process id, after start.
    """

    def __init__(self, start_timeout: float = 30.0) -> None:
        self.start_timeout = float(start_timeout)
        self.zmq_url: str | None = None
        self.web_url: str | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._visualizers: list[Any] = []

    # -- life cycle -----------------------------------------------------------

    @property
    def pid(self) -> int | None:
        """Process id of the server (None before :meth:`start`)."""
        return None if self._proc is None else self._proc.pid

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self._proc is not None and self._proc.poll() is None

    @property
    def ports(self) -> tuple[int, int]:
        """(ZMQ port, web port) of the running server."""
        if self.zmq_url is None or self.web_url is None:
            raise VisualizationError("the meshcat server is not started")
        zmq_port = int(self.zmq_url.rsplit(":", 1)[1])
        web_port = int(self.web_url.split("//", 1)[1].split("/", 1)[0].rsplit(":", 1)[1])
        return zmq_port, web_port

    def start(self) -> MeshcatServer:
        """Start the server subprocess and wait for its URLs.

        Raises:
            VisualizationError: meshcat is not installed, or the server did not start
                within ``start_timeout`` seconds (its last output is in the message).
        """
        if self.running:
            return self
        _import_meshcat()
        cmd = [sys.executable, "-u", "-m", "manipquat.viz._serve", "--parent-pid", str(os.getpid())]
        self._proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # Ctrl-C in the terminal reaches us, not the server
            close_fds=True,
        )
        _LIVE.add(self)
        _install_sigterm()
        lines: list[str] = []
        deadline = time.monotonic() + self.start_timeout
        out = self._proc.stdout
        if out is None:  # pragma: no cover - Popen(stdout=PIPE) always gives a pipe
            raise VisualizationError("the meshcat server has no output pipe")
        sel = selectors.DefaultSelector()
        sel.register(out, selectors.EVENT_READ)
        buf = b""
        try:
            while self.zmq_url is None or self.web_url is None:
                left = deadline - time.monotonic()
                if left <= 0 or self._proc.poll() is not None:
                    break
                if not sel.select(timeout=min(left, 0.2)):
                    continue
                chunk = os.read(out.fileno(), 4096)
                if not chunk:
                    break
                buf += chunk
                while b"\n" in buf:
                    raw, buf = buf.split(b"\n", 1)
                    line = raw.decode("utf-8", "replace").strip()
                    lines.append(line)
                    if line.startswith("zmq_url="):
                        self.zmq_url = line[len("zmq_url=") :]
                    elif line.startswith("web_url="):
                        self.web_url = line[len("web_url=") :]
        finally:
            sel.close()
            out.close()  # the server writes nothing more (its output goes to devnull)
        if self.zmq_url is None or self.web_url is None:
            self.stop()
            tail = " | ".join(lines[-5:]) or "no output"
            raise VisualizationError(
                f"the meshcat server did not start within {self.start_timeout:g} s ({tail})"
            )
        logger.info("meshcat server pid %d at %s (%s)", self._proc.pid, self.web_url, self.zmq_url)
        return self

    def stop(self, timeout: float = 3.0) -> None:
        """Close the connected visualizers and stop the server (SIGTERM, then SIGKILL)."""
        for vis in self._visualizers:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        self._visualizers.clear()
        proc = self._proc
        if proc is None:
            return
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=timeout)
        else:
            proc.wait()
        _LIVE.discard(self)

    def __enter__(self) -> MeshcatServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.stop()

    # -- clients --------------------------------------------------------------

    def visualizer(self) -> Any:
        """A ``meshcat.Visualizer`` connected to this server (closed by :meth:`stop`)."""
        if not self.running:
            self.start()
        meshcat = _import_meshcat()
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
            vis = meshcat.Visualizer(zmq_url=self.zmq_url)
        self._visualizers.append(vis)
        return vis

    def open_browser(self) -> bool:
        """Open the viewer page in the default web browser; whether one was launched."""
        import webbrowser

        if self.web_url is None:
            return False
        try:
            return bool(webbrowser.open(self.web_url, new=2))
        except webbrowser.Error:
            return False


def _import_meshcat() -> Any:
    try:
        with warnings.catch_warnings():  # meshcat 0.3.2 imports the deprecated zmq.eventloop.ioloop
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
            import meshcat.animation
            import meshcat.geometry
            import meshcat.transformations
    except ImportError as exc:
        raise VisualizationError(
            f"the 3-D viewer needs meshcat (and IPython, which meshcat 0.3.2 imports): "
            f"pip install meshcat ipython ({exc})"
        ) from None
    return meshcat
