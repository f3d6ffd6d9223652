"""From snake to wheel: latching, starting the tumble, unlatching (docs/snake-to-wheel.md).
Two simulations are shared by the tests: the full manoeuvre on 10 deg, and on flat ground
curl, latch and unlatch without the CoM shift."""

import numpy as np
import pytest
from conftest import SCENARIOS

from cobra_drake import constants as C
from cobra_drake.config import ScenarioConfig, load_scenario
from cobra_drake.config.schema import check_commands
from cobra_drake.errors import ConfigError
from cobra_drake.robot.model import JOINT_NAMES
from cobra_drake.robot.plant import cobra_parts
from cobra_drake.run.runner import run_scenario
from cobra_drake.systems.mode_supervisor import (
    CURLING,
    LATCHED,
    LATCHING,
    ModeSupervisor,
)

FAST = [
    "output.recording=false",
    "output.figures=false",
    "output.log_period=0.005",
    "observer.enabled=false",
]
CLOSURE_TOL = 1e-3  # m


@pytest.fixture(scope="module")
def tumble_run():
    config = load_scenario(SCENARIOS / "latch_and_tumble.yaml", FAST + ["duration=8.5"])
    return run_scenario(config)


@pytest.fixture(scope="module")
def flat_run():
    """Flat ground, no CoM shift: curl, latch, hold, then unlatch at 4.75 s."""
    config = load_scenario(
        SCENARIOS / "latch_and_tumble.yaml",
        FAST
        + [
            "duration=5.75",
            "environment.slope_deg=0",
            "maneuver.open_duration=0.6",
            "maneuver.commands=[{mode: curling, at: 0.3}, {mode: unlatching, at: 4.75}]",
        ],
    )
    return run_scenario(config)


def _modes(run):
    return [m["mode"] for m in run.summary["mode_timeline"]]


def test_full_maneuver_reaches_steady_tumble(tumble_run):
    s, df = tumble_run.summary, tumble_run.timeseries
    assert tumble_run.error is None
    assert _modes(tumble_run) == [
        "open_chain",
        "curling",
        "latching",
        "latched",
        "initiating",
        "tumbling",
    ]
    # Rolling steadily: the spin over the last 2 s near the measured steady tumble on
    # 10 deg (about 3.3 rad/s from a rolling start), downhill all the while.
    late = df[df.t > df.t.iloc[-1] - 2.0]
    assert 2.5 < late["spin"].mean() < 4.0
    assert np.all(np.diff(late["downhill"].to_numpy()[::40]) > 0)
    assert s["downhill_distance"] > 3.0
    assert abs(df["tilt_deg"]).max() < 5.0  # still upright


def test_latch_engages_and_holds(tumble_run):
    df = tumble_run.timeseries
    held = df[df.mode_name.isin(["latched", "initiating", "tumbling"])]
    assert len(held) > 0
    assert held["latch_error"].max() < CLOSURE_TOL
    assert tumble_run.summary["max_closure_error_latched"] < CLOSURE_TOL
    # It engaged within the tolerance: at the switch to latching the plug was inside.
    start = df[df.mode_name == "latching"].iloc[0]
    assert start["latch_error"] <= tumble_run.config.maneuver.latch_tolerance + 2e-3


def test_torques_within_limits_and_reported(tumble_run):
    df, s = tumble_run.timeseries, tumble_run.summary
    tau = np.abs(df[[f"tau_{j}" for j in JOINT_NAMES]].to_numpy())
    # The drive's torque (at most the stall torque) plus the gear's friction.
    assert tau.max() <= C.ACTUATOR_EFFORT_LIMIT + C.ACTUATOR_COULOMB_FRICTION + 1e-9
    assert s["peak_abs_torque"] == pytest.approx(tau.max())
    for mode, numbers in s["by_mode"].items():
        rows = df.mode_name == mode
        assert numbers["peak_abs_torque"] == pytest.approx(tau[rows.to_numpy()].max())
    # Holding the standing hexagon needs far less than the limit.
    assert s["by_mode"]["latched"]["peak_abs_torque"] < 0.6 * C.ACTUATOR_EFFORT_LIMIT


