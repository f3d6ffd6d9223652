"""Stops a run that diverges: a LeafSystem checking the plant's state at 100 Hz."""

from __future__ import annotations

import re

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from cobra_drake.config import LimitsConfig
from cobra_drake.kinematics import depths

# Divergence is slow next to a step and the logs until then are kept, so 100 Hz is
# enough. A periodic event of a system costs nothing between its instants; a Simulator
# monitor would be called, in Python, after every step.
CHECK_PERIOD = 0.01  # s
_FAILED = re.compile(r'failed with message: "(.*)"\s*$', re.DOTALL)


def failure_cause(error: BaseException) -> str | None:
    """The message an event failed with, as the Simulator's exception carries it
    (the cause travels with the event, not in a Python attribute); None if the error
    is not an event's failure (a solver's, say)."""
    match = _FAILED.search(str(error))
    return match.group(1) if match else None


class DivergenceMonitor(LeafSystem):
    """Fails the simulation (the Simulator raises RuntimeError, whose text carries the
    cause: `failure_cause`) when the state is not finite, a generalized velocity exceeds
    `limits.max_speed` (m/s or rad/s), or a module's lowest point sinks deeper than
    `limits.max_penetration` (m) below the ground plane. Inputs `state` (the plant's
    [q; v]) and `body_poses` (the plant's). `bodies` are the modules, `lengths` and
    `radii` (m) their shells', `X_WG` the ground frame. Stateless."""

    def __init__(
        self,
        plant,
        bodies,
        lengths,
        radii,
        X_WG,
        limits: LimitsConfig,
        period: float = CHECK_PERIOD,
    ):
        super().__init__()
        self._plant = plant
        self._nq = plant.num_positions()
        self._index = [int(b.index()) for b in bodies]
        self._lengths = np.asarray(lengths, dtype=float)
        self._radii = np.asarray(radii, dtype=float)
        self._n = np.asarray(X_WG.rotation().col(2), dtype=float)
        self._origin = np.asarray(X_WG.translation(), dtype=float)
        self._limits = limits
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self.DeclarePeriodicPublishEvent(period, 0.0, self._check)

    def diagnose(self, context) -> str | None:
        """Why the state in `context` counts as diverged, or None."""
        x = self._state.Eval(context)
        t = context.get_time()
        if not np.all(np.isfinite(x)):
            return f"state became NaN/inf at t = {t:.4f} s"
        if np.max(np.abs(x[self._nq :])) > self._limits.max_speed:
            return (
                f"a velocity exceeded limits.max_speed = {self._limits.max_speed} at t = {t:.4f} s"
            )
        poses = self._poses.Eval(context)
        centres = np.array([poses[i].translation() for i in self._index])
        axes = np.array([poses[i].rotation().col(2) for i in self._index])
        depth = float(
            np.max(depths(axes, centres, self._lengths, self._radii, self._n, self._origin))
        )
        if depth > self._limits.max_penetration:
            return (
                f"runaway penetration: a module is {depth:.3f} m into the ground "
                f"(limits.max_penetration = {self._limits.max_penetration} m) at "
                f"t = {t:.4f} s"
            )
        return None

    def _check(self, context):
        message = self.diagnose(context)
        if message is None:
            return EventStatus.DidNothing()
        # Blamed on the plant, whose state diverged: naming a Python system in the
        # Simulator's error message crashes pydrake 1.58 (it looks up the Python class
        # name without holding the GIL).
        return EventStatus.Failed(self._plant, message)
