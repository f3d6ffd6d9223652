"""Kinematics of logged plant states, vectorized over samples: the plant is queried once
per sample, the geometry (cobra_drake/kinematics.py) is done on whole arrays after."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cobra_drake.robot.plant import cobra_parts, latch_frames


class StateKinematics(NamedTuple):
    """Per sample: CoM (n, 3, m), its velocity (m/s), the angular momentum about it
    (N m s); each module's centre (m), angular velocity (rad/s) and long (z) axis
    (n, 12, 3); the latch's position error (n, m)."""

    com: np.ndarray
    vcom: np.ndarray
    sigma: np.ndarray
    positions: np.ndarray
    omegas: np.ndarray
    long_axes: np.ndarray
    latch: np.ndarray


def state_kinematics(plant, instance, x: np.ndarray) -> StateKinematics:
    """The StateKinematics of each of the plant states `x` (nx, n)."""
    bodies, _ = cobra_parts(plant, instance)
    socket, plug = latch_frames(plant, instance)
    context = plant.CreateDefaultContext()
    n = x.shape[1]
    com = np.zeros((n, 3))
    vcom = np.zeros((n, 3))
    sigma = np.zeros((n, 3))
    positions = np.zeros((n, len(bodies), 3))
    omegas = np.zeros((n, len(bodies), 3))
    long_axes = np.zeros((n, len(bodies), 3))
    latch = np.zeros(n)
    index = [int(b.index()) for b in bodies]
    poses_port = plant.get_body_poses_output_port()
    velocities_port = plant.get_body_spatial_velocities_output_port()
    for k in range(n):
        plant.SetPositionsAndVelocities(context, x[:, k])
        p = plant.CalcCenterOfMassPositionInWorld(context)
        com[k] = p
        vcom[k] = plant.CalcCenterOfMassTranslationalVelocityInWorld(context)
        sigma[k] = plant.CalcSpatialMomentumInWorldAboutPoint(context, p).rotational()
        poses = poses_port.Eval(context)
        velocities = velocities_port.Eval(context)
        positions[k] = [poses[i].translation() for i in index]
        omegas[k] = [velocities[i].rotational() for i in index]
        long_axes[k] = [poses[i].rotation().col(2) for i in index]
        latch[k] = np.linalg.norm(plug.CalcPose(context, socket).translation())
    return StateKinematics(com, vcom, sigma, positions, omegas, long_axes, latch)
