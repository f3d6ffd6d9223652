"""What the robot itself measures: an IMU on one module and the joints' encoders.

Both are stateless: a sample depends only on the time and the seed (sample k of a
sensor running at `rate` Hz is drawn from (seed, k)), so a cloned Context repeats a run.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.systems.framework import LeafSystem

from cobra_drake.config.schema import require

_BLOCK = 1024  # noise samples drawn at a time


class _SeededNoise:
    """Unit Gaussian samples of `size`, sample k a function of (seed, k) only."""

    def __init__(self, seed: int, size: int):
        self._seed, self._size = int(seed), size
        self._blocks: dict[int, np.ndarray] = {}

    def __call__(self, k: int) -> np.ndarray:
        block, i = divmod(k, _BLOCK)
        if block not in self._blocks:
            rng = np.random.default_rng([self._seed, block])
            self._blocks[block] = rng.standard_normal((_BLOCK, self._size))
        return self._blocks[block][i]


def rotation_from_vector(r) -> np.ndarray:
    """The rotation matrix exp([r]x) of a rotation vector r (rad), Rodrigues' formula."""
    r = np.asarray(r, dtype=float)
    angle = math.sqrt(r @ r)
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


class NoisyImu(LeafSystem):
    """An attitude-and-rate IMU fixed to one module (`body`), sampled at `rate` Hz.

    Inputs "body_poses" and "body_spatial_velocities" (the plant's). Outputs
    "orientation" (4: the quaternion w, x, y, z of the module in world, the attitude
    filter's output) and "angular_rate" (3, rad/s, the gyro, in the module frame).
    Orientation error: a fixed rotation `orientation_bias` (rotation vector, rad, in the
    module frame) then a fresh one of `orientation_noise` rad std per axis each sample.
    Rate error: the constant `rate_bias` (3, rad/s) plus `rate_noise` rad/s std per axis."""

    def __init__(
        self,
        plant,
        body,
        orientation_noise: float,
        rate_noise: float,
        rate: float,
        seed: int = 0,
        orientation_bias=(0.0, 0.0, 0.0),
        rate_bias=(0.0, 0.0, 0.0),
    ):
        super().__init__()
        for name, value in (("orientation_noise", orientation_noise), ("rate_noise", rate_noise)):
            require(value >= 0, f"steering.imu.{name}: must be >= 0, got {value!r}")
        require(rate > 0, f"steering.imu.rate: must be > 0 Hz, got {rate!r}")
        self._index = int(body.index())
        self._sigma = np.array([orientation_noise] * 3 + [rate_noise] * 3)
        self._R_bias = rotation_from_vector(orientation_bias)
        self._rate_bias = np.asarray(rate_bias, dtype=float)
        self._rate = float(rate)
        self._noise = _SeededNoise(seed, 6)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", plant.get_body_spatial_velocities_output_port().Allocate()
        )
        self.DeclareVectorOutputPort("orientation", 4, self._calc_orientation)
        self.DeclareVectorOutputPort("angular_rate", 3, self._calc_rate)

    def _sample(self, context) -> np.ndarray:
        k = int(math.floor(context.get_time() * self._rate + 1e-6))
        return self._sigma * self._noise(k)

    def _calc_orientation(self, context, output):
        R_WB = self._poses.Eval(context)[self._index].rotation().matrix()
        R = R_WB @ self._R_bias @ rotation_from_vector(self._sample(context)[:3])
        q = RotationMatrix(R).ToQuaternion()
        output.SetFromVector([q.w(), q.x(), q.y(), q.z()])

    def _calc_rate(self, context, output):
        R_WB = self._poses.Eval(context)[self._index].rotation().matrix()
        w_W = self._velocities.Eval(context)[self._index].rotational()
        output.SetFromVector(R_WB.T @ w_W + self._rate_bias + self._sample(context)[3:])


def quaternion_to_matrix(q_wxyz) -> np.ndarray:
    """The rotation matrix of a quaternion (w, x, y, z), normalized first."""
    q = np.asarray(q_wxyz, dtype=float)
    return RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()


class JointEncoders(LeafSystem):
    """The joints' encoders: input "state" (the plant's [q; v]), outputs "position"
    (rad) and "velocity" (rad/s), one per joint of `joints`, rounded to
    `position_resolution` rad and `velocity_resolution` rad/s (0: exact)."""

    def __init__(self, plant, joints, position_resolution: float, velocity_resolution: float):
        super().__init__()
        nq = plant.num_positions()
        self._q = [j.position_start() for j in joints]
        self._v = [nq + j.velocity_start() for j in joints]
        self._dq, self._dv = float(position_resolution), float(velocity_resolution)
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        n = len(joints)
        self.DeclareVectorOutputPort("position", n, self._calc_position)
        self.DeclareVectorOutputPort("velocity", n, self._calc_velocity)

    @staticmethod
    def _round(x: np.ndarray, step: float) -> np.ndarray:
        return np.round(x / step) * step if step > 0 else x

    def _calc_position(self, context, output):
        output.SetFromVector(self._round(self._state.Eval(context)[self._q], self._dq))

    def _calc_velocity(self, context, output):
        output.SetFromVector(self._round(self._state.Eval(context)[self._v], self._dv))
