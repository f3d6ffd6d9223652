"""The tumbling loop's lean, heading and spin as the robot itself can know them: from the
IMU on one module and the joints' encoders only (systems/robot_sensors.py).

The encoders give the loop's shape, so the loop normal in the IMU module's frame is
known (forward kinematics on a private context); the IMU's attitude carries it into the
world. With n the loop normal (oriented by the loop's circulation, as the station's
`tilt_deg` column) and z the slope's normal:
  lean phi = asin(n . z) (the `tilt_deg` column's angle, rad);
  travel direction d = n x z / |n x z| (positive spin rolls along d);
  heading psi = the angle of d from the fall line (slope x) about z;
  lean rate and heading rate from dn/dt = omega x n + R (dn_I/dq) qdot (n's turning in
  the IMU frame as the joints move, from the encoders), omega the gyro's rate in world;
  spin = omega . n.
Position on the slope plane (x downhill, y across, m, from the start) is dead reckoned:
d spin r_roll integrated, r_roll the rolling radius (perimeter / 2 pi of the loop
offset by the modules' radius).
The contact phase, from the same two sensors: the module centres in the IMU frame
(encoders) turned into the world by the attitude; the contacting module is the lowest
along the slope normal (1..12, the observers' convention, docs/contact-estimation.md),
and the phase (rad, [0, 2 pi)) the angle of the downward direction in the loop's plane
from L01's side of the loop's centre, about the loop normal (2 pi per revolution).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from cobra_drake.kinematics import cross, loop_normal
from cobra_drake.systems.robot_sensors import quaternion_to_matrix

# The "estimate" output's layout.
LEAN, LEAN_RATE, HEADING, HEADING_RATE, SPIN, X, Y, CONTACT_MODULE, PHASE = range(9)
ESTIMATE_NAMES = (
    "lean",
    "lean_rate",
    "heading",
    "heading_rate",
    "spin",
    "x",
    "y",
    "contact_module",
    "phase",
)


def wrap_angle(a):
    """a (rad) wrapped to [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def heading_of(normal: np.ndarray, R_WG: np.ndarray) -> tuple[float, np.ndarray]:
    """(heading rad, travel direction in world) of a loop with unit `normal` (world) on
    the slope whose frame's rotation is `R_WG` (x downhill, z the normal)."""
    d = cross(normal, R_WG[:, 2])
    d = d / max(math.sqrt(d @ d), 1e-12)
    return math.atan2(d @ R_WG[:, 1], d @ R_WG[:, 0]), d


class TumbleEstimator(LeafSystem):
    """Inputs "imu_orientation" (4, w x y z), "imu_angular_rate" (3, rad/s, module
    frame), "joint_position" (11, rad), "joint_velocity" (11, rad/s). Output
    "estimate" (ESTIMATE_NAMES: rad, rad/s, m, module 1..12, rad), updated every
    `period` s (its discrete state), and "contact_module" (1: its contacting module).
    `plant`, `bodies` and `joints` are used only for the loop's shape from the
    encoders (a private context); `imu_body` is the module carrying the IMU, `R_WG`
    the slope frame's rotation and `rolling_radius` (m) scales the dead reckoning."""

    def __init__(self, plant, bodies, joints, imu_body, R_WG, rolling_radius: float, period):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._bodies, self._joints = list(bodies), list(joints)
        self._imu = imu_body
        self._R_WG = np.asarray(R_WG.matrix() if hasattr(R_WG, "matrix") else R_WG)
        self._radius = float(rolling_radius)
        self._period = float(period)
        self._orientation = self.DeclareVectorInputPort("imu_orientation", 4)
        self._rate = self.DeclareVectorInputPort("imu_angular_rate", 3)
        self._q = self.DeclareVectorInputPort("joint_position", len(self._joints))
        self._qdot = self.DeclareVectorInputPort("joint_velocity", len(self._joints))
        self._state = self.DeclareDiscreteState(BasicVector(np.zeros(len(ESTIMATE_NAMES))))
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareStateOutputPort("estimate", self._state)
        self.DeclareVectorOutputPort("contact_module", 1, self._calc_contact_module)

    def shape_in_imu_frame(self, q_joints) -> np.ndarray:
        """The module centres (12, 3) in the IMU module's frame at joint angles (rad)."""
        for joint, q in zip(self._joints, q_joints):
            joint.set_angle(self._context, q)
        X_IW = self._plant.EvalBodyPoseInWorld(self._context, self._imu).inverse()
        return np.array(
            [
                (X_IW @ self._plant.EvalBodyPoseInWorld(self._context, b)).translation()
                for b in self._bodies
            ]
        )

    def normal_in_imu_frame(self, q_joints) -> np.ndarray:
        """The loop normal in the IMU module's frame at joint angles `q_joints` (rad)."""
        return loop_normal(self.shape_in_imu_frame(q_joints))

    def contact_phase(self, p_W: np.ndarray, n: np.ndarray) -> tuple[int, float]:
        """(contacting module 1..12, phase rad in [0, 2 pi)) of module centres `p_W`
        (12, 3; world-aligned, any origin) with unit loop normal `n`."""
        z = self._R_WG[:, 2]
        module = int(np.argmin(p_W @ z)) + 1
        r = p_W[0] - p_W.mean(axis=0)
        e1 = r - (r @ n) * n
        e1 /= max(math.sqrt(e1 @ e1), 1e-12)
        e2 = cross(n, e1)
        return module, float(math.atan2(-z @ e2, -z @ e1) % (2 * math.pi))

    def measure(self, context) -> np.ndarray:
        """The estimate from the inputs now (dead reckoning aside: X, Y are 0)."""
        R_WI = quaternion_to_matrix(self._orientation.Eval(context))
        q, qdot = self._q.Eval(context), self._qdot.Eval(context)
        p_I = self.shape_in_imu_frame(q)
        n_I = loop_normal(p_I)
        n = R_WI @ n_I
        w = R_WI @ self._rate.Eval(context)
        z = self._R_WG[:, 2]
        heading, d = heading_of(n, self._R_WG)
        # dn/dt: the IMU module's turning (gyro) plus the normal's turning in the IMU
        # frame as the joints move (a bend moves the IMU module against the loop),
        # dn_I/dq qdot by a central difference along the encoders' speeds.
        h = 1e-4
        dn_I = (self.normal_in_imu_frame(q + h * qdot) - self.normal_in_imu_frame(q - h * qdot)) / (
            2 * h
        )
        dn = cross(w, n) + R_WI @ dn_I
        # lean: d(n . z)/dt = cos(lean) lean_rate; heading: the turning of n's
        # projection onto the slope plane, about z.
        cos_lean = max(math.sqrt(max(1.0 - (n @ z) ** 2, 0.0)), 1e-6)
        n_h = n - (n @ z) * z
        dn_h = dn - (dn @ z) * z
        heading_rate = float(cross(n_h, dn_h) @ z / max(n_h @ n_h, 1e-12))
        lean = math.asin(float(np.clip(n @ z, -1.0, 1.0)))
        module, phase = self.contact_phase(p_I @ R_WI.T, n)
        # The loop's own spin: the gyro's rate about n (joint rates about n are small).
        return np.array(
            [lean, (dn @ z) / cos_lean, heading, heading_rate, w @ n, 0.0, 0.0, module, phase]
        )

    def _initialize(self, context, state):
        state.get_mutable_vector().SetFromVector(self.measure(context))

    def _update(self, context, state):
        old = context.get_discrete_state_vector().value()
        new = self.measure(context)
        # Dead reckoning: the last estimate's travel direction and spin over one period.
        c, s = math.cos(old[HEADING]), math.sin(old[HEADING])
        step = old[SPIN] * self._radius * self._period
        new[X], new[Y] = old[X] + c * step, old[Y] + s * step
        state.get_mutable_vector().SetFromVector(new)

    def _calc_contact_module(self, context, output):
        output.SetFromVector([context.get_discrete_state_vector().value()[CONTACT_MODULE]])


def rolling_radius(plant, joints, q_joints, yaw_joints, module_radius: float) -> float:
    """The distance (m) the loop rolls per radian of spin: the perimeter of the polygon
    through its yaw joints (its corners), offset outward by `module_radius` (the shell
    rolls, not the axis), over 2 pi."""
    context = plant.CreateDefaultContext()
    for joint, q in zip(joints, q_joints):
        joint.set_angle(context, q)
    corners = np.array(
        [joints[k].frame_on_child().CalcPoseInWorld(context).translation() for k in yaw_joints]
    )
    perimeter = float(np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1).sum())
    return perimeter / (2 * math.pi) + module_radius
