"""Run a tumbling scenario headless: simulate, stop cleanly on divergence, and turn the
loggers into a pandas table and a summary."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pandas as pd
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.primitives import VectorLogSink

from cobra_drake.config import ScenarioConfig
from cobra_drake.diagram import TumblingParts, build_tumbling_parts, make_meshcat, set_initial_state
from cobra_drake.errors import SimulationDiverged, first_line
from cobra_drake.model import JOINT_NAMES, MODULE_NAMES
from cobra_drake.plant import cobra_parts, latch_frames
from cobra_drake.systems import contact_forces as CF
from cobra_drake.geometry import cross
from cobra_drake.systems.paper_ground import cylinder_dimensions, support_points


@dataclass
class RunResult:
    """What one run produced. `error` is set (and the logs end early) if it diverged."""

    config: ScenarioConfig
    timeseries: pd.DataFrame
    summary: dict
    recording_html: str | None = None
    error: str | None = None
    parts: TumblingParts | None = field(default=None, repr=False)
    # The plant's logged state [q; v], one row per row of `timeseries`.
    states: np.ndarray | None = field(default=None, repr=False)


def make_simulator(config: ScenarioConfig, diagram) -> Simulator:
    """A Simulator set up for the scenario's integrator."""
    simulator = Simulator(diagram)
    if config.integrator.scheme == "cenic":
        ApplySimulatorConfig(SimulatorConfig(
            integration_scheme="cenic", accuracy=config.integrator.accuracy,
            max_step_size=config.integrator.max_step, use_error_control=True), simulator)
    return simulator


def run_scenario(config: ScenarioConfig, record: bool | None = None, meshcat=None) -> RunResult:
    """Simulates `config` for `config.duration` s and returns the logs as a DataFrame
    plus a summary dict. `record` (default `config.output.recording`) makes a Meshcat
    recording, returned as a self-contained HTML page. A diverged run returns its logs
    up to the failure with `error` set; it does not raise."""
    record = config.output.recording if record is None else record
    if record and meshcat is None:
        meshcat = make_meshcat()
    parts = build_tumbling_parts(config, meshcat if record else None)
    simulator = make_simulator(config, parts.diagram)
    root = simulator.get_mutable_context()
    plant_context = parts.plant.GetMyMutableContextFromRoot(root)
    if config.maneuver.enabled:  # from snake to wheel: the open chain lying on the slope
        from cobra_drake import maneuver

        maneuver.set_lying_state(config, parts, plant_context)
    else:
        set_initial_state(config, parts, plant_context)
    monitor = parts.diagram.GetSubsystemByName("divergence_monitor")
    if record:
        _aim_camera(meshcat, parts, config)
        parts.visualizer.StartRecording()
    error, interrupted = None, False
    wall = time.perf_counter()
    try:
        simulator.Initialize()
        if config.maneuver.enabled:  # steps of the supervisor's period, switching the latch
            maneuver.advance(simulator, parts, config.duration, config.maneuver.period)
        else:
            simulator.AdvanceTo(config.duration)
    except RuntimeError as e:
        error = monitor.message or f"solver failure at t = {root.get_time():.4f} s: {first_line(e)}"
    except KeyboardInterrupt:  # keep what was computed, as for a divergence
        error = f"interrupted by the user at t = {root.get_time():.4f} s"
        interrupted = True
    wall = time.perf_counter() - wall
    html = None
    if record:
        parts.visualizer.StopRecording()
        parts.visualizer.PublishRecording()
        html = meshcat.StaticHtml()
    df = timeseries(parts, root)
    summary = summarize(config, parts, df, wall, error)
    summary["diverged"] = error is not None and not interrupted
    summary["interrupted"] = interrupted
    if config.maneuver.enabled:
        q_desired = maneuver.setpoints(parts, root, len(df))
        summary.update(maneuver.maneuver_summary(config, df, q_desired))
    states = _log(parts, root, "state_log").data()[:, :len(df)].T.copy()
    return RunResult(config, df, summary, html, error, parts, states)


def _aim_camera(meshcat, parts: TumblingParts, config: ScenarioConfig) -> None:
    """Looks at the middle of the expected path from the side (the loop rolls along
    the world x axis at roughly 1.4 m/s on 10 deg)."""
    along = min(0.7 * config.duration, 8.0)
    target = parts.X_WG @ np.array([along, 0.0, 0.4])
    camera = target + np.array([0.0, -2.5 - along, 1.5])
    meshcat.SetCameraPose(camera, target)
    # Meshcat's horizontal grid and axes would cut through the inclined ground.
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)


def run_or_raise(config: ScenarioConfig, **kwargs) -> RunResult:
    """`run_scenario`, raising SimulationDiverged (with `.result`) if the run diverged."""
    result = run_scenario(config, **kwargs)
    if result.error:
        exc = SimulationDiverged(result.error, float(result.timeseries["t"].iloc[-1]))
        exc.result = result
        raise exc
    return result


