"""Laws that hold for all inputs, checked on random ones (hypothesis)."""

import math

import numpy as np
import pytest
from conftest import SCENARIOS
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from cobra_drake.config import ModelConfig, dump_scenario, load_scenario
from cobra_drake.errors import ConfigError
from cobra_drake.robot.model import YAW_JOINTS
from cobra_drake.robot.plant import latch_frames, make_plant
from cobra_drake.robot.posture import hexagon_posture

SLOW = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SLOW
@given(
    body=st.floats(0.17, 0.21),
    head=st.floats(0.15, 0.20),
    tail=st.floats(0.22, 0.30),
    slack=st.floats(-0.015, 0.015),
)
def test_the_solved_hexagon_closes_and_its_bends_sum_to_a_full_turn(body, head, tail, slack):
    """For any module lengths and insertion near the hexagon's: the solved posture
    brings the plug onto the socket (checked on a fresh plant) and, the loop being a
    closed planar polygon, its six bends add up to 360 deg."""
    insertion = tail + head - 2 * body + slack
    assume(0.02 < insertion < min(head, tail) - 0.02)  # the head must go into the tail
    model = ModelConfig(
        body_length=body, head_length=head, tail_length=tail, latch_insertion=insertion
    )
    q = np.array(hexagon_posture(model).q)
    robot = make_plant(model)
    context = robot.plant.CreateDefaultContext()
    for joint, angle in zip(robot.parts()[1], q):
        joint.set_angle(context, float(angle))
    socket, plug = latch_frames(robot.plant, robot.instance)
    X = plug.CalcPose(context, socket)
    assert np.linalg.norm(X.translation()) < 1e-9
    assert X.rotation().ToAngleAxis().angle() < 1e-9
    assert q[YAW_JOINTS].sum() == pytest.approx(2 * math.pi, abs=1e-9)
    assert np.abs(np.delete(q, YAW_JOINTS)).max() < 1e-12  # planar: pitch joints straight


@settings(max_examples=25, deadline=None)
@given(
    slope=st.floats(0.0, 45.0),
    spin=st.floats(-10.0, 10.0),
    gravity=st.floats(0.5, 20.0),
    lean=st.floats(-20.0, 20.0),
    mu=st.floats(0.1, 1.0),
    side=st.integers(1, 6),
)
def test_a_resolved_scenario_loads_back_to_the_same_config(slope, spin, gravity, lean, mu, side):
    config = load_scenario(
        SCENARIOS / "paper_tumble.yaml",
        [
            f"environment.slope_deg={slope!r}",
            f"initial.spin_rate={spin!r}",
            f"environment.gravity={gravity!r}",
            f"initial.lateral_tilt_deg={lean!r}",
            f"contact.mu_dynamic={mu!r}",
            f"contact.mu_static={mu!r}",
            f"initial.resting_side={side}",
        ],
    )
    assert load_scenario(data=dump_scenario(config)) == config


def test_scenario_yaml_repeats_the_run(tmp_path):
    """The run from a written scenario.yaml is the run that wrote it, to the bit."""
    from cobra_drake.run.outputs import write_run
    from cobra_drake.run.runner import run_scenario

    config = load_scenario(
        SCENARIOS / "paper_tumble.yaml",
        [
            "duration=0.3",
            "output.recording=false",
            "output.figures=false",
            "initial.lateral_tilt_deg=1.5",
            "environment.slope_deg=13",
        ],
    )
    first = run_scenario(config)
    write_run(first, tmp_path)
    again = run_scenario(load_scenario(tmp_path / "scenario.yaml"))
    assert again.timeseries.equals(first.timeseries)


BAD = st.sampled_from(
    [
        ("environment.slope_deg", st.floats(90.0, 1e6) | st.floats(-1e6, -1e-9)),
        ("duration", st.floats(-1e6, 0.0)),
        ("model.body_mass", st.floats(-1e3, 0.0)),
        ("contact.mu_dynamic", st.floats(-10.0, -1e-9)),
        ("integrator.time_step", st.floats(-1.0, 0.0)),
        ("initial.resting_side", st.integers(7, 1000) | st.integers(-1000, 0)),
        ("output.log_period", st.just(float("nan")) | st.just(float("inf"))),
        ("model.actuator.rotor_inertia", st.floats(-1.0, -1e-12)),
    ]
)


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_a_bad_value_is_always_one_line_naming_its_field(data):
    field, values = data.draw(BAD)
    value = data.draw(values)
    with pytest.raises(ConfigError) as error:
        load_scenario(SCENARIOS / "paper_tumble.yaml", [f"{field}={value!r}"])
    message = str(error.value)
    assert "\n" not in message and message.startswith(field), message
