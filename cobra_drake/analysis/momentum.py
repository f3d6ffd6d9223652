"""Angular momentum about the CoM, and where it is the derivative of K.

The paper obtains sigma_cm "from the kinetic energy" as the momentum conjugate to the
head's orientation. Precisely (checked in `energy_checks`):

* In Drake's coordinates v = (omega_H, v_Ho, qdot) (head angular velocity and
  head-origin velocity, world components), dK/d omega_H = (M v)[0:3] is the angular
  momentum about the head origin Ho, h_Ho = sigma_cm + m (p_cm - p_Ho) x v_cm.
* With the CoM velocity as the linear coordinate, nu = (omega_H, v_cm, qdot), the
  cross term vanishes and dK/d omega_H = sigma_cm exactly (world components; in
  head-frame components it is R_WH^T sigma_cm).
* With the paper's Euler-angle rates qdot_H (omega_H = E(q_H) qdot_H) it is
  E(q_H)^T sigma_cm: equal to sigma_cm only where E = I.

Units: kg, m, s; momenta in N m s.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable


def com_coordinates(plant, context) -> np.ndarray:
    """T with v = T nu: Drake's generalized velocities v = (w_WH, v_WHo, qdot) from the
    CoM coordinates nu = (w_WH, v_cm, qdot). Uses Drake's CoM Jacobian only:
    v_cm = Jc v, and Jc's head-origin block is the identity."""
    W = plant.world_frame()
    Jc = plant.CalcJacobianCenterOfMassTranslationalVelocity(context, JacobianWrtVariable.kV, W, W)
    n = plant.num_velocities()
    T = np.eye(n)
    T[3:6, :] = -Jc
    T[3:6, 3:6] = np.eye(3)  # v_Ho = v_cm - Jc_w w - Jc_q qdot
    return T


def mass_matrix_in_com_coordinates(plant, context) -> np.ndarray:
    """M_nu = T^T M T: the kinetic energy is 1/2 nu^T M_nu nu."""
    T = com_coordinates(plant, context)
    return T.T @ plant.CalcMassMatrix(context) @ T


def sigma_cm(plant, context) -> np.ndarray:
    """Drake's angular momentum about the CoM, world components (N m s)."""
    p = plant.CalcCenterOfMassPositionInWorld(context)
    return plant.CalcSpatialMomentumInWorldAboutPoint(context, p).rotational()


def locked_inertia(plant, context, bodies) -> np.ndarray:
    """Drake's inertia of all `bodies` as one rigid body about their CoM, world
    components (kg m^2): sigma_cm = I w for a rigid loop spinning at w."""
    M = plant.CalcSpatialInertia(context, plant.world_frame(), [b.index() for b in bodies])
    return M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()


def euler_rate_map(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """E with w_W = E (roll', pitch', yaw') for the paper's R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]])


def euler_rate_momentum(plant, context) -> tuple[np.ndarray, np.ndarray]:
    """For a plant with an RPY floating base: (dK/d(roll', pitch', yaw') with the CoM
    velocity and joint rates held, sigma_cm). The first uses only Drake's own maps:
    v = N+(q) qdot (MapQDotToVelocity) and M_nu."""
    n = plant.num_positions()
    Q = np.zeros((plant.num_velocities(), 3))
    for j in range(3):
        qdot = np.zeros(n)
        qdot[j] = 1.0
        Q[:, j] = plant.MapQDotToVelocity(context, qdot)
    T = com_coordinates(plant, context)
    v = plant.GetVelocities(context)
    nu = np.linalg.solve(T, v)
    p_nu = mass_matrix_in_com_coordinates(plant, context) @ nu  # dK/dnu
    # rpy rates move only w_WH (nu[0:3]) when v_cm and qdot are held.
    return Q[:3, :].T @ p_nu[:3], sigma_cm(plant, context)