def test_mode_column_and_timeline(tumble_run):
    df, s = tumble_run.timeseries, tumble_run.summary
    assert {"mode", "mode_name"} <= set(df.columns)
    timeline = s["mode_timeline"]
    assert [t["t_start"] for t in timeline] == sorted(t["t_start"] for t in timeline)
    # The CoM shift started the roll: the spin passed the threshold in `initiating`.
    initiating = df[df.mode_name == "initiating"]
    assert initiating["spin"].iloc[0] < 0.2
    assert df[df.mode_name == "tumbling"]["spin"].max() > 2.0


def test_flat_ground_without_shift_does_not_roll(flat_run):
    df = flat_run.timeseries
    assert "latched" in _modes(flat_run)
    latched = df[df.mode_name == "latched"]
    assert len(latched) * flat_run.config.output.log_period > 0.5  # s standing latched
    assert abs(latched["spin"]).max() < 0.1
    assert abs(latched["com_x"].iloc[-1] - latched["com_x"].iloc[0]) < 0.01  # m
    assert latched["latch_error"].max() < CLOSURE_TOL


def test_unlatching_releases_the_loop(flat_run):
    df = flat_run.timeseries
    assert _modes(flat_run)[-2:] == ["unlatching", "open_chain"]
    released = df[df.t >= df[df.mode_name == "unlatching"].t.iloc[0]]
    assert released[released.mode_name == "open_chain"]["latch_error"].min() > 0.05
    # Apart while the loop still stands (not by falling over): by 2 cm before it tips
    # past 10 deg (2.6 cm measured with the gearmotor, whose joints open slower than
    # the bare clamp's, which were 5 cm apart by then).
    upright = released[abs(released.tilt_deg) < 10.0]
    assert upright["latch_error"].max() > 0.02


# ---------------------------------------------------------------- the supervisor alone


def _supervisor_context(config, q):
    """A supervisor on a free plant, its input fixed to joint angles `q`, in curling."""
    from cobra_drake.robot.plant import make_plant
    from cobra_drake.station.maneuver import build_plan

    robot = make_plant(config.model)
    plant, instance = robot.plant, robot.instance
    supervisor = ModeSupervisor(
        plant, instance, build_plan(config), config.maneuver.commands, [0, 1, 0], 0.01
    )
    context = supervisor.CreateDefaultContext()
    plant_context = plant.CreateDefaultContext()
    _, joints = cobra_parts(plant, instance)
    for joint, angle in zip(joints, q):
        joint.set_angle(plant_context, angle)
    x = plant.GetPositionsAndVelocities(plant_context)
    supervisor.get_input_port().FixValue(context, x)
    supervisor.set_state_vector(context, np.array([CURLING, 0.0, 0.0, 0.0, 1.0, 0.0]))
    context.SetTime(5.0)
    return supervisor, context


def _offset_posture(config, offset):
    from cobra_drake.robot.posture import hexagon_posture
    from cobra_drake.station.maneuver import solve_approach

    hexagon = np.array(hexagon_posture(config.model).q)
    return solve_approach(config.model, hexagon, offset)


@pytest.mark.parametrize("offset, engages", [(0.02, False), (0.012, False), (0.006, True)])
def test_latch_engages_only_within_tolerance(offset, engages):
    config = ScenarioConfig()
    config.maneuver.enabled = True
    assert config.maneuver.latch_tolerance == 0.01
    supervisor, context = _supervisor_context(config, _offset_posture(config, offset))
    assert supervisor.latch_error(context)[0] == pytest.approx(offset, abs=1e-6)
    x = supervisor.next_state(supervisor.state_vector(context), context)
    assert int(x[0]) == (LATCHING if engages else CURLING)
    supervisor.set_state_vector(context, x)
    latch = supervisor.GetOutputPort("latch_active").Eval(context)[0]
    assert latch == (1.0 if engages else 0.0)


