"""The recording's cue of the commanded heading: an arrow over the rolling loop."""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import Cylinder, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from cobra_drake.systems.tumble_controller import COMMAND_NAMES, HEADING_COMMAND


class HeadingMarker(LeafSystem):
    """An arrow (a shaft and a ball at its tip) `height` m above the CoM, parallel to
    the slope plane, pointing along the commanded heading (the controller's "command"
    input). Set with `time_in_recording`, so it is part of a Meshcat recording."""

    PATH = "/steering/heading_command"

    def __init__(self, meshcat, plant, X_WG, period: float, height: float = 0.8, length=0.5):
        super().__init__()
        self._meshcat, self._plant = meshcat, plant
        self._context = plant.CreateDefaultContext()
        self._R_WG = X_WG.rotation()
        self._height, self._length = height, length
        self._command = self.DeclareVectorInputPort("command", len(COMMAND_NAMES))
        self._state = self.DeclareVectorInputPort(
            "plant_state", plant.num_positions() + plant.num_velocities()
        )
        color = Rgba(1.0, 0.2, 0.6, 1.0)
        meshcat.SetObject(f"{self.PATH}/shaft", Cylinder(0.012, length), color)
        meshcat.SetObject(f"{self.PATH}/tip", Sphere(0.03), color)
        # The shaft's cylinder is along its z: turn it onto x, centred half way out.
        meshcat.SetTransform(
            f"{self.PATH}/shaft",
            RigidTransform(RotationMatrix.MakeYRotation(math.pi / 2), [length / 2, 0.0, 0.0]),
        )
        meshcat.SetTransform(f"{self.PATH}/tip", RigidTransform([length, 0.0, 0.0]))
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _publish(self, context):
        self._plant.SetPositionsAndVelocities(self._context, self._state.Eval(context))
        p = self._plant.CalcCenterOfMassPositionInWorld(self._context)
        heading = float(self._command.Eval(context)[HEADING_COMMAND])
        R = self._R_WG @ RotationMatrix.MakeZRotation(heading)
        up = np.asarray(self._R_WG.col(2))
        X = RigidTransform(R, p + self._height * up)
        self._meshcat.SetTransform(self.PATH, X, time_in_recording=context.get_time())
