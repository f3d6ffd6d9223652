"""The tumbling station: COBRA latched on the inclined ground under posture control,
with a divergence monitor and loggers, and whatever add-ons plug into it.

`build_station(config, addons, meshcat)` returns a `Station`: the Diagram and typed
handles into it. The station itself has no features: observers, kicks, the manoeuvre,
the ground law and the coming controllers and terrains are add-ons
(cobra_drake/station/addon.py) that it loops over.

Subsystems the station names: "plant", "scene_graph", "posture_source" (unless an
add-on supplies the set-points), "posture_controller", "torque_limit" (the joints'
drive: a Saturation or the gearmotor drive), "applied_forces", "divergence_monitor",
and the loggers "state_log", "torque_log",
"contact_log" (the `module_forces` slot, systems/contact_forces.py layout),
"setpoint_log" (the joints' desired [q; v]). Named ports for add-ons (`ports`): "state",
"body_poses", "body_spatial_velocities", "joint_torques" (after the effort limit),
"contact_results"; add-ons add theirs ("kick_force", ...). Exported: input
"external_forces" (a list of ExternallyAppliedSpatialForce, added to the add-ons'
applied forces); outputs "state", "contact_results", "joint_torques", "module_forces".
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JointActuatorIndex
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
from cobra_drake.config.drake import plant_config
from cobra_drake.robot.initial_state import set_upright_loop
from cobra_drake.robot.model import modules
from cobra_drake.robot.plant import make_plant
from cobra_drake.robot.posture import ClosedPosture, posture_angles
from cobra_drake.station.addon import AddOn
from cobra_drake.systems.divergence import DivergenceMonitor
from cobra_drake.systems.force_sum import ForceListSum
from cobra_drake.systems.gearmotor import GearmotorDrive


def make_meshcat(announce: bool = False) -> Meshcat:
    """A Meshcat server on loopback only, on a free port; it opens no browser. Drake's
    "Meshcat listening at ..." line is shown only with `announce` (a live viewer a user
    asked for): a headless run's recording server is nobody's to open."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    if not announce:
        drake_log.setLevel(logging.WARNING)
    try:
        return Meshcat(MeshcatParams(host="localhost", port=0))
    finally:
        drake_log.setLevel(level)


def add_actuators(builder, plant, config: ScenarioConfig):
    """The joints' drive between the posture controller and the plant ("torque_limit"):
    Drake's Saturation at the effort limit for the bare clamp (no gearbox friction, no
    current drive), else the GearmotorDrive (systems/gearmotor.py), which also reads
    the joints' speeds. Returns the system; its input "command" (or the Saturation's
    input) takes the controller's output."""
    a, limit, n = config.model.actuator, config.model.effort_limit, plant.num_actuators()
    if a.coulomb_friction == 0 and a.drive != "current":
        return builder.AddNamedSystem(
            "torque_limit", Saturation(np.full(n, -limit), np.full(n, limit))
        )
    # The actuation vector is in actuator order: each actuator's joint speed.
    nq = plant.num_positions()
    selector = np.zeros((n, plant.num_multibody_states()))
    for k in range(n):
        joint = plant.get_joint_actuator(JointActuatorIndex(k)).joint()
        selector[k, nq + joint.velocity_start()] = 1.0
    drive = builder.AddNamedSystem("torque_limit", GearmotorDrive(selector, limit, a))
    builder.Connect(plant.get_state_output_port(), drive.GetInputPort("state"))
    return drive


def posture_controller(state_projection, output_projection, gains: ControllerConfig, n_joints: int):
    """The joints' PID: u = kp e + ki integral(e) + kd de/dt, e = q_d - q (rad), with
    ports named as Drake's PidController's ("estimated_state", "desired_state" in,
    "control" out, N m). With ki = 0 it is that law without the integral's state, a
    stateless gain on [x_d; x]: continuous state would make the simulator integrate
    every step and ask every Python system in the diagram for derivatives it does not
    have (each such call costs an exception inside the bindings)."""
    kp, ki, kd = (np.full(n_joints, g) for g in (gains.kp, gains.ki, gains.kd))
    if gains.ki != 0.0:
        return PidController(
            state_projection=state_projection,
            output_projection=output_projection,
            kp=kp,
            ki=ki,
            kd=kd,
        )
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
class Station:
    """Handles into a built tumbling station (all owned by `diagram`), and the slots
    add-ons fill while it is built."""

    config: ScenarioConfig
    plant: object
    scene_graph: object
    instance: object
    latch_id: object
    posture: ClosedPosture  # the posture the controller holds without other set-points
    X_WG: RigidTransform  # the ground frame (x downhill, z the normal)
    bodies: list
    joints: list
    meshcat: Meshcat | None = None
    addons: list[AddOn] = field(default_factory=list)
    ports: dict = field(default_factory=dict)
    # Slots an add-on may fill in `add_to`:
    desired_state: object | None = None  # output port of the joints' [q; v] set-points
    module_forces: object | None = None  # output port, systems/contact_forces.py layout
    applied_forces: list = field(default_factory=list)  # ports of force lists
    diagram: Diagram | None = None
    visualizer: object | None = None

    def addon(self, name: str) -> AddOn | None:
        """The add-on called `name`, or None."""
        return next((a for a in self.addons if a.name == name), None)

    def log(self, name: str, root_context):
        """The VectorLog of the logger called `name` in the run's root context."""
        return self.diagram.GetSubsystemByName(name).FindLog(root_context)

    def log_data(self, name: str, root_context, n: int) -> np.ndarray:
        """The first `n` samples of a logger, (size, n)."""
        return self.log(name, root_context).data()[:, :n]

    def set_initial_state(self, root_context) -> None:
        """The station's initial state (the latched loop upright on the slope, as
        `config.initial` says), then each add-on's."""
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        set_upright_loop(
            self.plant,
            self.instance,
            plant_context,
            self.posture.q,
            self.X_WG,
            self.config.model,
            self.config.initial,
        )
        self.plant.SetConstraintActiveStatus(
            plant_context, self.latch_id, self.config.initial.latched
        )
        for addon in self.addons:
            addon.set_initial_state(self, root_context)


