"""Child process entry point: meshcat 0.3.2's ZMQ/websocket server, bound to 127.0.0.1.

Run as ``python -m manipquat.viz._serve --parent-pid PID``. Differences from
``meshcat.servers.zmqserver``:

* the HTTP/websocket port listens on 127.0.0.1 only (meshcat binds every
  interface);
* after the two start-up lines (``zmq_url=...``, ``web_url=...``) stdout and
  stderr are redirected to ``os.devnull``, so a parent that stops reading the
  pipes can never block the server on a full pipe;
* it exits on SIGTERM/SIGINT, and when its parent process is gone (the parent
  PID changes: killed by SIGKILL, crashed), so no server outlives its user.
"""

from __future__ import annotations

import argparse
import functools
import os
import signal
import sys
from typing import Any

HOST = "127.0.0.1"


def main(argv: list[str] | None = None) -> int:
    """Start the server and run its event loop until told to stop."""
    ap = argparse.ArgumentParser(prog="manipquat.viz._serve")
    ap.add_argument("--parent-pid", type=int, default=os.getppid())
    args = ap.parse_args(argv)

    import tornado.ioloop
    from meshcat.servers import zmqserver

    make_app = zmqserver.ZMQWebSocketBridge.make_app

    def make_local_app(self: Any) -> Any:
        app = make_app(self)
        app.listen = functools.partial(app.listen, address=HOST)
        return app

    zmqserver.ZMQWebSocketBridge.make_app = make_local_app
    bridge = zmqserver.ZMQWebSocketBridge(host=HOST)
    sys.stdout.write(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}\n")
    sys.stdout.flush()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os.close(devnull)

    loop = tornado.ioloop.IOLoop.current()

    def stop(*_: Any) -> None:
        loop.add_callback(loop.stop)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)

    def watchdog() -> None:
        if os.getppid() != args.parent_pid:
            loop.stop()

    tornado.ioloop.PeriodicCallback(watchdog, 250).start()
    loop.start()
    return 0


if __name__ == "__main__":
    sys.exit(main())
