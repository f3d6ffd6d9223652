"""The tumbling controller (steering:): its sensors, its estimator, its postures, its
torque budget, and what it does to the rolling loop (docs/steering.md)."""

import math
from pathlib import Path

import numpy as np
import pytest

from cobra_drake.config import ModelConfig, load_scenario
from cobra_drake.errors import ConfigError
from cobra_drake.kinematics import loop_normal
from cobra_drake.robot.plant import cobra_parts, latch_frames, make_plant
from cobra_drake.robot.posture import closed_bend_table, hexagon_posture
from cobra_drake.run.runner import Run, run_scenario
from cobra_drake.systems import tumble_estimator as TE
from cobra_drake.systems.robot_sensors import rotation_from_vector
from cobra_drake.systems.tumble_controller import PostureTable
from cobra_drake.systems.tumble_estimator import heading_of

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
        ("steering.gains_near=[1]", "steering.gains_near"),
        ("steering.schedule_lean_deg=[5,2]", "steering.schedule_lean_deg"),
        ("steering.rate_gains=[1,2,3]", "steering.rate_gains"),
        ("steering.excitation_deg=-1", "steering.excitation_deg"),
        ("steering.excitation_period=0", "steering.excitation_period"),
        ("steering.phase_pattern=zigzag", "steering.phase_pattern"),
        ("steering.phase_source=camera", "steering.phase_source"),
    ):
        with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
            load_scenario(BALANCE, [item])


EXACT = [
    "steering.imu.orientation_noise_deg=0",
    "steering.imu.rate_noise=0",
    "steering.encoder_resolution_deg=0",
    "steering.encoder_velocity_resolution=0",
]


@pytest.fixture(scope="module")
def exact_run():
    """1 s of the balance scenario with noiseless sensors and exact encoders, stopped
    mid-weave (the bend moving)."""
    run = Run(config(1.0, *EXACT))
    run.advance(1.0)
    return run


def truth_from_plant(run):
    """Lean, heading (rad) and lean rate (rad/s) from the plant's own state: every
    module's centre and velocity, the loop normal's derivative by a finite step along
    them (no sensor, no encoder)."""
    station = run.station
    plant = station.plant
    context = plant.GetMyContextFromRoot(run.root)
    p = np.array([plant.EvalBodyPoseInWorld(context, b).translation() for b in station.bodies])
    v = np.array(
        [plant.EvalBodySpatialVelocityInWorld(context, b).translational() for b in station.bodies]
    )
    R = station.X_WG.rotation().matrix()
    n = loop_normal(p)
    h = 1e-6
    dn = (loop_normal(p + h * v) - loop_normal(p - h * v)) / (2 * h)
    lean = math.asin(n @ R[:, 2])
    return lean, heading_of(n, R)[0], (dn @ R[:, 2]) / math.cos(lean)


def test_estimated_lean_heading_and_lean_rate_match_the_plants_own(exact_run):
    """Two computations at one instant: the estimator's (IMU attitude of L01 and forward
    kinematics from the encoders; the lean rate from the gyro plus the normal's turning
    in the IMU frame at the encoders' speeds) and the plant's (every module's pose and
    velocity). All agree to round-off and finite-difference error."""
    estimator = exact_run.station.diagram.GetSubsystemByName("tumble_estimator")
    context = estimator.GetMyContextFromRoot(exact_run.root)
    est = estimator.measure(context)
    lean, heading, lean_rate = truth_from_plant(exact_run)
    assert abs(lean) > math.radians(2)  # it leans: the test sees something
    assert est[TE.LEAN] == pytest.approx(lean, abs=1e-9)
    assert est[TE.HEADING] == pytest.approx(heading, abs=1e-9)
    assert abs(lean_rate) > 0.2
    assert est[TE.LEAN_RATE] == pytest.approx(lean_rate, abs=1e-5)


def test_dead_reckoned_distance_follows_the_com():
    """Spin x rolling radius (the loop's perimeter over 2 pi) against the CoM's path
    length: within 2 %; the end point within 10 % of the distance (the CoM weaves about
    the travel direction)."""
    df = run_scenario(config(2.0, *EXACT)).timeseries
    rolled = np.hypot(np.diff(df.path_x), np.diff(df.path_y)).sum()
    reckoned = np.hypot(np.diff(df.est_x), np.diff(df.est_y)).sum()
    assert rolled > 1.0
    assert reckoned == pytest.approx(rolled, rel=0.02)
    miss = np.hypot(df.est_x.iloc[-1] - df.path_x.iloc[-1], df.est_y.iloc[-1] - df.path_y.iloc[-1])
    assert miss < 0.1 * rolled


