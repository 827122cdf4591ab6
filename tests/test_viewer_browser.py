"""End to end: a run's viewer.html rendered by headless Chromium draws the robot, and the animation plays.

Needs Debian's `chromium` (.ci/install_browser.sh installs it); skipped with a reason when no Chromium is found.
The pixels are judged by colour: meshcat's background is a blue gradient and its grid grey, while the arm's links are
blue and orange (URDF colours), so "warm" pixels (red well above blue) are robot pixels.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fel import viewer

# Headless Chromium pages (about 30 s of CPU): in the slow run, which .ci/run gives them alone after the other slow
# tests (README's pytest stays under 5 minutes on a machine that has Chromium).
pytestmark = pytest.mark.slow

WINDOW = (800, 600)
MIN_ROBOT_PIXELS = 800  # a drawn arm covers ~2000 warm pixels of 800 x 600; a blank page none
MIN_CHANGED_FRACTION = 0.005  # later in the animation the arm has moved: ~2.5 % of the pixels changed when measured


def _chromium() -> str:
    names = (os.environ.get("FEL_CHROMIUM"), "chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
    for name in names:
        if name and shutil.which(name):
            return shutil.which(name)
    if os.environ.get("FEL_REQUIRE_BROWSER"):  # CI installs Chromium: its absence there is a failure, not a skip
        pytest.fail("FEL_REQUIRE_BROWSER is set but no Chromium was found (bash .ci/install_browser.sh)")
    pytest.skip("no Chromium found (install Debian's chromium: bash .ci/install_browser.sh)")


def _screenshot(page: Path | str, png: Path, budget_ms: int, profile: Path) -> np.ndarray:
    """Render a file or URL for budget_ms of virtual time (the animation clock runs on it) and return the RGB pixels."""
    command = [
        _chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={png}",
        page.resolve().as_uri() if isinstance(page, Path) else page,
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    assert png.is_file(), f"chromium wrote no screenshot (exit {result.returncode}): {result.stderr[-2000:]}"
    from PIL import Image

    with Image.open(png) as image:
        return np.asarray(image.convert("RGB")).astype(int)


def _robot_pixels(rgb: np.ndarray) -> np.ndarray:
    return rgb[..., 0] > rgb[..., 2] + 40


def test_viewer_html_draws_the_arm_and_plays_its_animation(tmp_path, arm_run):
    html = viewer.write_viewer_html(arm_run)  # cycle 0 (0-2 s): actual lags desired; cycle 9 (2-4 s): matches
    assert html == arm_run / "viewer.html"
    early = _screenshot(html, tmp_path / "early.png", 1000, tmp_path / "profile")
    late = _screenshot(html, tmp_path / "late.png", 3000, tmp_path / "profile")
    assert early.shape == late.shape == (WINDOW[1], WINDOW[0], 3)
    for name, rgb in (("early", early), ("late", late)):
        assert rgb.std() > 10, f"{name} screenshot is a blank page"
        assert _robot_pixels(rgb).sum() > MIN_ROBOT_PIXELS, f"{name} screenshot shows no robot"
    changed = (np.abs(early - late).sum(axis=-1) > 30).mean()
    assert changed > MIN_CHANGED_FRACTION, f"the animation did not move: {changed:.4f} of the pixels changed"


def test_viewer_html_draws_the_walker_on_its_floor(tmp_path, walker_run):
    rgb = _screenshot(viewer.write_viewer_html(walker_run), tmp_path / "walker.png", 500, tmp_path / "profile")
    assert _robot_pixels(rgb).sum() > MIN_ROBOT_PIXELS, "no robot drawn"
    grey = (np.ptp(rgb, axis=-1) < 12) & (rgb.mean(axis=-1) > 150)  # the light grey floor
    assert grey.mean() > 0.10, f"no floor drawn: {grey.mean():.3f} of the pixels are floor grey"


def test_served_page_draws_the_robot(tmp_path, arm_run):
    """`fel view` without --html: a browser at the server's URL gets the scene over the websocket and draws it."""
    _chromium()
    server, _, _, _ = viewer.serve_run(arm_run)
    try:
        rgb = _screenshot(server.web_url, tmp_path / "served.png", 2000, tmp_path / "profile")
    finally:
        server.close()
    assert _robot_pixels(rgb).sum() > MIN_ROBOT_PIXELS, "the served page shows no robot"
