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
# candidate's (deg^2 s), the number of candidates that fell, then the state of the
# planner's heading loop (TURN; 0 when it has none): the heading error's integral (deg
# s), the estimated turn at zero lean (deg/s), the heading (rad) and lean (deg) at the
# last decision, 1 once there was one, the trim added to the lean asked for (deg), the
# heading command at the last decision (rad) and its rate (deg/s), and the lean the turn
# law asked for then (deg from the vertical, the trim not included; within the turn's
# lean limit, or past it by the rate's lean with command_rate_outside_limit): at the
# limit, the loop turns as fast as the limit lets it. Last, the bend the chosen plan
# switches to later (rad; the bend itself when it is held: switch_fractions).
BEND, COST, WORST, FALLEN = range(4)
TURN_INTEGRAL, TURN_OFFSET, TURN_HEADING, TURN_LEAN, TURN_SEEN, TURN_TRIM = range(4, 10)
TURN_COMMAND, TURN_COMMAND_RATE, TURN_LEAN_ASKED = range(10, 13)
TURN = slice(TURN_INTEGRAL, TURN_LEAN_ASKED + 1)
BEND_THEN = TURN_LEAN_ASKED + 1
PLAN_NAMES = ("bend", "cost", "worst_cost", "fallen") + (
    "turn_integral",
    "turn_offset",
    "turn_heading",
    "turn_lean",
    "turn_seen",
    "turn_trim",
    "turn_command",
    "turn_command_rate",
    "turn_lean_asked",
    "bend_then",
)

Planner = typing.Callable[
    ..., tuple[float, float, float, int, np.ndarray | None, np.ndarray, float]
]


class PredictiveBend(LeafSystem):
    """Inputs "plant_state" (`nx`, the rebuilt [q; v]) and "command" (`n_command`, the
    tumbling controller's command state). Outputs "bend_command" (1, rad; 0 before the
    first decision) and "plan" (PLAN_NAMES). Every `period` s from t = 0,
    `planner(t, x, command, bend, predicted, turn)` returns (bend rad, cost, worst
    cost, candidates fallen, the state it predicts for the next decision or None, the
    heading loop's state updated, the bend its plan switches to later, rad), given the
    bend commanded until now (rad; the tumbling controller, updating at the same
    instant, still reads it), the state the last decision predicted for now (None at
    the first) and the heading loop's state until now (plan[TURN]). The prediction is
    the second group of this system's discrete state ([q; v], then 1 when set), so a
    cloned Context carries it, as it carries the heading loop's state (in "plan")."""

    def __init__(self, planner: Planner, nx: int, n_command: int, period: float):
        super().__init__()
        self._planner = planner
        self._x = self.DeclareVectorInputPort("plant_state", nx)
        self._command = self.DeclareVectorInputPort("command", n_command)
        self._plan = self.DeclareDiscreteState(BasicVector(np.zeros(len(PLAN_NAMES))))
        self._prediction = self.DeclareDiscreteState(BasicVector(np.zeros(nx + 1)))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        self.DeclareVectorOutputPort("bend_command", 1, self._calc_bend)
        self.DeclareStateOutputPort("plan", self._plan)

    def _update(self, context, state):
        plan = context.get_discrete_state(self._plan).value()
        held = context.get_discrete_state(self._prediction).value()
        bend, cost, worst, fallen, predicted, turn, then = self._planner(
            context.get_time(),
            self._x.Eval(context).copy(),
            self._command.Eval(context).copy(),
            plan[BEND],
            held[:-1].copy() if held[-1] else None,
            plan[TURN].copy(),
        )
        state.get_mutable_vector(self._plan).SetFromVector([bend, cost, worst, fallen, *turn, then])
        held = np.zeros(len(held)) if predicted is None else np.append(predicted, 1.0)
        state.get_mutable_vector(self._prediction).SetFromVector(held)

    def _calc_bend(self, context, output):
        output.SetFromVector([context.get_discrete_state(self._plan).value()[BEND]])
