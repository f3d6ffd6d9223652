"""The tumbling controller (steering:): its sensors, its estimator, its postures, its
torque budget, and what it does to the rolling loop (docs/steering.md)."""

import math

import numpy as np
import pytest

from cobra_drake.config import ModelConfig, load_scenario
from cobra_drake.errors import ConfigError
from cobra_drake.robot.plant import cobra_parts, latch_frames, make_plant
from cobra_drake.robot.posture import closed_bend_table, hexagon_posture
from cobra_drake.run.runner import Run, run_scenario
from cobra_drake.systems.robot_sensors import rotation_from_vector
from cobra_drake.systems.tumble_controller import PostureTable

BALANCE = "scenarios/balance_tumble.yaml"
QUIET = ["output.recording=false", "output.figures=false", "kicks=[]"]


def config(duration, *extra):
    return load_scenario(BALANCE, [f"duration={duration}", *QUIET, *extra])


def latch_error(model, q):
    robot = make_plant(model)
    plant, context = robot.plant, robot.plant.CreateDefaultContext()
    _, joints = cobra_parts(plant, robot.instance)
    for joint, angle in zip(joints, q):
        joint.set_angle(context, angle)
    socket, plug = latch_frames(plant, robot.instance)
    return float(np.linalg.norm(plug.CalcPose(context, socket).translation()))


def test_rodrigues_rotation_is_orthonormal_and_turns_by_its_angle():
    r = np.array([0.3, -0.2, 0.5])
    R = rotation_from_vector(r)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.allclose(R @ r, r, atol=1e-12)  # the axis is fixed
    angle = math.acos((np.trace(R) - 1) / 2)
    assert angle == pytest.approx(np.linalg.norm(r), abs=1e-12)


@pytest.mark.parametrize("family", ["lateral_shift", "closed_bend"])
def test_the_controllers_postures_close_and_their_interpolation_stays_within_a_tenth_mm(family):
    """Every knot is solved for closure; between knots the set-point is a spline,
    which the latch residual at the midpoints bounds (claim: closure under 1 mm; the
    set-point itself is within 0.1 mm). A straight line between the knots would leave
    about 1 mm near 60 deg."""
    model = ModelConfig()
    base = np.array(hexagon_posture(model).q)
    u = np.radians(np.linspace(-60, 60, 17))
    table = PostureTable(u, closed_bend_table(model, base, family, u))
    for q in table.q:
        assert latch_error(model, q) < 1e-9
    for a, b in zip(u[:-1], u[1:]):
        q_mid, _ = table.at(0.5 * (a + b))
        assert latch_error(model, q_mid) < 1e-4
    # Planted bug: the bend without the yaw joints' closure opens the latch by mm.
    q_open = base.copy()
    q_open[[1, 5, 9]] += math.radians(20)
    assert latch_error(model, q_open) > 1e-3


def test_config_errors_name_the_field():
    for item, field in (
        ("steering.family=twist", "steering.family"),
        ("steering.gains=[1,2]", "steering.gains"),
        ("steering.u_max_deg=95", "steering.u_max_deg"),
        ("steering.imu.module=L13", "steering.imu.module"),
        ("steering.table_knots=4", "steering.table_knots"),
        ("steering.mode=hover", "steering.mode"),
        ("steering.waypoints=[[1,2,3]]", "steering.waypoints[0]"),
    ):
        with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
            load_scenario(BALANCE, [item])


@pytest.fixture(scope="module")
def exact_sensors():
    """2 s with noiseless sensors and exact encoders: the estimate against the truth."""
    c = config(
        2.0,
        "steering.imu.orientation_noise_deg=0",
        "steering.imu.rate_noise=0",
        "steering.encoder_resolution_deg=0",
        "steering.encoder_velocity_resolution=0",
    )
    return run_scenario(c).timeseries


def test_estimated_lean_and_heading_equal_the_truth_with_exact_sensors(exact_sensors):
    """Two computations: the estimator's (IMU attitude of L01 and forward kinematics
    from the encoders) and the table's (every module's pose from the plant's state)."""
    df = exact_sensors.iloc[1:]
    assert np.abs(df.est_lean_deg - df.lean_deg).max() < 1e-6
    error = (df.est_heading_deg - df.heading_deg + 180) % 360 - 180
    assert np.abs(error).max() < 1e-6


