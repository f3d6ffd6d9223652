"""The tumbling diagram: COBRA latched on the inclined ground, posture control, kicks,
loggers and (optionally) Meshcat.

Subsystems are named so callers can find them: "plant", "scene_graph",
"posture_source", "posture_controller", "torque_limit", "kick_source",
"contact_forces" (Drake contact) or "paper_ground" and "applied_forces" (the paper's
ground law, `contact.model: paper`), "divergence_monitor" (systems/divergence.py),
with `maneuver.enabled` the "mode_supervisor" in place of "posture_source"
(cobra_drake/maneuver.py), and the loggers "state_log",
"torque_log", "contact_log", "kick_log". Exported ports: input "external_forces" (a list of
ExternallyAppliedSpatialForce added to the configured kicks); outputs "state",
"contact_results" (empty under the paper's law), "joint_torques", "module_forces"
(ground force per module, laid out as in systems/contact_forces.py, for every model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LogVectorOutput,
    MatrixGain,
    Multiplexer,
    Saturation,
)

from cobra_drake.config import ControllerConfig, ScenarioConfig
from cobra_drake.model import modules
from cobra_drake.plant import (
    add_cobra,
    add_ground,
    add_latch,
    cobra_parts,
    configure_robot_geometry,
    ground_frame,
)
from cobra_drake.posture import ClosedPosture, posture_angles
from cobra_drake.systems.contact_forces import ModuleContactForces
from cobra_drake.systems.divergence import DivergenceMonitor
from cobra_drake.systems.kick import KickSource
from cobra_drake.systems.paper_ground import ForceListSum, PaperGround


def plant_config(config: ScenarioConfig) -> MultibodyPlantConfig:
    """The MultibodyPlantConfig a scenario asks for."""
    discrete = config.integrator.scheme == "discrete"
    return MultibodyPlantConfig(
        time_step=config.integrator.time_step if discrete else 0.0,
        discrete_contact_approximation=(
            config.integrator.discrete_contact_approximation if discrete else ""),
        contact_model=("hydroelastic_with_fallback" if config.contact.model == "hydroelastic"
                       else "point"),  # "paper": no ground geometry, Drake sees no contact
    )


def make_meshcat() -> Meshcat:
    """A Meshcat server on loopback only, on a free port; it opens no browser."""
    return Meshcat(MeshcatParams(host="localhost", port=0))


def posture_controller(state_projection, output_projection, gains: ControllerConfig,
                       n_joints: int):
    """The joints' PID: u = kp e + ki integral(e) + kd de/dt, e = q_d - q (rad), with
    ports named as Drake's PidController's ("estimated_state", "desired_state" in,
    "control" out, N m). With ki = 0 it is that law without the integral's state, a
    stateless gain on [x_d; x]: continuous state would make the simulator integrate
    every step and ask every Python system in the diagram for derivatives it does not
    have (each such call costs an exception inside the bindings)."""
    kp, ki, kd = (np.full(n_joints, g) for g in (gains.kp, gains.ki, gains.kd))
    if gains.ki != 0.0:
        return PidController(state_projection=state_projection,
                             output_projection=output_projection, kp=kp, ki=ki, kd=kd)
    K = np.hstack([np.diag(kp), np.diag(kd)])  # on [q_d - q; v_d - v]
    builder = DiagramBuilder()
    stack = builder.AddSystem(Multiplexer([2 * n_joints, state_projection.shape[1]]))
    gain = builder.AddSystem(MatrixGain(output_projection @ np.hstack([K, -K @ state_projection])))
    builder.Connect(stack.get_output_port(), gain.get_input_port())
    builder.ExportInput(stack.get_input_port(1), "estimated_state")
    builder.ExportInput(stack.get_input_port(0), "desired_state")
    builder.ExportOutput(gain.get_output_port(), "control")
    return builder.Build()


@dataclass
class TumblingParts:
    """Handles into a built tumbling diagram (all owned by `diagram`)."""

    diagram: Diagram
    plant: object
    scene_graph: object
    instance: object
    latch_id: object
    posture: ClosedPosture
    X_WG: RigidTransform
    visualizer: object | None


def build_tumbling_diagram(config: ScenarioConfig, meshcat: Meshcat | None = None) -> Diagram:
    """Builds the tumbling diagram for `config`; with `meshcat`, also a visualizer."""
    return build_tumbling_parts(config, meshcat).diagram


def build_tumbling_parts(config: ScenarioConfig, meshcat: Meshcat | None = None) -> TumblingParts:
    """Like `build_tumbling_diagram`, and returns handles to the parts as well."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(plant_config(config), builder)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    instance = add_cobra(plant, config.model)
    add_ground(plant, config.environment, config.contact)
    latch_id = add_latch(plant, instance)
    configure_robot_geometry(plant, scene_graph, instance, config.contact)
    plant.Finalize()

    bodies, joints = cobra_parts(plant, instance)
    posture = posture_angles(config.posture, config.model)
    n_joints = len(joints)
    joint_indices = [j.index() for j in joints]

    # Posture: desired [q, v] of the 11 joints, held by Drake's PID.
    desired = np.concatenate([posture.q, np.zeros(n_joints)])
    if config.maneuver.enabled:
        # From snake to wheel: the mode supervisor's set-points (cobra_drake/maneuver.py).
        from cobra_drake.maneuver import add_mode_supervisor

        source = add_mode_supervisor(builder, config, plant, instance,
                                     ground_frame(config.environment.slope_deg), meshcat)
        desired_port = source.GetOutputPort("desired_state")
    else:
        source = builder.AddNamedSystem("posture_source", ConstantVectorSource(desired))
        desired_port = source.get_output_port()
    pid = builder.AddNamedSystem("posture_controller", posture_controller(
        plant.MakeStateSelectorMatrix(joint_indices),
        plant.MakeActuatorSelectorMatrix(joint_indices), config.controller, n_joints))
    limit = config.model.effort_limit
    saturation = builder.AddNamedSystem(
        "torque_limit", Saturation(np.full(n_joints, -limit), np.full(n_joints, limit)))
    builder.Connect(plant.get_state_output_port(), pid.GetInputPort("estimated_state"))
    builder.Connect(desired_port, pid.GetInputPort("desired_state"))
    builder.Connect(pid.GetOutputPort("control"), saturation.get_input_port())
    builder.Connect(saturation.get_output_port(), plant.get_actuation_input_port())

    X_WG = ground_frame(config.environment.slope_deg)
    n_W = X_WG.rotation().col(2)
    period = config.integrator.time_step if config.integrator.scheme == "discrete" else 1e-3
    kick = builder.AddNamedSystem(
        "kick_source", KickSource(plant, instance, config.kicks, n_W, period))
    builder.Connect(plant.get_body_poses_output_port(), kick.GetInputPort("body_poses"))
    builder.ExportInput(kick.GetInputPort("external_forces"), "external_forces")

    if config.contact.model == "paper":
        # The paper's law as applied forces: the ground has no collision geometry.
        cylinders = [(b, m.length, m.diameter / 2) for b, m in zip(bodies, modules(config.model))]
        ground = builder.AddNamedSystem(
            "paper_ground", PaperGround(plant, cylinders, X_WG, config.contact.paper))
        builder.Connect(plant.get_body_poses_output_port(), ground.GetInputPort("body_poses"))
        builder.Connect(plant.get_body_spatial_velocities_output_port(),
                        ground.GetInputPort("body_spatial_velocities"))
        applied = builder.AddNamedSystem("applied_forces", ForceListSum(2))
        builder.Connect(kick.GetOutputPort("spatial_forces"), applied.GetInputPort("forces_0"))
        builder.Connect(ground.GetOutputPort("spatial_forces"), applied.GetInputPort("forces_1"))
        builder.Connect(applied.GetOutputPort("spatial_forces"),
                        plant.get_applied_spatial_force_input_port())
        module_forces = ground.GetOutputPort("module_forces")
    else:
        builder.Connect(kick.GetOutputPort("spatial_forces"),
                        plant.get_applied_spatial_force_input_port())
        contact = builder.AddNamedSystem("contact_forces",
                                         ModuleContactForces(plant, instance, n_W))
        builder.Connect(plant.get_contact_results_output_port(), contact.get_input_port())
        module_forces = contact.get_output_port()

    monitor = builder.AddNamedSystem("divergence_monitor", DivergenceMonitor(
        plant, bodies, [m.diameter / 2 for m in modules(config.model)], n_W, config.limits))
    builder.Connect(plant.get_state_output_port(), monitor.GetInputPort("state"))
    builder.Connect(plant.get_body_poses_output_port(), monitor.GetInputPort("body_poses"))

    dt = config.output.log_period
    for name, port in (("state_log", plant.get_state_output_port()),
                       ("torque_log", saturation.get_output_port()),
                       ("contact_log", module_forces),
                       ("kick_log", kick.GetOutputPort("kick_force"))):
        LogVectorOutput(port, builder, dt).set_name(name)

    # --- Momentum observers of the contact (config.observer; systems/observers.py):
    # "centroidal_observer", "generalized_observer", "state_sensor" (with noise) and
    # the loggers "observer_log", "gm_observer_log", "generalized_contact_log".
    if config.observer.enabled:
        from cobra_drake.systems.observers import add_observers

        add_observers(builder, config, plant, instance, X_WG, saturation.get_output_port(),
                      kick.GetOutputPort("kick_force"))

    builder.ExportOutput(plant.get_state_output_port(), "state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(saturation.get_output_port(), "joint_torques")
    builder.ExportOutput(module_forces, "module_forces")

    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat,
            MeshcatVisualizerParams(publish_period=1.0 / config.output.recording_fps))
    diagram = builder.Build()
    diagram.set_name(f"tumbling_diagram[{config.name}]")
    return TumblingParts(diagram, plant, scene_graph, instance, latch_id, posture, X_WG,
                         visualizer)


