"""The recording's cue of the manoeuvre's mode: a coloured sphere above the CoM."""

from __future__ import annotations

from pydrake.geometry import Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from cobra_drake.config import MANEUVER_MODES

MODE_COLORS = {  # by mode name
    "open_chain": (0.6, 0.6, 0.6),
    "curling": (0.1, 0.5, 1.0),
    "latching": (1.0, 0.85, 0.0),
    "latched": (0.0, 0.8, 0.2),
    "initiating": (1.0, 0.5, 0.0),
    "tumbling": (0.9, 0.1, 0.1),
    "unlatching": (0.7, 0.2, 0.9),
}


class ModeMarker(LeafSystem):
    """A sphere above the CoM whose colour shows the supervisor's mode (MODE_COLORS): one
    sphere per mode under /maneuver/mode/<name>, only the current one visible. Set with
    `time_in_recording`, so the cue is part of a Meshcat recording."""

    def __init__(self, meshcat, plant, period: float, height: float = 0.9):
        super().__init__()
        self._meshcat, self._plant = meshcat, plant
        self._context = plant.CreateDefaultContext()
        self._height = height
        self._mode = self.DeclareVectorInputPort("mode", 1)
        self._state = self.DeclareVectorInputPort(
            "plant_state", plant.num_positions() + plant.num_velocities()
        )
        for name, rgb in MODE_COLORS.items():
            meshcat.SetObject(f"/maneuver/mode/{name}", Sphere(0.04), Rgba(*rgb, 1.0))
            meshcat.SetProperty(f"/maneuver/mode/{name}", "visible", False)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _publish(self, context):
        t = context.get_time()
        self._plant.SetPositionsAndVelocities(self._context, self._state.Eval(context))
        p = self._plant.CalcCenterOfMassPositionInWorld(self._context)
        X = RigidTransform(p + [0.0, 0.0, self._height])
        current = MANEUVER_MODES[int(round(self._mode.Eval(context)[0]))]
        for name in MODE_COLORS:
            path = f"/maneuver/mode/{name}"
            self._meshcat.SetProperty(path, "visible", name == current, time_in_recording=t)
            self._meshcat.SetTransform(path, X, time_in_recording=t)
