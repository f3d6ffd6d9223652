"""What the gearmotor model changes (issue 13; docs/actuators.md), against the bare
clamp (`model.actuator.preset: clamp`, the model before it):

- the paper's tumble on 10 and 24 deg, 10 s: distance, mean spin, joint deflection at
  impacts (largest and 95th percentile deviation from the posture), peak torque;
- 16 deg for 30 s from a 2 deg lean: heading of travel (deg off the fall line, mean over
  the last 5 s), largest tilt, whether and when it toppled, distance; with the
  sensitivity table (rotor inertia x0.5 / x1 / x2, gear friction off / estimate / x2);
- topple thresholds (50 ms sideways kick after 1 s, 4 and 10 rad/s starts);
- the manoeuvre (latch_and_tumble.yaml, 10 s): when it latches and starts rolling,
  under the voltage drive (the scenario's ki = 0 and main's ki = 60), the current drive
  and the clamp (with main's ki = 60), with the per-mode torques.

Every case is one full contact simulation, run one after another in this process."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = REPO_ROOT / "scenarios"
QUIET = [
    "output.recording=false",
    "output.figures=false",
    "observer.enabled=false",
    "output.log_period=0.01",
]
CLAMP = ["model.actuator.preset=clamp"]


def tumble(overrides: list[str]) -> dict:
    """One run of the paper scenario with `overrides`: its numbers."""
    from cobra_drake.config import load_scenario
    from cobra_drake.robot.model import JOINT_NAMES
    from cobra_drake.run.runner import run_scenario

    config = load_scenario(SCENARIOS / "paper_tumble.yaml", QUIET + overrides)
    result = run_scenario(config)
    df, s = result.timeseries, result.summary
    q = df[[f"q_{j}" for j in JOINT_NAMES]].to_numpy()
    deviation = np.degrees(np.abs(q - np.asarray(result.station.posture.q)).max(axis=1))
    settled = df["t"].to_numpy() >= 0.2
    R = result.station.X_WG.rotation().matrix()
    v_G = df[["vcom_x", "vcom_y", "vcom_z"]].to_numpy() @ R  # ground-frame components
    last = df["t"].to_numpy() >= df["t"].iloc[-1] - 5.0
    heading = np.degrees(np.arctan2(v_G[last, 1], v_G[last, 0]))
    over = np.flatnonzero(np.abs(df["tilt_deg"].to_numpy()) > config.output.topple_tilt_deg)
    return {
        "distance_m": s["downhill_distance"],
        "mean_spin_rad_s": s["mean_spin_rate"],
        "max_joint_deflection_deg": float(deviation[settled].max()),
        "p95_joint_deflection_deg": float(np.percentile(deviation[settled], 95)),
        "peak_torque_Nm": s["max_abs_torque"],
        "max_tilt_deg": s["max_tilt_deg"],
        "toppled": s["toppled"],
        "topple_time_s": float(df["t"].iloc[over[0]]) if over.size else None,
        "heading_last_5s_deg": float(np.mean(heading)) if not s["toppled"] else None,
        "wall_s": s["wall_time"],
        "error": s["error"],
    }


def threshold(overrides: list[str]) -> dict:
    from cobra_drake.studies.topple import find_threshold, load_topple

    config, topple = load_topple(SCENARIOS / "topple_paper.yaml", overrides)
    r = find_threshold(config, topple)
    return {
        "spin_at_kick_rad_s": r.spin_at_kick,
        "threshold_N": r.threshold,
        "status": r.status,
        "n_simulations": r.n_simulations,
        "wall_s": r.wall_time,
    }


def maneuver(overrides: list[str]) -> dict:
    """One run of the manoeuvre: when each mode starts (s), per mode the peak |torque|,
    its joint and the share of samples with a saturated joint, the closure error while
    latched, the peak joint speed of the curl (rad/s, from the logged angles), the
    spin over the last second, the distance and the tilt (docs/snake-to-wheel.md)."""
    from cobra_drake.config import load_scenario
    from cobra_drake.robot.model import JOINT_NAMES
    from cobra_drake.run.runner import run_scenario

    config = load_scenario(SCENARIOS / "latch_and_tumble.yaml", QUIET + overrides)
    result = run_scenario(config)
    df, s = result.timeseries, result.summary
    start = {m["mode"]: m["t_start"] for m in s["mode_timeline"]}
    limit = config.model.effort_limit
    tau = np.abs(df[[f"tau_{j}" for j in JOINT_NAMES]].to_numpy())
    q = df[[f"q_{j}" for j in JOINT_NAMES]].to_numpy()
    qdot = np.gradient(q, df["t"].to_numpy(), axis=0)
    names = df["mode_name"].to_numpy()
    by_mode = {}
    for mode, row in s["by_mode"].items():
        rows = names == mode
        by_mode[mode] = {
            "start_s": start.get(mode),
            "peak_torque_Nm": row["peak_abs_torque"],
            "peak_torque_joint": row["peak_torque_joint"],
            "peak_torque_fraction_of_limit": row["peak_torque_fraction_of_limit"],
            "saturated_fraction": float(np.mean(np.any(tau[rows] >= limit - 1e-6, axis=1))),
            "max_tracking_error_deg": row["max_tracking_error_deg"],
        }
    curl = names == "curling"
    return {
        "latching_s": start.get("latching"),
        "tumbling_s": start.get("tumbling"),
        "spin_last_second_rad_s": s["spin_last_second"],
        "peak_torque_Nm": s["peak_abs_torque"],
        "curling_tracking_error_deg": s["by_mode"].get("curling", {}).get("max_tracking_error_deg"),
        "curling_peak_joint_speed_rad_s": float(np.abs(qdot[curl]).max()) if curl.any() else None,
        "max_closure_error_latched_m": s["max_closure_error_latched"],
        "distance_m": s["downhill_distance"],
        "max_tilt_deg": s["max_tilt_deg"],
        "final_tilt_deg": float(abs(df["tilt_deg"].iloc[-1])),
        "duration_s": float(df["t"].iloc[-1]),
        "by_mode": by_mode,
    }


def _call(job):
    kind, overrides = job
    return {"tumble": tumble, "threshold": threshold, "maneuver": maneuver}[kind](overrides)


def run(quick: bool = False) -> dict:
    def dur(seconds):
        return [f"duration={0.3 if quick else seconds}"]

    jobs = {}
    for model, extra in (("gearmotor", []), ("clamp", CLAMP)):
        for slope in (10, 24):
            jobs[f"{model}/slope_{slope}"] = (
                "tumble",
                [f"environment.slope_deg={slope}"] + dur(10) + extra,
            )
        jobs[f"{model}/slope_16_lean_2_30s"] = (
            "tumble",
            ["environment.slope_deg=16", "initial.lateral_tilt_deg=2"] + dur(30) + extra,
        )
        for spin in (4.0, 10.0):
            topple = [f"initial.spin_rate={spin}"] + (
                ["topple.kick_time=0.2", "topple.horizon=0.3", "topple.rel_tol=0.3"]
                if quick
                else []
            )
            jobs[f"{model}/threshold_spin_{spin:g}"] = ("threshold", topple + extra)
    for name, extra in (
        ("voltage", []),
        ("current", ["model.actuator.drive=current"]),
        ("voltage_ki60", ["controller.ki=60"]),
        ("clamp_ki60", CLAMP + ["controller.ki=60"]),
    ):
        jobs[f"maneuver/{name}"] = ("maneuver", (["duration=0.5"] if quick else []) + extra)
    rotor, friction = 1.0e-6, 0.3  # the estimates (constants.py)
    for rs in (0.5, 1.0, 2.0):
        for fs in (0.0, 1.0, 2.0):
            if (rs, fs) == (1.0, 1.0):
                continue  # the gearmotor run above
            jobs[f"sensitivity/rotor_x{rs:g}_friction_x{fs:g}"] = (
                "tumble",
                ["environment.slope_deg=16", "initial.lateral_tilt_deg=2"]
                + dur(30)
                + [
                    f"model.actuator.rotor_inertia={rotor * rs}",
                    f"model.actuator.coulomb_friction={friction * fs}",
                ],
            )
    done = {key: _call(job) for key, job in jobs.items()}
    out: dict = {
        "settings": {
            "scenario": "paper_tumble.yaml / topple_paper.yaml / latch_and_tumble.yaml",
            "quick": quick,
        }
    }
    for key, value in done.items():
        group, name = key.split("/", 1)
        out.setdefault(group, {})[name] = value
    table = {"rotor_x1_friction_x1": done["gearmotor/slope_16_lean_2_30s"]}
    table.update(out.pop("sensitivity"))
    out["sensitivity_16deg_30s"] = {
        k: {
            f: v[f]
            for f in (
                "distance_m",
                "mean_spin_rad_s",
                "max_tilt_deg",
                "toppled",
                "topple_time_s",
                "heading_last_5s_deg",
                "max_joint_deflection_deg",
            )
        }
        for k, v in sorted(table.items())
    }
    for model in ("gearmotor", "clamp"):
        for v in out[model].values():
            if isinstance(v.get("threshold_N"), float) and not math.isfinite(v["threshold_N"]):
                v["threshold_N"] = None
    if not quick:
        check(out)
    return out


def check(out: dict) -> None:
    """What the README concludes from this study (Actuators), asserted in full mode:
    every run completes; the gearmotor keeps the joints' deflection at impacts below the
    clamp's and its torque within stall + gear friction; on 16 deg from a 2 deg lean the
    gearmotor stays upright and on the fall line (within 1 deg over the last 5 s) while
    the clamp topples; every rotor x friction combination of the sensitivity table stays
    upright; the manoeuvre latches and starts rolling under both drives and the clamp,
    and with ki = 60 the gearmotor latches more than a second later than with PD alone;
    latched, the closure error stays under 1e-5 m."""
    from cobra_drake import constants as C

    g, c = out["gearmotor"], out["clamp"]
    for model in (g, c):
        for name, run in model.items():
            if "distance_m" in run:
                assert run["error"] is None, (name, run["error"])
    for slope in ("slope_10", "slope_24"):
        assert g[slope]["max_joint_deflection_deg"] < c[slope]["max_joint_deflection_deg"]
        assert g[slope]["peak_torque_Nm"] <= C.ACTUATOR_EFFORT_LIMIT + C.ACTUATOR_COULOMB_FRICTION
    lean = "slope_16_lean_2_30s"
    assert not g[lean]["toppled"] and abs(g[lean]["heading_last_5s_deg"]) < 1.0, g[lean]
    assert c[lean]["toppled"], c[lean]
    upright = {k: not v["toppled"] for k, v in out["sensitivity_16deg_30s"].items()}
    assert all(upright.values()), upright
    for name, m in out["maneuver"].items():
        assert m["latching_s"] is not None, (name, m)
        if name != "voltage_ki60":
            assert m["tumbling_s"] is not None, (name, m)
    # Why the scenario has ki = 0 (docs/snake-to-wheel.md): with the gearmotor, integral
    # action makes the head hunt around the socket and latch later than PD alone.
    man = out["maneuver"]
    assert man["voltage_ki60"]["latching_s"] > man["voltage"]["latching_s"] + 1.0, man
    # Latched, the weld holds plug to socket within 1e-5 m (docs/snake-to-wheel.md).
    for name, m in man.items():
        assert m["max_closure_error_latched_m"] < 1e-5, (name, m["max_closure_error_latched_m"])