def test_the_controller_is_wired_only_to_the_robots_sensors():
    run = Run(config(0.05))
    diagram = run.station.diagram
    allowed = {"imu", "encoders", "tumble_estimator"}
    for (system, _), (source, _) in diagram.connection_map().items():
        if system.get_name() in ("tumble_estimator", "tumble_controller"):
            assert source.get_name() in allowed, (system.get_name(), source.get_name())


def test_the_controllers_output_changes_when_the_imu_noise_is_raised():
    """If it read the truth, the IMU's noise would not reach its bend."""
    upright = "initial.lateral_tilt_deg=0"  # small bends: not at the rate or amplitude limit
    quiet = run_scenario(config(0.6, upright, "steering.imu.orientation_noise_deg=0.5"))
    noisy = run_scenario(config(0.6, upright, "steering.imu.orientation_noise_deg=3.0"))
    quiet, noisy = quiet.timeseries, noisy.timeseries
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
        c.GetInputPort("estimate").FixValue(context, [math.radians(10), 0, 0, 0, 3, 0, 0, 7, 0])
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


def test_steer_map_command_writes_its_table(tmp_path):
    """One open-loop case through the sweep runner: the CSV has the map's columns, the
    bend really was applied (the settled lean moved off zero), the torque is a torque."""
    import pandas as pd

    from cobra_drake.cli.main import main

    out = tmp_path / "map"
    code = main(
        [
            "steer-map",
            "scenarios/paper_tumble.yaml",
            "--out",
            str(out),
            "--grid",
            "steering.family=lateral_shift;steering.bend_deg=30;slope=10",
            "--set",
            "duration=4.0",
            "--set",
            "initial.spin_rate=3.2",
            "--workers",
            "1",
        ]
    )
    assert code == 0
    table = pd.read_csv(out / "steer_map.csv")
    assert len(table) == 1
    row = table.iloc[0]
    assert row.family == "lateral_shift" and row.bend_deg == 30 and row.slope_deg == 10
    assert row.settled_lean_deg > 1.0  # a positive bend leans the loop positive (the map)
    assert 0 < row.peak_joint_torque < 20
    assert (out / "figures" / "steer_map.png").exists()


def test_the_recording_draws_the_commanded_heading():
    run = Run(load_scenario("scenarios/steer_tumble.yaml", ["duration=0.05"]), record=True)
    run.advance(0.05)
    result = run.collect()
    assert result.recording_html
    assert run.meshcat.HasPath("/steering/heading_command/shaft")
    assert run.meshcat.HasPath("/steering/heading_command/tip")


def test_waypoints_are_steered_to_in_order_and_passed_within_the_radius_or_along_the_leg():
    from cobra_drake.systems.tumble_controller import TumbleController

    table = PostureTable(np.array([-1.0, 0.0, 1.0]), np.zeros((3, 11)))
    c = TumbleController(table, [0] * 5, 0.01, 0.5, 1.0, waypoints=[[10, 0], [20, 10]])
    heading, k = c.heading_command(0.0, 0.0, 3.0, 0)
    assert k == 0 and heading == pytest.approx(math.atan2(-3.0, 10.0))
    _, k = c.heading_command(0.0, 9.5, 0.5, 0)  # within 1 m
    assert k == 1
    _, k = c.heading_command(0.0, 10.5, 3.0, 0)  # 3 m off, but past it along the leg
    assert k == 1
    heading, k = c.heading_command(0.0, 21.0, 10.0, 1)  # the course is done
    assert k == 2 and heading == pytest.approx(math.atan2(10.0, 10.0))
    steps = TumbleController(table, [0] * 5, 0.01, 0.5, 1.0, heading_steps=[(2.0, 0.5)])
    assert steps.heading_command(1.0, 0, 0, 0)[0] == 0.5


