"""The MuJoCo peer: the same COBRA scenario simulated in MuJoCo, with the same outputs
(downhill distance, mean spin rate, peak normal force on L10).

MJCF comes from cobra_drake.robot.model_mjcf (same parameters as the SDF); the initial state
is the one the Drake workbench computes, mapped to MuJoCo's free-joint convention.
MuJoCo is a benchmark extra (`pip install -e '.[bench]'`), not a package dependency.
"""

from __future__ import annotations

import time

import numpy as np
from convergence import windowed_peak

from cobra_drake.config import ScenarioConfig
from cobra_drake.kinematics import loop_normal
from cobra_drake.robot.model import JOINT_NAMES, MODULE_NAMES
from cobra_drake.robot.model_mjcf import generate_mjcf
from cobra_drake.run.runner import Run


def drake_initial_state(config: ScenarioConfig):
    """(X_WB of L01, V_WB of L01, joint angles by name, posture set-points) from the
    workbench's own initial state."""
    run = Run(config, record=False)
    station = run.station
    context = station.plant.GetMyContextFromRoot(run.root)
    X = station.plant.EvalBodyPoseInWorld(context, station.bodies[0])
    V = station.plant.EvalBodySpatialVelocityInWorld(context, station.bodies[0])
    angles = {j.name(): j.get_angle(context) for j in station.joints}
    return X, V, angles, np.asarray(station.posture.q)


def simulate_mujoco(config: ScenarioConfig, timestep: float, sample_period: float = 1e-3) -> dict:
    """Runs the scenario in MuJoCo for `config.duration` s. Returns the outputs and the
    wall time of the stepping alone (s)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(generate_mjcf(config, timestep=timestep))
    data = mujoco.MjData(model)
    X, V, angles, q_set = drake_initial_state(config)
    data.qpos[0:3] = X.translation()
    data.qpos[3:7] = X.rotation().ToQuaternion().wxyz()
    R = X.rotation().matrix()
    data.qvel[0:3] = V.translational()
    data.qvel[3:6] = R.T @ V.rotational()  # MuJoCo: free-joint angular velocity in body frame
    for k, name in enumerate(JOINT_NAMES):
        data.qpos[7 + k] = angles[name]
    data.ctrl[:] = q_set
    mujoco.mj_forward(model, data)

    body_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in MODULE_NAMES]
    l10 = body_ids[MODULE_NAMES.index("L10")]
    slope = np.radians(config.environment.slope_deg)
    downhill = np.array([np.cos(slope), 0.0, -np.sin(slope)])
    n_ground = np.array([np.sin(slope), 0.0, np.cos(slope)])
    axis = np.cross(n_ground, downhill)
    com0 = data.subtree_com[body_ids[0]].copy()
    f6 = np.zeros(6)
    steps = int(round(config.duration / timestep))
    every = max(1, int(round(sample_period / timestep)))
    spins, peak_l10, wall = [], 0.0, 0.0
    times, fn_l10 = [], []
    for step in range(steps):
        start = time.perf_counter()
        mujoco.mj_step(model, data)
        wall += time.perf_counter() - start
        fn = 0.0
        for i in range(data.ncon):
            contact = data.contact[i]
            if l10 in (model.geom_bodyid[contact.geom1], model.geom_bodyid[contact.geom2]):
                mujoco.mj_contactForce(model, data, i, f6)
                fn += f6[0]
        peak_l10 = max(peak_l10, fn)
        times.append(data.time)
        fn_l10.append(fn)
        if step % every == 0:
            positions = data.xpos[body_ids]
            normal = loop_normal(positions)
            w = data.cvel[body_ids, :3].mean(axis=0)
            spins.append(w @ (normal if normal @ axis >= 0 else -normal))
        if not np.all(np.isfinite(data.qpos)):
            raise RuntimeError(f"MuJoCo diverged at t = {data.time:.3f} s")
    com = data.subtree_com[body_ids[0]]
    return {
        "downhill_distance": float((com - com0) @ downhill),
        "mean_spin_rate": float(np.mean(spins)),
        "peak_normal_L10": float(peak_l10),
        "peak_normal_L10_5ms": windowed_peak(times, fn_l10),
        "wall_time": wall,
        "timestep": timestep,
    }
