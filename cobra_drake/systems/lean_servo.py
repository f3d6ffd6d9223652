"""An oracle lean servo: an external torque about the rolling loop's travel direction that
holds its lean at a set-point, from the plant's true poses (a measuring device, not a
controller the robot could have: docs/steering.md, "The bend's direct turn").

With n the loop normal (the plane through the module centres, oriented by the
circulation, as the `tilt_deg` column) and z the slope's normal, the lean is
phi = asin(n . z) and the travel direction d = n x z / |n x z|; a torque along +d turns
n toward z, so it raises the lean. The servo's torque is a PID on the lean error,
tau = -(kp (phi - phi_0) + ki integral + kd phi'), phi' from the modules' mean angular
velocity w: phi' = ((w x n) . z) / cos(phi). It is applied as a pure couple, tau d / 12
on each module (no net force), updated every `period` s.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import BasicVector, LeafSystem

from cobra_drake.kinematics import cross, loop_normal
from cobra_drake.systems.force_sum import ForceList

# Discrete state and the "servo" output: the torque (N m, along d), the lean error's
# integral (rad s), the lean (rad), its rate (rad/s), the travel direction d (3, world).
TORQUE, INTEGRAL, LEAN, LEAN_RATE = range(4)
DIRECTION = slice(4, 7)
SERVO_NAMES = ("torque", "integral", "lean", "lean_rate", "d_x", "d_y", "d_z")


def lean_and_direction(positions: np.ndarray, omegas: np.ndarray, z: np.ndarray):
    """(lean rad, lean rate rad/s, travel direction d) of the loop through module centres
    `positions` (12, 3) turning at the modules' angular velocities `omegas` (12, 3), on
    the slope of unit normal `z` (world)."""
    n = loop_normal(positions)
    sin_lean = float(np.clip(n @ z, -1.0, 1.0))
    d = cross(n, z)
    d = d / max(math.sqrt(d @ d), 1e-12)
    cos_lean = max(math.sqrt(1.0 - sin_lean**2), 1e-6)
    rate = float(cross(omegas.mean(axis=0), n) @ z) / cos_lean
    return math.asin(sin_lean), rate, d


class LeanServo(LeafSystem):
    """Inputs "body_poses" and "body_spatial_velocities" (the plant's). Outputs
    "spatial_forces" (a list of ExternallyAppliedSpatialForce: the couple, into the
    plant) and "servo" (SERVO_NAMES: N m, rad s, rad, rad/s, unit vector). `bodies` the
    12 modules, `z` the slope's unit normal (world); gains `kp` (N m/rad), `ki`
    (N m/(rad s)), `kd` (N m s/rad); `lean` the set-point (rad); updated every `period`
    s from `start` s on (before, no torque)."""

    def __init__(self, plant, bodies, z, kp, ki, kd, period, lean=0.0, start=0.0):
        super().__init__()
        self._bodies = list(bodies)
        self._index = [int(b.index()) for b in self._bodies]
        self._z = np.asarray(z, dtype=float)
        self._kp, self._ki, self._kd = float(kp), float(ki), float(kd)
        self._period, self._lean, self._start = float(period), float(lean), float(start)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", plant.get_body_spatial_velocities_output_port().Allocate()
        )
        self._state = self.DeclareDiscreteState(BasicVector(np.zeros(len(SERVO_NAMES))))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: Value[ForceList](),
            self._calc_forces,
            prerequisites_of_calc={self.all_state_ticket()},
        )
        self.DeclareStateOutputPort("servo", self._state)

    def _update(self, context, discrete_state):
        s = context.get_discrete_state_vector().value().copy()
        poses, velocities = self._poses.Eval(context), self._velocities.Eval(context)
        p = np.array([poses[i].translation() for i in self._index])
        w = np.array([velocities[i].rotational() for i in self._index])
        lean, rate, d = lean_and_direction(p, w, self._z)
        on = context.get_time() >= self._start - 1e-12
        error = lean - self._lean
        s[INTEGRAL] += error * self._period if on else 0.0
        s[TORQUE] = -(self._kp * error + self._ki * s[INTEGRAL] + self._kd * rate) if on else 0.0
        s[LEAN], s[LEAN_RATE], s[DIRECTION] = lean, rate, d
        discrete_state.get_mutable_vector().SetFromVector(s)

    def _calc_forces(self, context, output):
        s = context.get_discrete_state_vector().value()
        couple = s[TORQUE] * s[DIRECTION] / len(self._bodies)
        forces = []
        for body in self._bodies:
            applied = ExternallyAppliedSpatialForce_[float]()
            applied.body_index = body.index()
            applied.p_BoBq_B = np.zeros(3)
            applied.F_Bq_W = SpatialForce(couple, np.zeros(3))
            forces.append(applied)
        output.set_value(forces)
