"""Progress as an add-on: `report(t)` every `period` simulated seconds."""

from __future__ import annotations

from cobra_drake.station.addon import AddOn
from cobra_drake.systems.progress_clock import ProgressClock


class Progress(AddOn):
    """Adds a "progress_clock" calling `report(t)` every `period` s of simulated time."""

    name = "progress"

    def __init__(self, report, period: float = 0.1):
        self.report, self.period = report, period

    def add_to(self, builder, station) -> None:
        builder.AddNamedSystem("progress_clock", ProgressClock(self.report, self.period))
