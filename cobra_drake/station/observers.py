"""The momentum observers of the contact as an add-on (`observer:`;
docs/contact-estimation.md): the centroidal observer (systems/centroidal_observer.py), the
joint-space one (systems/generalized_observer.py) and, with noise, the sensor they see
through."""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import LogVectorOutput

from cobra_drake.robot.model import modules
from cobra_drake.robot.state_kinematics import state_kinematics
from cobra_drake.station.addon import AddOn
from cobra_drake.systems import centroidal_observer as OB
from cobra_drake.systems import contact_forces as CF
from cobra_drake.systems.centroidal_observer import CentroidalMomentumObserver
from cobra_drake.systems.generalized_observer import GeneralizedMomentumObserver
from cobra_drake.systems.noisy_state_sensor import NoisyStateSensor
from cobra_drake.systems.plant_dynamics import PlantDynamics

XYZ = "xyz"


class Observers(AddOn):
    """Adds the observers of `config.observer`, sharing one PlantDynamics (they see the
    same state), with their loggers: "observer_log" (the centroidal `contact_wrench`;
    the centre of pressure and module are computed from it after the run,
    `estimates_from`), "observer_state_log" (with sensor noise: the state the observers
    saw), "gm_observer_log" (the generalised observer's estimate) and
    "generalized_contact_log" (the plant's generalised contact forces, its truth).
    Columns: `observer_columns`."""

    name = "observers"

    def add_to(self, builder, station) -> None:
        config, plant, instance = station.config, station.plant, station.instance
        o = config.observer
        rate = o.update_rate(config.integrator)
        dt = config.output.log_period
        state = station.ports["state"]
        if o.noise_position > 0 or o.noise_velocity > 0:
            sensor = builder.AddNamedSystem(
                "state_sensor",
                NoisyStateSensor(plant, o.noise_position, o.noise_velocity, rate, o.seed),
            )
            builder.Connect(state, sensor.get_input_port())
            state = sensor.GetOutputPort("measured_state")
            LogVectorOutput(state, builder, dt).set_name("observer_state_log")
        dynamics = PlantDynamics(plant, instance)
        shapes = [(m.length, m.diameter / 2) for m in modules(config.model)]
        centroidal = builder.AddNamedSystem(
            "centroidal_observer",
            CentroidalMomentumObserver(
                plant,
                instance,
                station.X_WG,
                shapes,
                o.gain,
                rate,
                o.contact_threshold,
                time_step=plant.time_step(),
                dynamics=dynamics,
            ),
        )
        builder.Connect(state, centroidal.GetInputPort("state"))
        if o.told_kicks and "kick_force" in station.ports:
            builder.Connect(station.ports["kick_force"], centroidal.GetInputPort("kick_force"))
        LogVectorOutput(centroidal.GetOutputPort("contact_wrench"), builder, dt).set_name(
            "observer_log"
        )
        if o.generalized:
            gm = builder.AddNamedSystem(
                "generalized_observer",
                GeneralizedMomentumObserver(
                    plant, o.gain, rate, plant.time_step(), dynamics=dynamics
                ),
            )
            builder.Connect(state, gm.GetInputPort("state"))
            builder.Connect(station.ports["joint_torques"], gm.GetInputPort("actuation"))
            LogVectorOutput(gm.GetOutputPort("generalized_force"), builder, dt).set_name(
                "gm_observer_log"
            )
            LogVectorOutput(
                plant.get_generalized_contact_forces_output_port(instance), builder, dt
            ).set_name("generalized_contact_log")

    def columns(self, station, root_context, n, columns, kinematics) -> dict:
        seen = (kinematics.com, kinematics.positions, kinematics.long_axes)
        if station.diagram.HasSubsystemNamed("observer_state_log"):  # noisy: what they saw
            k = state_kinematics(
                station.plant,
                station.instance,
                station.log_data("observer_state_log", root_context, n),
            )
            seen = (k.com, k.positions, k.long_axes)
        return observer_columns(station, root_context, n, columns, seen)


def _velocity_names(plant, instance) -> list[str]:
    prefix = plant.GetModelInstanceName(instance) + "_"
    return [n.removeprefix(prefix) for n in plant.GetVelocityNames()]


def observer_columns(station, root, n: int, columns: dict, seen) -> dict:
    """The observers' columns of the time series (empty if the diagram has none),
    given the first `n` log samples, the truth columns already built and `seen`, the
    kinematics of the state the observers saw (CoM (n, 3), module centres and axes
    (n, 12, 3)), from which the centroidal observer's geometry is computed:
    est_grf_x/y/z (N) and est_moment_x/y/z (N m, about the CoM): the estimated contact
    wrench; true_moment_x/y/z, the true one about the CoM; est_cop_x/y/z (m, NaN without
    contact); est_contact_module and true_contact_module (1..12, 0 for none; the true
    one carries the largest normal force); with the joint-space observer, gm_est_<v>
    and gm_true_<v> per generalised velocity v (the estimate and the plant's
    generalised contact forces)."""
    diagram = station.diagram
    if not diagram.HasSubsystemNamed("observer_log"):
        return {}
    out = {}
    est = diagram.GetSubsystemByName("observer_log").FindLog(root).data()[:, :n]
    observer = diagram.GetSubsystemByName("centroidal_observer")
    threshold = observer.contact_threshold
    cop, module = observer.estimates_from(est.T, *seen)
    for i, a in enumerate(XYZ):
        out[f"est_grf_{a}"] = est[OB.FORCE][i]
    for i, a in enumerate(XYZ):
        out[f"est_moment_{a}"] = est[OB.MOMENT][i]
    force = np.column_stack([columns[f"grf_{a}"] for a in XYZ])
    com = np.column_stack([columns[f"com_{a}"] for a in XYZ])
    contact = diagram.GetSubsystemByName("contact_log").FindLog(root).data()[:, :n]
    true_moment = contact[CF.MOMENT].T - np.cross(com, force)
    for i, a in enumerate(XYZ):
        out[f"true_moment_{a}"] = true_moment[:, i]
    for i, a in enumerate(XYZ):
        out[f"est_cop_{a}"] = cop[:, i]
    fn = contact[CF.FN]
    out["est_contact_module"] = module.astype(int)
    out["true_contact_module"] = np.where(fn.max(axis=0) > threshold, fn.argmax(axis=0) + 1, 0)
    if diagram.HasSubsystemNamed("gm_observer_log"):
        names = _velocity_names(station.plant, station.instance)
        gm = diagram.GetSubsystemByName("gm_observer_log").FindLog(root).data()[:, :n]
        truth = diagram.GetSubsystemByName("generalized_contact_log").FindLog(root).data()[:, :n]
        for i, name in enumerate(names):
            out[f"gm_est_{name}"] = gm[i]
        for i, name in enumerate(names):
            out[f"gm_true_{name}"] = truth[i]
    return out