def test_along_the_legs_the_command_is_the_line_of_sight_and_closes_the_error_as_theory_says():
    """`waypoint_path: legs` with lookahead D: on a straight leg the bearing to the point D
    ahead is the leg's direction chi less atan(e / D) (e: cross-track error, + left of
    the leg), by hand on a leg at 45 deg. A point moving at v along its command then has
    de/dt = -v e / sqrt(e^2 + D^2), whose solution is F(e) = F(e0) - v t with F(e) =
    sqrt(e^2 + D^2) - D ln((D + sqrt(e^2 + D^2)) / e); RK4 of the controller's own command
    against that closed form. Near a waypoint, where pursuit turns almost square to the
    leg, the carrot is already on the next leg (by hand)."""
    from cobra_drake.systems.tumble_controller import TumbleController

    table = PostureTable(np.array([-1.0, 0.0, 1.0]), np.zeros((3, 11)))
    course, D = [[10.0, 0.0], [60.0, 50.0]], 4.0
    kw = dict(waypoints=course, waypoint_path="legs", waypoint_lookahead=D)
    los = TumbleController(table, [0] * 5, 0.01, 0.5, 1.0, **kw)
    chi, u, n = math.pi / 4, np.array([1, 1]) / math.sqrt(2), np.array([-1, 1]) / math.sqrt(2)
    for along, e in [(3.0, 2.0), (20.0, -1.5), (40.0, 0.0)]:
        x, y = np.array(course[0]) + along * u + e * n
        heading, k = los.heading_command(0.0, x, y, 1)
        assert k == 1 and heading == pytest.approx(chi - math.atan(e / D), abs=1e-12)

    v, dt, e0 = 1.2, 0.01, 3.0

    def velocity(p):
        h = los.heading_command(0.0, p[0], p[1], 1)[0]
        return v * np.array([math.cos(h), math.sin(h)])

    def F(e):
        r = math.hypot(e, D)
        return r - D * math.log((D + r) / e)

    p = np.array(course[0]) + 1.0 * u + e0 * n
    for step in range(1, 2001):  # 20 s, 24 m along a 71 m leg
        k1 = velocity(p)
        k2 = velocity(p + 0.5 * dt * k1)
        k3 = velocity(p + 0.5 * dt * k2)
        k4 = velocity(p + dt * k3)
        p = p + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if step % 500 == 0:
            e = float(n @ (p - np.array(course[0])))
            assert F(e) == pytest.approx(F(e0) - v * step * dt, abs=1e-7)
    assert 0 < e < 0.05  # closed from 3 m without crossing the leg

    pursuit = TumbleController(table, [0] * 5, 0.01, 0.5, 1.0, waypoints=course)
    near = (8.8, 1.5)  # 1.9 m from the first waypoint, 1.5 m left of its leg
    assert abs(pursuit.heading_command(0.0, *near, 0)[0]) > math.radians(50)
    # nearest point (8.8, 0); D = 4 m on: 2.8 m into the 45 deg leg, at (10, 0) + 2.8 u
    carrot = np.array([10.0, 0.0]) + 2.8 * u
    expected = math.atan2(carrot[1] - near[1], carrot[0] - near[0])
    assert los.heading_command(0.0, *near, 0)[0] == pytest.approx(expected, abs=1e-12)
    # the station passes the settings on: the first leg, to (13, 4), from (5, 0.5)
    overrides = ["steering.waypoint_path=legs", "steering.waypoint_lookahead=4.0"]
    scenario = load_scenario("scenarios/waypoints.yaml", overrides)
    station = Run(scenario).station.diagram.GetSubsystemByName("tumble_controller")
    e = (-4 * 5 + 13 * 0.5) / math.hypot(4, 13)
    assert station.heading_command(0.0, 5.0, 0.5, 0)[0] == pytest.approx(
        math.atan2(4, 13) - math.atan(e / 4)
    )


def test_the_spline_path_passes_through_the_waypoints_without_corners():
    """`waypoint_path: spline`: the polyline passes through the start and every waypoint,
    its pieces are under 6 cm (one per 5 cm of chord) and turn by under 0.5 deg each (no
    corner) and by almost none at its two ends (natural), it carries on straight past
    the last; for waypoints on one line it is that line, and the command the line of
    sight of the legs."""
    from cobra_drake.systems.tumble_controller import TumbleController, WaypointPath

    course = [[13.0, 4.0], [27.0, 0.0], [40.0, 8.0]]
    path = WaypointPath(course, "spline")
    knots = np.vstack([[0.0, 0.0], course])
    for knot in knots:
        assert np.hypot(*(path.points - knot).T).min() < 1e-9
    pieces = np.diff(path.points[:-1], axis=0)
    assert np.hypot(*pieces.T).max() < 0.06
    turns = np.diff(np.unwrap(np.arctan2(pieces[:, 1], pieces[:, 0])))
    assert np.abs(turns).max() < math.radians(0.5)
    # natural: no curvature at the two ends (the turn per piece goes to 0 there)
    assert max(abs(turns[0]), abs(turns[-1])) < 0.02 * np.abs(turns).max()
    assert 20 < math.degrees(np.abs(np.arctan2(pieces[:, 1], pieces[:, 0])).max()) < 60
    assert path.s[-1] > 1000.0
    table = PostureTable(np.array([-1.0, 0.0, 1.0]), np.zeros((3, 11)))
    line = [[10.0, 5.0], [20.0, 10.0]]
    both = [
        TumbleController(table, [0] * 5, 0.01, 0.5, 1.0, waypoints=line, waypoint_path=shape)
        for shape in ("spline", "legs")
    ]
    for x, y in [(3.0, 0.5), (12.0, 7.5), (18.0, 8.0)]:
        chi = math.atan2(1, 2)
        e = -math.sin(chi) * x + math.cos(chi) * y
        for c in both:
            assert c.heading_command(0.0, x, y, 0)[0] == pytest.approx(
                chi - math.atan(e / 4.0), abs=1e-9
            )


