"""The plant's whole state [q; v] rebuilt from what the robot measures: the attitude of
the IMU's module, its gyro, and the joints' encoders (systems/robot_sensors.py). A
model-based controller (systems/predictive_bend.py) starts its rollouts from it.

- Orientation: the encoders give every module's pose relative to the IMU's module
  (forward kinematics on a private context); the attitude carries them into the world.
- Position: the loop rests on the ground. The lowest point of the lowest module (the
  modules are cylinders, kinematics.lowest_points) is put `contact_depth` m below the
  slope plane, at the ground frame's origin: the sensors cannot tell where on the
  uniform plane the loop is, and a rollout on a plane does not depend on it.
- Velocity: joint rates from the encoders; the base's six velocities solve two
  conditions, the IMU module's angular velocity equals the gyro's (3), and the lowest
  point does not move (rolling without slip, 3). While the loop is in the air (it
  bounces between sides) the second is wrong by its normal speed.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from cobra_drake.kinematics import lowest_points
from cobra_drake.systems.robot_sensors import quaternion_to_matrix


class LoopStateEstimator(LeafSystem):
    """Inputs "imu_orientation" (4, w x y z: the IMU module in world, e.g. the attitude
    filter's), "imu_angular_rate" (3, rad/s, module frame), "joint_position" (rad) and
    "joint_velocity" (rad/s), one per joint of `joints`. Output "plant_state" ([q; v]
    of `plant`, computed from the inputs now). `bodies` are the modules (cylinders of
    `lengths` and `radii` m along their z), `base` the floating body, `imu_body` the
    IMU's module, `X_WG` the ground frame (z its normal)."""

    def __init__(
        self, plant, bodies, joints, base, imu_body, X_WG, lengths, radii, contact_depth: float
    ):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._bodies, self._joints = list(bodies), list(joints)
        self._base, self._imu = base, imu_body
        self._lengths = np.asarray(lengths, dtype=float)
        self._radii = np.asarray(radii, dtype=float)
        self._n = X_WG.rotation().col(2)
        self._origin = X_WG.translation()
        self._depth = float(contact_depth)
        start = base.floating_velocities_start_in_v()
        self._base_v = np.arange(start, start + 6)
        self._orientation = self.DeclareVectorInputPort("imu_orientation", 4)
        self._rate = self.DeclareVectorInputPort("imu_angular_rate", 3)
        self._q = self.DeclareVectorInputPort("joint_position", len(self._joints))
        self._qdot = self.DeclareVectorInputPort("joint_velocity", len(self._joints))
        self.DeclareVectorOutputPort("plant_state", plant.num_multibody_states(), self._calc_state)

    def estimate(self, R_WI: np.ndarray, w_I: np.ndarray, q, qdot) -> np.ndarray:
        """[q; v] (the plant's) from the IMU module's rotation in world `R_WI`, its
        angular velocity `w_I` (rad/s, module frame) and the joints' angles and rates."""
        plant, ctx = self._plant, self._context
        for joint, angle, rate in zip(self._joints, q, qdot):
            joint.set_angle(ctx, angle)
            joint.set_angular_rate(ctx, rate)
        plant.SetFreeBodyPose(ctx, self._base, RigidTransform())
        R_BI = plant.EvalBodyPoseInWorld(ctx, self._imu).rotation().matrix()
        R_WB = RotationMatrix(R_WI @ R_BI.T)
        plant.SetFreeBodyPose(ctx, self._base, RigidTransform(R_WB, [0, 0, 0]))
        poses = [plant.EvalBodyPoseInWorld(ctx, b) for b in self._bodies]
        axes = np.array([X.rotation().col(2) for X in poses])
        centres = np.array([X.translation() for X in poses])
        low = lowest_points(axes, centres, self._lengths, self._radii, self._n)
        k = int(np.argmin(low @ self._n))
        # The base sat at the origin: the shift that puts low[k] in place is its position.
        shift = self._origin - self._depth * self._n - low[k]
        plant.SetFreeBodyPose(ctx, self._base, RigidTransform(R_WB, shift))
        # Velocities: joints known; the base's six from the gyro and no slip at low[k]
        # (the Jacobians depend on the positions only).
        v = plant.GetVelocities(ctx).copy()
        v[self._base_v] = 0.0
        world = plant.world_frame()
        J_I = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, self._imu.body_frame(), np.zeros(3), world, world
        )[:3]
        contact = self._bodies[k]
        p_C = poses[k].inverse() @ low[k]  # the contact point in its module's frame
        J_C = plant.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, contact.body_frame(), p_C, world, world
        )
        A = np.vstack([J_I[:, self._base_v], J_C[:, self._base_v]])
        b = np.concatenate([R_WI @ w_I - J_I @ v, -J_C @ v])
        v[self._base_v] = np.linalg.solve(A, b)
        plant.SetVelocities(ctx, v)
        return plant.GetPositionsAndVelocities(ctx).copy()

    def _calc_state(self, context, output):
        R_WI = quaternion_to_matrix(self._orientation.Eval(context))
        output.SetFromVector(
            self.estimate(
                R_WI,
                self._rate.Eval(context),
                self._q.Eval(context),
                self._qdot.Eval(context),
            )
        )
