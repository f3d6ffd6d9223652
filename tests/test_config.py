"""Scenario configs: typed loading, overrides, and one-line errors naming the field."""

import math

import pytest
from conftest import SCENARIOS

from cobra_drake.config import ScenarioConfig, dump_scenario, load_scenario
from cobra_drake.errors import ConfigError


def test_paper_scenario_loads_with_paper_values():
    config = load_scenario(SCENARIOS / "paper_tumble.yaml")
    assert config.environment.slope_deg == 10.0
    assert config.environment.gravity == pytest.approx(9.81)
    assert config.duration == 10.0
    assert config.posture.shape == "hexagon"
    # a scenario that names no slope is on the paper's 10 deg one
    assert load_scenario(data="duration: 1.0\n").environment.slope_deg == 10.0


def test_overrides_and_presets():
    config = load_scenario(
        SCENARIOS / "paper_tumble.yaml",
        [
            "environment.gravity=moon",
            "contact.model=hydroelastic",
            "duration=0.5",
            "integrator.time_step=5e-4",
            "initial.rolling=false",
        ],
    )
    assert config.environment.gravity == pytest.approx(1.62)
    assert config.contact.model == "hydroelastic"
    assert config.duration == 0.5 and config.integrator.time_step == 5e-4
    assert config.initial.rolling is False


def test_resolved_config_round_trips():
    config = load_scenario(SCENARIOS / "moon_tumble.yaml", ["controller.kp=80"])
    again = load_scenario(data=dump_scenario(config))
    assert again == config
    assert again.kicks == [] and isinstance(again, ScenarioConfig)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["contact.mu_dynamc=0.5"], "unknown field 'contact.mu_dynamc'"),
        (["enviroment.slope_deg=5"], "unknown field 'enviroment'"),
        (["model.body_mass=-1"], "model.body_mass: must be > 0"),
        (["model.tail_length=0"], "model.tail_length: must be > 0"),
        (["environment.slope_deg=90"], "environment.slope_deg: must be in"),
        (["environment.slope_deg=-5"], "environment.slope_deg: must be in"),
        (["environment.gravity=mars"], "environment.gravity: unknown preset 'mars'"),
        (["contact.model=soft"], "contact.model: unknown 'soft'"),
        (["contact.mu_static=.nan"], "contact.mu_static: must be a finite number"),
        (["initial.spin_rate=nan"], "initial.spin_rate: must be a finite number"),
        (["duration=abc"], "duration: expected a number"),
        (["integrator.scheme=euler"], "integrator.scheme: unknown 'euler'"),
        (["posture.shape=explicit"], "posture.joint_positions_deg: expected 11 values"),
        (["kicks=[{magnitude: -3}]"], r"kicks\[0\].magnitude: must be >= 0"),
        (["kicks=[{magnitude: 3, side: 0}]"], r"kicks\[0\].side: must be 1 .* or -1"),
        (["output.log_period=0"], "output.log_period: must be > 0"),
        (["steering.waypoint_lookahead=0"], "steering.waypoint_lookahead: must be > 0 m"),
        (["steering.waypoint_path=arc"], "steering.waypoint_path: unknown .arc."),
        (["steering.waypoint_aim=lead"], "steering.waypoint_aim: unknown .lead."),
        (["steering.waypoint_aim=tangent"], "steering.waypoint_aim: 'tangent' needs a path"),
        (["steering.waypoint_start=fall"], "steering.waypoint_start: unknown .fall."),
        (
            ["steering.waypoint_path=legs", "steering.waypoint_start=heading"],
            "steering.waypoint_start: 'heading' needs waypoint_path spline, not legs",
        ),
        (
            ["steering.waypoints=[[5, 1], [5, 1]]"],
            r"steering.waypoints\[1\]: \[5.0, 1.0\] is where",
        ),
        (["steering.waypoints=[[0, 0]]"], r"steering.waypoints\[0\]: \[0.0, 0.0\] is where"),
        (["steering.predictive.bend_deltas=[0]"], "steering.predictive.bend_deltas: expected"),
    ],
)
def test_bad_input_names_the_field(overrides, message):
    with pytest.raises(ConfigError, match=message) as info:
        load_scenario(SCENARIOS / "paper_tumble.yaml", overrides)
    assert "\n" not in str(info.value)


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scenario(bad)


def test_defaults_are_finite():
    config = ScenarioConfig()
    assert math.isfinite(config.model.latch_insertion) and config.model.latch_insertion > 0
