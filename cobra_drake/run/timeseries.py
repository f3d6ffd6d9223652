"""The run's table: the loggers turned into a pandas DataFrame, one row per sample."""

from __future__ import annotations

import pandas as pd
from pydrake.systems.primitives import VectorLogSink

from cobra_drake.kinematics import depths, loop_normals, rolling_axis, spin, tilt_deg
from cobra_drake.robot.model import JOINT_NAMES, MODULE_NAMES
from cobra_drake.robot.plant import cylinder_dimensions
from cobra_drake.robot.state_kinematics import state_kinematics
from cobra_drake.systems import contact_forces as CF

XYZ = "xyz"


def logged_samples(station, root) -> int:
    """How many samples every logger holds. A run stopped mid-publish (diverged,
    interrupted) can leave one logger a sample ahead of another: every column takes the
    first n samples, n from all loggers."""
    return min(
        sink.FindLog(root).sample_times().size
        for sink in station.diagram.GetSystems()
        if isinstance(sink, VectorLogSink)
    )


def timeseries(station, root) -> pd.DataFrame:
    """The run's table. The station's columns (SI units, world frame): t; q_Jxx (rad) and
    tau_Jxx (N m) per joint; fn_Lxx and ft_Lxx (N) per module; com_x/y/z (m);
    vcom_x/y/z (m/s); sigma_x/y/z, the angular momentum about the CoM (N m s);
    grf_x/y/z (N) and cop_x/y/z (m), the total ground force and its centre of pressure;
    downhill (m, CoM travel along the slope); spin (rad/s, about the loop normal);
    tilt_deg (loop plane from upright, signed); latch_error (m); penetration (m, depth
    of the deepest module's lowest point below the plane). Then each add-on's columns
    (kick_x/y/z, mode, the observers' estimates, ...)."""
    n = logged_samples(station, root)
    t = station.log("state_log", root).sample_times()[:n]
    x, tau, contact = (
        station.log_data(name, root, n) for name in ("state_log", "torque_log", "contact_log")
    )
    plant = station.plant
    R_WG = station.X_WG.rotation()
    n_G, downhill_W = R_WG.col(2), R_WG.col(0)
    kin = state_kinematics(plant, station.instance, x)
    normal = loop_normals(kin.positions)
    lengths, radii = cylinder_dimensions(plant, station.scene_graph, station.bodies)
    depth = depths(
        kin.long_axes, kin.positions, lengths, radii, n_G, station.X_WG.translation()
    ).max(axis=1)

    columns = {"t": t}
    for j, joint in enumerate(station.joints):
        columns[f"q_{JOINT_NAMES[j]}"] = x[joint.position_start()]
    for j in range(len(station.joints)):
        columns[f"tau_{JOINT_NAMES[j]}"] = tau[j]
    for m, name in enumerate(MODULE_NAMES):
        columns[f"fn_{name}"] = contact[CF.FN][m]
    for m, name in enumerate(MODULE_NAMES):
        columns[f"ft_{name}"] = contact[CF.FT][m]
    for prefix, values in (
        ("com", kin.com),
        ("vcom", kin.vcom),
        ("sigma", kin.sigma),
        ("grf", contact[CF.FORCE].T),
        ("cop", contact[CF.COP].T),
    ):
        for i, a in enumerate(XYZ):
            columns[f"{prefix}_{a}"] = values[:, i]
    columns["downhill"] = (kin.com - kin.com[0]) @ downhill_W
    columns["spin"] = spin(normal, kin.omegas.mean(axis=1), rolling_axis(R_WG))
    columns["tilt_deg"] = tilt_deg(normal, n_G)
    columns["latch_error"] = kin.latch
    columns["penetration"] = depth
    for addon in station.addons:
        columns.update(addon.columns(station, root, n, columns, kin))
    df = pd.DataFrame(columns)
    df.attrs["nq"] = plant.num_positions()
    return df
