"""The mode supervisor of the snake-to-wheel manoeuvre: which mode the robot is in, the
posture controller's set-points, and whether the latch should hold.

Modes (index: name): 0 open_chain, 1 curling, 2 latching, 3 latched, 4 initiating,
5 tumbling, 6 unlatching. Commands start curling, initiating and unlatching (each at its
time, or later once the mode it follows is reached); the supervisor itself goes
  curling -> latching     when the plug is within tolerance of the socket pose: the
                          fins unfold and pull the head home (the weld activates),
  latching -> latched     after the fins' engagement time, if the head is then within
                          tolerance (else back to curling: the fins retract),
  initiating -> tumbling  when the spin passes `return_spin`,
  unlatching -> open_chain after the fins retracted and the loop opened.
The latch holds from latching to tumbling and while the fins retract.

A LeafSystem cannot switch the plant's weld constraint (that is a parameter of the
plant's context), so the supervisor publishes `latch_active` and the runner
(the Maneuver add-on, station/maneuver.py) applies it between the runner's steps of
`period`. The mode is abstract state (an int), the times and path positions discrete
state; decisions are an unrestricted update, so they see the state at their own
instant, as the observers do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from cobra_drake.config import MANEUVER_MODES, ManeuverCommand
from cobra_drake.config.schema import check_commands
from cobra_drake.robot.plant import cobra_parts, latch_frames
from cobra_drake.robot.posture_trajectory import Move, MoveSequence, PosturePath

OPEN_CHAIN, CURLING, LATCHING, LATCHED, INITIATING, TUMBLING, UNLATCHING = range(7)
LATCH_HOLDS = (LATCHING, LATCHED, INITIATING, TUMBLING)

# The state: the mode (abstract, an int) and a discrete vector of the times and path
# positions it needs (the decision logic below reads them as one vector x, x[_MODE] the
# mode, so that `next_state` stays a plain function of x).
_MODE, _T_ENTRY, _T_CURL, _S_ENTRY, _NEXT, _UNLATCHED = range(6)
_N_STATE = 6


@dataclass
class ManeuverPlan:
    """Everything the supervisor moves along (joint angles in rad, times in s)."""

    curl: MoveSequence  # from the lying chain to the closed hexagon
    shift: PosturePath  # closed postures, s = 0 the standing hexagon, s = 1 the full shift
    rolling: np.ndarray  # the planar hexagon held while tumbling
    open_posture: np.ndarray  # after unlatching
    shift_duration: float
    return_duration: float
    open_duration: float
    engagement_time: float
    latch_tolerance: float  # m
    latch_angle_tolerance: float  # rad
    return_spin: float  # rad/s


class ModeSupervisor(LeafSystem):
    """Inputs: `plant_state` ([q; v] of the plant). Outputs: `desired_state` ([q; v] of
    the 11 joints, rad and rad/s, into the PID), `mode` (1: the mode index),
    `latch_active` (1: 1.0 when the weld should hold), `spin` (1: rad/s about the
    ground's y axis, positive rolling downhill, as the supervisor measures it).
    `standing`: it starts latched, in the hexagon, waiting for the initiating command.

    Decisions are a periodic discrete update every `period` s; set-points are
    evaluated continuously in time from the mode's entry time.
    """

    def __init__(
        self,
        plant,
        instance,
        plan: ManeuverPlan,
        commands: list[ManeuverCommand],
        rolling_axis_W,
        period: float,
        standing: bool = False,
    ):
        super().__init__()
        check_commands(commands, start="standing" if standing else "lying")
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._bodies, joints = cobra_parts(plant, instance)
        self._q_index = [j.position_start() for j in joints]
        self._socket, self._plug = latch_frames(plant, instance)
        self._plan = plan
        self._commands = [(MANEUVER_MODES.index(c.mode), c.at) for c in commands]
        self._axis = np.asarray(rolling_axis_W, dtype=float)
        self._n = len(joints)
        self._state_in = self.DeclareVectorInputPort(
            "plant_state", plant.num_positions() + plant.num_velocities()
        )
        # A standing start is latched already, in the hexagon (path position 0).
        self._mode = self.DeclareAbstractState(Value[object](LATCHED if standing else OPEN_CHAIN))
        self._state = self.DeclareDiscreteState(_N_STATE - 1)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._decide)
        state = {self.xd_ticket(), self.xa_ticket()}
        self.DeclareVectorOutputPort(
            "desired_state", 2 * self._n, self._calc_desired, {self.time_ticket()} | state
        )
        self.DeclareVectorOutputPort("mode", 1, self._calc_mode, state)
        self.DeclareVectorOutputPort(
            "latch_active", 1, self._calc_latch, {self.time_ticket()} | state
        )
        self.DeclareVectorOutputPort("spin", 1, self._calc_spin, {self.all_input_ports_ticket()})

    # ------------------------------------------------------------ measurements

    def _set_plant(self, context):
        x = self._state_in.Eval(context)
        self._plant.SetPositionsAndVelocities(self._plant_context, x)
        return self._plant_context

    def latch_error(self, context) -> tuple[float, float]:
        """(m, rad): the plug's distance from the socket and its rotation from it."""
        X_SP = self._plug.CalcPose(self._set_plant(context), self._socket)
        return (
            float(np.linalg.norm(X_SP.translation())),
            float(X_SP.rotation().ToAngleAxis().angle()),
        )

    def measured_spin(self, context) -> float:
        """Angular velocity of the side standing on the ground, (L06, L07), about the
        rolling axis (rad/s): unlike the mean over all modules it stays zero while the
        posture changes and only turns when the loop tips over its downhill vertex."""
        pc = self._set_plant(context)
        w = np.mean(
            [
                self._plant.EvalBodySpatialVelocityInWorld(pc, b).rotational()
                for b in self._bodies[5:7]
            ],
            axis=0,
        )
        return float(w @ self._axis)

    # ------------------------------------------------------------ set-points

    def _shift_s(self, x, t) -> float:
        """Where on the shift path the set-point is, t s into the current mode."""
        mode, s_entry = int(x[_MODE]), x[_S_ENTRY]
        p = self._plan
        if mode == INITIATING:
            return Move(p.shift, p.shift_duration, s_entry, 1.0).s(t)
        if mode == TUMBLING:
            return Move(p.shift, p.return_duration, s_entry, 0.0).s(t)
        return s_entry

    def desired(self, x, time: float) -> np.ndarray:
        """[q; v] set-point for discrete state `x` at `time`."""
        p = self._plan
        mode, t = int(x[_MODE]), time - x[_T_ENTRY]
        zeros = np.zeros(self._n)
        if mode == OPEN_CHAIN:
            q = p.open_posture if x[_UNLATCHED] else p.curl.desired(0.0)[: self._n]
            return np.concatenate([q, zeros])
        if mode in (CURLING, LATCHING):
            return p.curl.desired(time - x[_T_CURL])
        if mode == INITIATING:
            return Move(p.shift, p.shift_duration, x[_S_ENTRY], 1.0).desired(t)
        if mode == TUMBLING:  # straight to the planar hexagon
            path = PosturePath([p.shift.q(x[_S_ENTRY]), p.rolling])
            return Move(path, p.return_duration).desired(t)
        q_latched = p.rolling if x[_S_ENTRY] < 0 else p.shift.q(x[_S_ENTRY])
        if mode == UNLATCHING and t > p.engagement_time:
            opening = Move(PosturePath([q_latched, p.open_posture]), p.open_duration)
            return opening.desired(t - p.engagement_time)
        return np.concatenate([q_latched, zeros])  # latched; unlatching, fins retracting

    def state_vector(self, context) -> np.ndarray:
        """The supervisor's state as one vector (mode first, see _MODE...)."""
        mode = context.get_abstract_state(self._mode).get_value()
        return np.concatenate([[mode], context.get_discrete_state(self._state).get_value()])

    def set_state_vector(self, context, x) -> None:
        """Sets the supervisor's state in `context` from one vector (`state_vector`)."""
        context.get_mutable_abstract_state(int(self._mode)).set_value(int(x[_MODE]))
        context.SetDiscreteState(int(self._state), np.asarray(x[1:], dtype=float))

    def _calc_desired(self, context, output):
        output.SetFromVector(self.desired(self.state_vector(context), context.get_time()))

    def _calc_mode(self, context, output):
        output.SetAtIndex(0, float(context.get_abstract_state(self._mode).get_value()))

    def latch_holds(self, x, time: float) -> bool:
        mode = int(x[_MODE])
        return mode in LATCH_HOLDS or (
            mode == UNLATCHING and time - x[_T_ENTRY] < self._plan.engagement_time
        )

    def _calc_latch(self, context, output):
        x = self.state_vector(context)
        output.SetAtIndex(0, float(self.latch_holds(x, context.get_time())))

    def _calc_spin(self, context, output):
        output.SetAtIndex(0, self.measured_spin(context))

    # ------------------------------------------------------------ decisions

    def _command_due(self, x, t: float, mode: int) -> bool:
        k = int(x[_NEXT])
        return (
            k < len(self._commands)
            and self._commands[k][0] == mode
            and t >= self._commands[k][1] - 1e-9
        )

    def next_state(self, x, context) -> np.ndarray:
        """The discrete state after a decision at the context's time."""
        t = context.get_time()
        p = self._plan
        x = np.array(x, dtype=float)
        mode, in_mode = int(x[_MODE]), t - x[_T_ENTRY]

        def enter(new_mode, s_entry=None, command=False):
            x[_MODE], x[_T_ENTRY] = new_mode, t
            if s_entry is not None:
                x[_S_ENTRY] = s_entry
            if command:
                x[_NEXT] += 1

        def within() -> bool:
            pos, ang = self.latch_error(context)
            return pos <= p.latch_tolerance and ang <= p.latch_angle_tolerance

        if mode == OPEN_CHAIN and not x[_UNLATCHED] and self._command_due(x, t, CURLING):
            enter(CURLING, command=True)
            x[_T_CURL] = t
        elif mode == CURLING and within():
            enter(LATCHING)
        elif mode == LATCHING and in_mode >= p.engagement_time - 1e-9:
            enter(LATCHED if within() else CURLING, s_entry=0.0)
        elif mode == LATCHED and self._command_due(x, t, INITIATING):
            enter(INITIATING, s_entry=0.0, command=True)
        elif mode in (LATCHED, TUMBLING) and self._command_due(x, t, UNLATCHING):
            enter(UNLATCHING, s_entry=0.0 if mode == LATCHED else -1.0, command=True)
        elif mode == INITIATING and self.measured_spin(context) >= p.return_spin:
            enter(TUMBLING, s_entry=self._shift_s(x, in_mode))
        elif mode == UNLATCHING and in_mode >= p.engagement_time + p.open_duration - 1e-9:
            enter(OPEN_CHAIN)
            x[_UNLATCHED] = 1.0
        return x

    def _decide(self, context, state):
        x = self.next_state(self.state_vector(context), context)
        state.get_mutable_abstract_state(int(self._mode)).set_value(int(x[_MODE]))
        state.get_mutable_discrete_state(int(self._state)).SetFromVector(x[1:])

    def mode_of(self, context) -> int:
        return int(context.get_abstract_state(self._mode).get_value())


def mode_name(index: int) -> str:
    return MANEUVER_MODES[int(index)]
