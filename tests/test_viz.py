"""meshcat scene, HTML replay and the live server's life cycle (no browser needed)."""

from __future__ import annotations

import math
import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from manipquat import quaternion as quat
from manipquat import viz
from manipquat.cli import demos

umsgpack = pytest.importorskip("umsgpack")


def animation_tracks(window) -> dict[str, dict[str, list]]:
    """{node path: {track name: key values}} of the window's recorded animation."""
    data = umsgpack.unpackb(window._animation)
    out: dict[str, dict[str, list]] = {}
    for a in data["animations"]:
        out[a["path"]] = {t["name"]: [k["value"] for k in t["keys"]] for t in a["clip"]["tracks"]}
        out[a["path"]]["_times"] = [k["time"] for k in a["clip"]["tracks"][0]["keys"]]
        out[a["path"]]["_fps"] = a["clip"]["fps"]
    return out


def xyzw_to_wxyz(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return np.concatenate((v[..., 3:], v[..., :3]), axis=-1)


@pytest.mark.parametrize("robot", ["wrist", "ur5-wrist", "rigid-body"])
def test_replay_triads_follow_the_run(robot):
    """The replay's key frame i is the sample at t0 + i/fps (real time), the actual triad shows
    the run's true orientation λ⁺ (from the robot's displayed forward kinematics, compared with
    the recorded λ⁺ up to sign) and the program triad shows λ°.
    """
    duration = 0.5  # [s]: 11 key frames at 20 fps
    run, _, plant = demos.run_demo(robot, duration=duration)
    scene, window = viz.offline_scene(plant)
    fps = 20.0
    scene.play(run, fps, play=False)
    tracks = animation_tracks(window)
    actual = tracks["/meshcat/manipquat/actual"]
    program = tracks["/meshcat/manipquat/program"]
    n = math.floor(duration * fps) + 1
    assert actual["_fps"] == fps and actual["_times"] == list(range(n))
    idx = scene.frame_indices(run, fps)
    np.testing.assert_allclose(run.t[idx] - run.t[0], np.arange(n) / fps, atol=0.6e-3)
    for name, ref in (("actual", run.lam[idx]), ("program", run.lam_prog[idx])):
        got = xyzw_to_wxyz((actual if name == "actual" else program)[".quaternion"])
        d = np.minimum(np.abs(got - ref).max(axis=1), np.abs(got + ref).max(axis=1))
        assert d.max() < 1e-9, name
    # both triads share the end-link origin
    np.testing.assert_allclose(actual[".position"], program[".position"], atol=1e-12)
    # the trail's newest sphere sits on the actual z-axis tip
    tip0 = np.asarray(tracks["/meshcat/manipquat/trail/0"][".position"])
    rot = quat.to_matrix(xyzw_to_wxyz(actual[".quaternion"]))
    np.testing.assert_allclose(
        tip0, np.asarray(actual[".position"]) + scene.axis_length * rot[:, :, 2], atol=1e-9
    )


def test_html_export_is_standalone_and_autoplays(tmp_path):
    """The exported page inlines the viewer and carries the scene as one compressed stream
    that decodes (as the page's script does) to the window's commands, animation last; it
    plays once the page has loaded and the scene is built.
    """
    from manipquat.viz.html import unpack_commands

    run, _, plant = demos.run_demo("wrist", duration=0.5)
    scene, window = viz.offline_scene(plant)
    scene.show(run.q[0], run.lam[0], run.lam_prog[0])
    scene.play(run, 30.0, play=False)
    p = viz.export_html(run, plant, tmp_path / "w.html")
    text = p.read_text(encoding="utf-8")
    assert "http://" not in text.split("<script>")[0]  # nothing fetched from a server
    (blob,) = re.findall(
        r'<script id="manipquat-scene" type="application/octet-stream">\s*([A-Za-z0-9+/=]+)\s*<',
        text,
    )
    cmds = unpack_commands(blob)

    def what(c):  # (type, path) of a command (objects carry fresh uuids in every scene)
        d = umsgpack.unpackb(c)
        return d["type"], d.get("path")

    assert [what(c) for c in cmds] == [what(c) for c in window.commands()]
    types = [umsgpack.unpackb(c)["type"] for c in cmds]
    assert len(cmds) > 10
    assert types[-1] == "set_animation" and types.count("set_animation") == 1
    assert 'addEventListener("load"' in text and "viewer.animator.play()" in text
    assert 'new DecompressionStream("gzip")' in text


def test_html_replay_of_the_ur5_is_small(tmp_path):
    """The UR5 replay (meshes of about 7 MB as XML) is written in under 5 MB: the scene is
    compressed (it was 10.9 MB uncompressed for a 10-s run; a 1-s run holds the same meshes).
    """
    run, _, plant = demos.run_demo("ur5", duration=1.0)
    p = viz.export_html(run, plant, tmp_path / "ur5.html")
    assert p.stat().st_size < 5_000_000


def test_meshcat_is_not_imported_by_the_package():
    """Importing manipquat, manipquat.viz and manipquat.viz.plots imports neither meshcat nor matplotlib."""
    code = (
        "import sys, manipquat, manipquat.viz, manipquat.viz.plots, manipquat.cli; "
        "print('meshcat' in sys.modules, 'matplotlib' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == ["False", "False"], r.stderr


def port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def listeners(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) listening on ``port``."""
    found = set()
    for f in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(f):
            continue
        with open(f) as fh:
            for line in fh.readlines()[1:]:
                parts = line.split()
                addr, p = parts[1].rsplit(":", 1)
                if int(p, 16) == port and parts[3] == "0A":  # LISTEN
                    found.add(addr)
    return found


def pid_alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(") ", 1)[1][0] != "Z"
    except FileNotFoundError:
        return False


def wait_gone(pid: int, ports, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if not pid_alive(pid) and not any(port_open(p) for p in ports):
            return True
        time.sleep(0.1)
    return False


def test_live_viewer_shows_frames_and_leaves_nothing_behind():
    """A live viewer displays a few frames; both ports listen on 127.0.0.1 only; after stop()
    the server process is gone and both ports are closed.
    """
    run, _, plant = demos.run_demo("wrist", duration=0.3)
    with viz.MeshcatServer() as srv:
        scene = viz.Scene(srv.visualizer(), plant)
        for k in (0, 100, 200, 300):
            scene.show(run.q[k], run.lam[k], run.lam_prog[k])
        scene.play(run)
        pid, ports = srv.pid, srv.ports
        assert srv.web_url.startswith("http://127.0.0.1:")
        for port in ports:
            assert port_open(port)
            if os.path.exists("/proc/net/tcp"):
                assert listeners(port) == {"0100007F"}, f"port {port} not bound to 127.0.0.1 only"
    assert not srv.running
    assert wait_gone(pid, ports, timeout=5.0)


CHILD = textwrap.dedent(
    """
    import sys, time
    from manipquat import viz
    srv = viz.MeshcatServer().start()
    scene = viz.Scene(srv.visualizer(), None)
    scene.show([1.0, 0.0, 0.0, 0.0])
    print(srv.pid, *srv.ports, flush=True)
    time.sleep(120)
    """
)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_no_orphan_server_after_parent_is_killed(sig):
    """A script that started a viewer is killed (SIGTERM: the handler stops the server; SIGKILL:
    the server notices its parent is gone): the server process exits and its ports close.
    """
    p = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        pid, *ports = (int(x) for x in line.split())
        assert pid_alive(pid) and all(port_open(q) for q in ports)
        p.send_signal(sig)
        p.wait(timeout=20)
        if sig == signal.SIGTERM:
            assert p.returncode == -signal.SIGTERM  # still dies by SIGTERM, as it would have
        assert wait_gone(pid, ports, timeout=10.0)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_the_plot_shows_the_error_angle_and_its_settling_time():
    """The figure's first panel is the error angle θ(t) [deg] on a log scale: its curve is
    angle(run.error) in degrees, the closed form's is angle(predicted_error()), and the two
    vertical lines sit at the settling times the demo's table prints (summarize()).
    """
    pytest.importorskip("matplotlib")
    from manipquat.viz import plots

    run, summary, _ = demos.run_demo("rigid-body", "hold", duration=6.0, dt=1e-2)
    fig = plots.figure(run)
    (ax,) = [a for a in fig.axes if a.get_gid() == "angle"]
    assert ax.get_yscale() == "log"
    lines = {ln.get_gid(): ln for ln in ax.get_lines()}
    theta = np.rad2deg(quat.angle(run.error))
    np.testing.assert_allclose(lines["theta"].get_ydata(), np.maximum(theta, theta[0] * 1e-8))
    np.testing.assert_allclose(
        lines["theta_predicted"].get_ydata()[:50],
        np.rad2deg(quat.angle(run.predicted_error()))[:50],
    )
    assert lines["settling"].get_xdata()[0] == pytest.approx(summary.settling_measured)
    assert lines["settling_predicted"].get_xdata()[0] == pytest.approx(summary.settling_predicted)
    assert 0 < summary.settling_measured < 6.0
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_replay_of_a_frame_whose_name_a_fixed_joint_shares():
    """z1's ``gripperStator`` names both a fixed joint's frame and its link's frame: the scene
    finds the link's (Pinocchio's ``getFrameId`` alone raised here), and the actual triad shows
    the run's λ⁺.
    """
    import manipquat as mq

    arm = mq.Manipulator.from_example_robot_data("z1", frame="gripperStator")
    q0 = np.array([0.0, 0.8, -0.9, 0.2, 0.1, 0.3])
    lam0 = arm.end_link(q0, np.zeros(arm.nq)).lam
    ctrl = mq.OrientationController(
        mq.PlaneEulerTurn.about_axis([0.3, 0.5, 1.0], 0.5, 0.2, start=lam0), k=4.0, l=8.0
    )
    run = mq.simulate(arm, ctrl, q0, duration=0.2, mode="sampled", engine="fast")
    scene, window = viz.offline_scene(arm)
    scene.play(run, 20.0, play=False)
    actual = animation_tracks(window)["/meshcat/manipquat/actual"]
    got = xyzw_to_wxyz(actual[".quaternion"])
    ref = run.lam[scene.frame_indices(run, 20.0)]
    d = np.minimum(np.abs(got - ref).max(axis=1), np.abs(got + ref).max(axis=1))
    assert d.max() < 1e-9
