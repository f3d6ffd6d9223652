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

    In their discrete form with `observer.after_run` (the default), and logs a whole
    number of plant steps apart, the observers are not systems of the diagram: what
    they would see at each update (the state, the actuation, the known kick) is logged
    at every plant step ("observer_input_log", "observer_actuation_log",
    "observer_kick_log"), and their estimates are computed from those logs after the
    run (`wrench_after_run`, `force_after_run`), the same arithmetic vectorized over
    the samples. Columns: `observer_columns`."""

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
        self.centroidal = CentroidalMomentumObserver(
            plant,
            instance,
            station.X_WG,
            shapes,
            o.gain,
            rate,
            o.contact_threshold,
            time_step=plant.time_step(),
            dynamics=dynamics,
        )
        self.gm = (
            GeneralizedMomentumObserver(plant, o.gain, rate, plant.time_step(), dynamics=dynamics)
            if o.generalized
            else None
        )
        kick = station.ports.get("kick_force") if o.told_kicks else None
        # After the run needs every log time to be an update (a whole number of steps):
        # between updates an estimate depends on the time since the last one.
        steps = dt * rate
        self.after_run = bool(
            o.after_run
            and self.centroidal.discrete_form
            and round(steps) >= 1
            and abs(steps - round(steps)) < 1e-6
        )
        if self.after_run:
            period = 1.0 / rate  # every update of the discrete form
            LogVectorOutput(state, builder, period).set_name("observer_input_log")
            if kick is not None:
                LogVectorOutput(kick, builder, period).set_name("observer_kick_log")
            if self.gm is not None:
                LogVectorOutput(station.ports["joint_torques"], builder, period).set_name(
                    "observer_actuation_log"
                )
        else:
            centroidal = builder.AddNamedSystem("centroidal_observer", self.centroidal)
            builder.Connect(state, centroidal.GetInputPort("state"))
            # Online, its contacting module is a port others may use (the steering's phase).
            station.ports["observer_contact_module"] = centroidal.GetOutputPort("contact_module")
            if kick is not None:
                builder.Connect(kick, centroidal.GetInputPort("kick_force"))
            LogVectorOutput(centroidal.GetOutputPort("contact_wrench"), builder, dt).set_name(
                "observer_log"
            )
            if self.gm is not None:
                gm = builder.AddNamedSystem("generalized_observer", self.gm)
                builder.Connect(state, gm.GetInputPort("state"))
                builder.Connect(station.ports["joint_torques"], gm.GetInputPort("actuation"))
                LogVectorOutput(gm.GetOutputPort("generalized_force"), builder, dt).set_name(
                    "gm_observer_log"
                )
        if self.gm is not None:
            LogVectorOutput(
                plant.get_generalized_contact_forces_output_port(instance), builder, dt
            ).set_name("generalized_contact_log")

    def estimates(self, station, root_context, times) -> tuple[np.ndarray, np.ndarray | None]:
        """(wrench (6, n), generalised force (nv, n) or None) at the log `times` (n, s):
        from the observers' loggers, or computed from the logged inputs (`after_run`)."""
        diagram = station.diagram
        if not self.after_run:
            n = len(times)
            wrench = diagram.GetSubsystemByName("observer_log").FindLog(root_context).data()
            gm = None
            if self.gm is not None:
                gm = diagram.GetSubsystemByName("gm_observer_log").FindLog(root_context).data()
                gm = gm[:, :n]
            return wrench[:, :n], gm
        logs = {"states": "observer_input_log", "kicks": "observer_kick_log"}
        if self.gm is not None:
            logs["actuation"] = "observer_actuation_log"
        logs = {
            k: station.log(v, root_context) for k, v in logs.items() if diagram.HasSubsystemNamed(v)
        }
        # A run stopped mid-publish can leave one logger a sample ahead of another.
        m = min(log.sample_times().size for log in logs.values())
        t = logs["states"].sample_times()[:m]
        data = {k: log.data()[:, :m].T for k, log in logs.items()}
        # The update at each log time: both loggers publish at the plant's steps. A log
        # time past the last update (the same interrupted publish) gets NaN.
        known = times <= (t[-1] + 1e-9 if m else -np.inf)
        k = np.clip(np.searchsorted(t, times[known] - 1e-9), 0, max(m - 1, 0))
        if m and np.abs(t[k] - times[known]).max(initial=0.0) > 1e-9:
            raise ValueError("observers after the run: log_period is not whole plant steps")
        wrench = np.full((6, len(times)), np.nan)
        gm = None
        if m:
            wrench[:, known] = self.centroidal.wrench_after_run(
                t, data["states"], data.get("kicks")
            )[k].T
        if self.gm is not None:
            gm = np.full((station.plant.num_velocities(), len(times)), np.nan)
            if m:
                gm[:, known] = self.gm.force_after_run(t, data["states"], data["actuation"])[k].T
        return wrench, gm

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
    observers = station.addon("observers")
    if observers is None:
        return {}
    out = {}
    est, gm = observers.estimates(station, root, np.asarray(columns["t"])[:n])
    observer = observers.centroidal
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
    if gm is not None:
        names = _velocity_names(station.plant, station.instance)
        truth = diagram.GetSubsystemByName("generalized_contact_log").FindLog(root).data()[:, :n]
        for i, name in enumerate(names):
            out[f"gm_est_{name}"] = gm[i]
        for i, name in enumerate(names):
            out[f"gm_true_{name}"] = truth[i]
    return out
