"""Starting as the real robot does (maneuver.start: standing): latched and still on
side (L06, L07), the CoM shift tips the loop over its downhill vertex, and the posture
returns to the hexagon once it rolls."""

import numpy as np
import pytest
from conftest import SCENARIOS

from cobra_drake.config import load_scenario
from cobra_drake.errors import ConfigError
from cobra_drake.robot.model import JOINT_NAMES
from cobra_drake.run.runner import run_scenario

STANDING = [
    "output.recording=false",
    "output.figures=false",
    "observer.enabled=false",
    "output.log_period=0.01",
    "initial.spin_rate=0",
    "maneuver.enabled=true",
    "maneuver.start=standing",
]


def _run(*overrides, duration=3.0):
    config = load_scenario(
        SCENARIOS / "paper_tumble.yaml", [f"duration={duration}", *STANDING, *overrides]
    )
    return run_scenario(config)


def test_without_the_command_it_stands_still():
    """On 10 deg the hexagon stands (half its vertex angle, 30 deg, exceeds the slope):
    with no command it settles within 1 s (the controller takes up the load: the CoM
    sags about a centimetre) and then does not move."""
    result = _run("maneuver.commands=[]", duration=2.0)
    df = result.timeseries
    assert result.error is None
    settled = df[df.t >= 1.0]
    assert np.ptp(settled["downhill"]) < 5e-4  # m
    assert np.abs(settled["spin"]).max() < 0.01  # rad/s
    assert abs(df["downhill"].iloc[-1]) < 0.02
    assert set(df["mode_name"]) == {"latched"}


def test_the_shift_starts_the_tumble_and_the_hexagon_returns():
    result = _run("maneuver.commands=[{mode: initiating, at: 1.0}]", duration=4.0)
    df, s = result.timeseries, result.summary
    assert result.error is None
    modes = [m["mode"] for m in s["mode_timeline"]]
    assert modes == ["latched", "initiating", "tumbling"]
    before = df[(df.t >= 0.8) & (df.t < 1.0)]  # settled, not yet commanded
    assert np.abs(before["spin"]).max() < 0.01 and np.ptp(before["downhill"]) < 5e-4
    assert df["downhill"].iloc[-1] > 1.0  # m, rolling downhill
    assert s["spin_last_second"] > 1.0  # rad/s
    # Back to the hexagon: the last set-points are the station's hexagon.
    q_final = df[[f"q_{j}" for j in JOINT_NAMES]].iloc[-1].to_numpy()
    assert np.degrees(np.abs(q_final - result.station.posture.q)).max() < 8.0
    assert s["max_latch_error"] < 1e-3


@pytest.mark.parametrize(
    "override, message",
    [
        ("maneuver.commands=[{mode: curling, at: 0.1}]", r"'curling' is for a lying start"),
        ("maneuver.start=sitting", r"maneuver\.start: unknown 'sitting'"),
        ("initial.resting_side=2", r"maneuver\.start: standing starts latched on side"),
    ],
)
def test_bad_standing_start_is_a_one_line_error(override, message):
    with pytest.raises(ConfigError, match=message):
        load_scenario(
            SCENARIOS / "paper_tumble.yaml",
            [*STANDING, "maneuver.commands=[{mode: initiating, at: 0.5}]", override],
        )
