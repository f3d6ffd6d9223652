"""The tumbling controller: heading (or a path of waypoints) and lean by posture.

Every `period` s it reads the estimate (systems/tumble_estimator.py) and the encoders,
and chooses the bend amplitude u (rad) of one posture family (robot/posture.py,
BEND_FAMILIES) by linear state feedback

    u = -K . [lean, lean rate, heading error, heading rate, integral of heading error]

(heading error = heading - commanded heading, wrapped; rad, rad/s, rad s), or by the
curvature law (the same K . z as a lean-equivalent, times g / (v^2 kappa_u): the bend
whose turn holds that lean at the loop's speed v) or the rate law (du/dt = -K_rate .
[z, u]); optionally plus a PRBS (identification) and times a phase schedule (a weight per
contacting module, input "contact_module"); limited to |u| <= u_max and
|du/dt| <= u_rate_max. The set-points are the closed posture at u,
a cubic spline through a table of postures each solved for closure, with the table's slope
times du/dt as the desired joint speeds. Before it commits a new u it predicts the
posture PID's command kp (q_d - q) + kd (v_d - v) from the encoders and, where that
would pass `torque_margin` x the effort limit, steps u only as far toward the wanted
value as keeps it within (never asking more than the drive can give).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem
from scipy.interpolate import CubicSpline

from cobra_drake.systems.tumble_estimator import (
    ESTIMATE_NAMES,
    HEADING,
    HEADING_RATE,
    LEAN,
    LEAN_RATE,
    SPIN,
    X,
    Y,
    wrap_angle,
)

# Discrete state and the "command" output: u (rad), du/dt (rad/s), integral of the
# heading error (rad s), the index of the waypoint being steered to, the commanded
# heading (rad), the torque the PID was predicted to command (N m, largest joint), the
# feedback's part of u (rad; u less the excitation), the spin low-passed over
# SPIN_FILTER s (rad/s; the curvature law's speed, not the polygon's bumps within a side).
U, U_RATE, INTEGRAL, WAYPOINT, HEADING_COMMAND, PREDICTED_TORQUE, FEEDBACK, MEAN_SPIN = range(8)
SPIN_FILTER = 0.5
COMMAND_NAMES = (
    "u",
    "u_rate",
    "heading_integral",
    "waypoint",
    "heading_command",
    "torque",
    "u_feedback",
    "mean_spin",
)


class PostureTable:
    """Closed postures `q` (k, 11) at increasing bend amplitudes `u` (k,, rad); a cubic
    spline in between (the latch residual of a straight line between knots grows as
    the knots' spacing squared: about 1 mm at 7.5 deg near 60 deg, against 0.01 mm for
    the spline, tests/test_steering.py)."""

    def __init__(self, u: np.ndarray, q: np.ndarray):
        self.u, self.q = np.asarray(u, dtype=float), np.asarray(q, dtype=float)
        self._spline = CubicSpline(self.u, self.q, axis=0)
        self._slope = self._spline.derivative()

    def at(self, u: float) -> tuple[np.ndarray, np.ndarray]:
        """(posture rad, its slope dq/du) at amplitude u (clipped to the table)."""
        u = float(np.clip(u, self.u[0], self.u[-1]))
        return self._spline(u), self._slope(u)


class WaypointPath:
    """The path through the start (0, 0) and `waypoints` [(x, y) m], `shape` "legs" (the
    straight legs between them) or "spline" (a cubic spline through them in the chord
    length, natural, or leaving the start along the direction `start` rad if given; as
    a polyline of a piece per `step` m of it), continued straight past the last along
    its direction for `beyond` m. `heading(p, lookahead, leg)` is the bearing (rad)
    from p to the carrot, the point `lookahead` m along the path beyond p's nearest
    point on it at or after the start of leg `leg` (the legs already done are not
    searched). On a straight leg that is the line of sight, the leg's direction
    less atan(e / lookahead) for a cross-track error e (+ left of the leg); ahead of a
    corner the carrot turns into the next leg before the loop gets there, and on a curve
    of radius R it cuts inside, by R (1 - cos(lookahead / R)) once settled.
    `tangent_heading` is the path's own direction at the nearest point less atan(e /
    lookahead): on a straight leg the same, on a curve no inside cut (de/dt = -v e /
    sqrt(e^2 + lookahead^2) on any path, as on a line)."""

    def __init__(
        self, waypoints, shape: str = "legs", step: float = 0.05, beyond=1000.0, start=None
    ):
        knots = np.vstack([np.zeros(2), np.asarray(waypoints, dtype=float).reshape(-1, 2)])
        chord = np.r_[0.0, np.cumsum(np.hypot(*np.diff(knots, axis=0).T))]
        if shape == "spline" and (len(knots) > 2 or start is not None):
            # natural at both ends, or leaving the start along `start` (rad), as the loop
            # does (a unit first derivative in the chord length, which is about arc length)
            first = (2, [0.0, 0.0]) if start is None else (1, [math.cos(start), math.sin(start)])
            spline = CubicSpline(chord, knots, axis=0, bc_type=(first, (2, [0.0, 0.0])))
            # each piece on its own, so that every knot is a vertex of the polyline
            pieces = [
                np.linspace(a, b, int(math.ceil((b - a) / step)) + 1)[:-1]
                for a, b in zip(chord[:-1], chord[1:])
            ]
            u = np.concatenate([*pieces, chord[-1:]])
            points, end = spline(u), spline(chord[-1], 1)
            starts = np.r_[0, np.cumsum([len(piece) for piece in pieces])]  # knots' indices
        else:
            points, end, starts = knots, knots[-1] - knots[-2], np.arange(len(knots))
        end = end / np.linalg.norm(end)
        self.points = np.vstack([points, points[-1] + beyond * end])
        self.s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(self.points, axis=0).T))]
        self._starts = starts

    def nearest(self, p, leg: int = 0) -> float:
        """The arc length (m) of p's nearest point on the path from leg `leg`'s start."""
        k, t = self._nearest_piece(p, leg)
        return float(self.s[k] + t * (self.s[k + 1] - self.s[k]))

    def _nearest_piece(self, p, leg: int) -> tuple[int, float]:
        """(the index of the polyline's piece that holds p's nearest point, at and after
        leg `leg`'s start; the fraction along it, 0..1)."""
        i0 = int(self._starts[min(leg, len(self._starts) - 1)])
        a, ab = self.points[i0:-1], np.diff(self.points[i0:], axis=0)
        t = np.clip(((p - a) * ab).sum(axis=1) / (ab * ab).sum(axis=1), 0.0, 1.0)
        k = int(np.argmin(((a + t[:, None] * ab - p) ** 2).sum(axis=1)))
        return i0 + k, float(t[k])

    def at(self, s: float) -> np.ndarray:
        """The path's point (m) at arc length s (m)."""
        return np.array([np.interp(s, self.s, self.points[:, i]) for i in (0, 1)])

    def heading(self, p, lookahead: float, leg: int = 0) -> float:
        """The bearing (rad) from p (m) to the carrot `lookahead` m ahead (class doc)."""
        d = self.at(self.nearest(p, leg) + lookahead) - p
        return math.atan2(d[1], d[0])

    def tangent_heading(self, p, lookahead: float, leg: int = 0) -> float:
        """The path's direction (rad) at p's nearest point less atan(e / `lookahead`),
        e the signed distance (m, + left) of p from the line of the piece there."""
        k, _ = self._nearest_piece(p, leg)
        along = self.points[k + 1] - self.points[k]
        r = np.asarray(p, dtype=float) - self.points[k]
        e = (along[0] * r[1] - along[1] * r[0]) / np.linalg.norm(along)
        return math.atan2(along[1], along[0]) - math.atan(e / lookahead)


class TumbleController(LeafSystem):
    """Inputs "estimate" (the estimator's), "joint_position" and "joint_velocity" (the
    encoders'). Outputs "desired_state" ([q_d; v_d] of the 11 joints, for the posture
    PID) and "command" (COMMAND_NAMES). `gains` K (5), `table` a PostureTable,
    `heading_steps` [(t s, heading rad)] (the command from t on; the first from 0) or
    `waypoints` [(x, y) m on the slope plane, from the start] with `waypoint_radius` m
    (a waypoint counts as passed within it, or once the estimate is past it along the
    path), steered to straight (`waypoint_path` "pursuit") or along the path through
    them ("legs" or "spline", WaypointPath) at the point `waypoint_lookahead` m ahead
    (`waypoint_aim` "carrot") or by the path's direction there ("tangent"), the spline
    leaving the start along `waypoint_start` rad if given;
    `pid` (kp, kd) and `effort_limit` N m for the torque prediction; before `start` s it
    asks for u = 0; with `open_loop_bend` (rad) it asks for that bend from `start` on,
    with no feedback (the steer map; a parameter of the Context, which
    `set_open_loop_bend` changes); with `external_bend` it asks for input
    "bend_command" (rad) instead, read at each update. Input "contact_module" (1..12, 0
    none) is read only with `phase_weights` (12); `rate_gains` (6), `excitation`
    (amplitude rad, period s, seed) and `curvature` (kappa_u 1/m per rad, rolling radius
    m) select the other laws and the PRBS (module docstring)."""

    def __init__(
        self,
        table: PostureTable,
        gains,
        period: float,
        u_max: float,
        u_rate_max: float,
        heading_steps=(),
        waypoints=(),
        waypoint_radius: float = 1.0,
        waypoint_path: str = "pursuit",
        waypoint_lookahead: float = 4.0,
        waypoint_aim: str = "carrot",
        waypoint_start: float | None = None,
        pid=(60.0, 1.5),
        effort_limit: float = 10.6,
        torque_margin: float = 0.8,
        integral_limit: float = 1.0,
        start: float = 0.0,
        open_loop_bend: float | None = None,
        gains_near=None,
        schedule=(0.0, 0.0),
        rate_gains=None,
        excitation=None,
        phase_weights=None,
        curvature=None,
        external_bend: bool = False,
    ):
        super().__init__()
        self._table = table
        self._K = np.asarray(gains, dtype=float)
        self._period = float(period)
        self._u_max, self._u_rate_max = float(u_max), float(u_rate_max)
        self._steps = sorted((float(t), float(h)) for t, h in heading_steps) or [(0.0, 0.0)]
        self._waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        self._radius = float(waypoint_radius)
        self._lookahead = float(waypoint_lookahead)
        self._path = (
            None
            if waypoint_path == "pursuit" or len(self._waypoints) == 0
            else WaypointPath(self._waypoints, waypoint_path, start=waypoint_start)
        )
        self._tangent = waypoint_aim == "tangent"
        self._kp, self._kd = (float(g) for g in pid)
        self._tau_max = torque_margin * float(effort_limit)
        self._integral_limit = float(integral_limit)
        self._start = float(start)
        # The open-loop bend (rad) is a numeric parameter of the Context, so a study can
        # command it from outside (studies/steering_bound.py) without a branch here.
        self._open_loop = open_loop_bend is not None
        self._bend = self.DeclareNumericParameter(
            BasicVector([0.0 if open_loop_bend is None else float(open_loop_bend)])
        )
        # Gain schedule: `gains_near` for |lean| <= schedule[0] rad, `gains` beyond
        # schedule[1], blended linearly in between.
        self._K_near = None if gains_near is None else np.asarray(gains_near, dtype=float)
        self._schedule = tuple(float(a) for a in schedule)
        # The rate law: du/dt = -K_rate . [lean, lean rate, heading error, heading rate,
        # integral, u] (the bend's rate is the input of the design, analysis/lean_model.py).
        self._K_rate = None if rate_gains is None else np.asarray(rate_gains, dtype=float)
        # A PRBS added to the wanted bend from `start` on (identification): (amplitude
        # rad, switching period s, seed); each period's sign drawn from (seed, index).
        self._excitation = excitation
        # The curvature law: (kappa_u 1/m per rad of bend, rolling radius m). K . z is then
        # a lean-equivalent (rad): the turn curvature that holds a lean phi against gravity
        # at speed v is g phi / v^2, so u = -(g / (v^2 kappa_u)) K . z, v = |spin| r.
        self._curvature = curvature
        n = table.q.shape[1]
        # Phase-scheduled bends: the bend is u x phase_weights[m - 1] while module m
        # (1..12, input "contact_module"; 0: no contact, weight 0) touches the ground.
        self._phase_weights = None if phase_weights is None else np.asarray(phase_weights)
        # With `external_bend`, the wanted bend comes from input "bend_command" (rad), as
        # the open-loop bend does from the parameter (the predictive bend decides it).
        self._external = bool(external_bend)
        self._bend_command = self.DeclareVectorInputPort("bend_command", 1)
        self._estimate = self.DeclareVectorInputPort("estimate", len(ESTIMATE_NAMES))
        self._contact = self.DeclareVectorInputPort("contact_module", 1)
        self._q = self.DeclareVectorInputPort("joint_position", n)
        self._v = self.DeclareVectorInputPort("joint_velocity", n)
        self._state = self.DeclareDiscreteState(BasicVector(np.zeros(len(COMMAND_NAMES))))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort("desired_state", 2 * n, self._calc_desired)
        self.DeclareStateOutputPort("command", self._state)

    def heading_command(self, t: float, x: float, y: float, waypoint: int) -> tuple[float, int]:
        """(commanded heading rad, waypoint index) at time t and estimated position."""
        if len(self._waypoints) == 0:
            # Before the first step: the first step's heading.
            return next(
                (h for s, h in reversed(self._steps) if t >= s - 1e-9), self._steps[0][1]
            ), 0
        p = np.array([x, y])
        while waypoint < len(self._waypoints):
            w = self._waypoints[waypoint]
            along = w - self._leg_start(waypoint)
            passed = (p - w) @ along > 0 if along @ along > 0 else False
            if np.linalg.norm(p - w) > self._radius and not passed:
                break
            waypoint += 1
        if waypoint >= len(self._waypoints):  # the course is done: hold the last leg's heading
            last = self._waypoints[-1] - self._leg_start(len(self._waypoints) - 1)
            return math.atan2(last[1], last[0]), waypoint
        if self._path is not None:
            # Along the path (WaypointPath): near a waypoint the command stays near the
            # path's direction, where pursuit swings.
            if self._tangent:
                return self._path.tangent_heading(p, self._lookahead, waypoint), waypoint
            return self._path.heading(p, self._lookahead, waypoint), waypoint
        d = self._waypoints[waypoint] - p  # pursuit: straight at the waypoint
        return math.atan2(d[1], d[0]), waypoint

    def _leg_start(self, waypoint: int) -> np.ndarray:
        """Where the leg to waypoint `waypoint` starts (m): the one before, or the start."""
        return self._waypoints[waypoint - 1] if waypoint > 0 else np.zeros(2)

    def gains_at(self, lean: float) -> np.ndarray:
        """K at this lean (rad): the schedule's blend, or the one set of gains."""
        if self._K_near is None:
            return self._K
        a, b = self._schedule
        w = float(np.clip((abs(lean) - a) / max(b - a, 1e-9), 0.0, 1.0))
        return (1.0 - w) * self._K_near + w * self._K

    def set_open_loop_bend(self, context, bend: float) -> None:
        """Commands the open-loop bend (rad) in this system's `context`: the controller
        moves to it from its next update, within its rate and torque limits."""
        if not self._open_loop:
            raise ValueError("the open-loop bend is commanded only with steering.mode: open_loop")
        context.get_mutable_numeric_parameter(self._bend).SetAtIndex(0, float(bend))

    def excitation_at(self, t: float) -> float:
        """The PRBS (rad) at time t: +-amplitude, a new sign each period from `start`."""
        if self._excitation is None or t < self._start - 1e-9:
            return 0.0
        amplitude, period, seed = self._excitation
        k = int((t - self._start + 1e-9) // period)
        sign = np.random.default_rng([int(seed), k]).integers(0, 2) * 2 - 1
        return float(amplitude * sign)

    def curvature_scale(self, spin: float) -> float:
        """rad of bend per rad of lean-equivalent: g / (v^2 kappa_u) with the curvature
        law (v = |spin| r, at least 0.3 m/s), else 1 (K . z is the bend itself)."""
        if self._curvature is None:
            return 1.0
        kappa_u, radius = self._curvature
        v = max(abs(spin) * radius, 0.3)
        return 9.81 / (v * v * kappa_u)

    def phase_weight(self, context) -> float:
        """The phase schedule's weight of the module in contact now (0 without one)."""
        module = int(round(self._contact.Eval(context)[0]))
        return float(self._phase_weights[module - 1]) if 1 <= module <= 12 else 0.0

    def _update(self, context, state):
        s = context.get_discrete_state_vector().value().copy()
        e = self._estimate.Eval(context)
        heading_c, s[WAYPOINT] = self.heading_command(
            context.get_time(), e[X], e[Y], int(round(s[WAYPOINT]))
        )
        error = float(wrap_angle(e[HEADING] - heading_c))
        s[INTEGRAL] = np.clip(
            s[INTEGRAL] + error * self._period, -self._integral_limit, self._integral_limit
        )
        features = np.array([e[LEAN], e[LEAN_RATE], error, e[HEADING_RATE], s[INTEGRAL]])
        t = context.get_time()
        if s[MEAN_SPIN] == 0.0:  # the first update: start the filter at the spin seen
            s[MEAN_SPIN] = e[SPIN]
        s[MEAN_SPIN] += (e[SPIN] - s[MEAN_SPIN]) * min(self._period / SPIN_FILTER, 1.0)
        if self._open_loop:  # the steer map's fixed bend, no feedback
            s[FEEDBACK] = context.get_numeric_parameter(self._bend).GetAtIndex(0)
        elif self._external:
            s[FEEDBACK] = self._bend_command.Eval(context)[0]
        elif self._K_rate is None:
            s[FEEDBACK] = -self.gains_at(e[LEAN]) @ features * self.curvature_scale(s[MEAN_SPIN])
        else:  # the rate law integrates its own part of the bend
            s[FEEDBACK] -= self._period * (self._K_rate @ np.append(features, s[U]))
        if t < self._start - 1e-9:  # not yet: hold the rolling posture
            s[FEEDBACK], s[INTEGRAL] = 0.0, 0.0
        excitation = self.excitation_at(t)
        wanted = s[FEEDBACK] + excitation
        if self._phase_weights is not None:
            wanted *= self.phase_weight(context)
        wanted = float(np.clip(wanted, -self._u_max, self._u_max))
        u_old = s[U]
        step = float(
            np.clip(
                wanted - u_old, -self._u_rate_max * self._period, self._u_rate_max * self._period
            )
        )
        q, v = self._q.Eval(context), self._v.Eval(context)
        # Shrink the step until the PID's predicted command is within the margin (or no
        # step: the holding torque alone is then what it is, not of our asking).
        for _ in range(8):
            q_d, slope = self._table.at(u_old + step)
            rate = step / self._period
            tau = self._kp * (q_d - q) + self._kd * (slope * rate - v)
            peak = float(np.max(np.abs(tau)))
            if peak <= self._tau_max or abs(step) < 1e-6:
                break
            step *= 0.5
        s[U], s[U_RATE] = u_old + step, step / self._period
        if self._phase_weights is None:  # anti-windup: the part the limits let through
            s[FEEDBACK] = s[U] - excitation
        s[HEADING_COMMAND], s[PREDICTED_TORQUE] = heading_c, peak
        state.get_mutable_vector().SetFromVector(s)

    def _calc_desired(self, context, output):
        s = context.get_discrete_state_vector().value()
        q_d, slope = self._table.at(s[U])
        output.SetFromVector(np.concatenate([q_d, slope * s[U_RATE]]))
