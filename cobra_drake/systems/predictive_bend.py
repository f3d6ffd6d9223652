"""The predictive bend: every `period` s, the bend that a planner (a model of the loop
and a search over candidate bends, station/predictive.py) finds best from the state the
robot has rebuilt from its sensors (systems/loop_state_estimator.py) and the tumbling
controller's own command state. The planner sees only these two inputs and the time, so
a decision is a function of the Context: a cloned Context repeats it."""

from __future__ import annotations

import typing

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

# Discrete state and the "plan" output: the bend chosen (rad), its cost and the worst
# candidate's (deg^2 s), the number of candidates that fell.
BEND, COST, WORST, FALLEN = range(4)
PLAN_NAMES = ("bend", "cost", "worst_cost", "fallen")

Planner = typing.Callable[[float, np.ndarray, np.ndarray, float], tuple[float, float, float, int]]


class PredictiveBend(LeafSystem):
    """Inputs "plant_state" (`nx`, the rebuilt [q; v]) and "command" (`n_command`, the
    tumbling controller's command state). Outputs "bend_command" (1, rad; 0 before the
    first decision) and "plan" (PLAN_NAMES). `planner(t, x, command, bend)` returns
    (bend rad, cost, worst cost, candidates fallen) given the bend commanded until now
    (rad; the tumbling controller, updating at the same instant, still reads it); it is
    called every `period` s from t = 0."""

    def __init__(self, planner: Planner, nx: int, n_command: int, period: float):
        super().__init__()
        self._planner = planner
        self._x = self.DeclareVectorInputPort("plant_state", nx)
        self._command = self.DeclareVectorInputPort("command", n_command)
        self._state = self.DeclareDiscreteState(BasicVector(np.zeros(len(PLAN_NAMES))))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        self.DeclareVectorOutputPort("bend_command", 1, self._calc_bend)
        self.DeclareStateOutputPort("plan", self._state)

    def _update(self, context, state):
        bend, cost, worst, fallen = self._planner(
            context.get_time(),
            self._x.Eval(context).copy(),
            self._command.Eval(context).copy(),
            context.get_discrete_state_vector().value()[BEND],
        )
        state.get_mutable_vector().SetFromVector([bend, cost, worst, fallen])

    def _calc_bend(self, context, output):
        output.SetFromVector([context.get_discrete_state_vector().value()[BEND]])
