"""Kicks: force pulses on a module of the tumbling loop."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import BasicVector, LeafSystem

from cobra_drake.config import KickConfig
from cobra_drake.kinematics import loop_normal
from cobra_drake.robot.model import MODULE_NAMES
from cobra_drake.systems.force_sum import ForceList

_LATCHED, _MODULE, _DIR = 0, 1, slice(2, 5)


def pulse(kick: KickConfig, t: float, magnitude: float | None = None) -> float:
    """The kick's force magnitude (N) at time t (s); `magnitude` (N, peak) in place of
    the config's."""
    s = (t - kick.start) / kick.duration
    if not 0.0 <= s < 1.0:
        return 0.0
    peak = kick.magnitude if magnitude is None else magnitude
    return peak * (math.sin(math.pi * s) if kick.shape == "half_sine" else 1.0)


def impulse(kick: KickConfig, magnitude: float | None = None) -> float:
    """The kick's impulse, N s; `magnitude` (N, peak) in place of the config's."""
    shape = 2.0 / math.pi if kick.shape == "half_sine" else 1.0
    peak = kick.magnitude if magnitude is None else magnitude
    return peak * kick.duration * shape


class KickSource(LeafSystem):
    """Applies the configured kicks.

    Input: `body_poses` (the plant's). Outputs: `spatial_forces` (a list of
    ExternallyAppliedSpatialForce, into the plant) and `kick_force` (6: the kicks'
    total force in world, N, and where the last active one acts, m). The module and
    direction of a kick are fixed when it starts ("top" means the module highest above
    the ground then; no direction means the loop normal then; `side` -1 reverses it),
    sampled every `period` seconds; that choice is discrete state. The kicks' peak
    magnitudes (N) are a numeric parameter of the Context (`set_magnitudes`), so a
    cloned context carries them.
    """

    def __init__(self, plant, instance, kicks: list[KickConfig], n_ground_W, period: float):
        super().__init__()
        self._kicks = list(kicks)
        self._n = np.asarray(n_ground_W, dtype=float)
        self._bodies = [plant.GetBodyByName(n, instance) for n in MODULE_NAMES]
        self._body_index = [int(b.index()) for b in self._bodies]
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self._state = [self.DeclareDiscreteState(5) for _ in self._kicks]
        self._magnitudes = self.DeclareNumericParameter(
            BasicVector([k.magnitude for k in self._kicks])
        )
        if self._kicks:
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._latch)
        # Without kicks the outputs do not depend on time: Drake then caches them, and
        # the plant's every-step evaluation of its applied-force input costs nothing.
        timed = (
            {self.time_ticket(), self.all_state_ticket(), self.all_parameters_ticket()}
            if self._kicks
            else {self.nothing_ticket()}
        )
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: Value[ForceList](),
            self._calc_forces,
            prerequisites_of_calc=timed,
        )
        self.DeclareVectorOutputPort(
            "kick_force",
            6,
            self._calc_kick_force,
            prerequisites_of_calc=(
                timed | {self.input_port_ticket(self._poses.get_index())}
                if self._kicks
                else {self.nothing_ticket()}
            ),
        )

    def set_magnitudes(self, context, magnitudes) -> None:
        """Sets the kicks' peak magnitudes (N) in this system's `context`."""
        context.get_mutable_numeric_parameter(self._magnitudes).SetFromVector(
            np.asarray(magnitudes, dtype=float)
        )

    def magnitudes(self, context) -> np.ndarray:
        """The kicks' peak magnitudes (N) in `context`."""
        return context.get_numeric_parameter(self._magnitudes).get_value()

    def _positions(self, context):
        poses = self._poses.Eval(context)
        return np.array([poses[i].translation() for i in self._body_index])

    def _latch(self, context, discrete_state):
        t = context.get_time()
        for k, kick in enumerate(self._kicks):
            x = context.get_discrete_state(self._state[k]).get_value()
            if x[_LATCHED] or t < kick.start - 1e-12:
                continue
            p = self._positions(context)
            module = (
                int(np.argmax(p @ self._n))
                if kick.module == "top"
                else MODULE_NAMES.index(kick.module)
            )
            direction = np.asarray(kick.direction, float) if kick.direction else loop_normal(p)
            direction = kick.side * direction / np.linalg.norm(direction)
            new = np.concatenate([[1.0, module], direction])
            discrete_state.get_mutable_vector(self._state[k]).SetFromVector(new)

    def _active(self, context):
        t = context.get_time()
        peaks = self.magnitudes(context)
        for k, kick in enumerate(self._kicks):
            x = context.get_discrete_state(self._state[k]).get_value()
            magnitude = pulse(kick, t, peaks[k])
            if x[_LATCHED] and magnitude > 0:
                yield int(x[_MODULE]), magnitude * x[_DIR]

    def _calc_forces(self, context, output):
        forces = []
        for module, f_W in self._active(context):
            applied = ExternallyAppliedSpatialForce_[float]()
            applied.body_index = self._bodies[module].index()
            applied.p_BoBq_B = np.zeros(3)  # the module's CoM
            applied.F_Bq_W = SpatialForce(np.zeros(3), f_W)
            forces.append(applied)
        output.set_value(forces)

    def _calc_kick_force(self, context, output):
        total, point = np.zeros(3), np.zeros(3)
        active = list(self._active(context))
        if active:
            poses = self._poses.Eval(context)
            for module, f_W in active:
                total += f_W
                point = poses[self._body_index[module]].translation()
        output.SetFromVector(np.concatenate([total, point]))
