"""The tumbling station (`station.build_station`) and its add-ons: one add-on per
feature, picked from a scenario by `addons_for`."""

from __future__ import annotations

from cobra_drake.config import ScenarioConfig
from cobra_drake.station.addon import AddOn
from cobra_drake.station.ground import DrakeContact, PaperGroundLaw
from cobra_drake.station.kicks import Kicks
from cobra_drake.station.maneuver import Maneuver
from cobra_drake.station.observers import Observers
from cobra_drake.station.predictive import PredictiveSteering
from cobra_drake.station.station import Station, build_station, make_meshcat
from cobra_drake.station.steering import Steering
from cobra_drake.station.terrain import Terrain

# Each entry: (does the scenario want it?, how to make it). Order matters: an add-on may
# use the ports of those before it (the observers use the kicks' "kick_force").
REGISTRY = [
    (lambda c: True, lambda c: Kicks()),
    # Before the ground law: the terrain's cracks lower the ground's half-space.
    (lambda c: not c.environment.terrain.is_flat(), Terrain),
    (lambda c: c.contact.model != "paper", lambda c: DrakeContact(c.contact)),
    (lambda c: c.contact.model == "paper", lambda c: PaperGroundLaw()),
    (lambda c: c.maneuver.enabled, Maneuver),
    (lambda c: c.observer.enabled, lambda c: Observers()),
    (lambda c: c.steering.enabled, Steering),
    # After the steering: it takes the tumbling controller's bend. The planner's model is
    # a station of its own, built with addons_for.
    (
        lambda c: c.steering.enabled and c.steering.mode == "predictive",
        lambda c: PredictiveSteering(c, addons_for),
    ),
]


def addons_for(config: ScenarioConfig, extra: list[AddOn] = ()) -> list[AddOn]:
    """The add-ons `config` asks for (REGISTRY order), then `extra` ones."""
    return [make(config) for wanted, make in REGISTRY if wanted(config)] + list(extra)


__all__ = ["AddOn", "REGISTRY", "Station", "addons_for", "build_station", "make_meshcat"]
