"""A complementary attitude filter: the IMU's attitude, whose error is fresh each sample,
blended with the gyro's rate, whose error integrates only slowly.

Every 1/rate s: R <- R exp([w dt]x) (the gyro, module frame), then R <- R exp([a e]x)
with e the rotation vector of R^T R_imu (the attitude's disagreement, module frame) and
a = dt / tau. For white attitude noise of sigma per axis and gyro noise of sigma_g
rad/s, the small-angle error obeys e' = (1 - a)(e + dt g) + a n, whose stationary
variance per axis is (a^2 sigma^2 + (1 - a)^2 dt^2 sigma_g^2) / (1 - (1 - a)^2)
(tests/test_predictive.py checks it): with 0.5 deg, 0.02 rad/s, 200 Hz and tau 0.5 s,
about 0.06 deg. A constant gyro bias b leaves a lag of tau b (not estimated here).
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem

from cobra_drake.config.schema import require
from cobra_drake.systems.robot_sensors import quaternion_to_matrix, rotation_from_vector


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector (rad) of rotation matrix R: the inverse of
    rotation_from_vector for angles below pi."""
    aa = RotationMatrix(R).ToAngleAxis()
    return aa.angle() * aa.axis()


def wxyz(R: np.ndarray) -> np.ndarray:
    """The quaternion (w, x, y, z) of rotation matrix R."""
    q = RotationMatrix(R).ToQuaternion()
    return np.array([q.w(), q.x(), q.y(), q.z()])


class AttitudeFilter(LeafSystem):
    """Inputs "imu_orientation" (4, w x y z, module in world) and "imu_angular_rate" (3,
    rad/s, module frame); output "orientation" (4, w x y z): the filtered attitude of the
    last update (every 1 / `rate` s; started at the IMU's attitude) carried to the
    present by the gyro (a reader at an update's instant sees that update's prediction
    step, not an attitude 1 / rate s old). `time_constant` s (tau): 0 passes the IMU's
    attitude through."""

    def __init__(self, rate: float, time_constant: float):
        super().__init__()
        require(rate > 0, f"attitude filter rate: must be > 0 Hz, got {rate!r}")
        require(
            time_constant >= 0,
            f"attitude filter time constant: must be >= 0 s, got {time_constant!r}",
        )
        self._dt = 1.0 / float(rate)
        self._gain = 1.0 if time_constant == 0 else min(self._dt / float(time_constant), 1.0)
        self._orientation = self.DeclareVectorInputPort("imu_orientation", 4)
        self._rate = self.DeclareVectorInputPort("imu_angular_rate", 3)
        # [w, x, y, z, time of the update (s)]
        self._state = self.DeclareDiscreteState(BasicVector([1.0, 0.0, 0.0, 0.0, 0.0]))
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareVectorOutputPort("orientation", 4, self._calc_orientation)

    def _initialize(self, context, state):
        q = self._orientation.Eval(context)
        state.get_mutable_vector().SetFromVector([*(q / np.linalg.norm(q)), context.get_time()])

    def _propagated(self, context) -> np.ndarray:
        """The last update's attitude carried by the gyro to the context's time."""
        s = context.get_discrete_state_vector().value()
        dt = context.get_time() - s[4]
        return quaternion_to_matrix(s[:4]) @ rotation_from_vector(self._rate.Eval(context) * dt)

    def _update(self, context, state):
        R = self._propagated(context)
        R_imu = quaternion_to_matrix(self._orientation.Eval(context))
        R = R @ rotation_from_vector(self._gain * rotation_vector(R.T @ R_imu))
        state.get_mutable_vector().SetFromVector([*wxyz(R), context.get_time()])

    def _calc_orientation(self, context, output):
        if self._gain == 1.0:  # no filtering: the IMU's attitude as it comes
            q = self._orientation.Eval(context)
            output.SetFromVector(q / np.linalg.norm(q))
        else:
            output.SetFromVector(wxyz(self._propagated(context)))
