"""From snake to wheel: the open chain lying on the slope curls into the hexagon, latches,
shifts its CoM downhill to start the tumble, rolls, and unlatches on command
(`config.maneuver`; the paper, "Head-tail Locking Mechanism").

Geometry. The chain lies on its side along the fall line, head uphill: module x (dorsal)
across the slope, module -y up. Positive yaw bends then lift head and tail, and the
hexagon stands on side (L06, L07) with J07 its downhill vertex. The hexagon stands
stably on 10 deg (half the vertex angle, 30 deg, exceeds the slope), so the tumble
starts by leaning the loop: J07 and J01 open to `shift_vertex_deg`, J05 and J11 close to
`shift_opposite_deg`, J03 and J09 close the loop; the CoM then lies downhill of J07.

Pieces: `build_plan` (the set-point paths) and the `Maneuver` add-on: the mode
supervisor feeding the posture controller, the lying start, the latch switched between
the runner's steps, the mode columns and the manoeuvre's summary (`mode_timeline`,
`maneuver_summary`).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.primitives import LogVectorOutput

from cobra_drake.config import MANEUVER_MODES, ModelConfig, ScenarioConfig
from cobra_drake.errors import ConfigError
from cobra_drake.robot.initial_state import set_lying_chain
from cobra_drake.robot.model import JOINT_NAMES, YAW_JOINTS
from cobra_drake.robot.posture import (
    hexagon_posture,
    solve_closed_posture,
    solve_latch_pose,
)
from cobra_drake.robot.posture_trajectory import Move, MoveSequence, PosturePath
from cobra_drake.station.addon import AddOn
from cobra_drake.systems.mode_marker import ModeMarker
from cobra_drake.systems.mode_supervisor import ManeuverPlan, ModeSupervisor

# Yaw joints by role in the standing hexagon (0-based joint indices).
OUTER_YAW = [0, 2, 8, 10]  # J01, J03, J09, J11: folded first
BOTTOM_YAW = [4, 6]  # J05, J07: the ends of the side on the ground
# ---------------------------------------------------------------- set-point paths


def _check_limits(q: np.ndarray, limit_deg: float, what: str) -> np.ndarray:
    worst = float(np.degrees(np.max(np.abs(q))))
    if worst > limit_deg + 1e-9:
        raise ConfigError(
            f"maneuver: the {what} needs a set-point of {worst:.1f} deg, outside "
            f"the joint limit +-{limit_deg} deg"
        )
    return q


def solve_approach(model: ModelConfig, q_seed: np.ndarray, offset: float) -> np.ndarray:
    """Yaw angles (nearest `q_seed`) that put the plug `offset` m outside the socket on the
    socket's axis, coaxial: the head lined up to slide in. Gauss-Newton on the latch
    residual minus its target, with the null-space step pulling towards the seed."""
    q, r = solve_latch_pose(model, q_seed, target=[0.0, 0.0, offset, 0.0, 0.0, 0.0], tol=1e-10)
    if np.linalg.norm(r) > 1e-6:
        raise ConfigError(
            f"maneuver.approach_offset: no posture puts the plug {offset} m "
            f"outside the socket (residual {np.linalg.norm(r):.3g})"
        )
    return q


def shift_targets(
    hexagon: np.ndarray, vertex: float, opposite: float, s: float, mirrored: bool = False
) -> np.ndarray:
    """The centrally symmetric lean at fraction s: J07, J01 -> `vertex`, J05, J11 ->
    `opposite` (rad), J03, J09 -> 180 deg - vertex - opposite (closing for equal sides).
    `mirrored`: J05 is the downhill vertex (the standing start's loop, whose head lies
    the other way): J05, J11 -> `vertex`, J07, J01 -> `opposite`."""
    q = hexagon.copy()
    down, other = ([4, 10], [6, 0]) if mirrored else ([6, 0], [4, 10])
    a = hexagon[down[0]] + s * (vertex - hexagon[down[0]])
    c = hexagon[other[0]] + s * (opposite - hexagon[other[0]])
    q[down] = a
    q[other] = c
    q[[2, 8]] = math.pi - a - c
    return q


def build_plan(config: ScenarioConfig, knots: int = 7) -> ManeuverPlan:
    """The supervisor's set-point paths for `config`, checked against the joint limit."""
    m, model = config.maneuver, config.model
    limit = model.joint_limit_deg
    n = len(JOINT_NAMES)
    hexagon = np.array(hexagon_posture(model, config.posture.yaw_deg).q)
    lying = np.zeros(n)
    folded = lying.copy()
    folded[OUTER_YAW] = math.radians(m.fold_deg)
    if m.approach_offset <= model.latch_insertion:
        raise ConfigError(
            f"maneuver.approach_offset: must exceed model.latch_insertion "
            f"({model.latch_insertion} m) so that the head starts outside the "
            f"tail, got {m.approach_offset}"
        )
    approach = solve_approach(model, hexagon, m.approach_offset)
    for q, what in ((folded, "fold"), (approach, "approach posture")):
        _check_limits(q, limit, what)
    curl = MoveSequence(
        [
            Move(PosturePath([lying, folded]), m.fold_duration),
            Move(PosturePath([folded, approach]), m.lift_duration),
            Move(PosturePath([approach, hexagon]), m.insert_duration),
        ]
    )
    # The lean: closed postures at evenly spaced fractions, each solved for closure.
    vertex, opposite = math.radians(m.shift_vertex_deg), math.radians(m.shift_opposite_deg)
    shift = [hexagon]
    for s in np.linspace(0.0, 1.0, knots)[1:]:
        target = shift_targets(hexagon, vertex, opposite, s, m.start == "standing")
        try:
            shift.append(np.array(solve_closed_posture(model, target).q))
        except ConfigError as e:
            raise ConfigError(
                f"maneuver.shift_vertex_deg, shift_opposite_deg: the CoM shift "
                f"cannot close within the joint limit ({e})"
            ) from None
    shift = np.array([_check_limits(q, limit, "CoM shift") for q in shift])
    open_posture = np.zeros(n)
    open_posture[YAW_JOINTS] = math.radians(m.open_yaw_deg)
    return ManeuverPlan(
        curl=curl,
        shift=PosturePath(shift, smooth=True),
        rolling=hexagon,
        open_posture=open_posture,
        shift_duration=m.shift_duration,
        return_duration=m.return_duration,
        open_duration=m.open_duration,
        engagement_time=m.engagement_time,
        latch_tolerance=m.latch_tolerance,
        latch_angle_tolerance=math.radians(m.latch_angle_tolerance_deg),
        return_spin=m.return_spin,
    )


