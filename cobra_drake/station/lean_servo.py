"""The oracle lean servo as an add-on (systems/lean_servo.py; docs/steering.md, "The bend's
direct turn"): an external roll torque that holds the loop's lean, for measuring what a
bend does to the heading at a fixed lean. Not a scenario field: a study passes it to
`Run(config, extra=[LeanHold(LeanServoConfig(...))])`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.primitives import LogVectorOutput

from cobra_drake.kinematics import loop_normal
from cobra_drake.station.addon import AddOn
from cobra_drake.systems import contact_forces as CF
from cobra_drake.systems import lean_servo as LS
from cobra_drake.systems.lean_servo import LeanServo


@dataclass
class LeanServoConfig:
    """The servo's PID on the lean (about 4.5x the gravity stiffness m g h = 22 N m/rad
    of the 6 kg loop, critically damped on its 1.2 kg m^2 about the contact), its
    set-point and timing."""

    kp: float = 100.0  # N m/rad
    ki: float = 100.0  # N m/(rad s): no steady lean offset under a steady torque
    kd: float = 15.0  # N m s/rad
    period: float = 0.001  # s, the update period (the plant's step)
    lean_deg: float = 0.0  # the lean held, deg
    start: float = 0.0  # s, before: no torque


class LeanHold(AddOn):
    """Adds the "lean_servo" (its couple into the plant's applied forces) and the logger
    "lean_servo_log". Columns: servo_torque (N m, along the travel direction d; + raises
    the lean), servo_lean_deg; from Drake at each logged state: spin_momentum (N m s, the
    angular momentum about the CoM along the loop normal n, H . n), spin_inertia (kg m^2,
    n . I_cm n), contact_roll_moment (N m, the ground force's moment about the CoM
    along d), com_height (m, the CoM above the contact point along the slope normal)."""

    name = "lean_servo"

    def __init__(self, servo: LeanServoConfig):
        self.servo = servo

    def add_to(self, builder, station) -> None:
        s = self.servo
        system = builder.AddNamedSystem(
            "lean_servo",
            LeanServo(
                station.plant,
                station.bodies,
                station.X_WG.rotation().col(2),
                s.kp,
                s.ki,
                s.kd,
                s.period,
                math.radians(s.lean_deg),
                s.start,
            ),
        )
        builder.Connect(station.ports["body_poses"], system.GetInputPort("body_poses"))
        builder.Connect(
            station.ports["body_spatial_velocities"],
            system.GetInputPort("body_spatial_velocities"),
        )
        station.applied_forces.append(system.GetOutputPort("spatial_forces"))
        LogVectorOutput(
            system.GetOutputPort("servo"), builder, station.config.output.log_period
        ).set_name("lean_servo_log")

    def columns(self, station, root_context, n, columns, kinematics) -> dict:
        servo = station.log_data("lean_servo_log", root_context, n)
        spin_momentum, spin_inertia = spin_quantities(station, root_context, n)
        contact = station.log_data("contact_log", root_context, n)
        force, moment_O = contact[CF.FORCE].T, contact[CF.MOMENT].T
        moment_cm = moment_O - np.cross(kinematics.com, force)
        d = servo[LS.DIRECTION].T
        return {
            "servo_torque": servo[LS.TORQUE],
            "servo_lean_deg": np.degrees(servo[LS.LEAN]),
            "spin_momentum": spin_momentum,
            "spin_inertia": spin_inertia,
            "contact_roll_moment": np.einsum("ij,ij->i", moment_cm, d),
            "com_height": (kinematics.com - contact[CF.COP].T) @ station.X_WG.rotation().col(2),
        }


def spin_quantities(station, root_context, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(H . n N m s, n . I_cm n kg m^2) at the first `n` logged states: the loop's
    angular momentum about its CoM and its rotational inertia about the CoM, from
    Drake's CalcSpatialMomentumInWorldAboutPoint and CalcSpatialInertia, along the
    loop normal n of the module centres."""
    plant, instance = station.plant, station.instance
    context = plant.CreateDefaultContext()
    x = station.log_data("state_log", root_context, n)
    index = [b.index() for b in station.bodies]
    momentum, inertia = np.zeros(n), np.zeros(n)
    for k in range(n):
        plant.SetPositionsAndVelocities(context, x[:, k])
        p = np.array([plant.EvalBodyPoseInWorld(context, b).translation() for b in station.bodies])
        normal = loop_normal(p)
        com = plant.CalcCenterOfMassPositionInWorld(context, [instance])
        H = plant.CalcSpatialMomentumInWorldAboutPoint(context, [instance], com).rotational()
        I_cm = plant.CalcSpatialInertia(context, plant.world_frame(), index).Shift(com)
        momentum[k] = H @ normal
        inertia[k] = normal @ I_cm.CalcRotationalInertia().CopyToFullMatrix3() @ normal
    return momentum, inertia
