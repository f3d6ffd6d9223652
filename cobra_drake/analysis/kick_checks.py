"""Independent checks of the paper's kick: inverse dynamics of the prescribed motion,
a free simulation under the computed moment, Euler's equations."""

from __future__ import annotations

import math

import numpy as np

from cobra_drake.analysis.kick import (
    LOOP_NORMAL_0,
    TILT_VECTORS,
    KickResult,
    KickSettings,
)
from cobra_drake.config import ModelConfig
from cobra_drake.robot.plant import make_plant


def _args(settings: KickSettings, k: float):
    return (k, settings.spin, math.radians(settings.tilt_deg), settings.t0)


def inverse_dynamics_check(
    result: KickResult, k: float, samples: int = 100, model: ModelConfig | None = None
) -> dict:
    """Imposes the prescribed motion on the articulated free plant (joints held at the
    posture: zero joint rates and accelerations; the CoM fixed) and compares the wrench
    that Drake's inverse dynamics needs on the floating base, taken about the CoM, with
    M = d sigma / dt. Returns the worst error relative to the peak moment."""
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.tree import MultibodyForces

    from cobra_drake.analysis.energy import cobra

    c = cobra(model)
    plant = c.plant
    context = c.context_at()
    forces = MultibodyForces(plant)
    s = result.settings
    t = np.linspace(0.0, s.duration, samples)
    out = result.function(t, *_args(s, k))
    com_H = result.loop.com_H
    worst, peak, joint_torque = 0.0, 0.0, 0.0
    n = plant.num_velocities()
    for j in range(samples):
        R = out["R"][:, :, j]
        w, w_dot = out["w"][:, j], out["w_dot"][:, j]
        r = -R @ com_H  # from the CoM (at the origin) to the head origin
        plant.SetFreeBodyPose(context, c.bodies[0], RigidTransform(RotationMatrix(R), r))
        v = np.zeros(n)
        v[:3], v[3:6] = w, np.cross(w, r)
        plant.SetVelocities(context, v)
        vdot = np.zeros(n)
        vdot[:3], vdot[3:6] = w_dot, np.cross(w_dot, r) + np.cross(w, np.cross(w, r))
        tau = plant.CalcInverseDynamics(context, vdot, forces)
        # The base's generalized force is the wrench at the head origin (world): shift
        # its moment to the CoM.
        M_id = tau[:3] + np.cross(r, tau[3:6])
        M = out["moment"][:, j]
        worst = max(worst, float(np.linalg.norm(M_id - M)))
        peak = max(peak, float(np.linalg.norm(M)))
        joint_torque = max(joint_torque, float(np.abs(tau[6:]).max()))
    return {
        "k": k,
        "samples": samples,
        "max_error_rel_peak": worst / peak,
        "max_joint_torque_to_hold_posture_Nm": joint_torque,
    }


def _moment_source(fn, args, body_index, com_H, scale):
    from pydrake.common.value import Value
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
    from pydrake.systems.framework import LeafSystem

    from cobra_drake.systems.kick import ForceList

    class MomentSource(LeafSystem):
        """Applies scale * M(t) to the loop as a pure moment (at its CoM, no net force:
        a force couple, so the CoM is not accelerated)."""

        def __init__(self):
            super().__init__()
            self.DeclareAbstractOutputPort("spatial_forces", lambda: Value[ForceList](), self._calc)

        def _calc(self, context, output):
            M = scale * fn.moment_at(context.get_time(), *args)
            applied = ExternallyAppliedSpatialForce_[float]()
            applied.body_index = body_index
            applied.p_BoBq_B = com_H
            applied.F_Bq_W = SpatialForce(M, np.zeros(3))
            output.set_value([applied])

    return MomentSource()


