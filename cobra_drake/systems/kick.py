"""Kicks: force pulses on a module of the tumbling loop, plus any external forces."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import LeafSystem

from cobra_drake.config import KickConfig
from cobra_drake.geometry import loop_normal
from cobra_drake.model import MODULE_NAMES

ForceList = List[ExternallyAppliedSpatialForce_[float]]
_LATCHED, _MODULE, _DIR = 0, 1, slice(2, 5)


def pulse(kick: KickConfig, t: float) -> float:
    """The kick's force magnitude (N) at time t (s)."""
    s = (t - kick.start) / kick.duration
    if not 0.0 <= s < 1.0:
        return 0.0
    return kick.magnitude * (math.sin(math.pi * s) if kick.shape == "half_sine" else 1.0)


def impulse(kick: KickConfig) -> float:
    """The kick's impulse, N s."""
    shape = 2.0 / math.pi if kick.shape == "half_sine" else 1.0
    return kick.magnitude * kick.duration * shape


class KickSource(LeafSystem):
    """Applies the configured kicks and passes on external forces.

    Inputs: `body_poses` (the plant's), `external_forces` (optional, a list of
    ExternallyAppliedSpatialForce). Outputs: `spatial_forces` (into the plant) and
    `kick_force` (6: the kicks' total force in world, N, and where the last active one
    acts, m). The module and direction of a kick are fixed when it starts ("top" means
    the module highest above the ground then; no direction means the loop normal then),
    sampled every `period` seconds.
    """

    def __init__(self, plant, instance, kicks: list[KickConfig], n_ground_W, period: float):
        super().__init__()
        self._kicks = list(kicks)
        self._n = np.asarray(n_ground_W, dtype=float)
        self._bodies = [plant.GetBodyByName(n, instance) for n in MODULE_NAMES]
        self._body_index = [int(b.index()) for b in self._bodies]
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate())
        self._external = self.DeclareAbstractInputPort("external_forces", Value[ForceList]())
        self._state = [self.DeclareDiscreteState(5) for _ in self._kicks]
        if self._kicks:
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._latch)
        # Without kicks the outputs do not depend on time: Drake then caches them, and
        # the plant's every-step evaluation of its applied-force input costs nothing.
        external = {self.input_port_ticket(self._external.get_index())}
        timed = {self.time_ticket(), self.all_state_ticket()} if self._kicks else set()
        self.DeclareAbstractOutputPort("spatial_forces", lambda: Value[ForceList](),
                                       self._calc_forces,
                                       prerequisites_of_calc=external | timed)
        self.DeclareVectorOutputPort(
            "kick_force", 6, self._calc_kick_force,
            prerequisites_of_calc=(timed | {self.input_port_ticket(self._poses.get_index())}
                                   if self._kicks else {self.nothing_ticket()}))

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
            module = (int(np.argmax(p @ self._n)) if kick.module == "top"
                      else MODULE_NAMES.index(kick.module))
            direction = (np.asarray(kick.direction, float) if kick.direction
                         else loop_normal(p))
            new = np.concatenate([[1.0, module], direction / np.linalg.norm(direction)])
            discrete_state.get_mutable_vector(self._state[k]).SetFromVector(new)

    def _active(self, context):
        t = context.get_time()
        for k, kick in enumerate(self._kicks):
            x = context.get_discrete_state(self._state[k]).get_value()
            magnitude = pulse(kick, t)
            if x[_LATCHED] and magnitude > 0:
                yield int(x[_MODULE]), magnitude * x[_DIR]

    def _calc_forces(self, context, output):
        forces = []
        if self._external.HasValue(context):
            forces.extend(self._external.Eval(context))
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