# ---------------------------------------------------------------- post-processing

def _log(parts: TumblingParts, root, name):
    return parts.diagram.GetSubsystemByName(name).FindLog(root)


def timeseries(parts: TumblingParts, root) -> pd.DataFrame:
    """The run's table: one row per log sample. Columns (SI units, world frame):
    t; q_Jxx (rad) and tau_Jxx (N m) per joint; fn_Lxx and ft_Lxx (N) per module;
    com_x/y/z (m); vcom_x/y/z (m/s); sigma_x/y/z, the angular momentum about the CoM (N m s); grf_x/y/z
    (N) and cop_x/y/z (m), the total ground force and its centre of pressure;
    kick_x/y/z (N); downhill (m, CoM travel along the slope); spin (rad/s, about the
    loop normal); tilt_deg (loop plane from upright, signed); latch_error (m);
    penetration (m, depth of the deepest module's lowest point below the plane)."""
    plant, instance = parts.plant, parts.instance
    logs = [_log(parts, root, n) for n in ("state_log", "torque_log", "contact_log", "kick_log")]
    # A run stopped mid-publish (diverged, interrupted) can leave one logger a sample
    # ahead of another: every column takes the first n samples, n from all loggers.
    n = min(sink.FindLog(root).sample_times().size for sink in parts.diagram.GetSystems()
            if isinstance(sink, VectorLogSink))
    t = logs[0].sample_times()[:n]
    x, tau, contact, kick = (log.data()[:, :n] for log in logs)
    bodies, joints = cobra_parts(plant, instance)
    nq = plant.num_positions()
    n_G = parts.X_WG.rotation().col(2)
    downhill_W = parts.X_WG.rotation().col(0)
    com, vcom, sigma, positions, omegas, long_axes, latch = state_kinematics(parts, x)
    normal = _loop_normals(positions)
    tilt = np.degrees(np.arcsin(np.clip(normal @ n_G, -1.0, 1.0)))
    # Positive spin rolls downhill: about (ground normal x downhill), i.e. G's +y.
    axis = cross(n_G, downhill_W)
    sign = np.where(normal @ axis >= 0, 1.0, -1.0)
    spin = sign * np.einsum("ij,ij->i", omegas.mean(axis=1), normal)
    lengths, radii = cylinder_dimensions(plant, parts.scene_graph, bodies)
    lowest = support_points(long_axes, positions, lengths, radii, n_G)
    depth = np.maximum(-((lowest - parts.X_WG.translation()) @ n_G).min(axis=1), 0.0)

    columns = {"t": t}
    for j, joint in enumerate(joints):
        columns[f"q_{JOINT_NAMES[j]}"] = x[joint.position_start()]
    for j in range(len(joints)):
        columns[f"tau_{JOINT_NAMES[j]}"] = tau[j]
    for m, name in enumerate(MODULE_NAMES):
        columns[f"fn_{name}"] = contact[CF.FN][m]
    for m, name in enumerate(MODULE_NAMES):
        columns[f"ft_{name}"] = contact[CF.FT][m]
    for i, axis_name in enumerate("xyz"):
        columns[f"com_{axis_name}"] = com[:, i]
    for i, axis_name in enumerate("xyz"):
        columns[f"vcom_{axis_name}"] = vcom[:, i]
    for i, axis_name in enumerate("xyz"):
        columns[f"sigma_{axis_name}"] = sigma[:, i]
    for i, axis_name in enumerate("xyz"):
        columns[f"grf_{axis_name}"] = contact[CF.FORCE][i]
    for i, axis_name in enumerate("xyz"):
        columns[f"cop_{axis_name}"] = contact[CF.COP][i]
    for i, axis_name in enumerate("xyz"):
        columns[f"kick_{axis_name}"] = kick[i]
    columns["downhill"] = (com - com[0]) @ downhill_W
    columns["spin"] = spin
    columns["tilt_deg"] = tilt
    columns["latch_error"] = latch
    columns["penetration"] = depth
    if parts.diagram.HasSubsystemNamed("mode_supervisor"):  # mode, mode_name
        from cobra_drake.maneuver import mode_columns

        columns.update(mode_columns(parts, root, n))
    # The contact observers' estimates and their truth (config.observer.enabled).
    from cobra_drake.analysis.observer_metrics import observer_columns

    seen = (com, positions, long_axes)
    if parts.diagram.HasSubsystemNamed("observer_state_log"):  # noisy: what they saw
        k = state_kinematics(parts, _log(parts, root, "observer_state_log").data()[:, :n])
        seen = (k.com, k.positions, k.long_axes)
    columns.update(observer_columns(parts, root, n, columns, seen))
    df = pd.DataFrame(columns)
    df.attrs["nq"] = nq
    return df