def test_the_spline_can_leave_the_start_the_way_the_loop_rolls_off():
    """`waypoint_start: heading`: the spline leaves (0, 0) along initial.heading_deg
    (its first piece's direction, to the turn of one 5 cm piece), still through every
    waypoint and natural at the far end; the station builds the controller's path that
    way. Natural, the first piece points 27 deg off the fall line."""
    from cobra_drake.station.steering import waypoint_start
    from cobra_drake.systems.tumble_controller import WaypointPath

    course = [[13.0, 4.0], [27.0, 0.0], [40.0, 8.0]]

    def first_direction(path):
        d = path.points[1] - path.points[0]
        return math.atan2(d[1], d[0])

    assert math.degrees(first_direction(WaypointPath(course, "spline"))) > 20
    for start in (0.0, math.radians(-15)):
        path = WaypointPath(course, "spline", start=start)
        assert first_direction(path) == pytest.approx(start, abs=0.01)
        for knot in course:
            assert np.hypot(*(path.points - knot).T).min() < 1e-9
        pieces = np.diff(path.points[:-1], axis=0)
        turns = np.diff(np.unwrap(np.arctan2(pieces[:, 1], pieces[:, 0])))
        assert abs(turns[-1]) < 0.02 * np.abs(turns).max()
    overrides = ["steering.waypoint_path=spline", "steering.waypoint_start=heading"]
    config = load_scenario("scenarios/waypoints.yaml", [*overrides, "initial.heading_deg=-15"])
    assert waypoint_start(config) == pytest.approx(math.radians(-15))
    station = Run(config).station
    controller = station.diagram.GetSubsystemByName("tumble_controller")
    # at the start, on the path: the carrot 4 m ahead on a path leaving along -15 deg
    carrot = WaypointPath(course, "spline", start=math.radians(-15)).at(4.0)
    assert controller.heading_command(0.0, 0.0, 0.0, 0)[0] == pytest.approx(
        math.atan2(carrot[1], carrot[0]), abs=1e-12
    )
    natural = load_scenario("scenarios/waypoints.yaml", overrides[:1])
    assert waypoint_start(natural) is None


