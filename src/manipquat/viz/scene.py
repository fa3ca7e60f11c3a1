"""The meshcat scene of a run: robot, program and actual frames, fading axis trail.

What is drawn (all under the meshcat path ``/meshcat/manipquat`` except the robot):

* the robot, through Pinocchio's ``MeshcatVisualizer`` (visual geometry of the
  FULL model, so locked joints are drawn at their reference values), or a box
  for a free rigid body;
* ``actual``: an opaque triad (x red, y green, z blue) at the end-link frame X,
  oriented by the true λ⁺(t);
* ``program``: a larger translucent triad at the same origin, oriented by the
  program λ°(t) (with the controller's sign, which does not change the drawn
  rotation) — the two triads merge as the error μ → 1;
* ``trail``: spheres at the tip of the end link's X3 (z) axis at the last
  ``trail_count`` frame times, fading and shrinking with age;
* ``path/actual`` and ``path/program``: thin lines through the whole tip path of
  the actual and of the program X3 axis.

For a full-pose run (a :class:`~manipquat.sim.pose.PoseSimResult`, which records the program
origin ``pos_prog``) the program triad sits at the program origin, and the trail and the
paths follow the tool origin and the program origin (the position trail).

A replay is a meshcat ``Animation`` whose key frame i is the run's sample at
t0 + i/fps, so it plays at real time in the browser. Poses of the robot come
from ``MeshcatVisualizer.display`` on the full configuration
(``Manipulator.full_configuration``), the end-link placement from its
``data.oMi[parentJoint] * frame.placement`` (the visualizer's own data; this
package imports Pinocchio only in :mod:`manipquat.robot`).

meshcat 0.3.2's packer rejects numpy scalars and float32/int64 arrays in
transforms and properties: everything sent here is float64 or plain lists.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from .. import quaternion as quat
from .._validate import FloatArray
from ..exceptions import VisualizationError
from .server import _import_meshcat

__all__ = ["Scene"]

logger = logging.getLogger(__name__)

ROOT = "manipquat"
_AXIS_COLORS = (0xE0301E, 0x2CA02C, 0x1F5FD0)  # x, y, z
_TRAIL_COLOR = 0xFFA000
_PROGRAM_PATH_COLOR = 0x808080
_ACTUAL_PATH_COLOR = 0xFF8C00


def _is_manipulator(plant: Any) -> bool:
    return hasattr(plant, "full_model") and hasattr(plant, "full_configuration")


def _translation(p: Any) -> FloatArray:
    t = np.eye(4)
    t[:3, 3] = np.asarray(p, dtype=np.float64)
    return t


def _pose(rot: FloatArray, p: FloatArray) -> FloatArray:
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = p
    return t


class Scene:
    """A robot (or rigid body) with program/actual triads and an axis trail on a meshcat viewer.

    Args:
        vis: a ``meshcat.Visualizer`` (live, from :meth:`MeshcatServer.visualizer`,
            or offline, for :func:`manipquat.viz.export_html`).
        plant: a :class:`~manipquat.robot.Manipulator` (drawn with its
            visual geometry) or a :class:`~manipquat.sim.RigidBody`/``None``
            (drawn as a box at the origin).
        axis_length: length of the actual triad's axes [m]; default 0.2 m for a
            manipulator, 0.5 m for a rigid body. The program triad is 1.3 times longer.
        trail_count: number of trail spheres (0 for none).
        trail_step: frames between two trail spheres (at ``fps`` frames per second).
        camera: camera position [m] in the base frame (default: chosen from the robot).

    Raises:
        VisualizationError: meshcat is missing or the robot geometry cannot be loaded.
    """

    def __init__(
        self,
        vis: Any,
        plant: Any = None,
        *,
        axis_length: float | None = None,
        trail_count: int = 20,
        trail_step: int = 2,
        camera: Any = None,
    ) -> None:
        self._mc = _import_meshcat()
        self.vis = vis
        self.plant = plant
        self.is_manipulator = _is_manipulator(plant)
        self.axis_length = float(
            axis_length if axis_length is not None else (0.2 if self.is_manipulator else 0.5)
        )
        if not (math.isfinite(self.axis_length) and self.axis_length > 0):
            raise VisualizationError(f"axis_length: expected a length > 0 [m], got {axis_length}")
        if int(trail_count) < 0 or int(trail_step) < 1:
            raise VisualizationError(
                f"trail_count >= 0 and trail_step >= 1 expected, got {trail_count}, {trail_step}"
            )
        self.trail_count = int(trail_count)
        self.trail_step = int(trail_step)
        self._pv: Any = None
        if self.is_manipulator:
            self._load_robot()
        else:
            self._load_body()
        self._load_triad("actual", self.axis_length, 0.006 if self.is_manipulator else 0.015, 1.0)
        self._load_triad(
            "program", 1.3 * self.axis_length, 0.012 if self.is_manipulator else 0.03, 0.35
        )
        self._load_trail()
        self._set_camera(camera)

    # -- building -------------------------------------------------------------

    def _load_robot(self) -> None:
        from ..robot.loading import frame_index

        try:
            from pinocchio.visualize import MeshcatVisualizer
        except ImportError as exc:  # pragma: no cover - pinocchio is a dependency
            raise VisualizationError(f"pinocchio.visualize is not available: {exc}") from None
        m = self.plant
        try:
            visual = m.visual_model
        except Exception as exc:
            raise VisualizationError(f"cannot load the geometry of {m.name}: {exc}") from None
        self._model = m.full_model
        self._pv = MeshcatVisualizer(self._model, None, visual)
        self._pv.initViewer(viewer=self.vis)
        self._pv.loadViewerModel(rootNodeName=f"{ROOT}_robot")
        self._fid = frame_index(self._model, m.frame)  # a link and its fixed joint may share a name
        frame = self._model.frames[self._fid]
        self._parent = int(frame.parentJoint)
        self._placement = frame.placement

    def _load_body(self) -> None:
        g = self._mc.geometry
        a = self.axis_length
        self.vis[f"{ROOT}/body"].set_object(
            g.Box([0.9 * a, 0.55 * a, 0.22 * a]),
            g.MeshLambertMaterial(color=0x9EA7B3, opacity=0.9),
        )

    def _load_triad(self, name: str, length: float, radius: float, opacity: float) -> None:
        g = self._mc.geometry
        tf = self._mc.transformations
        node = self.vis[f"{ROOT}/{name}"]
        # meshcat cylinders lie along y: turn them onto x, y, z and shift by half a length
        turns = (
            tf.rotation_matrix(-math.pi / 2, [0.0, 0.0, 1.0]),
            np.eye(4),
            tf.rotation_matrix(math.pi / 2, [1.0, 0.0, 0.0]),
        )
        for i, (axis, color) in enumerate(zip("xyz", _AXIS_COLORS, strict=True)):
            shift = np.zeros(3)
            shift[i] = 0.5 * length
            child = node[axis]
            child.set_object(
                g.Cylinder(length, radius),
                g.MeshLambertMaterial(color=color, opacity=opacity),
            )
            child.set_transform((_translation(shift) @ turns[i]).astype(np.float64))
        node["origin"].set_object(
            g.Sphere(1.6 * radius), g.MeshLambertMaterial(color=0x333333, opacity=opacity)
        )

    def _load_trail(self) -> None:
        g = self._mc.geometry
        r0 = 0.012 if self.is_manipulator else 0.025
        for j in range(self.trail_count):
            age = j / max(self.trail_count, 1)
            self.vis[f"{ROOT}/trail/{j}"].set_object(
                g.Sphere(r0 * (1.0 - 0.6 * age)),
                g.MeshLambertMaterial(color=_TRAIL_COLOR, opacity=0.9 * (1.0 - age) + 0.05),
            )

    def _set_camera(self, camera: Any) -> None:
        if camera is None:
            if self.is_manipulator:
                p = self.end_pose(self.plant.reference_q)[:3, 3]
                target = np.array([0.0, 0.0, 0.6 * float(p[2])])
                dist = max(1.2, 2.2 * float(np.linalg.norm(p)))
                cam = target + dist * np.array([0.75, -0.55, 0.35])
            else:
                target = np.zeros(3)
                cam = np.array([1.6, -1.2, 0.9])
        else:
            cam = np.asarray(camera, dtype=np.float64)
            target = np.zeros(3)
        rel = cam - target
        # the grid renders as a thin strip from oblique views in headless Chromium: hide it
        self.vis["/Grid"].set_property("visible", False)
        self.vis["/Cameras/default"].set_transform(_translation(target))
        # the camera child frame is y-up: (x, y, z) of the base is (x, z, -y) there
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(rel[0]), float(rel[2]), float(-rel[1])]
        )

    # -- poses ----------------------------------------------------------------

    def end_pose(self, q: Any) -> FloatArray:
        """4x4 pose of the end link X in the base (manipulator: from the displayed FK)."""
        if not self.is_manipulator:
            return _pose(quat.to_matrix(quat.normalize(np.asarray(q, dtype=float))), np.zeros(3))
        self._pv.display(self.plant.full_configuration(np.asarray(q, dtype=float)))
        omf = self._pv.data.oMi[self._parent] * self._placement
        return np.array(omf.homogeneous, dtype=np.float64)

    def _place(
        self,
        target: Any,
        q: FloatArray,
        lam: FloatArray,
        lam_prog: FloatArray,
        pos_prog: FloatArray | None = None,
    ) -> FloatArray:
        """Put robot, triads into ``target`` (a visualizer or an animation frame); X pose.

        The program triad sits at ``pos_prog`` (a pose run), else at the end link's origin.
        """
        if self.is_manipulator:
            saved = self._pv.viewer
            self._pv.viewer = target
            try:
                pose = self.end_pose(q)
            finally:
                self._pv.viewer = saved
            p = pose[:3, 3]
            rot = pose[:3, :3]
        else:
            p = np.zeros(3)
            rot = quat.to_matrix(quat.normalize(np.asarray(lam, dtype=float)))
            target[f"{ROOT}/body"].set_transform(_pose(rot, p))
        target[f"{ROOT}/actual"].set_transform(_pose(rot, p))
        rot_prog = quat.to_matrix(quat.normalize(np.asarray(lam_prog, dtype=float)))
        p_prog = p if pos_prog is None else pos_prog
        target[f"{ROOT}/program"].set_transform(_pose(rot_prog, p_prog))
        return _pose(rot, p)

    def show(self, q: Any, lam: Any = None, lam_prog: Any = None) -> None:
        """Display one state now (live viewer).

        Args:
            q: joint positions (manipulator) or λ⁺ (rigid body, wxyz).
            lam: actual λ⁺ (wxyz); only used for a rigid body (default ``q``).
            lam_prog: program λ° (wxyz); default: the actual orientation.
        """
        qa = np.asarray(q, dtype=float)
        if self.is_manipulator:
            rot = self.end_pose(qa)[:3, :3]
            lam_a = quat.from_matrix(rot)
        else:
            lam_a = qa if lam is None else np.asarray(lam, dtype=float)
        lp = lam_a if lam_prog is None else np.asarray(lam_prog, dtype=float)
        pose = self._place(self.vis, qa, lam_a, lp)
        tip = pose[:3, 3] + self.axis_length * pose[:3, 2]
        for j in range(self.trail_count):
            self.vis[f"{ROOT}/trail/{j}"].set_transform(_translation(tip))

    # -- replay ---------------------------------------------------------------

    def frame_indices(self, run: Any, fps: float) -> np.ndarray:
        """Sample index of each key frame: the sample nearest to t0 + i/fps."""
        t = np.asarray(run.t, dtype=float)
        n = math.floor((t[-1] - t[0]) * fps + 1e-9) + 1
        times = t[0] + np.arange(n) / fps
        idx = np.searchsorted(t, times)
        idx = np.clip(idx, 0, len(t) - 1)
        prev = np.clip(idx - 1, 0, len(t) - 1)
        use_prev = np.abs(t[prev] - times) <= np.abs(t[idx] - times)
        return np.where(use_prev, prev, idx)

    def animation(self, run: Any, fps: float = 30.0) -> Any:
        """A meshcat ``Animation`` replaying ``run`` at real time (key frame i at t0 + i/fps)."""
        if not (math.isfinite(fps) and fps > 0):
            raise VisualizationError(f"fps: expected frames per second > 0, got {fps}")
        anim = self._mc.animation.Animation(default_framerate=fps)
        idx = self.frame_indices(run, fps)
        tips = np.empty((len(idx), 3))
        prog_tips = np.empty((len(idx), 3))
        pos_prog = getattr(run, "pos_prog", None)  # a pose run: the position trail
        if pos_prog is not None and len(pos_prog) != len(run.t):
            pos_prog = None
        for i, k in enumerate(idx):
            frame = anim.at_frame(self.vis, i)
            pp = None if pos_prog is None else np.asarray(pos_prog[k], dtype=np.float64)
            pose = self._place(frame, run.q[k], run.lam[k], run.lam_prog[k], pp)
            if pp is not None:
                tips[i], prog_tips[i] = pose[:3, 3], pp
                continue
            rp = quat.to_matrix(quat.normalize(np.asarray(run.lam_prog[k], dtype=float)))
            tips[i] = pose[:3, 3] + self.axis_length * pose[:3, 2]
            prog_tips[i] = pose[:3, 3] + self.axis_length * rp[:, 2]
        for i in range(len(idx)):
            frame = anim.at_frame(self.vis, i)
            for j in range(self.trail_count):
                src = max(i - j * self.trail_step, 0)
                frame[f"{ROOT}/trail/{j}"].set_transform(_translation(tips[src]))
        self._draw_paths(tips, prog_tips)
        return anim

    def _draw_paths(self, tips: FloatArray, prog_tips: FloatArray) -> None:
        g = self._mc.geometry
        for name, pts, color in (
            ("actual", tips, _ACTUAL_PATH_COLOR),
            ("program", prog_tips, _PROGRAM_PATH_COLOR),
        ):
            if len(pts) < 2:
                continue
            self.vis[f"{ROOT}/path/{name}"].set_object(
                g.Line(
                    g.PointsGeometry(np.ascontiguousarray(pts.T, dtype=np.float32)),
                    g.LineBasicMaterial(color=color),
                )
            )

    def play(self, run: Any, fps: float = 30.0, *, play: bool = True, repetitions: int = 1) -> Any:
        """Send the replay of ``run`` to the viewer (it plays at real time); returns it."""
        anim = self.animation(run, fps)
        self.vis.set_animation(anim, play=play, repetitions=int(repetitions))
        return anim
