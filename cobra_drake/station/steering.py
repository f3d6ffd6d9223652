"""Steering and balancing the tumble by posture, as an add-on (`steering:`;
docs/steering.md): the robot's own sensors (an IMU on one module, the joints'
encoders), the estimator of lean, heading and spin built only from them, and the
tumbling controller whose set-points (closed postures of one bend family) replace the
constant posture at the posture PID's input."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.primitives import LogVectorOutput

from cobra_drake.config import ScenarioConfig
from cobra_drake.config.schema import STEERING_PHASE_PATTERNS
from cobra_drake.errors import ConfigError
from cobra_drake.kinematics import loop_normals
from cobra_drake.robot.model import JOINT_NAMES, MODULE_NAMES, YAW_JOINTS, modules
from cobra_drake.robot.posture import closed_bend_table
from cobra_drake.station.addon import AddOn
from cobra_drake.station.steering_figures import heading_and_lean_figure, path_figure
from cobra_drake.systems import tumble_controller as TC
from cobra_drake.systems import tumble_estimator as TE
from cobra_drake.systems.heading_marker import HeadingMarker
from cobra_drake.systems.robot_sensors import JointEncoders, NoisyImu
from cobra_drake.systems.tumble_controller import PostureTable, TumbleController, WaypointPath
from cobra_drake.systems.tumble_estimator import TumbleEstimator, heading_of, rolling_radius


def posture_table(config: ScenarioConfig, base) -> PostureTable:
    """The controller's closed postures of `steering.family` across +-u_max, around the
    rolling posture `base` (rad)."""
    s = config.steering
    u = np.linspace(-1.0, 1.0, s.table_knots) * math.radians(s.u_max_deg)
    return PostureTable(u, closed_bend_table(config.model, np.asarray(base), s.family, u))


def waypoint_start(config: ScenarioConfig) -> float | None:
    """The direction (rad) the waypoints' spline leaves the start along: the loop's initial
    heading with `steering.waypoint_start` "heading", else None (natural)."""
    if config.steering.waypoint_start == "heading":
        return math.radians(config.initial.heading_deg)
    return None


def planned_path(config: ScenarioConfig) -> WaypointPath | None:
    """The path the controller steers along (`steering.waypoint_path` legs or spline
    through the waypoints), or None (pursuit, or no waypoints)."""
    s = config.steering
    if not s.waypoints or s.waypoint_path == "pursuit":
        return None
    return WaypointPath(s.waypoints, s.waypoint_path, start=waypoint_start(config))


def true_headings(positions: np.ndarray, R_WG) -> np.ndarray:
    """Heading (rad, unwrapped) of the loop through module centres (samples, 12, 3)."""
    R = np.asarray(R_WG.matrix())
    normals = loop_normals(positions)
    return np.unwrap([heading_of(n, R)[0] for n in normals])


class Steering(AddOn):
    """Adds "imu", "encoders", "tumble_estimator", "tumble_controller" (its
    `desired_state` fills the station's set-point slot) and the loggers
    "steering_estimate_log", "steering_command_log"; with Meshcat, the
    "heading_marker" (an arrow of the commanded heading over the loop). Columns and
    summary: `steering_columns`, `steering_summary`."""

    name = "steering"

    def __init__(self, config: ScenarioConfig):
        self.config = config

    def add_to(self, builder, station) -> None:
        config, plant = station.config, station.plant
        s = config.steering
        imu_body = station.bodies[MODULE_NAMES.index(s.imu.module)]
        imu = builder.AddNamedSystem(
            "imu",
            NoisyImu(
                plant,
                imu_body,
                math.radians(s.imu.orientation_noise_deg),
                s.imu.rate_noise,
                s.imu.rate,
                s.imu.seed,
                np.radians(s.imu.orientation_bias_deg),
                s.imu.rate_bias,
            ),
        )
        builder.Connect(station.ports["body_poses"], imu.GetInputPort("body_poses"))
        builder.Connect(
            station.ports["body_spatial_velocities"], imu.GetInputPort("body_spatial_velocities")
        )
        encoders = builder.AddNamedSystem(
            "encoders",
            JointEncoders(
                plant,
                station.joints,
                math.radians(s.encoder_resolution_deg),
                s.encoder_velocity_resolution,
            ),
        )
        builder.Connect(station.ports["state"], encoders.GetInputPort("state"))
        base = np.array(station.posture.q)
        radius = rolling_radius(
            plant, station.joints, base, YAW_JOINTS, modules(config.model)[1].diameter / 2
        )
        estimator = builder.AddNamedSystem(
            "tumble_estimator",
            TumbleEstimator(
                plant,
                station.bodies,
                station.joints,
                imu_body,
                station.X_WG.rotation(),
                radius,
                s.period,
            ),
        )
        builder.Connect(imu.GetOutputPort("orientation"), estimator.GetInputPort("imu_orientation"))
        builder.Connect(
            imu.GetOutputPort("angular_rate"), estimator.GetInputPort("imu_angular_rate")
        )
        builder.Connect(
            encoders.GetOutputPort("position"), estimator.GetInputPort("joint_position")
        )
        builder.Connect(
            encoders.GetOutputPort("velocity"), estimator.GetInputPort("joint_velocity")
        )
        controller = builder.AddNamedSystem(
            "tumble_controller",
            TumbleController(
                posture_table(config, base),
                s.gains,
                s.period,
                math.radians(s.u_max_deg),
                math.radians(s.u_rate_max_deg),
                heading_steps=[(h.at, math.radians(h.heading_deg)) for h in s.heading_steps]
                or [(0.0, math.radians(s.heading_deg))],
                waypoints=s.waypoints,
                waypoint_radius=s.waypoint_radius,
                waypoint_path=s.waypoint_path,
                waypoint_lookahead=s.waypoint_lookahead,
                waypoint_aim=s.waypoint_aim,
                waypoint_start=waypoint_start(config),
                pid=(config.controller.kp, config.controller.kd),
                effort_limit=config.model.effort_limit,
                torque_margin=s.torque_margin,
                integral_limit=s.integral_limit,
                start=s.start,
                open_loop_bend=math.radians(s.bend_deg) if s.mode == "open_loop" else None,
                external_bend=s.mode == "predictive",
                gains_near=s.gains_near or None,
                schedule=np.radians(s.schedule_lean_deg),
                rate_gains=s.rate_gains or None,
                excitation=(math.radians(s.excitation_deg), s.excitation_period, s.excitation_seed)
                if s.excitation_deg > 0
                else None,
                curvature=(s.curvature_per_deg, radius) if s.curvature_per_deg > 0 else None,
                phase_weights=None
                if s.phase_pattern == "none"
                else STEERING_PHASE_PATTERNS[s.phase_pattern],
            ),
        )
        if s.phase_source == "observer":
            if "observer_contact_module" not in station.ports:
                raise ConfigError(
                    "steering.phase_source: 'observer' needs the centroidal observer in the "
                    "diagram (observer.enabled: true, observer.after_run: false)"
                )
            contact = station.ports["observer_contact_module"]
        else:
            contact = estimator.GetOutputPort("contact_module")
        builder.Connect(contact, controller.GetInputPort("contact_module"))
        builder.Connect(estimator.GetOutputPort("estimate"), controller.GetInputPort("estimate"))
        builder.Connect(
            encoders.GetOutputPort("position"), controller.GetInputPort("joint_position")
        )
        builder.Connect(
            encoders.GetOutputPort("velocity"), controller.GetInputPort("joint_velocity")
        )
        station.desired_state = controller.GetOutputPort("desired_state")
        station.ports.update(
            steering_estimate=estimator.GetOutputPort("estimate"),
            steering_command=controller.GetOutputPort("command"),
            imu_orientation=imu.GetOutputPort("orientation"),
            imu_angular_rate=imu.GetOutputPort("angular_rate"),
            encoder_position=encoders.GetOutputPort("position"),
            encoder_velocity=encoders.GetOutputPort("velocity"),
        )
        dt = config.output.log_period
        LogVectorOutput(estimator.GetOutputPort("estimate"), builder, dt).set_name(
            "steering_estimate_log"
        )
        LogVectorOutput(controller.GetOutputPort("command"), builder, dt).set_name(
            "steering_command_log"
        )
        if station.meshcat is not None:
            marker = builder.AddNamedSystem(
                "heading_marker",
                HeadingMarker(
                    station.meshcat, plant, station.X_WG, 1.0 / config.output.recording_fps
                ),
            )
            builder.Connect(controller.GetOutputPort("command"), marker.GetInputPort("command"))
            builder.Connect(station.ports["state"], marker.GetInputPort("plant_state"))

    def columns(self, station, root_context, n, columns, kinematics) -> dict:
        return steering_columns(station, root_context, n, columns, kinematics)

    def summary(self, station, root_context, df) -> dict:
        return steering_summary(station.config, df)

    def figures(self, config, df) -> list:
        """figures/path.png (the CoM's path with the waypoints) and
        figures/heading_and_lean.png."""
        s = config.steering
        path = planned_path(config)
        planned = None if path is None else path.points
        return [
            ("path.png", lambda: path_figure(df, s.waypoints, s.waypoint_radius, planned)),
            ("heading_and_lean.png", lambda: heading_and_lean_figure(df)),
        ]


def steering_columns(station, root, n: int, columns: dict, kinematics) -> dict:
    """The controller's columns: heading_deg (true, unwrapped, from the fall line),
    lean_deg (true: the tilt), turn_rate (deg/s) and turn_per_metre (deg/m, per metre
    rolled), path_x, path_y (m, the CoM on the slope plane from its start: x downhill,
    y across); heading_command_deg, bend_deg (u), bend_rate_deg (du/dt, deg/s),
    waypoint (index being steered to), predicted_torque (N m, the largest joint
    command the controller predicted); est_lean_deg, est_lean_rate (rad/s),
    est_heading_deg, est_heading_rate (rad/s), est_spin (rad/s), est_x, est_y (m),
    est_lowest_module (1..12, the lowest module as the estimator sees it: its contact
    phase's module; not est_contact_module, the observers' column), est_phase (rad): the
    controller's estimates; lowest_module (1..12, the truth: the module whose centre is
    lowest along the slope normal in the plant); commanded_torque (N m, the largest
    |kp (q_d - q) + kd (v_d - v)| of the posture PID, before the effort limit)."""
    config = station.config
    est = station.log_data("steering_estimate_log", root, n)
    cmd = station.log_data("steering_command_log", root, n)
    R = station.X_WG.rotation().matrix()
    t = columns["t"]
    heading = true_headings(kinematics.positions, station.X_WG.rotation())
    travelled = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(kinematics.com, axis=0), axis=1))]
    )
    rate = np.gradient(np.degrees(heading), t) if n > 1 else np.zeros(n)
    speed = np.gradient(travelled, t) if n > 1 else np.zeros(n)
    path = (kinematics.com - kinematics.com[0]) @ R[:, :2]
    out = {
        "heading_deg": np.degrees(heading),
        "lean_deg": np.asarray(columns["tilt_deg"]),
        "turn_rate": rate,
        "turn_per_metre": np.divide(rate, speed, out=np.zeros(n), where=speed > 0.05),
        "path_x": path[:, 0],
        "path_y": path[:, 1],
        "heading_command_deg": np.degrees(cmd[TC.HEADING_COMMAND]),
        "bend_deg": np.degrees(cmd[TC.U]),
        "bend_rate_deg": np.degrees(cmd[TC.U_RATE]),
        "waypoint": np.rint(cmd[TC.WAYPOINT]).astype(int),
        "predicted_torque": cmd[TC.PREDICTED_TORQUE],
        "est_lean_deg": np.degrees(est[TE.LEAN]),
        "est_lean_rate": est[TE.LEAN_RATE],
        "est_heading_deg": np.degrees(est[TE.HEADING]),
        "est_heading_rate": est[TE.HEADING_RATE],
        "est_spin": est[TE.SPIN],
        "est_x": est[TE.X],
        "est_y": est[TE.Y],
        "est_lowest_module": np.rint(est[TE.CONTACT_MODULE]).astype(int),
        "est_phase": est[TE.PHASE],
        "lowest_module": np.argmin(kinematics.positions @ R[:, 2], axis=1) + 1,
    }
    x = station.log_data("state_log", root, n)
    desired = station.log_data("setpoint_log", root, n)
    nq, nj = station.plant.num_positions(), len(JOINT_NAMES)
    q = np.array([x[j.position_start()] for j in station.joints])
    v = np.array([x[nq + j.velocity_start()] for j in station.joints])
    kp, kd = config.controller.kp, config.controller.kd
    tau = kp * (desired[:nj] - q) + kd * (desired[nj:] - v)
    out["commanded_torque"] = np.abs(tau).max(axis=0)
    return out


def settle_time(t: np.ndarray, error: np.ndarray, band: float, after: float = 0.0) -> float:
    """The first time (s, from `after`) from which |error| stays within `band`; NaN if
    it never does."""
    rows = t >= after
    t, outside = t[rows], np.abs(error[rows]) > band
    if not len(t) or outside[-1]:
        return math.nan
    last = np.flatnonzero(outside)
    return float(t[last[-1] + 1] - after) if len(last) else 0.0


def steering_summary(config: ScenarioConfig, df) -> dict:
    """The controller's numbers: peak |lean| (deg) and the lean's settling time into
    1 deg; heading error against the command (final 2 s mean |error|, peak), peak
    predicted and commanded PID torque against the effort limit (N m), the latch's
    closure error (m), distance rolled (m), and for waypoints each one's closest
    approach (m)."""
    t = df["t"].to_numpy()
    lean = df["lean_deg"].to_numpy()
    error = df["heading_deg"].to_numpy() - df["heading_command_deg"].to_numpy()
    error = (error + 180.0) % 360.0 - 180.0
    last = t >= t[-1] - 2.0
    out = {
        "peak_abs_lean_deg": float(np.abs(lean).max()),
        "lean_settle_1deg_s": settle_time(t, lean, 1.0),
        "final_heading_error_deg": float(np.abs(error[last]).mean()),
        "peak_abs_heading_error_deg": float(np.abs(error).max()),
        "peak_predicted_torque": float(df["predicted_torque"].max()),
        "peak_commanded_torque": float(df["commanded_torque"].max()),
        "effort_limit": config.model.effort_limit,
        "max_closure_error": float(df["latch_error"].max()),
        "peak_abs_bend_deg": float(df["bend_deg"].abs().max()),
        "final_spin": float(df["spin"].to_numpy()[last].mean()),
        "path_end": [float(df["path_x"].iloc[-1]), float(df["path_y"].iloc[-1])],
    }
    out.update(settled_motion(config, df))
    waypoints = config.steering.waypoints
    if waypoints:
        p = df[["path_x", "path_y"]].to_numpy()
        out["waypoint_miss_m"] = [
            float(np.linalg.norm(p - np.asarray(w), axis=1).min()) for w in waypoints
        ]
    return out


def settled_motion(config: ScenarioConfig, df, topple_deg: float = 45.0) -> dict:
    """The motion once the bend is in (the steer map's numbers), over the second half of
    the time after `steering.start` (up to a topple: |lean| past `topple_deg`):
    turn_rate_deg_s (mean), turn_deg_per_m (heading change over distance rolled),
    settled_lean_deg (mean lean), speed (m/s, CoM path over time), peak_joint_torque
    (N m, largest |tau| of any joint, after the effort limit), toppled and
    topple_time (s, NaN if not)."""
    t = df["t"].to_numpy()
    lean = df["lean_deg"].to_numpy()
    over = np.flatnonzero(np.abs(lean) > topple_deg)
    end = over[0] if len(over) else len(t)
    start = config.steering.start
    rows = np.flatnonzero((t >= start + 0.5 * (t[end - 1] - start)) & (np.arange(len(t)) < end))
    tau = df[[f"tau_{j}" for j in JOINT_NAMES]].abs().to_numpy()
    out = {
        "toppled": bool(len(over)),
        "topple_time": float(t[over[0]]) if len(over) else math.nan,
        "peak_joint_torque": float(tau[:end].max()),
    }
    if len(rows) < 2:
        return out | {
            "turn_rate_deg_s": math.nan,
            "turn_deg_per_m": math.nan,
            "settled_lean_deg": math.nan,
            "speed": math.nan,
        }
    a, b = rows[0], rows[-1]
    heading = df["heading_deg"].to_numpy()
    path = df[["path_x", "path_y"]].to_numpy()
    distance = float(np.linalg.norm(np.diff(path[a : b + 1], axis=0), axis=1).sum())
    turned = float(heading[b] - heading[a])
    return out | {
        "turn_rate_deg_s": turned / (t[b] - t[a]),
        "turn_deg_per_m": turned / distance if distance > 0 else math.nan,
        "settled_lean_deg": float(lean[rows].mean()),
        "speed": distance / (t[b] - t[a]),
    }