# ---------------------------------------------------------------- initial state

def _lowest_point_height(X_GB: RigidTransform, length: float, radius: float) -> float:
    """Height above the ground plane (G's z) of the lowest point of a cylinder whose
    axis is B's z, centred at B's origin."""
    a_z = X_GB.rotation().col(2)[2]
    return X_GB.translation()[2] - 0.5 * length * abs(a_z) - radius * math.sqrt(max(0.0, 1 - a_z**2))


def set_initial_state(config: ScenarioConfig, parts: TumblingParts, plant_context) -> None:
    """Puts the closed loop upright on the slope, side `initial.resting_side` down and
    `initial.gap` above the ground, spinning at `initial.spin_rate` about the loop
    normal: rolling about the resting side when `initial.rolling`, else about the CoM
    (the CoM at rest)."""
    plant, instance = parts.plant, parts.instance
    bodies, joints = cobra_parts(plant, instance)
    for joint, q in zip(joints, parts.posture.q):
        joint.set_angle(plant_context, q)
        joint.set_angular_rate(plant_context, 0.0)
    base = bodies[0]
    plant.SetFreeBodyPose(plant_context, base, RigidTransform())
    X_BL = [plant.EvalBodyPoseInWorld(plant_context, b) for b in bodies]  # in the base
    p_B = np.array([X.translation() for X in X_BL])
    from cobra_drake.geometry import loop_normal

    n_B = loop_normal(p_B)
    c_B = p_B.mean(axis=0)
    side = config.initial.resting_side
    members = [0, 11] if side == 6 else [2 * side - 1, 2 * side]
    u = p_B[members].mean(axis=0) - c_B
    u -= (u @ n_B) * n_B
    u /= np.linalg.norm(u)
    # R_GB0 maps the loop normal to G's y and the resting side's outward direction to -z.
    R_B_G0 = np.column_stack([np.cross(n_B, -u), n_B, -u])  # G0 axes expressed in B
    R_GG0 = (RotationMatrix.MakeZRotation(math.radians(config.initial.heading_deg))
             @ RotationMatrix.MakeXRotation(math.radians(config.initial.lateral_tilt_deg)))
    R_GB = R_GG0 @ RotationMatrix(R_B_G0.T)
    X_GB = RigidTransform(R_GB, np.zeros(3))
    mods = modules(config.model)
    lowest = min(_lowest_point_height(X_GB @ X, m.length, m.diameter / 2)
                 for X, m in zip(X_BL, mods))
    X_GB.set_translation([0.0, 0.0, config.initial.gap - lowest])
    X_WB = parts.X_WG @ X_GB
    plant.SetFreeBodyPose(plant_context, base, X_WB)

    R_WG = parts.X_WG.rotation()
    w_W = config.initial.spin_rate * (R_WG @ R_GG0).col(1)
    # The base moves with the loop turning about a fixed point: the contact line under
    # the loop centre when rolling without slip, else the CoM.
    p_center_W = X_WB @ c_B
    if config.initial.rolling:
        p_fixed_W = p_center_W - (p_center_W @ R_WG.col(2)) * R_WG.col(2)
    else:
        p_fixed_W = plant.CalcCenterOfMassPositionInWorld(plant_context)
    v_W = np.cross(w_W, X_WB.translation() - p_fixed_W)
    from pydrake.multibody.math import SpatialVelocity

    plant.SetFreeBodySpatialVelocity(plant_context, base, SpatialVelocity(w_W, v_W))