def test_the_tangent_aim_closes_the_error_on_a_curve_as_on_a_line_where_the_carrot_cuts():
    """On a circle of radius R (legs through its points every 0.25 m), a point moving at v
    along its command, RK4: with `waypoint_aim: tangent` (the path's direction less
    atan(e / D)) de/dt = -v e / sqrt(e^2 + D^2) as on a line, so e(t) solves F(e) = F(e0)
    - v t (test_along_the_legs_...); the carrot D m ahead instead settles inside, where
    its bearing is the point's own heading: radius R cos(D / R), e = R (1 - cos(D / R)).
    The legs' chords are within 0.25^2 / 8R = 0.5 mm of the circle. On a straight leg
    the two aims are one command; the station passes the aim on."""
    from scipy.optimize import brentq

    from cobra_drake.systems.tumble_controller import TumbleController, WaypointPath

    R, D, v, dt = 15.0, 6.0, 1.2, 0.01
    theta = np.arange(1, int(1.5 * math.pi * R / 0.25)) * 0.25 / R
    path = WaypointPath(np.c_[R * np.sin(theta), R * (1 - np.cos(theta))], "legs")

    def F(e):
        r = math.hypot(e, D)
        return r - D * math.log((D + r) / e)

    def run(aim, e0, seconds):
        p, es = np.array([0.0, e0]), []
        for step in range(1, int(round(seconds / dt)) + 1):
            ks = [np.zeros(2)]
            for a in (0.0, 0.5, 0.5, 1.0):
                h = aim(p + a * dt * ks[-1], D)
                ks.append(v * np.array([math.cos(h), math.sin(h)]))
            p = p + dt / 6 * (ks[1] + 2 * ks[2] + 2 * ks[3] + ks[4])
            es.append((step * dt, R - math.hypot(p[0], p[1] - R)))  # + inside (left)
        return es

    e0 = 2.0
    for t, e in run(path.tangent_heading, e0, 20.0)[99::100]:
        expected = brentq(lambda x, t=t: F(x) - (F(e0) - v * t), 1e-9, e0)
        assert e == pytest.approx(expected, abs=1e-3), t
    assert abs(e) < 0.05  # closed on the curve
    settled = R * (1 - math.cos(D / R))  # 1.18 m inside
    assert run(path.heading, 0.0, 40.0)[-1][1] == pytest.approx(settled, abs=1e-3)

    line = WaypointPath([[10.0, 5.0], [20.0, 10.0]], "legs")
    for p in [(3.0, 0.5), (12.0, -7.5)]:
        assert line.tangent_heading(p, D) == pytest.approx(line.heading(p, D), abs=1e-12)
    table = PostureTable(np.array([-1.0, 0.0, 1.0]), np.zeros((3, 11)))
    course = [[13.0, 4.0], [27.0, 0.0], [40.0, 8.0]]
    kw = dict(waypoints=course, waypoint_path="spline", waypoint_lookahead=D)
    tangent = TumbleController(table, [0] * 5, 0.01, 0.5, 1.0, waypoint_aim="tangent", **kw)
    spline = WaypointPath(course, "spline")
    near = np.array([12.0, 5.0])
    assert tangent.heading_command(0.0, *near, 0)[0] == spline.tangent_heading(near, D)
    overrides = [
        "steering.waypoint_path=spline",
        f"steering.waypoint_lookahead={D}",
        "steering.waypoint_aim=tangent",
    ]
    station = Run(load_scenario("scenarios/waypoints.yaml", overrides)).station
    controller = station.diagram.GetSubsystemByName("tumble_controller")
    assert controller.heading_command(0.0, 20.0, 1.0, 1)[0] == pytest.approx(
        spline.tangent_heading((20.0, 1.0), D, 1), abs=1e-12
    )


def test_the_gain_schedule_blends_linearly_between_its_leans():
    from cobra_drake.systems.tumble_controller import TumbleController

    table = PostureTable(np.array([-1.0, 0.0, 1.0]), np.zeros((3, 11)))
    far, near = np.array([12.0, 5, 0, 0, 0]), np.array([0.0, 2, 0, 0, 0])
    c = TumbleController(table, far, 0.01, 0.5, 1.0, gains_near=near, schedule=(0.02, 0.06))
    assert np.allclose(c.gains_at(0.01), near)
    assert np.allclose(c.gains_at(-0.04), 0.5 * (near + far))
    assert np.allclose(c.gains_at(0.1), far)
    assert np.allclose(TumbleController(table, far, 0.01, 0.5, 1.0).gains_at(0.0), far)


def test_lean_model_identification_recovers_a_known_linear_system_and_lqr_stabilizes_it():
    """Synthetic runs of a known model (lean: an unstable mode and the turn coupling,
    like the loop's weave) with a random bend: least squares recovers the coefficients,
    and the LQR of the recovered model makes the true closed loop stable."""
    import pandas as pd

    from cobra_drake.analysis.lean_model import LeanModel, identify_lean_model, lqr_gains

    truth = LeanModel(4.0, -0.2, 2.0, 1.5, 0.5, -5.0, -0.6, 0.3, 1.0, 1.0, 0)
    A, B = truth.matrices()
    rng = np.random.default_rng(3)
    dt, runs = 0.001, []
    for _ in range(3):
        z = np.zeros(5)
        u, rows = 0.0, []
        K_hold = np.array([8.0, 3.0, 0, 0, 0])  # keeps the synthetic loop in range
        for k in range(6000):
            if k % 300 == 0:
                u_ext = rng.uniform(-0.3, 0.3)
            u = u_ext - K_hold @ z
            if k % 10 == 0:
                rows.append((k * dt, math.degrees(z[0]), math.degrees(z[2]), math.degrees(u)))
            z = z + dt * (A @ z + B[:, 0] * u)
        runs.append(pd.DataFrame(rows, columns=["t", "lean_deg", "heading_deg", "bend_deg"]))
    fit = identify_lean_model(runs, max_lean_deg=90.0, window=9)
    # (The two small cross terms a_dphi and c_phi are not resolved to 10 %.)
    for name in ("a_phi", "a_r", "b", "c_dphi", "c_r", "d"):
        assert getattr(fit, name) == pytest.approx(getattr(truth, name), rel=0.1, abs=0.05), name
    K = lqr_gains(fit, [10, 1, 1, 0.1, 0.1], 1.0)
    assert np.all(np.linalg.eigvals(A - B @ K[None, :]).real < 0)


