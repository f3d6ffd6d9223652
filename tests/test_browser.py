"""The recording is a web page: Debian's Chromium, headless, loads a short run's
recording.html; it holds the whole run as an animation that starts playing by itself, the
screenshots show the robot (its colours where the camera looks), and the robot moves
between two playback times."""

import numpy as np
import pytest
from browser import needs_chromium, recording_at, robot_pixels, with_chromium
from conftest import SCENARIOS

from cobra_drake.config import load_scenario
from cobra_drake.run.outputs import write_run
from cobra_drake.run.runner import run_scenario


@needs_chromium
def test_recording_plays_in_a_real_browser(tmp_path):
    config = load_scenario(
        SCENARIOS / "paper_tumble.yaml",
        ["duration=2", "output.figures=false", "observer.enabled=false"],
    )
    write_run(run_scenario(config), tmp_path)
    page = tmp_path / "recording.html"

    def look(browser):
        browser.open(page)
        return recording_at(browser, (0.5, 1.5), tmp_path)

    seen = with_chromium((800, 600), look)
    assert seen["playing"], "the recording does not start playing by itself"
    assert seen["duration"] == pytest.approx(2.0, abs=0.05)  # the whole 2 s run
    early, late = seen[0.5], seen[1.5]
    for image in (early, late):
        masks = robot_pixels(image)
        assert masks["orange"].sum() > 20 and masks["blue"].sum() > 20  # the head, the tail
    # The animation moves the robot: the tail's pixels moved between the two times.
    moved = robot_pixels(early)["blue"] ^ robot_pixels(late)["blue"]
    assert moved.sum() > 20
    assert np.abs(early - late).mean() > 1e-4
