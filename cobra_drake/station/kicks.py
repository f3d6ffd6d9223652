"""Kicks as an add-on: the scenario's force pulses (`kicks:`), their log and columns."""

from __future__ import annotations

from pydrake.systems.primitives import LogVectorOutput

from cobra_drake.station.addon import AddOn
from cobra_drake.systems.kick import KickSource

XYZ = "xyz"


class Kicks(AddOn):
    """Adds the "kick_source" (systems/kick.py) for `config.kicks`, its applied forces
    and the port "kick_force" (the observers' known kick), the logger "kick_log" and
    the columns kick_x/y/z (N, world). With no kicks it still logs zeros, so every run
    has the same columns."""

    name = "kicks"

    def add_to(self, builder, station) -> None:
        config = station.config
        n_W = station.X_WG.rotation().col(2)
        period = config.integrator.time_step if config.integrator.scheme == "discrete" else 1e-3
        kick = builder.AddNamedSystem(
            "kick_source", KickSource(station.plant, station.instance, config.kicks, n_W, period)
        )
        builder.Connect(station.ports["body_poses"], kick.GetInputPort("body_poses"))
        station.applied_forces.append(kick.GetOutputPort("spatial_forces"))
        station.ports["kick_force"] = kick.GetOutputPort("kick_force")
        LogVectorOutput(
            kick.GetOutputPort("kick_force"), builder, config.output.log_period
        ).set_name("kick_log")

    def columns(self, station, root_context, n, columns, kinematics) -> dict:
        kick = station.log_data("kick_log", root_context, n)
        return {f"kick_{a}": kick[i] for i, a in enumerate(XYZ)}


def kick_source(station) -> KickSource:
    """The station's KickSource."""
    return station.diagram.GetSubsystemByName("kick_source")
