"""Closed tumbling postures: solve the joint angles that make the head meet the tail.

With the six yaw joints bent and the five pitch joints straight, the loop is a polygon
in the plane of the yaw bends. Whether it closes depends on the module lengths and how
deep the head enters the tail, so the angles are solved, not assumed: the yaw angles
nearest the target bend (60 deg: a hexagon) at which `latch_plug` meets `latch_socket`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from pydrake.math import RigidTransform

from cobra_drake.config import ModelConfig, PostureConfig
from cobra_drake.config.loading import config_from_key, config_key
from cobra_drake.errors import ConfigError
from cobra_drake.robot.model import YAW_JOINTS
from cobra_drake.robot.plant import cobra_parts, latch_frames, make_plant


@dataclass(frozen=True)
class ClosedPosture:
    """Joint angles (rad, J01..J11) and how well the loop closes at them."""

    q: tuple[float, ...]
    position_error: float  # m, distance between plug and socket
    angle_error: float  # rad, rotation between plug and socket frames


def latch_residual(plant, context, instance) -> np.ndarray:
    """6-vector: the plug's position in the socket frame (m) and its rotation (axis-angle,
    rad). Zero when the loop is exactly closed."""
    socket, plug = latch_frames(plant, instance)
    X_SP: RigidTransform = plug.CalcPose(context, socket)
    aa = X_SP.rotation().ToAngleAxis()
    return np.concatenate([X_SP.translation(), aa.angle() * aa.axis()])


def closure_error(plant, context, instance) -> tuple[float, float]:
    """(position error m, angle error rad) of the head-tail latch at `context`."""
    r = latch_residual(plant, context, instance)
    return float(np.linalg.norm(r[:3])), float(np.linalg.norm(r[3:]))


def solve_latch_pose(
    model: ModelConfig,
    q_seed: np.ndarray,
    target=None,
    free: list[int] | None = None,
    tol: float = 1e-12,
):
    """Joint angles nearest `q_seed` (rad) at which the latch residual equals `target`
    (6-vector, default 0: closed), moving only the joints in `free` (default: the yaw
    joints). Gauss-Newton on the residual, with the null-space step pulling towards the
    seed. Returns (q, remaining residual); the caller judges whether it is close enough."""
    robot = make_plant(model)
    plant, instance = robot.plant, robot.instance
    context = plant.CreateDefaultContext()
    _, joints = cobra_parts(plant, instance)
    free = list(YAW_JOINTS if free is None else free)
    target = np.zeros(6) if target is None else np.asarray(target, dtype=float)
    q_seed = np.asarray(q_seed, dtype=float)
    q = q_seed.copy()

    def residual(qq):
        for j, joint in enumerate(joints):
            joint.set_angle(context, qq[j])
        return latch_residual(plant, context, instance) - target

    r = residual(q)
    for _ in range(100):
        if np.linalg.norm(r) < tol:
            break
        J = np.empty((6, len(free)))
        h = 1e-7
        for k, j in enumerate(free):
            dq = q.copy()
            dq[j] += h
            J[:, k] = (residual(dq) - r) / h
        J_pinv = np.linalg.pinv(J, rcond=1e-8)
        null = np.eye(len(free)) - J_pinv @ J
        q[free] += -J_pinv @ r + 0.5 * null @ (q_seed[free] - q[free])
        r = residual(q)
    return q, r


def solve_closed_posture(
    model: ModelConfig, q_target: np.ndarray, free: list[int] | None = None, tol: float = 1e-12
) -> ClosedPosture:
    """Joint angles nearest `q_target` (rad) that close the loop, moving only the joints
    in `free` (default: the yaw joints). Raises ConfigError if it cannot close."""
    q, r = solve_latch_pose(model, q_target, free=free, tol=tol)
    pos, ang = float(np.linalg.norm(r[:3])), float(np.linalg.norm(r[3:]))
    limit = math.radians(model.joint_limit_deg)
    if pos > 1e-6 or ang > 1e-6:
        raise ConfigError(
            f"posture: the loop does not close with these module lengths "
            f"(closure error {pos:.3g} m, {math.degrees(ang):.3g} deg)"
        )
    if np.any(np.abs(q) > limit):
        raise ConfigError(
            f"posture: the closed loop needs joint angles beyond the joint "
            f"limit +-{model.joint_limit_deg} deg: {np.degrees(q).round(1)}"
        )
    return ClosedPosture(tuple(q), pos, ang)


@lru_cache(maxsize=32)
def _hexagon(model_key: tuple, yaw: float) -> ClosedPosture:
    model = config_from_key(model_key, ModelConfig)
    q_target = np.zeros(len(YAW_JOINTS) * 2 - 1)
    q_target[YAW_JOINTS] = yaw
    return solve_closed_posture(model, q_target)


def hexagon_posture(model: ModelConfig | None = None, yaw_deg: float = 60.0) -> ClosedPosture:
    """The closed tumbling posture nearest six equal yaw bends of `yaw_deg`, pitch 0."""
    return _hexagon(config_key(model or ModelConfig()), math.radians(yaw_deg))


def posture_angles(posture: PostureConfig, model: ModelConfig) -> ClosedPosture:
    """The posture a scenario asks for: solved hexagon, or explicit angles with their
    closure error measured (not corrected)."""
    if posture.shape == "hexagon":
        return hexagon_posture(model, posture.yaw_deg)
    q = np.radians(posture.joint_positions_deg)
    robot = make_plant(model)
    plant, instance = robot.plant, robot.instance
    context = plant.CreateDefaultContext()
    _, joints = cobra_parts(plant, instance)
    for j, joint in enumerate(joints):
        joint.set_angle(context, q[j])
    pos, ang = closure_error(plant, context, instance)
    return ClosedPosture(tuple(q), pos, ang)


# Posture families that steer (docs/steering.md): the pitch joints' bend per unit
# amplitude. "lateral_shift": J02, J06, J10 bend alike; the loop stays planar (the yaw
# joints close it) and its CoM moves off the plane of its corners, about 4 mm per
# 10 deg, to the side opposite the loop normal for a positive bend. "closed_bend": every
# pitch joint, in the proportions of the closed posture nearest "all pitch +d" (every
# joint free): a non-planar loop. "fold": J02 and J08 only.
BEND_FAMILIES = {
    "lateral_shift": {1: 1.0, 5: 1.0, 9: 1.0},
    "closed_bend": {1: 1.25, 3: 0.75, 5: 0.5, 7: 0.75, 9: 1.25},
    "fold": {1: 1.0, 7: 1.0},
}


def bend_target(base: np.ndarray, family: str, amplitude: float) -> np.ndarray:
    """`base` joint angles with the pitch bend of `family` at `amplitude` rad added."""
    q = np.array(base, dtype=float)
    for j, weight in BEND_FAMILIES[family].items():
        q[j] += weight * amplitude
    return q


def closed_bend_table(
    model: ModelConfig, base: np.ndarray, family: str, amplitudes: np.ndarray
) -> np.ndarray:
    """Closed postures (len(amplitudes), 11) of `family` at each amplitude (rad): the
    pitch joints as the family says, the yaw joints (every joint for "closed_bend")
    solved for closure nearest `base`. Raises ConfigError where a posture cannot close
    within the joint limit."""
    if family not in BEND_FAMILIES:
        raise ConfigError(
            f"steering.family: unknown '{family}' (choose from {', '.join(BEND_FAMILIES)})"
        )
    free = None if family != "closed_bend" else list(range(len(base)))
    table = []
    for a in amplitudes:
        try:
            table.append(solve_closed_posture(model, bend_target(base, family, a), free=free).q)
        except ConfigError as e:
            raise ConfigError(
                f"steering: the {family} bend of {math.degrees(a):.1f} deg does not close ({e})"
            ) from None
    return np.array(table)
