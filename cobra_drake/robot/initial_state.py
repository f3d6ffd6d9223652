"""Initial states of the robot on the slope: the latched loop standing upright, spinning
(`set_upright_loop`), and the open chain lying on its side (`set_lying_chain`)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity

from cobra_drake.config import InitialConfig, ModelConfig
from cobra_drake.kinematics import loop_normal, lowest_point_height
from cobra_drake.robot.model import modules
from cobra_drake.robot.plant import cobra_parts

# The hexagon's sides, as 0-based module indices (docs/model.md).
_SIDE_MEMBERS = {side: [2 * side - 1, 2 * side] for side in range(1, 6)} | {6: [0, 11]}


def set_upright_loop(
    plant, instance, plant_context, q_joints, X_WG, model: ModelConfig, initial: InitialConfig
) -> None:
    """Puts the closed loop (joint angles `q_joints`, rad) upright on the slope, side
    `initial.resting_side` down and `initial.gap` above the ground, turned by
    `initial.heading_deg` and leaning by `initial.lateral_tilt_deg`, spinning at
    `initial.spin_rate` about the loop normal: rolling about the resting side when
    `initial.rolling`, else about the CoM (the CoM at rest)."""
    bodies, joints = cobra_parts(plant, instance)
    for joint, q in zip(joints, q_joints):
        joint.set_angle(plant_context, q)
        joint.set_angular_rate(plant_context, 0.0)
    base = bodies[0]
    plant.SetFreeBodyPose(plant_context, base, RigidTransform())
    X_BL = [plant.EvalBodyPoseInWorld(plant_context, b) for b in bodies]  # in the base
    p_B = np.array([X.translation() for X in X_BL])
    n_B = loop_normal(p_B)
    c_B = p_B.mean(axis=0)
    u = p_B[_SIDE_MEMBERS[initial.resting_side]].mean(axis=0) - c_B
    u -= (u @ n_B) * n_B
    u /= np.linalg.norm(u)
    # R_GB0 maps the loop normal to G's y and the resting side's outward direction to -z.
    R_B_G0 = np.column_stack([np.cross(n_B, -u), n_B, -u])  # G0 axes expressed in B
    R_GG0 = RotationMatrix.MakeZRotation(
        math.radians(initial.heading_deg)
    ) @ RotationMatrix.MakeXRotation(math.radians(initial.lateral_tilt_deg))
    R_GB = R_GG0 @ RotationMatrix(R_B_G0.T)
    X_GB = RigidTransform(R_GB, np.zeros(3))
    lowest = min(
        lowest_point_height(X_GB @ X, m.length, m.diameter / 2)
        for X, m in zip(X_BL, modules(model))
    )
    X_GB.set_translation([0.0, 0.0, initial.gap - lowest])
    X_WB = X_WG @ X_GB
    plant.SetFreeBodyPose(plant_context, base, X_WB)

    R_WG = X_WG.rotation()
    w_W = initial.spin_rate * (R_WG @ R_GG0).col(1)
    # The base moves with the loop turning about a fixed point: the contact line under
    # the loop centre when rolling without slip, else the CoM.
    p_center_W = X_WB @ c_B
    if initial.rolling:
        p_fixed_W = p_center_W - (p_center_W @ R_WG.col(2)) * R_WG.col(2)
    else:
        p_fixed_W = plant.CalcCenterOfMassPositionInWorld(plant_context)
    v_W = np.cross(w_W, X_WB.translation() - p_fixed_W)
    plant.SetFreeBodySpatialVelocity(plant_context, base, SpatialVelocity(w_W, v_W))


def set_lying_chain(plant, instance, plant_context, X_WG, model: ModelConfig, gap: float) -> None:
    """The open chain at rest, straight, lying on its side along the fall line with the
    head uphill (module x, dorsal, across the slope; module -y up), tilted in its plane
    so that head and tail (of different radii) both touch, `gap` m above the ground."""
    bodies, joints = cobra_parts(plant, instance)
    for joint in joints:
        joint.set_angle(plant_context, 0.0)
        joint.set_angular_rate(plant_context, 0.0)
    mods = modules(model)
    # Module axes in G: z (chain) downhill, -y (where positive yaw bends) up.
    R_GB = RotationMatrix(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]))
    span = sum(mod.length for mod in mods[:-1])  # head tip to the tail's near end
    tilt = math.atan2(mods[-1].diameter / 2 - mods[0].diameter / 2, span)
    R_GB = RotationMatrix.MakeYRotation(-tilt) @ R_GB  # the tail end up
    base = bodies[0]
    plant.SetFreeBodyPose(plant_context, base, RigidTransform())
    X_BL = [plant.EvalBodyPoseInWorld(plant_context, b) for b in bodies]
    X_GB = RigidTransform(R_GB, np.zeros(3))
    middle = 0.5 * ((X_GB @ X_BL[5]).translation() + (X_GB @ X_BL[6]).translation())
    lowest = min(
        lowest_point_height(X_GB @ X, mod.length, mod.diameter / 2) for X, mod in zip(X_BL, mods)
    )
    X_GB.set_translation([-middle[0], -middle[1], gap - lowest])
    plant.SetFreeBodyPose(plant_context, base, X_WG @ X_GB)
    plant.SetFreeBodySpatialVelocity(plant_context, base, SpatialVelocity.Zero())
