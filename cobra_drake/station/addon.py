"""The interface by which features plug into the tumbling station.

An add-on is asked, in this order: `add_geometry` (before the plant is finalized: the
ground's collision shape, terrain), `add_to` (its systems, their connections to the
station's named ports, its loggers; it may fill the station's slots: the posture
set-point source, applied forces, the per-module ground forces), `set_initial_state`
(after the station's own), then while running `between_steps` (every `step_period` s,
if it has one) and `monitor` (after every step), and after the run `columns` (its
columns of the time series), `summary` (its fields of summary.json) and, when the run's
outputs are written, `figures` (its figures of the time series).

Add-ons depend on the station, never the reverse: the station builder only loops over
the add-ons it is given (`cobra_drake.station.addons_for` picks them from a config).
"""

from __future__ import annotations


class AddOn:
    """A feature of the station. Every method is optional: the defaults do nothing."""

    #: Name, for messages and for `Station.addon`.
    name = "addon"
    #: s between the runner's stops to call `between_steps`; None: never stop.
    step_period: float | None = None

    def add_geometry(self, robot) -> None:
        """Registers geometry before the plant is finalized (`robot`: a RobotPlant)."""

    def add_to(self, builder, station) -> None:
        """Adds systems to `builder` and connects them to `station.ports`."""

    def set_initial_state(self, station, root_context) -> None:
        """Changes the initial state (after the station's own)."""

    def between_steps(self, station, root_context) -> None:
        """Acts on the context every `step_period` s (e.g. switches a constraint)."""

    def monitor(self, station, root_context):
        """Called after every step: None, or an EventStatus (ReachedTermination stops
        the run)."""
        return None

    def columns(self, station, root_context, n: int, columns: dict, kinematics) -> dict:
        """Time series columns from the first `n` log samples; `columns` holds the
        station's own (and earlier add-ons') columns so far, `kinematics` the
        StateKinematics (robot/state_kinematics.py) of the logged states."""
        return {}

    def summary(self, station, root_context, df) -> dict:
        """Fields of the run's summary, from its time series `df`."""
        return {}

    def figures(self, config, df) -> list:
        """Figures of the run's time series `df`: (file name under figures/, a function
        returning a matplotlib Figure). The run's writer saves and closes each, in order,
        as it does its own; one that fails is skipped with the others."""
        return []


def overrides(addon: AddOn, method: str) -> bool:
    """True if `addon` has its own `method` (the runner skips hooks nobody uses)."""
    return getattr(type(addon), method) is not getattr(AddOn, method)
