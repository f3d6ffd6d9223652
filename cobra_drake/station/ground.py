"""The ground law as an add-on: Drake's own contact (point or hydroelastic, on a
half-space) or the paper's penalty law (systems/paper_ground.py). Exactly one of them
fills the station's `module_forces` slot."""

from __future__ import annotations

from cobra_drake.robot.model import modules
from cobra_drake.robot.plant import add_ground_collision
from cobra_drake.station.addon import AddOn
from cobra_drake.systems.contact_forces import ModuleContactForces
from cobra_drake.systems.paper_ground import PaperGround


class DrakeContact(AddOn):
    """The ground as a half-space with the scenario's materials; Drake computes the
    contact (`contact.model`: point or hydroelastic) and "contact_forces" sums it per
    module."""

    name = "drake_contact"

    def __init__(self, contact):
        self.contact = contact

    def add_geometry(self, robot) -> None:
        add_ground_collision(
            robot.plant, robot.X_WG, self.contact, robot.floor_depth, robot.ground_extent
        )

    def add_to(self, builder, station) -> None:
        contact = builder.AddNamedSystem(
            "contact_forces",
            ModuleContactForces(station.plant, station.instance, station.X_WG.rotation().col(2)),
        )
        builder.Connect(station.ports["contact_results"], contact.get_input_port())
        station.module_forces = contact.get_output_port()


class PaperGroundLaw(AddOn):
    """The paper's ground law (`contact.model: paper`) as applied forces at each module's
    lowest point ("paper_ground"); the ground has no collision geometry, so Drake
    computes no contact."""

    name = "paper_ground"

    def add_to(self, builder, station) -> None:
        config = station.config
        cylinders = [
            (b, m.length, m.diameter / 2) for b, m in zip(station.bodies, modules(config.model))
        ]
        ground = builder.AddNamedSystem(
            "paper_ground",
            PaperGround(station.plant, cylinders, station.X_WG, config.contact.paper),
        )
        builder.Connect(station.ports["body_poses"], ground.GetInputPort("body_poses"))
        builder.Connect(
            station.ports["body_spatial_velocities"], ground.GetInputPort("body_spatial_velocities")
        )
        station.applied_forces.append(ground.GetOutputPort("spatial_forces"))
        station.module_forces = ground.GetOutputPort("module_forces")
