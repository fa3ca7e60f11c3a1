"""3-D views of a run: live meshcat viewer and standalone HTML replay.

meshcat is imported on first use, not when this package is imported.

* :func:`export_html`: one ``.html`` file that replays a :class:`~manipquat.SimResult`
  in any browser, no server needed (meshcat's static export, playback starts
  when the page has loaded).
* :func:`live_viewer` / :class:`MeshcatServer`: a live viewer on
  ``http://127.0.0.1:<port>/static/``, stopped on exit, Ctrl-C and SIGTERM.
* :class:`Scene`: the robot, the program frame λ°(t), the actual end-link frame
  and a fading trail of the end-link X3 axis on any meshcat visualizer;
  :meth:`Scene.play` replays a run at real time.

Example::

    from manipquat import demos, viz
    run, summary, plant = demos.run_demo("wrist", duration=5.0)
    viz.export_html(run, plant, "wrist.html")
    with viz.MeshcatServer() as srv:
        scene = viz.Scene(srv.visualizer(), plant)
        srv.open_browser()
        scene.play(run)
        input("Enter to quit")
"""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path
from typing import Any

from .html import OfflineWindow, write_html
from .scene import Scene
from .server import MeshcatServer, display_available

__all__ = [
    "MeshcatServer",
    "OfflineWindow",
    "Scene",
    "display_available",
    "export_html",
    "legend_text",
    "live_viewer",
    "offline_scene",
]


def legend_text(run: Any) -> str:
    """A two-line caption of a replay (robot, law, gains; what the triads mean)."""
    m = run.meta
    if m.get("task") == "pose":  # a full-pose run (manipquat.sim.pose)
        return (
            f"manipquat: {m.get('robot', m.get('plant', '?'))}, {m.get('frame', '?')} pose law, "
            f"{float(run.t[-1] - run.t[0]):.1f} s\nsolid triad: the tool · translucent triad: "
            "the program pose · orange / grey lines: paths of the tool and program origins"
        )
    return (
        f"manipquat: {m.get('robot', m.get('plant', '?'))}, {m.get('frame', '?')} law, "
        f"k = {m.get('k', '?')}, l = {m.get('l', '?')}, {float(run.t[-1] - run.t[0]):.1f} s\n"
        "solid triad: end link λ(t) · translucent triad: program λ°(t) · "
        "orange: trail of the end-link z axis"
    )


def offline_scene(plant: Any = None, **kwargs: Any) -> tuple[Scene, OfflineWindow]:
    """A :class:`Scene` on a server-less meshcat visualizer (no process, no port)."""
    from .server import _import_meshcat

    meshcat = _import_meshcat()
    window = OfflineWindow()
    with contextlib.redirect_stdout(io.StringIO()):
        vis = meshcat.Visualizer(window=window)
    return Scene(vis, plant, **kwargs), window


def export_html(
    run: Any,
    plant: Any = None,
    path: str | os.PathLike[str] = "replay.html",
    *,
    fps: float = 30.0,
    autoplay: bool = True,
    legend: bool = True,
    **scene_kwargs: Any,
) -> Path:
    """Write a standalone HTML replay of ``run`` (no server needed to view it).

    Args:
        run: the :class:`~manipquat.SimResult` to replay.
        plant: the robot it ran on (a :class:`~manipquat.Manipulator`), or ``None``/a
            :class:`~manipquat.RigidBody` for a free rigid body.
        path: output file.
        fps: key frames per second of the replay [1/s] (it plays at real time).
        autoplay: start playback once the page has loaded.
        legend: draw a caption in the lower-left corner.
        **scene_kwargs: options of :class:`Scene`.

    Returns:
        The path written.

    Raises:
        VisualizationError: meshcat is missing or the geometry cannot be loaded.
        ConfigError: the file cannot be written.
    """
    scene, window = offline_scene(plant, **scene_kwargs)
    scene.show(run.q[0], run.lam[0], run.lam_prog[0])
    scene.play(run, fps, play=False)
    title = f"manipquat replay: {run.meta.get('robot', run.meta.get('plant', ''))}"
    return write_html(
        window, path, autoplay=autoplay, title=title, legend=legend_text(run) if legend else ""
    )


def live_viewer(
    plant: Any = None, *, open_browser: bool = False, **scene_kwargs: Any
) -> tuple[MeshcatServer, Scene]:
    """Start a local meshcat server and put the robot's scene on it.

    The caller owns the server: use it in a ``with`` block or call ``stop()``
    (it is also stopped at exit and on SIGTERM).
    """
    srv = MeshcatServer().start()
    try:
        scene = Scene(srv.visualizer(), plant, **scene_kwargs)
        if open_browser:
            srv.open_browser()
    except BaseException:
        srv.stop()
        raise
    return srv, scene