class StateKinematics(NamedTuple):
    """Per sample: CoM (n, 3, m), its velocity (m/s), the angular momentum about it
    (N m s); each module's centre (m), angular velocity (rad/s) and long (z) axis
    (n, 12, 3); the latch's position error (n, m)."""

    com: np.ndarray
    vcom: np.ndarray
    sigma: np.ndarray
    positions: np.ndarray
    omegas: np.ndarray
    long_axes: np.ndarray
    latch: np.ndarray


def state_kinematics(parts: TumblingParts, x: np.ndarray) -> StateKinematics:
    """The StateKinematics of each of the states `x` (nx, n)."""
    plant, instance = parts.plant, parts.instance
    bodies, _ = cobra_parts(plant, instance)
    socket, plug = latch_frames(plant, instance)
    context = plant.CreateDefaultContext()
    n = x.shape[1]
    com = np.zeros((n, 3))
    vcom = np.zeros((n, 3))
    sigma = np.zeros((n, 3))
    positions = np.zeros((n, len(bodies), 3))
    omegas = np.zeros((n, len(bodies), 3))
    long_axes = np.zeros((n, len(bodies), 3))
    latch = np.zeros(n)
    index = [int(b.index()) for b in bodies]
    poses_port = plant.get_body_poses_output_port()
    velocities_port = plant.get_body_spatial_velocities_output_port()
    # Only plant queries in the loop; the geometry is vectorized over samples after.
    for k in range(n):
        plant.SetPositionsAndVelocities(context, x[:, k])
        p = plant.CalcCenterOfMassPositionInWorld(context)
        com[k] = p
        vcom[k] = plant.CalcCenterOfMassTranslationalVelocityInWorld(context)
        sigma[k] = plant.CalcSpatialMomentumInWorldAboutPoint(context, p).rotational()
        poses = poses_port.Eval(context)
        velocities = velocities_port.Eval(context)
        positions[k] = [poses[i].translation() for i in index]
        omegas[k] = [velocities[i].rotational() for i in index]
        long_axes[k] = [poses[i].rotation().col(2) for i in index]
        latch[k] = np.linalg.norm(plug.CalcPose(context, socket).translation())
    return StateKinematics(com, vcom, sigma, positions, omegas, long_axes, latch)


def _loop_normals(positions: np.ndarray) -> np.ndarray:
    """`geometry.loop_normal` for every sample of (samples, modules, 3) positions."""
    d = positions - positions.mean(axis=1, keepdims=True)
    n = np.cross(d, np.roll(d, -1, axis=1)).sum(axis=1)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.tile([0.0, 1.0, 0.0], (len(n), 1)), where=norm > 0)


def summarize(config: ScenarioConfig, parts: TumblingParts, df: pd.DataFrame,
              wall_time: float, error: str | None) -> dict:
    """The run's key numbers (SI units; angles in degrees where named)."""
    sim_time = float(df["t"].iloc[-1]) if len(df) else 0.0
    q_cols = [f"q_{j}" for j in JOINT_NAMES]
    posture_error = np.abs(df[q_cols].to_numpy() - np.asarray(parts.posture.q)[None, :])
    # Skip the first 0.2 s, while the controller takes up the landing.
    settled = df["t"].to_numpy() >= min(0.2, sim_time)
    max_tilt = float(np.abs(df["tilt_deg"]).max())
    return {
        "scenario": config.name,
        "simulated_time": sim_time,
        "wall_time": wall_time,
        "realtime_factor": sim_time / wall_time if wall_time > 0 else float("nan"),
        "downhill_distance": float(df["downhill"].iloc[-1]),
        "mean_speed": float(df["downhill"].iloc[-1] / sim_time) if sim_time > 0 else 0.0,
        "mean_spin_rate": float(df["spin"].mean()),
        "max_tilt_deg": max_tilt,
        "toppled": bool(max_tilt > config.output.topple_tilt_deg),
        "max_latch_error": float(df["latch_error"].max()),
        "max_penetration": float(df["penetration"].max()),  # m, the deepest lowest point
        "max_posture_error_deg": float(np.degrees(posture_error[settled].max()))
        if settled.any() else 0.0,
        "max_abs_torque": float(np.abs(df[[f"tau_{j}" for j in JOINT_NAMES]].to_numpy()).max()),
        "posture_closure_error": parts.posture.position_error,
        "contact_model": config.contact.model,
        "integrator": (f"discrete {config.integrator.discrete_contact_approximation}, "
                       f"time_step {config.integrator.time_step} s"
                       if config.integrator.scheme == "discrete"
                       else f"cenic, accuracy {config.integrator.accuracy}, "
                            f"max step {config.integrator.max_step} s"),
        "diverged": error is not None,
        "error": error,
    }
