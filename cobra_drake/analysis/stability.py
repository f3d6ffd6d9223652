"""The lateral stability law of the rolling loop, from the plant's own inertias.

Linearizing the upright rolling of an axisymmetric body (transverse inertia A about its
CoM, axial C, mass m, rolling radius a) about steady rolling at spin Omega gives a
stable lean for
    Omega^2 > Omega_c^2 = A m g_n a / (C (C + m a^2)),
g_n = g cos(slope) the gravity normal to the plane (a thin hoop: g_n / (4 a); a disk:
g_n / (3 a)). The hexagon is not a disk: it rolls from side to side with an impact at
each vertex, so its spin varies over a sixth of a turn; `cobra-drake stability`
measures where its boundary really lies (docs/actuators.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cobra_drake.config import ModelConfig
from cobra_drake.kinematics import loop_normal
from cobra_drake.robot.model import YAW_JOINTS, modules
from cobra_drake.robot.plant import make_plant
from cobra_drake.robot.posture import hexagon_posture


@dataclass(frozen=True)
class RollingBody:
    """The loop as a rigid rolling body: mass (kg), transverse and axial inertias about
    its CoM (kg m^2) and rolling radius (m, distance rolled per radian of spin)."""

    mass: float
    transverse: float  # A: mean of the two in-plane principal moments
    axial: float  # C: about the loop normal
    rolling_radius: float  # a


def rolling_body(model: ModelConfig | None = None, yaw_deg: float = 60.0) -> RollingBody:
    """The latched loop in its tumbling posture as a RollingBody, from Drake's inertia
    of the rigid loop and the posture's geometry. The rolling radius is the perimeter
    the loop rolls over per turn, the polygon through the yaw joints (its corners) plus
    the shells' rounding of the corners (2 pi r), over 2 pi."""
    model = model or ModelConfig()
    q = np.array(hexagon_posture(model, yaw_deg).q)
    robot = make_plant(model)
    plant = robot.plant
    context = plant.CreateDefaultContext()
    bodies, joints = robot.parts()
    for joint, angle in zip(joints, q):
        joint.set_angle(context, float(angle))
    M = plant.CalcSpatialInertia(context, plant.world_frame(), [b.index() for b in bodies])
    inertia = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    centres = np.array([plant.EvalBodyPoseInWorld(context, b).translation() for b in bodies])
    n = loop_normal(centres)
    axial = float(n @ inertia @ n)
    transverse = float((np.trace(inertia) - axial) / 2.0)
    corners = np.array(
        [joints[k].frame_on_child().CalcPoseInWorld(context).translation() for k in YAW_JOINTS]
    )
    sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1).sum()
    radius = modules(model)[1].diameter / 2
    perimeter = sides + 2.0 * math.pi * radius
    return RollingBody(M.get_mass(), transverse, axial, perimeter / (2.0 * math.pi))


def critical_spin(body: RollingBody, gravity: float, slope_deg: float = 0.0) -> float:
    """Omega_c (rad/s): the spin above which upright rolling is laterally stable, for
    `gravity` (m/s^2) on a slope of `slope_deg`."""
    A, C, m, a = body.transverse, body.axial, body.mass, body.rolling_radius
    g_n = gravity * math.cos(math.radians(slope_deg))
    return math.sqrt(A * m * g_n * a / (C * (C + m * a * a)))


def boundary_spin(spins, rates) -> float:
    """The spin (rad/s) where a measured lean growth rate changes sign from growing
    (slower) to decaying (faster), linearly interpolated between the neighbouring
    measurements around the fastest growing-to-decaying change; NaN without one."""
    order = np.argsort(spins)
    s, r = np.asarray(spins, float)[order], np.asarray(rates, float)[order]
    ok = np.isfinite(s) & np.isfinite(r)
    s, r = s[ok], r[ok]
    for k in range(len(s) - 1, 0, -1):  # the last crossing: stable from there on
        if r[k - 1] > 0 >= r[k]:
            return float(s[k - 1] + (s[k] - s[k - 1]) * r[k - 1] / (r[k - 1] - r[k]))
    return math.nan
