"""The live view in a real headless browser: Debian's chromium loads the viser page, and the
screenshot must show the robot (pixels of the backbone colour where the robot stands).
Skipped when viser or chromium is not installed (``pip install 'ccrobot[viz]'``;
``apt-get install chromium``); WebGL runs in software (SwiftShader), no GPU needed."""

from __future__ import annotations

import shutil
import subprocess
import time

import numpy as np
import pytest

from ccrobot.robot import load_robot
from ccrobot.runtime.estimate import ShapeFromTensions

pytest.importorskip("viser")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium (apt-get install chromium)")


def robot_pixels(png, region=None) -> int:
    """Pixels of the backbone's orange (lit: from deep orange to yellow-orange)."""
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB")).astype(int)
    if region is not None:
        a = a[region]
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    return int(np.count_nonzero((r > 180) & (b < 110) & (r - b > 110) & (g > 60)))


def screenshot(url, out, tmp_path):
    cmd = [
        CHROMIUM, "--headless", "--no-sandbox", "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--window-size=800,600",
        f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=8000",
        f"--screenshot={out}", url,
    ]  # fmt: skip
    subprocess.run(cmd, capture_output=True, timeout=90, check=True)
    return out


def test_the_page_shows_the_robot(tmp_path):
    from ccrobot.runtime.view import LiveView

    robot = load_robot("dual")
    tension = np.full(8, 0.3)
    tension[0] = 4.0
    est = ShapeFromTensions(robot).step(0.0, tension)
    view = LiveView(robot.length, port=0)
    try:
        view.show(est)
        time.sleep(0.5)
        shot = screenshot(view.url, tmp_path / "robot.png", tmp_path)
        view.backbone.visible = False  # the same page without the robot
        time.sleep(0.3)
        empty = screenshot(view.url, tmp_path / "empty.png", tmp_path)
    finally:
        view.close()
    scene = (slice(150, 600), slice(150, 650))  # below the notification, left of the panel
    with_robot, without = robot_pixels(shot, scene), robot_pixels(empty, scene)
    assert with_robot > 500, with_robot  # the backbone: a few thousand pixels at 800x600
    assert without < 50, without
