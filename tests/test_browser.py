"""The recording is a web page: Debian's Chromium, headless, loads a short run's
recording.html; the screenshots show the robot (its colours where the camera looks)
and change with playback time (the animation plays)."""

import os
import shutil
import subprocess
import tempfile

import numpy as np
import pytest
from conftest import SCENARIOS

from cobra_drake.config import load_scenario
from cobra_drake.run.outputs import write_run
from cobra_drake.run.runner import run_scenario

CHROMIUM = shutil.which("chromium")
# .ci/run installs Debian's chromium; on a machine without it the test says so (in CI,
# where it must run, a missing browser fails it).
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None and os.environ.get("CI") != "true",
    reason="Debian's chromium is not installed (apt-get install chromium; .ci/run does)",
)


def screenshot(page, path, budget_ms: int, size: str = "800,600") -> np.ndarray:
    """The page after `budget_ms` of virtual time, as an RGB array in [0, 1] (a window of
    `size` pixels, "width,height")."""
    import matplotlib.image

    assert CHROMIUM, "chromium is not installed"
    for _ in range(3):  # headless Chromium now and then hangs at exit: try again
        # a hung Chromium's helpers may still write into the profile as it is removed
        with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
            try:
                subprocess.run(
                    [
                        CHROMIUM,
                        "--headless",
                        "--no-sandbox",
                        "--disable-gpu",
                        "--disable-quic",
                        "--no-first-run",
                        "--disable-background-networking",
                        "--disable-component-update",
                        "--disable-sync",
                        "--disable-dev-shm-usage",
                        f"--user-data-dir={profile}",
                        f"--window-size={size}",
                        f"--virtual-time-budget={budget_ms}",
                        f"--screenshot={path}",
                        page.as_uri(),
                    ],
                    check=True,
                    capture_output=True,
                    timeout=60,
                )
            except subprocess.TimeoutExpired:
                pass
        if path.exists():
            return matplotlib.image.imread(path)[..., :3]
    raise AssertionError("chromium wrote no screenshot")


def robot_pixels(image: np.ndarray) -> dict:
    """Masks of the head's orange and the tail's blue (model.py's colours, shaded)."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return {
        "orange": (r > 0.6) & (g > 0.25) & (g < 0.7) & (b < 0.25),
        "blue": (b > 0.5) & (r < 0.35) & (g < 0.6),
    }


@needs_chromium
def test_recording_plays_in_a_real_browser(tmp_path):
    config = load_scenario(
        SCENARIOS / "paper_tumble.yaml",
        ["duration=2", "output.figures=false", "observer.enabled=false"],
    )
    write_run(run_scenario(config), tmp_path)
    page = tmp_path / "recording.html"
    early = screenshot(page, tmp_path / "early.png", 500)
    late = screenshot(page, tmp_path / "late.png", 4000)
    for image in (early, late):
        masks = robot_pixels(image)
        assert masks["orange"].sum() > 20 and masks["blue"].sum() > 20  # the head, the tail
    # The animation plays: the tail's pixels moved between the two playback times.
    moved = robot_pixels(early)["blue"] ^ robot_pixels(late)["blue"]
    assert moved.sum() > 20
    assert np.abs(early - late).mean() > 1e-4
