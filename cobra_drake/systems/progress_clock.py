"""Calls a function with the simulated time every `period` s: how a run shows progress
without a Simulator monitor in Python after every step."""

from __future__ import annotations

from pydrake.systems.framework import EventStatus, LeafSystem


class ProgressClock(LeafSystem):
    """A periodic publish event calling `report(t)` (t in s). Reporting only: it reads
    nothing and keeps nothing in the Context, so it changes no run."""

    def __init__(self, report, period: float):
        super().__init__()
        self._report = report
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _publish(self, context):
        self._report(context.get_time())
        return EventStatus.Succeeded()
