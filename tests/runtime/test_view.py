"""The live view in a real headless browser: Debian's chromium loads the viser page, and the
screenshot must show the robot (pixels of the backbone colour where the robot stands).
Skipped when viser or chromium is not installed (``pip install 'ccrobot[viz]'``;
``apt-get install chromium``); WebGL runs in software (SwiftShader), no GPU needed."""

from __future__ import annotations

import dataclasses
import shutil
import threading
import time

import numpy as np
import pytest

from ccrobot.robot import load_robot
from ccrobot.runtime.estimate import ShapeFromTensions

pytest.importorskip("viser")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="no chromium (apt-get install chromium)"
)


SCENE = (slice(150, 600), slice(150, 650))  # below the notification, left of the panel


def robot_pixels(png, region=None) -> int:
    """Pixels of the backbone's orange (lit: from deep orange to yellow-orange)."""
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB")).astype(int)
    if region is not None:
        a = a[region]
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    return int(np.count_nonzero((r > 180) & (b < 110) & (r - b > 110) & (g > 60)))


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """One headless chromium page for the module's browser tests (tests/runtime/headless.py):
    each test loads its view's page in it; a screenshot waits for the scene it looks for."""
    from runtime.headless import HeadlessPage

    with HeadlessPage(CHROMIUM, tmp_path_factory.mktemp("chromium") / "profile") as p:
        yield p


def _has_robot(png) -> bool:
    return robot_pixels(png, SCENE) > 500


def red_pixels(png, region=None) -> int:
    """Pixels of the contact arrow and band's red."""
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB")).astype(int)
    if region is not None:
        a = a[region]
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    return int(np.count_nonzero((r > 150) & (g < 70) & (b < 70)))


def wait_for_update(view, n, timeout=10.0):
    t0 = time.monotonic()
    while view.updates < n and time.monotonic() - t0 < timeout:
        time.sleep(0.01)
    assert view.updates >= n, (view.updates, view.errors)


@needs_chromium
def test_the_page_shows_the_robot_and_the_contact_arrow(tmp_path, page):
    from ccrobot.runtime.view import LiveView

    robot = load_robot("dual")
    tension = np.full(8, 0.3)
    tension[0] = 4.0
    est = ShapeFromTensions(robot).step(0.0, tension)
    view = LiveView(robot.length, port=0)
    scene = (slice(150, 600), slice(150, 650))  # below the notification, left of the panel
    try:
        view(est, None)  # as the loop publishes: the view thread draws it
        wait_for_update(view, 1)
        page.open(view.url)
        shot = page.screenshot(tmp_path / "robot.png", _has_robot)
        # a contact force of 0.5 N pressing the tube near 2/3 of its length, in -x
        s_lo, s_hi = 0.6 * robot.length, 0.7 * robot.length
        touched = dataclasses.replace(est, contact_force=np.array([-0.5, 0.0, 0.0]),
                                      contact_s=(s_lo, s_hi))  # fmt: skip
        view(touched, None)
        wait_for_update(view, 2)
        assert view.contact_arrow.visible and view.contact_band.visible
        # the open page receives the update over viser's websocket, as a user's browser does
        contact = page.screenshot(
            tmp_path / "contact.png",
            lambda png: red_pixels(png, scene) > red_pixels(shot, scene) + 200,
        )
        view.show(est)  # no contact: arrow and band hidden again
        assert not view.contact_arrow.visible and not view.contact_band.visible
        view.backbone.visible = False  # the same page without the robot
        empty = page.screenshot(tmp_path / "empty.png", lambda png: robot_pixels(png, scene) < 50)
    finally:
        view.close()
    with_robot, without = robot_pixels(shot, scene), robot_pixels(empty, scene)
    assert with_robot > 500, with_robot  # the backbone: a few thousand pixels at 800x600
    assert without < 50, without
    red_before, red_contact = red_pixels(shot, scene), red_pixels(contact, scene)
    # the arrow and the band add the red (the tip frame's x axis is red in both shots)
    assert red_contact > red_before + 200, (red_contact, red_before)