def build_station(
    config: ScenarioConfig, addons: list[AddOn] = (), meshcat: Meshcat | None = None
) -> Station:
    """Builds the tumbling station for `config` with `addons` (in order); with
    `meshcat`, also a visualizer. Returns the Station, its diagram built."""
    builder = DiagramBuilder()
    addons = list(addons)
    robot = make_plant(
        config.model,
        builder=builder,
        config=plant_config(config),
        environment=config.environment,
        contact=config.contact,
        latched=True,
        add_geometry=[a.add_geometry for a in addons],
    )
    plant = robot.plant
    bodies, joints = robot.parts()
    station = Station(
        config,
        plant,
        robot.scene_graph,
        robot.instance,
        robot.latch_id,
        posture_angles(config.posture, config.model),
        robot.X_WG,
        bodies,
        joints,
        meshcat,
        addons,
    )
    n_joints = len(joints)
    joint_indices = [j.index() for j in joints]

    # Posture control: desired [q, v] of the 11 joints, PID, effort limit.
    pid = builder.AddNamedSystem(
        "posture_controller",
        posture_controller(
            plant.MakeStateSelectorMatrix(joint_indices),
            plant.MakeActuatorSelectorMatrix(joint_indices),
            config.controller,
            n_joints,
        ),
    )
    saturation = add_actuators(builder, plant, config)
    builder.Connect(plant.get_state_output_port(), pid.GetInputPort("estimated_state"))
    builder.Connect(pid.GetOutputPort("control"), saturation.get_input_port(0))
    builder.Connect(saturation.get_output_port(), plant.get_actuation_input_port())
    station.ports.update(
        state=plant.get_state_output_port(),
        body_poses=plant.get_body_poses_output_port(),
        body_spatial_velocities=plant.get_body_spatial_velocities_output_port(),
        joint_torques=saturation.get_output_port(),
        contact_results=plant.get_contact_results_output_port(),
    )

    for addon in addons:
        addon.add_to(builder, station)

    if station.desired_state is None:
        desired = np.concatenate([station.posture.q, np.zeros(n_joints)])
        station.desired_state = builder.AddNamedSystem(
            "posture_source", ConstantVectorSource(desired)
        ).get_output_port()
    builder.Connect(station.desired_state, pid.GetInputPort("desired_state"))
    if station.module_forces is None:
        raise ValueError(
            "the station has no ground law: one add-on must fill the "
            "module_forces slot (see cobra_drake.station.addons_for)"
        )

    forces = builder.AddNamedSystem("applied_forces", ForceListSum(1 + len(station.applied_forces)))
    for k, port in enumerate(station.applied_forces):
        builder.Connect(port, forces.GetInputPort(f"forces_{k + 1}"))
    builder.Connect(
        forces.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port()
    )
    builder.ExportInput(forces.GetInputPort("forces_0"), "external_forces")

    mods = modules(config.model)
    limits = config.limits
    if robot.floor_depth > 0:  # the terrain's cracks: the ground lies that much lower
        limits = replace(limits, max_penetration=limits.max_penetration + robot.floor_depth)
    monitor = builder.AddNamedSystem(
        "divergence_monitor",
        DivergenceMonitor(
            plant,
            bodies,
            [m.length for m in mods],
            [m.diameter / 2 for m in mods],
            robot.X_WG,
            limits,
        ),
    )
    builder.Connect(plant.get_state_output_port(), monitor.GetInputPort("state"))
    builder.Connect(plant.get_body_poses_output_port(), monitor.GetInputPort("body_poses"))

    dt = config.output.log_period
    for name, port in (
        ("state_log", plant.get_state_output_port()),
        ("torque_log", saturation.get_output_port()),
        ("contact_log", station.module_forces),
        ("setpoint_log", station.desired_state),
    ):
        LogVectorOutput(port, builder, dt).set_name(name)

    builder.ExportOutput(plant.get_state_output_port(), "state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(saturation.get_output_port(), "joint_torques")
    builder.ExportOutput(station.module_forces, "module_forces")

    if meshcat is not None:
        station.visualizer = MeshcatVisualizer.AddToBuilder(
            builder,
            robot.scene_graph,
            meshcat,
            MeshcatVisualizerParams(publish_period=1.0 / config.output.recording_fps),
        )
    station.diagram = builder.Build()
    station.diagram.set_name(f"tumbling_diagram[{config.name}]")
    return station