def test_latching_falls_back_when_the_head_drifts_out():
    config = ScenarioConfig()
    config.maneuver.enabled = True
    supervisor, context = _supervisor_context(config, _offset_posture(config, 0.03))
    supervisor.set_state_vector(context, np.array([LATCHING, 4.0, 0.0, 0.0, 1.0, 0.0]))
    x = supervisor.next_state(supervisor.state_vector(context), context)
    assert int(x[0]) == CURLING  # engagement time over, head outside: fins retract
    supervisor, context = _supervisor_context(config, _offset_posture(config, 0.004))
    supervisor.set_state_vector(context, np.array([LATCHING, 4.0, 0.0, 0.0, 1.0, 0.0]))
    x = supervisor.next_state(supervisor.state_vector(context), context)
    assert int(x[0]) == LATCHED


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "override, field",
    [
        ("maneuver.latch_tolerance=0", "maneuver.latch_tolerance"),
        ("maneuver.latch_tolerance=-0.001", "maneuver.latch_tolerance"),
        ("maneuver.latch_angle_tolerance_deg=0", "maneuver.latch_angle_tolerance_deg"),
        ("maneuver.fold_deg=95", "maneuver.fold_deg"),
        ("maneuver.shift_opposite_deg=120", "maneuver.shift_opposite_deg"),
        ("maneuver.open_yaw_deg=-91", "maneuver.open_yaw_deg"),
        ("maneuver.commands=[{mode: initiating, at: 1}]", "maneuver.commands[0].mode"),
        (
            "maneuver.commands=[{mode: curling, at: 1}, {mode: unlatching, at: 2}, "
            "{mode: initiating, at: 3}]",
            "maneuver.commands[2].mode",
        ),
        (
            "maneuver.commands=[{mode: curling, at: 1}, {mode: curling, at: 2}]",
            "maneuver.commands[1].mode",
        ),
        (
            "maneuver.commands=[{mode: curling, at: 1}, {mode: latched, at: 2}]",
            "maneuver.commands[1].mode",
        ),
        (
            "maneuver.commands=[{mode: curling, at: 3}, {mode: initiating, at: 2}]",
            "maneuver.commands[1].at",
        ),
    ],
)
def test_bad_input_is_one_line_naming_the_field(override, field):
    with pytest.raises(ConfigError) as e:
        load_scenario(SCENARIOS / "latch_and_tumble.yaml", [override])
    message = str(e.value)
    assert message.startswith(field) and "\n" not in message


def test_derived_set_points_beyond_the_joint_limit_are_rejected():
    # Each given bend is within +-90 deg, but closing the lean then needs J03 and J09 at
    # 180 - 10 - 70 = 100 deg.
    from cobra_drake.station.maneuver import build_plan

    config = load_scenario(
        SCENARIOS / "latch_and_tumble.yaml",
        ["maneuver.shift_vertex_deg=10", "maneuver.shift_opposite_deg=70"],
    )
    with pytest.raises(ConfigError, match="^maneuver.shift_vertex_deg.*joint limit"):
        build_plan(config)


def test_supervisor_rejects_commands_out_of_order():
    from cobra_drake.config import ManeuverCommand

    with pytest.raises(ConfigError, match="out of order"):
        check_commands(
            [
                ManeuverCommand("curling", 0.0),
                ManeuverCommand("unlatching", 1.0),
                ManeuverCommand("initiating", 2.0),
            ]
        )
    check_commands([ManeuverCommand("curling", 0.0), ManeuverCommand("unlatching", 1.0)])


def test_posture_error_is_measured_against_the_manoeuvres_own_set_points(tumble_run):
    """summary.max_posture_error_deg follows the set-points the controller was given:
    in a manoeuvre that starts as a straight chain it is the tracking error, not the
    60 deg between the lying chain and the hexagon."""
    s = tumble_run.summary
    per_mode = max(m["max_tracking_error_deg"] for m in s["by_mode"].values())
    assert s["max_posture_error_deg"] <= per_mode + 1e-9  # the same error, after 0.2 s
    assert s["max_posture_error_deg"] < 45.0