def test_from_a_5_deg_lean_the_controller_outlasts_the_passive_loop():
    """The claim the controller does meet (docs/steering.md): from a 5 deg lean on 10
    deg the passive loop passes 45 deg within 2 s (1.3 s measured); the controlled one
    (the scenario's curvature law) is still below 45 deg at 4 s (measured: up for 30 s
    with IMU seeds 1 and 2, fell at 12.3 s with seed 3)."""
    passive = run_scenario(config(2.0, "steering.enabled=false")).timeseries
    assert np.abs(passive.tilt_deg).max() > 45
    controlled = run_scenario(config(4.0)).timeseries
    assert np.abs(controlled.lean_deg).max() < 45


def test_a_steering_run_writes_its_path_and_heading_figures(tmp_path):
    """`simulate` of the waypoint course writes figures/path.png and
    figures/heading_and_lean.png beside the table, which carries the columns they plot."""
    import pandas as pd

    from cobra_drake.cli.main import main

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "waypoints.yaml"
    out = tmp_path / "run"
    code = main(
        ["simulate", str(scenario), "--out", str(out), "--quiet"]
        + ["--set", "duration=0.5", "--set", "output.recording=false"]
    )
    assert code == 0
    for name in ("path.png", "heading_and_lean.png"):
        assert (out / "figures" / name).stat().st_size > 10_000, name
    df = pd.read_csv(out / "timeseries.csv")
    for column in ("path_x", "path_y", "est_x", "heading_deg", "heading_command_deg", "lean_deg"):
        assert df[column].notna().all(), column


def test_the_path_figure_draws_the_path_followed_through_the_waypoints():
    """With `waypoint_path: spline` the add-on's path figure draws the spline it follows
    (through every waypoint, up to just past the course), with pursuit none."""
    import pandas as pd

    from cobra_drake.station.steering import Steering

    df = pd.DataFrame({"path_x": [0.0, 20.0], "path_y": [0.0, 1.0]})
    df = df.assign(est_x=df.path_x, est_y=df.path_y)
    lines = {}
    for shape in ("spline", "pursuit"):
        scenario = load_scenario("scenarios/waypoints.yaml", [f"steering.waypoint_path={shape}"])
        (_, draw), _ = Steering(scenario).figures(scenario, df)
        ax = draw().axes[0]
        lines[shape] = [ln for ln in ax.get_lines() if ln.get_label() == "path followed"]
    assert not lines["pursuit"] and len(lines["spline"]) == 1
    xy = np.array(lines["spline"][0].get_xydata())
    for w in scenario.steering.waypoints:
        assert np.hypot(*(xy - w).T).min() < 1e-9
    assert 40.0 <= xy[:, 0].max() <= 42.0