def simulate_kick(
    result: KickResult,
    k: float,
    scale: float = 1.0,
    samples: int = 41,
    model: ModelConfig | None = None,
    accuracy: float = 1e-6,
    widths: float = 6.0,
) -> dict:
    """Forward simulation of the rigid loop (welded plant, no ground or gravity) with
    scale x the computed moment applied, from the prescribed state at the start of the
    window t0 +- widths / k (the tilt then changes by tilt * (1 - 2 / (1 + e^widths)),
    99.5 % of it for 6 widths). Measures the tilt of the loop normal about the tilt axis.
    `passed`: the measured tilt tracks the prescribed one within 3 % of the total tilt
    throughout, and the measured change is the total tilt within 3 %. `scale` != 1 is
    the control experiment: it should fail."""
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from cobra_drake.analysis.energy import cobra

    s = result.settings
    loop, fn = result.loop, result.function
    args = _args(s, k)
    robot = make_plant(model, welded_posture=cobra(model).posture)
    plant_, head = robot.plant, robot.parts()[0][0]
    builder = DiagramBuilder()
    plant = builder.AddSystem(plant_)
    source = builder.AddSystem(_moment_source(fn, args, head.index(), loop.com_H, scale))
    builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    simulator = Simulator(builder.Build())
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    root = simulator.get_mutable_context()
    t_start, t_end = s.t0 - widths / k, s.t0 + widths / k
    root.SetTime(t_start)
    context = plant.GetMyMutableContextFromRoot(root)
    start = fn(t_start, *args)
    R0, w0 = start["R"][:, :, 0], start["w"][:, 0]
    r = -R0 @ loop.com_H  # CoM at the origin
    plant.SetFreeBodyPose(context, head, RigidTransform(RotationMatrix(R0), r))
    plant.SetVelocities(context, np.concatenate([w0, np.cross(w0, r)]))
    simulator.Initialize()
    u = np.cross(TILT_VECTORS[s.tilt_about], LOOP_NORMAL_0)
    tilt = math.radians(s.tilt_deg)
    times = np.linspace(t_start, t_end, samples)
    measured, com_drift = [], 0.0
    for t in times:
        simulator.AdvanceTo(t)
        n = plant.EvalBodyPoseInWorld(context, head).rotation().matrix() @ loop.normal_H
        measured.append(math.atan2(n @ u, n @ LOOP_NORMAL_0))
        com_drift = max(
            com_drift, float(np.linalg.norm(plant.CalcCenterOfMassPositionInWorld(context)))
        )
    measured = np.array(measured)
    prescribed = fn(times, *args)["theta"]
    tracking = float(np.max(np.abs(measured - prescribed)) / tilt)
    change = float(measured[-1] - measured[0])
    return {
        "k": k,
        "scale": scale,
        "t_start": t_start,
        "t_end": t_end,
        "tilt_deg": s.tilt_deg,
        "measured_tilt_change_deg": math.degrees(change),
        "prescribed_tilt_change_deg": math.degrees(prescribed[-1] - prescribed[0]),
        "tilt_change_error_fraction": abs(change - tilt) / tilt,
        "max_tracking_error_fraction_of_tilt": tracking,
        "com_drift_m": com_drift,
        "passed": bool(tracking <= 0.03 and abs(change - tilt) <= 0.03 * tilt),
        "times": times.tolist(),
        "measured_tilt_deg": np.degrees(measured).tolist(),
    }


def euler_equations_check(result: KickResult, k: float, samples: int = 400) -> float:
    """max |M - (I_W w' + w x I_W w)| / max |M|: the symbolic d sigma/dt against Euler's
    equations for the rigid body with the plant-independent locked inertia."""
    s = result.settings
    t = np.linspace(0.0, s.duration, samples)
    out = result.function(t, *_args(s, k))
    I_H = result.loop.inertia_H
    worst = 0.0
    for j in range(samples):
        R = out["R"][:, :, j]
        I_W = R @ I_H @ R.T
        w, w_dot = out["w"][:, j], out["w_dot"][:, j]
        worst = max(
            worst, float(np.linalg.norm(out["moment"][:, j] - I_W @ w_dot - np.cross(w, I_W @ w)))
        )
    return worst / float(np.linalg.norm(out["moment"], axis=0).max())