# ---------------------------------------------------------------- the add-on


class Maneuver(AddOn):
    """From snake to wheel (`maneuver.enabled`). Adds the "mode_supervisor" (its
    `desired_state` fills the station's set-point slot; `maneuver.period` s between its
    decisions), the logger "mode_log" and, with Meshcat, the "mode_marker". Starts the
    robot as the open chain lying on the slope, latch open; between the runner's steps
    (of `maneuver.period`) sets the latch's weld to the supervisor's `latch_active`
    (the fins lock or release at most one period after the supervisor decided).
    With `maneuver.start: standing` it starts from the station's latched loop at rest
    instead, and the first command is initiating.
    Columns `mode` and `mode_name`; summary: `maneuver_summary`."""

    name = "maneuver"

    def __init__(self, config: ScenarioConfig):
        self.step_period = config.maneuver.period
        self.plan = build_plan(config)

    def add_to(self, builder, station) -> None:
        config = station.config
        supervisor = builder.AddNamedSystem(
            "mode_supervisor",
            ModeSupervisor(
                station.plant,
                station.instance,
                self.plan,
                config.maneuver.commands,
                station.X_WG.rotation().col(1),
                config.maneuver.period,
                standing=config.maneuver.start == "standing",
            ),
        )
        builder.Connect(station.ports["state"], supervisor.GetInputPort("plant_state"))
        station.desired_state = supervisor.GetOutputPort("desired_state")
        LogVectorOutput(
            supervisor.GetOutputPort("mode"), builder, config.output.log_period
        ).set_name("mode_log")
        if station.meshcat is not None:
            marker = builder.AddNamedSystem(
                "mode_marker",
                ModeMarker(station.meshcat, station.plant, 1.0 / config.output.recording_fps),
            )
            builder.Connect(supervisor.GetOutputPort("mode"), marker.GetInputPort("mode"))
            builder.Connect(station.ports["state"], marker.GetInputPort("plant_state"))

    def set_initial_state(self, station, root_context) -> None:
        plant_context = station.plant.GetMyMutableContextFromRoot(root_context)
        if station.config.maneuver.start == "standing":
            # The station's latched loop on side (L06, L07), standing still.
            station.plant.SetVelocities(plant_context, np.zeros(station.plant.num_velocities()))
            return
        set_lying_chain(
            station.plant,
            station.instance,
            plant_context,
            station.X_WG,
            station.config.model,
            station.config.initial.gap,
        )
        station.plant.SetConstraintActiveStatus(plant_context, station.latch_id, False)

    def between_steps(self, station, root_context) -> None:
        supervisor = station.diagram.GetSubsystemByName("mode_supervisor")
        want = bool(
            supervisor.GetOutputPort("latch_active").Eval(
                supervisor.GetMyContextFromRoot(root_context)
            )[0]
            > 0.5
        )
        plant_context = station.plant.GetMyMutableContextFromRoot(root_context)
        if want != station.plant.GetConstraintActiveStatus(plant_context, station.latch_id):
            station.plant.SetConstraintActiveStatus(plant_context, station.latch_id, want)

    def columns(self, station, root_context, n, columns, kinematics) -> dict:
        mode = np.rint(station.log_data("mode_log", root_context, n)[0]).astype(int)
        return {"mode": mode, "mode_name": [MANEUVER_MODES[k] for k in mode]}

    def summary(self, station, root_context, df) -> dict:
        q_desired = station.log_data("setpoint_log", root_context, len(df))[: len(JOINT_NAMES)].T
        return maneuver_summary(station.config, df, q_desired)