def test_the_estimated_contacting_module_is_the_plants_lowest(exact_run):
    """The contact phase from the IMU's attitude and the encoders against the plant's
    own module positions: the lowest module along the slope normal, and the phase (the
    downward direction about the loop normal) points at it within half a module's
    angle. After 1 s the loop has rolled off its starting module (the test sees a
    change). Planted bug: the module positions read in the IMU frame, not turned into
    the world by the attitude, give another module."""
    station = exact_run.station
    plant = station.plant
    context = plant.GetMyContextFromRoot(exact_run.root)
    p = np.array([plant.EvalBodyPoseInWorld(context, b).translation() for b in station.bodies])
    z = station.X_WG.rotation().matrix()[:, 2]
    lowest = int(np.argmin(p @ z)) + 1
    estimator = station.diagram.GetSubsystemByName("tumble_estimator")
    est = estimator.measure(estimator.GetMyContextFromRoot(exact_run.root))
    assert lowest != station.config.initial.resting_side * 2 + 1  # it has rolled on
    assert int(est[TE.CONTACT_MODULE]) == lowest
    n = loop_normal(p)
    r = p - p.mean(axis=0)
    e1 = r[0] - (r[0] @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    angles = np.arctan2(r @ e2, r @ e1) % (2 * math.pi)
    gap = abs((angles[lowest - 1] - est[TE.PHASE] + math.pi) % (2 * math.pi) - math.pi)
    assert gap < math.radians(15 + 1)
    q = exact_run.station.diagram.GetSubsystemByName("encoders").GetOutputPort("position")
    p_I = estimator.shape_in_imu_frame(q.Eval(q.get_system().GetMyContextFromRoot(exact_run.root)))
    assert estimator.contact_phase(p_I, loop_normal(p_I))[0] != lowest


def test_the_phase_scheduled_bend_moves_only_while_its_sides_touch():
    """Open loop, the fold (J02, J08) scheduled on the sides of J02 and J08
    (`sides_1_4`: modules L02, L03, L08, L09): while another module is the lowest the
    controller takes the bend back toward none (never further), and while those touch
    it bends to the full 10 deg."""
    df = run_scenario(
        config(
            2.5,
            "initial.lateral_tilt_deg=0",
            "steering.mode=open_loop",
            "steering.bend_deg=10",
            "steering.family=fold",
            "steering.phase_pattern=sides_1_4",
        )
    ).timeseries
    on = df.est_lowest_module.isin([2, 3, 8, 9]).to_numpy()
    bend = df.bend_deg.abs().to_numpy()
    # The command follows the contact of the estimate one update (10 ms) later.
    grows = bend[1:] - bend[:-1]
    assert grows[~on[:-1]].max() < 1e-9
    assert grows[on[:-1]].max() > 1.0
    assert bend[1:][on[:-1]].max() == pytest.approx(10.0)
    assert bend[1:][~on[:-1]].min() == 0.0


def test_the_observers_contact_as_phase_needs_them_online():
    """With observer.after_run (the default) the observers are computed after the run
    and cannot time a bend: a one-line error naming the field. Online, the controller's
    contact input comes from the centroidal observer."""
    with pytest.raises(ConfigError, match="steering.phase_source"):
        load_scenario(BALANCE, ["steering.phase_source=observer", "observer.enabled=true"])
    run = Run(
        config(
            0.02,
            "steering.phase_source=observer",
            "steering.phase_pattern=alternate",
            "observer.enabled=true",
            "observer.after_run=false",
            "observer.generalized=false",
        )
    )
    run.advance(0.02)
    diagram = run.station.diagram
    sources = {
        system.get_input_port(index).get_name(): source.get_name()
        for (system, index), (source, _) in diagram.connection_map().items()
        if system.get_name() == "tumble_controller"
    }
    assert sources["contact_module"] == "centroidal_observer"


def test_the_prbs_is_plus_or_minus_its_amplitude_switching_only_on_its_period():
    from cobra_drake.systems.tumble_controller import TumbleController

    table = PostureTable(np.array([-1.0, 0.0, 1.0]), np.zeros((3, 11)))
    c = TumbleController(table, [0] * 5, 0.01, 0.5, 1.0, start=1.0, excitation=(0.2, 0.25, 4))
    assert c.excitation_at(0.5) == 0.0  # before the start
    t = np.arange(1.0, 6.0, 0.01)
    e = np.array([c.excitation_at(x) for x in t])
    assert set(np.round(e, 12)) == {-0.2, 0.2}
    switches = t[1:][np.diff(e) != 0] - 1.0
    assert np.allclose(switches / 0.25, np.round(switches / 0.25), atol=1e-6)
    again = TumbleController(table, [0] * 5, 0.01, 0.5, 1.0, start=1.0, excitation=(0.2, 0.25, 4))
    assert [again.excitation_at(x) for x in t] == list(e)  # a function of (seed, index)


def test_the_rate_model_is_identified_and_its_lqr_stabilises_it():
    """A known model with the bend's rate as an input (the wrong-way start, b_rate < 0)
    driven by a PRBS bend: the fit recovers b and b_rate, and the rate law's LQR
    (bend a state, its rate the input) makes the true closed loop stable. Planted bug:
    fitted without the rate term, b_rate is lost (0)."""
    import pandas as pd

    from cobra_drake.analysis.lean_model import LeanModel, identify_lean_model, rate_lqr_gains

    truth = LeanModel(4.0, 0.5, 2.0, 1.5, 0.5, -5.0, -0.3, 0.2, 1, 1, 0, b_rate=-0.4, d_rate=0)
    A, B = truth.rate_matrices()
    rng = np.random.default_rng(5)
    dt, runs = 0.001, []
    for _ in range(3):
        x, rows = np.zeros(6), []
        for k in range(6000):
            if k % 200 == 0:
                target = rng.choice([-0.2, 0.2])
            # A fast bend toward the PRBS less a lean feedback that keeps it in range.
            v = float(np.clip(30.0 * (target - 8.0 * x[0] - 3.0 * x[1] - x[5]), -3, 3))
            if k % 10 == 0:
                rows.append((k * dt, math.degrees(x[0]), math.degrees(x[2]), math.degrees(x[5])))
            x = x + dt * (A @ x + B[:, 0] * v)
        runs.append(pd.DataFrame(rows, columns=["t", "lean_deg", "heading_deg", "bend_deg"]))
    fit = identify_lean_model(runs, max_lean_deg=90.0, window=9, with_rate=True)
    assert fit.b == pytest.approx(truth.b, rel=0.15)
    assert fit.b_rate == pytest.approx(truth.b_rate, rel=0.25)
    assert identify_lean_model(runs, max_lean_deg=90.0, window=9).b_rate == 0.0
    K = rate_lqr_gains(fit, [10, 1, 1, 0.1, 0.1, 1], 1.0)
    assert np.all(np.linalg.eigvals(A - B @ K[None, :]).real < 0)


def test_the_curvature_law_asks_for_the_turn_that_holds_the_lean_at_the_loops_speed():
    """Steer into the lean: the curvature that holds a lean phi against gravity at speed
    v is g phi / v^2, so with the family's turn per radian of bend kappa_u the bend is
    g phi / (v^2 kappa_u): a quarter at twice the spin. Planted bug: the plain law's bend
    does not depend on the speed."""
    from pydrake.systems.analysis import Simulator

    from cobra_drake.systems.tumble_controller import TumbleController

    table = PostureTable(np.array([-1.0, 0.0, 1.0]), np.zeros((3, 11)))

    def bend(spin, curvature):
        c = TumbleController(
            table, [1, 0, 0, 0, 0], 0.01, 1.0, 1e3, effort_limit=1e9, curvature=curvature
        )
        sim = Simulator(c)
        context = sim.get_mutable_context()
        c.GetInputPort("estimate").FixValue(context, [0.02, 0, 0, 0, spin, 0, 0, 7, 0])
        c.GetInputPort("joint_position").FixValue(context, np.zeros(11))
        c.GetInputPort("joint_velocity").FixValue(context, np.zeros(11))
        sim.AdvanceTo(0.005)  # the first update, at 0
        return c.GetOutputPort("command").Eval(context)[0]

    kappa_u, radius = 0.25, 0.4
    slow, fast = bend(3.0, (kappa_u, radius)), bend(6.0, (kappa_u, radius))
    assert slow == pytest.approx(-9.81 * 0.02 / ((3.0 * radius) ** 2 * kappa_u), rel=1e-9)
    assert fast == pytest.approx(slow / 4, rel=1e-9)
    assert bend(3.0, None) == bend(6.0, None) == pytest.approx(-0.02)


def test_the_phased_steer_map_grid_is_every_family_and_pattern_and_each_case_is_valid():
    """`steer-map --phased`: the grid names scenario fields, and every case (with the
    open-loop settings every steer-map case gets) is a valid scenario."""
    from cobra_drake.config.loading import config_from_tree, read_tree
    from cobra_drake.config.schema import STEERING_FAMILIES, STEERING_PHASE_PATTERNS
    from cobra_drake.studies import sweeps
    from cobra_drake.studies.steer_map import OPEN_LOOP, PHASED_GRID

    grid = sweeps.parse_grid(PHASED_GRID)
    assert set(grid["steering.family"]) == set(STEERING_FAMILIES)
    assert set(grid["steering.phase_pattern"]) == set(STEERING_PHASE_PATTERNS)
    base = read_tree("scenarios/paper_tumble.yaml")
    cases = sweeps.make_cases(base, grid, "simulate", OPEN_LOOP)
    assert len(cases) == 3 * len(STEERING_PHASE_PATTERNS) * 2
    for case in cases:
        config = config_from_tree(sweeps.case_tree(case))
        assert config.steering.phase_pattern == case["params"]["steering.phase_pattern"]
