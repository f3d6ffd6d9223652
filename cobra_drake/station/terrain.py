"""Rough ground as an add-on (`environment.terrain`, docs/terrain.md): the terrain's
geometry in the plant, its contact forces per feature logged, and which feature the
loop was on when its tilt started growing."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.primitives import LogVectorOutput

from cobra_drake.robot.model import MODULE_NAMES
from cobra_drake.robot.terrain import KINDS, register_terrain, terrain_layout
from cobra_drake.station.addon import AddOn
from cobra_drake.systems import terrain_forces as TF
from cobra_drake.systems.terrain_forces import TerrainContactForces

# |tilt| below this counts as upright when finding a topple's onset: a rock's knock
# leaves a few degrees of lean that grow for seconds before the loop falls.
ONSET_TILT_DEG = 1.0
GROUND_MARGIN = 10.0  # m of ground box beyond the lane, under hydroelastic contact
ONSET_WINDOW = 0.3  # s either side of the onset in which the feature touched is looked for


class Terrain(AddOn):
    """Registers the layout `terrain_layout(config.environment.terrain)` before the
    ground's half-space (which it lowers to the deepest crack floor), adds
    "terrain_forces" and its logger "terrain_log". Columns `terrain_f_<kind>` (N) and
    `terrain_n_<kind>` (contacts) for plane, rock, crack, bump; summary: the layout's
    counts and `topple_feature`."""

    name = "terrain"

    def __init__(self, config):
        self.contact = config.contact
        self.terrain = config.environment.terrain
        self.layout = terrain_layout(config.environment.terrain)
        self.kinds: dict = {}

    def add_geometry(self, robot) -> None:
        self.kinds = register_terrain(robot.plant, robot.X_WG, self.layout, self.contact)
        robot.floor_depth = self.layout.floor_depth
        # The ground under the lane as a box, not a half-space (RobotPlant.ground_extent).
        t = self.terrain
        robot.ground_extent = (
            t.start - GROUND_MARGIN,
            t.start + t.length + GROUND_MARGIN,
            t.width + 2 * GROUND_MARGIN,
        )

    def add_to(self, builder, station) -> None:
        plant = station.plant
        robot_ids = [
            g
            for name in MODULE_NAMES
            for g in plant.GetCollisionGeometriesForBody(
                plant.GetBodyByName(name, station.instance)
            )
        ]
        forces = builder.AddNamedSystem(
            "terrain_forces",
            TerrainContactForces(self.kinds, robot_ids, self.layout.cracks, station.X_WG),
        )
        builder.Connect(station.ports["contact_results"], forces.get_input_port())
        station.ports["terrain_forces"] = forces.get_output_port()
        LogVectorOutput(
            forces.get_output_port(), builder, station.config.output.log_period
        ).set_name("terrain_log")

    def columns(self, station, root_context, n, columns, kinematics) -> dict:
        data = station.log_data("terrain_log", root_context, n)
        out = {}
        for k, kind in enumerate(KINDS):
            out[f"terrain_f_{kind}"] = data[TF.FORCE.start + k]
        for k, kind in enumerate(KINDS):
            out[f"terrain_n_{kind}"] = data[TF.COUNT.start + k].astype(int)
        out["terrain_rock_height"] = data[TF.ROCK_HEIGHT]
        return out

    def summary(self, station, root_context, df) -> dict:
        layout = self.layout
        t = df["t"].to_numpy()
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        out = {
            "terrain_rocks": len(layout.rocks),
            "terrain_cracks": len(layout.cracks),
            "terrain_bumps": len(layout.bumps),
            "terrain_floor_depth": layout.floor_depth,
        }
        for kind in KINDS:
            f = df[f"terrain_f_{kind}"].to_numpy()
            out[f"terrain_{kind}_contact_time"] = float((f > 0).sum() * dt)
            out[f"terrain_{kind}_peak_force"] = float(f.max()) if len(f) else 0.0
        onset, feature = topple_onset(df, station.config.output.topple_tilt_deg)
        out["topple_onset_time"] = onset
        out["topple_feature"] = feature
        return out


def topple_onset(
    df, topple_tilt_deg: float, stopped_at_topple: bool = False
) -> tuple[float, str | None]:
    """(s, feature) for a run that toppled: the last time |tilt| was below
    ONSET_TILT_DEG before it first passed `topple_tilt_deg`, and the terrain feature
    (rock, crack, bump) with the largest contact impulse within ONSET_WINDOW s of then
    (a knock and the lean it starts are simultaneous), "plane" if none touched; (NaN,
    None) if it did not topple. `stopped_at_topple`: the run was stopped as it toppled
    (a topple watch checks between log samples): its last sample is the topple's."""
    t, tilt = df["t"].to_numpy(), np.abs(df["tilt_deg"].to_numpy())
    over = np.flatnonzero(tilt > topple_tilt_deg)
    if not over.size and stopped_at_topple and len(t):
        over = np.array([len(t) - 1])
    if not over.size:
        return math.nan, None
    upright = np.flatnonzero(tilt[: over[0]] < ONSET_TILT_DEG)
    k = upright[-1] if upright.size else 0
    window = (t >= t[k] - ONSET_WINDOW) & (t <= t[k] + ONSET_WINDOW)
    impulses = {  # (no columns: the smooth plane)
        kind: float(df[f"terrain_f_{kind}"].to_numpy()[window].sum())
        if f"terrain_f_{kind}" in df
        else 0.0
        for kind in KINDS[1:]
    }
    best = max(impulses, key=impulses.get)
    return float(t[k]), best if impulses[best] > 0 else "plane"
