"""A real browser opens the exported HTML replay and shows the robot (headless Chromium).

Skipped only when Chromium is missing and the environment variable CI is not set;
in CI a missing Chromium is a failure (CI must install the Debian package ``chromium``).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from manipquat import viz
from manipquat.cli import demos

pytestmark = pytest.mark.browser

CANDIDATES = ("/usr/lib/chromium/chromium", "chromium", "chromium-browser", "google-chrome")
FLAGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
    # each frame is composited before the next draw: same screenshot, and fewer hung attempts
    # (1 in 60 against 6 in 59 without it, on the UR5 replay on a 2-core machine)
    "--run-all-compositor-stages-before-draw",
]


def find_chromium() -> str | None:
    for c in CANDIDATES:
        p = c if os.path.isabs(c) and os.access(c, os.X_OK) else shutil.which(c)
        if p:
            return p
    return None


@pytest.fixture(scope="module")
def chromium() -> str:
    exe = find_chromium()
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("CI is set but headless Chromium is missing: apt-get install -y chromium")
        pytest.skip("headless Chromium is not installed (apt-get install -y chromium)")
    return exe


def screenshot(
    exe: str, page: Path, out: Path, tmp: Path, attempts: int = 4, timeout: float = 30.0
) -> np.ndarray:
    """Headless Chromium's screenshot of ``page``.

    Headless Chromium now and then hangs (seen in CI: no output for 120 s, where a
    screenshot normally takes 3–12 s, and up to 20 s on a loaded 2-core machine). A hung
    attempt keeps its GPU process busy and never writes the screenshot; it is killed with
    its whole process group (no orphaned renderer left behind) after ``timeout`` and
    retried with a fresh profile. What is asserted about the picture does not change.
    """
    why = ""
    for k in range(attempts):
        proc = subprocess.Popen(
            [
                exe,
                *FLAGS,
                f"--user-data-dir={tmp / f'profile{k}'}",
                f"--screenshot={out}",
                "--window-size=1024,768",
                "--virtual-time-budget=5000",
                page.resolve().as_uri(),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        try:
            _, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            why += f"attempt {k + 1}: no screenshot after {timeout:.0f} s\n"
            continue
        if out.exists():
            break
        why += f"attempt {k + 1}: exit {proc.returncode}: {err[-1500:]}\n"
    assert out.exists(), why
    from PIL import Image

    return np.asarray(Image.open(out).convert("RGB"), dtype=float)


def foreground_fraction(img: np.ndarray) -> float:
    """Share of pixels of the central region that differ from their row's median colour.

    The default meshcat background is a vertical gradient, so each row's median is the
    background there; the region excludes the controls bar (top right) and the caption
    (bottom left).
    """
    h, w, _ = img.shape
    roi = img[int(0.05 * h) : int(0.85 * h), int(0.1 * w) : int(0.9 * w)]
    med = np.median(roi, axis=1, keepdims=True)
    diff = np.abs(roi - med).max(axis=2)
    return float(np.mean(diff > 40.0))


def test_foreground_measure_rejects_blank_pages():
    """The measure gives 0 for a white page and for a pure background gradient."""
    white = np.full((768, 1024, 3), 255.0)
    grad = np.repeat(np.linspace(0, 255, 768)[:, None, None], 1024, axis=1).repeat(3, axis=2)
    assert foreground_fraction(white) == 0.0
    assert foreground_fraction(grad) == 0.0


@pytest.mark.parametrize("robot", ["wrist", "ur5"])
def test_exported_replay_shows_the_robot(chromium, robot, tmp_path):
    """Headless Chromium renders the standalone replay (no server): the screenshot is not blank
    (>= 1 % foreground pixels against the row median) and shows the triads' saturated colours.
    A 0.5-s replay is enough: the page holds the same scene (robot, both triads, the trail).
    """
    run, _, plant = demos.run_demo(robot, duration=0.5)
    page = viz.export_html(run, plant, tmp_path / f"{robot}.html")
    img = screenshot(chromium, page, tmp_path / f"{robot}.png", tmp_path)
    assert img.shape == (768, 1024, 3)
    frac = foreground_fraction(img)
    assert frac > 0.01, f"only {frac:.2%} foreground pixels: blank page?"
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    red = np.sum((r > 150) & (g < 90) & (b < 90))  # x axes of the triads
    green = np.sum((g > 120) & (r < 100) & (b < 100))  # y axes
    assert red > 50 and green > 50, (red, green)