def test_estimated_lean_rate_matches_the_derivative_of_the_lean(exact_sensors):
    """The gyro plus the normal's turning in the IMU frame against the central
    difference of the true lean (10 ms log): within 0.05 rad/s where the lean rate
    swings by about 1 rad/s."""
    df = exact_sensors
    t, lean = df.t.to_numpy(), np.radians(df.lean_deg.to_numpy())
    rate = np.gradient(lean, t)
    est = df.est_lean_rate.to_numpy()
    assert np.abs(rate).max() > 0.3  # the test sees motion
    assert np.abs(est[5:-5] - rate[5:-5]).max() < 0.05


def test_dead_reckoned_position_follows_the_com(exact_sensors):
    """Spin x rolling radius along the estimated heading against the CoM's path: within
    5 % of the distance rolled (the radius is the loop's perimeter over 2 pi)."""
    df = exact_sensors
    rolled = np.hypot(df.path_x.iloc[-1], df.path_y.iloc[-1])
    miss = np.hypot(df.est_x.iloc[-1] - df.path_x.iloc[-1], df.est_y.iloc[-1] - df.path_y.iloc[-1])
    assert rolled > 1.0
    assert miss < 0.05 * rolled


def test_the_controller_is_wired_only_to_the_robots_sensors():
    run = Run(config(0.05))
    diagram = run.station.diagram
    allowed = {"imu", "encoders", "tumble_estimator"}
    for (system, _), (source, _) in diagram.connection_map().items():
        if system.get_name() in ("tumble_estimator", "tumble_controller"):
            assert source.get_name() in allowed, (system.get_name(), source.get_name())


def test_the_controllers_output_changes_when_the_imu_noise_is_raised():
    """If it read the truth, the IMU's noise would not reach its bend."""
    quiet = run_scenario(config(0.6, "steering.imu.orientation_noise_deg=0.5")).timeseries
    noisy = run_scenario(config(0.6, "steering.imu.orientation_noise_deg=3.0")).timeseries
    assert np.abs(quiet.bend_deg - noisy.bend_deg).max() > 1.0


def test_the_controller_never_asks_the_pid_for_more_than_the_margin():
    """The controller alone, a 10 deg lean asking for the full bend at once (3000 deg/s):
    its set-points after one update, put through the posture PID's law
    kp (q_d - q) + kd (v_d - v) at the encoders' reading, stay within 0.8 x 10.6 N m.
    Planted bug: with an effort limit it never reaches (1e6 N m) the same step asks
    several times the real limit."""
    from pydrake.systems.analysis import Simulator

    from cobra_drake.systems.tumble_controller import TumbleController

    model = ModelConfig()
    base = np.array(hexagon_posture(model).q)
    u = np.radians(np.linspace(-60, 60, 17))
    table = PostureTable(u, closed_bend_table(model, base, "lateral_shift", u))
    kp, kd, limit = 60.0, 1.5, model.effort_limit

    def commanded(effort_limit):
        c = TumbleController(
            table,
            [12, 5, 0, 0, 0],
            0.01,
            u[-1],
            math.radians(3000),
            pid=(kp, kd),
            effort_limit=effort_limit,
        )
        sim = Simulator(c)
        context = sim.get_mutable_context()
        c.GetInputPort("estimate").FixValue(context, [math.radians(10), 0, 0, 0, 3, 0, 0])
        c.GetInputPort("joint_position").FixValue(context, base)
        c.GetInputPort("joint_velocity").FixValue(context, np.zeros(11))
        sim.AdvanceTo(0.015)  # one update (at 0 and 0.01 s)
        x_d = c.GetOutputPort("desired_state").Eval(context)
        return np.abs(kp * (x_d[:11] - base) + kd * x_d[11:]).max()

    assert commanded(limit) <= 0.8 * limit + 1e-9
    assert commanded(1e6) > 2 * limit


def test_the_commanded_torque_stays_within_the_effort_limit_in_a_run():
    """Before the drive's clamp, from the logs: kp (q_d - q) + kd (v_d - v)."""
    df = run_scenario(config(1.5)).timeseries
    assert df.commanded_torque.max() <= ModelConfig().effort_limit
    assert df.latch_error.max() < 1e-3
