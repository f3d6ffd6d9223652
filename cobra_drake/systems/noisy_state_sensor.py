"""The state an observer sees: the plant's state plus seeded Gaussian noise."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from cobra_drake.config.schema import check_gain_rate, require
from cobra_drake.systems.plant_dynamics import quaternion_starts


class NoisyStateSensor(LeafSystem):
    """The plant state plus zero-mean Gaussian noise: `state` in, `measured_state` out.

    Standard deviations: `noise_position` on every generalised position (rad or m; on a
    quaternion's components, which are then renormalised, ~2x that in rad of rotation)
    and `noise_velocity` on every generalised velocity (rad/s or m/s). A new sample is
    drawn every 1/`rate` s; sample k depends only on (`seed`, k), so runs repeat.
    """

    _BLOCK = 1024  # samples drawn at a time

    def __init__(
        self, plant, noise_position: float, noise_velocity: float, rate: float, seed: int = 0
    ):
        super().__init__()
        check_gain_rate(1.0, rate)
        for name, value in (("noise_position", noise_position), ("noise_velocity", noise_velocity)):
            require(value >= 0, f"observer.{name}: must be >= 0, got {value!r}")
        nq, nv = plant.num_positions(), plant.num_velocities()
        self._sigma = np.concatenate([np.full(nq, noise_position), np.full(nv, noise_velocity)])
        self._rate, self._seed = float(rate), int(seed)
        self._quaternions = quaternion_starts(plant)
        self._blocks: dict[int, np.ndarray] = {}
        self.DeclareVectorInputPort("state", nq + nv)
        self.DeclareVectorOutputPort("measured_state", nq + nv, self._calc)

    def noise(self, k: int) -> np.ndarray:
        """Noise sample k (standard deviations applied)."""
        block, i = divmod(k, self._BLOCK)
        if block not in self._blocks:
            rng = np.random.default_rng([self._seed, block])
            self._blocks[block] = rng.standard_normal((self._BLOCK, self._sigma.size))
        return self._sigma * self._blocks[block][i]

    def _calc(self, context, output):
        k = int(math.floor(context.get_time() * self._rate + 1e-6))
        x = self.get_input_port(0).Eval(context) + self.noise(k)
        for s in self._quaternions:
            x[s : s + 4] /= np.linalg.norm(x[s : s + 4])
        output.SetFromVector(x)