# ---------------------------------------------------------------- outputs


def mode_timeline(df) -> list[dict]:
    """[{mode, t_start, t_end}] from the timeseries' `mode_name` column (s)."""
    names, t = df["mode_name"].to_list(), df["t"].to_numpy()
    out = []
    for k, name in enumerate(names):
        if not out or out[-1]["mode"] != name:
            if out:
                out[-1]["t_end"] = float(t[k])
            out.append({"mode": name, "t_start": float(t[k])})
    if out:
        out[-1]["t_end"] = float(t[-1])
    return out


def maneuver_summary(config: ScenarioConfig, df, q_desired: np.ndarray) -> dict:
    """The manoeuvre's numbers for summary.json: the mode timeline; per mode, the peak
    |joint torque| (N m), its share of the effort limit and the joint, and the largest
    tracking error of the set-points (deg); the latch's closure error while it held
    (m); the spin over the last second (rad/s)."""
    limit = config.model.effort_limit
    tau = np.abs(df[[f"tau_{j}" for j in JOINT_NAMES]].to_numpy())
    q = df[[f"q_{j}" for j in JOINT_NAMES]].to_numpy()
    tracking = np.degrees(np.abs(q - q_desired))
    names = df["mode_name"].to_numpy()
    per_mode = {}
    for name in MANEUVER_MODES:
        rows = names == name
        if not rows.any():
            continue
        k = np.unravel_index(np.argmax(tau[rows]), tau[rows].shape)
        peak = float(tau[rows][k])
        per_mode[name] = {
            "duration": float(rows.sum() * config.output.log_period),
            "peak_abs_torque": peak,
            "peak_torque_joint": JOINT_NAMES[k[1]],
            "peak_torque_fraction_of_limit": peak / limit,
            "max_tracking_error_deg": float(tracking[rows].max()),
        }
    held = np.isin(names, ["latched", "initiating", "tumbling"])
    last = df["t"].to_numpy() >= df["t"].iloc[-1] - 1.0
    return {
        "mode_timeline": mode_timeline(df),
        "effort_limit": limit,
        "peak_abs_torque": float(tau.max()),
        "torque_margin": float(limit - tau.max()),
        "saturated_fraction": float(np.mean(np.any(tau >= limit - 1e-6, axis=1))),
        "by_mode": per_mode,
        "max_closure_error_latched": float(df["latch_error"][held].max()) if held.any() else None,
        "final_mode": str(names[-1]) if len(names) else None,
        "spin_last_second": float(df["spin"][last].mean()),
    }