def test_the_loop_only_hands_over_the_newest_estimate():
    """Publishing never draws on the loop's thread; a burst of estimates is drawn as its
    newest one (older ones dropped), and an estimate without backbone points is drawn
    from a shape the view thread solves itself."""
    from ccrobot.runtime.estimate import Estimate
    from ccrobot.runtime.view import LiveView

    robot = load_robot("dual")
    view = LiveView(robot.length, port=0, robot=robot, max_rate_hz=20.0)
    drawn = []
    show = view.show

    def spy(estimate, stats=None):
        drawn.append((threading.current_thread().name, estimate.time))
        show(estimate, stats)

    view.show = spy
    try:
        tension = np.full(8, 0.3)
        tension[0] = 4.0
        for k in range(2000):  # 2 s of a 1 kHz loop, published in a burst
            view(Estimate(k * 1e-3, True, "", tension), None)
        wait_for_update(view, 1)
        time.sleep(0.2)
    finally:
        view.close()
    assert drawn and all(name == "live-view" for name, _ in drawn)
    assert drawn[-1][1] == pytest.approx(1.999)  # the newest
    assert len(drawn) <= 3 and view.published == 2000
    assert view.dropped >= 2000 - len(drawn) - 1  # the rest were replaced, never drawn
    # the view solved the shape: the backbone bends toward +x (C1 pulled)
    pts = view.backbone.points.reshape(-1, 3)
    assert pts[:, 0].max() > 0.05, pts  # scene units (robot length 1)


def green_pixels(png, region=None) -> np.ndarray:
    """(row, col) of the tip frame's green y axis (nothing else in the scene is green)."""
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB")).astype(int)
    if region is not None:
        a = a[region]
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    return np.argwhere((g > 120) & (g - r > 60) & (g - b > 60))


@needs_chromium
def test_the_tip_frame_sits_on_the_tip_and_nan_or_invalid_estimates_show_as_such(tmp_path, page):
    """The contact estimator's estimates carry no backbone points: the view solves the shape
    and puts the tip frame on the tip it draws. An invalid estimate greys the robot (no orange left on the page); a NaN
    tip pose hides the frame (never a stale one)."""
    from ccrobot.runtime.view import INVALID_RGB, LiveView

    robot = load_robot("dual")
    tension = np.full(8, 0.3)
    tension[0] = 4.0
    shape = ShapeFromTensions(robot).step(0.0, tension)
    # as the contact stage publishes: no backbone points, its own tip pose (here shifted
    # 20 mm: the view must draw the frame on its drawn tip, not beside it)
    T_off = shape.T_base_tip.copy()
    T_off[0, 3] += 0.020
    est = dataclasses.replace(shape, ring_position=None, cable_points=None, T_base_tip=T_off)
    view = LiveView(robot.length, port=0, robot=robot)
    scene = (slice(150, 600), slice(150, 650))  # below the notification, left of the panel
    try:
        view(est, None)
        wait_for_update(view, 1)
        tip_scene = np.asarray(view.tip.position)
        drawn_tip = view.backbone.points.reshape(-1, 3)[-1]
        page.open(view.url)
        valid = page.screenshot(
            tmp_path / "valid.png",
            lambda png: _has_robot(png) and len(green_pixels(png, scene)) > 30,
        )
        nan = dataclasses.replace(est, valid=False, reason="stale",
                                  T_base_tip=np.full((4, 4), np.nan))  # fmt: skip
        view(nan, None)
        wait_for_update(view, 2)
        assert not view.tip.visible
        invalid_colors = np.asarray(view.backbone.colors).reshape(-1, 3)
        g_valid = len(green_pixels(valid, scene))
        invalid = page.screenshot(
            tmp_path / "invalid.png",
            lambda png: (
                robot_pixels(png, scene) < 50 and len(green_pixels(png, scene)) < g_valid - 30
            ),
        )
    finally:
        view.close()
    np.testing.assert_allclose(tip_scene, drawn_tip, atol=1e-9)  # scene units
    # the frame's green y axis is drawn for the valid estimate and gone with the NaN tip
    g_valid, g_nan = len(green_pixels(valid, scene)), len(green_pixels(invalid, scene))
    assert g_valid > g_nan + 30, (g_valid, g_nan)
    # valid: an orange robot; invalid: no orange robot, a grey one
    assert robot_pixels(valid, scene) > 500
    assert robot_pixels(invalid, scene) < 50
    assert np.all(invalid_colors == INVALID_RGB)  # drawn grey (the page: no orange left)
