"""The tumbling station (`station.build_station`) and its add-ons: one add-on per
feature, picked from a scenario by `addons_for`."""

from __future__ import annotations

from cobra_drake.config import ScenarioConfig
from cobra_drake.station.addon import AddOn
from cobra_drake.station.ground import DrakeContact, PaperGroundLaw
from cobra_drake.station.kicks import Kicks
from cobra_drake.station.maneuver import Maneuver
from cobra_drake.station.observers import Observers
from cobra_drake.station.station import Station, build_station, make_meshcat
from cobra_drake.station.steering import Steering

# Each entry: (does the scenario want it?, how to make it). Order matters: an add-on may
# use the ports of those before it (the observers use the kicks' "kick_force").
REGISTRY = [
    (lambda c: True, lambda c: Kicks()),
    (lambda c: c.contact.model != "paper", lambda c: DrakeContact(c.contact)),
    (lambda c: c.contact.model == "paper", lambda c: PaperGroundLaw()),
    (lambda c: c.maneuver.enabled, Maneuver),
    (lambda c: c.observer.enabled, lambda c: Observers()),
    (lambda c: c.steering.enabled, Steering),
]


def addons_for(config: ScenarioConfig, extra: list[AddOn] = ()) -> list[AddOn]:
    """The add-ons `config` asks for (REGISTRY order), then `extra` ones."""
    return [make(config) for wanted, make in REGISTRY if wanted(config)] + list(extra)


__all__ = ["AddOn", "REGISTRY", "Station", "addons_for", "build_station", "make_meshcat"]
