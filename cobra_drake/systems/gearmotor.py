"""The joints' gearmotor drive: what the servo's electronics and gearbox make of the
posture controller's command (docs/actuators.md).

The rest of the gearmotor is in the plant, by Drake's own means: the rotor's inertia
reflected through the gear (J N^2 on the joint's diagonal of the mass matrix) and,
under a voltage drive, the back EMF as joint damping tau_stall / no_load_speed, which
together with the voltage clamp here is the DC motor's torque-speed line
    tau = tau_stall V / V_max - (tau_stall / w_0) w,   |V| <= V_max.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from cobra_drake.config import ActuatorConfig


def drive_torque(command, w, stall: float, actuator: ActuatorConfig) -> np.ndarray:
    """Joint torques (N m) for the controller's `command` (N m) at joint speeds `w`
    (rad/s): the drive's limit, then the gear's Coulomb friction.

    - voltage drive: the command sets the voltage, clamped at +-stall (the plant's joint
      damping adds the back EMF's -stall w / w_0);
    - current drive: the back EMF is compensated within the voltage limit, so the
      torque stays in [-stall - b w, stall - b w] and within +-stall, b = stall / w_0;
    - none: the bare clamp at +-stall.
    The friction -c tanh(w / w_f) opposes the motion, c = `coulomb_friction`."""
    command, w = np.asarray(command, dtype=float), np.asarray(w, dtype=float)
    if actuator.drive == "current":
        b = stall / actuator.no_load_speed
        low, high = np.maximum(-stall, -stall - b * w), np.minimum(stall, stall - b * w)
    else:
        low, high = -stall, stall
    torque = np.clip(command, low, high)
    if actuator.coulomb_friction > 0:
        torque = torque - actuator.coulomb_friction * np.tanh(w / actuator.friction_velocity)
    return torque


class GearmotorDrive(LeafSystem):
    """Inputs `command` (n, N m: the posture controller's output) and `state` (the
    plant's [q; v]); output `torque` (n, N m) into the plant's actuation, by
    `drive_torque` at the joints' speeds. `velocity_selector` (n x nx) picks the
    joints' speeds out of the state."""

    def __init__(self, velocity_selector: np.ndarray, stall: float, actuator: ActuatorConfig):
        super().__init__()
        self._S = np.asarray(velocity_selector, dtype=float)
        self._stall, self._actuator = float(stall), actuator
        n, nx = self._S.shape
        self._command = self.DeclareVectorInputPort("command", n)
        self._state = self.DeclareVectorInputPort("state", nx)
        self.DeclareVectorOutputPort("torque", n, self._calc)

    def _calc(self, context, output):
        w = self._S @ self._state.Eval(context)
        output.SetFromVector(
            drive_torque(self._command.Eval(context), w, self._stall, self._actuator)
        )
