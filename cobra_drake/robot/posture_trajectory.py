"""Smooth joint set-points for the manoeuvre: minimum-jerk moves along joint-space paths.

A `PosturePath` is a curve q(s), s in [0, 1], through knots (linear between them, or a
cubic spline through closed postures so that every point of it nearly closes the loop).
A `Move` runs along a path from s0 to s1 in T seconds with minimum-jerk timing
s(t) = s0 + (s1 - s0) (10 u^3 - 15 u^4 + 6 u^5), u = t / T: it starts and ends at rest
with zero acceleration, so the set-points ask for no step in torque. Units: rad, rad/s, s.
"""

from __future__ import annotations

import numpy as np
from pydrake.trajectories import PiecewisePolynomial


def min_jerk(u: float) -> tuple[float, float]:
    """(s, ds/du) of the minimum-jerk profile from 0 to 1 at u in [0, 1] (clamped)."""
    u = min(max(u, 0.0), 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2), 30 * u**2 * (1 - u) ** 2


class PosturePath:
    """Joint angles q(s) (rad) for s in [0, 1], through `knots` (rows) at evenly spaced
    s. `smooth` uses a cubic spline with continuous second derivatives (for closed
    postures: between closed knots it leaves a closure error of second order in the
    knot spacing), else straight lines between the knots."""

    def __init__(self, knots, smooth: bool = False):
        knots = np.atleast_2d(np.asarray(knots, dtype=float))
        self.knots = knots
        s = np.linspace(0.0, 1.0, len(knots))
        if len(knots) == 1:
            knots = np.vstack([knots, knots])
            s = np.array([0.0, 1.0])
        if smooth and len(knots) > 2:
            self._pp = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
                s, knots.T, periodic_end_condition=False
            )
        else:
            self._pp = PiecewisePolynomial.FirstOrderHold(s, knots.T)
        self._dpp = self._pp.derivative(1)

    def q(self, s: float) -> np.ndarray:
        """Joint angles at path parameter s (clamped to [0, 1])."""
        return self._pp.value(min(max(s, 0.0), 1.0)).ravel()

    def dq_ds(self, s: float) -> np.ndarray:
        return self._dpp.value(min(max(s, 0.0), 1.0)).ravel()

    @property
    def start(self) -> np.ndarray:
        return self.knots[0]

    @property
    def end(self) -> np.ndarray:
        return self.knots[-1]


class Move:
    """A minimum-jerk move along `path` from s0 to s1 taking `duration` s."""

    def __init__(self, path: PosturePath, duration: float, s0: float = 0.0, s1: float = 1.0):
        if duration <= 0:
            raise ValueError(f"a move needs a duration > 0 s, got {duration}")
        self.path, self.duration, self.s0, self.s1 = path, duration, s0, s1

    def s(self, t: float) -> float:
        """Path parameter t s after the move started."""
        return self.s0 + (self.s1 - self.s0) * min_jerk(t / self.duration)[0]

    def desired(self, t: float) -> np.ndarray:
        """[q; v] (rad; rad/s) t s after the move started (held at the end)."""
        shape, rate = min_jerk(t / self.duration)
        s = self.s0 + (self.s1 - self.s0) * shape
        v = self.path.dq_ds(s) * (self.s1 - self.s0) * rate / self.duration
        return np.concatenate([self.path.q(s), v])


class MoveSequence:
    """Moves one after the other; `desired(t)` holds the last set-point at the end."""

    def __init__(self, moves: list[Move]):
        self.moves = list(moves)
        self.duration = sum(m.duration for m in self.moves)

    def desired(self, t: float) -> np.ndarray:
        for move in self.moves:
            if t < move.duration:
                return move.desired(t)
            t -= move.duration
        return self.moves[-1].desired(self.moves[-1].duration)
