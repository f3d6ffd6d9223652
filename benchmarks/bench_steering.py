"""Steering and balancing the tumble by posture (issue 14; docs/steering.md): on 10 deg,
point contact, SAP 1 ms, default robot, the tumbling controller (steering:, the
J02/J06/J10 lateral-shift family) seeing an IMU on L01 with 0.5 deg attitude noise and
0.02 rad/s gyro noise, and 12-bit encoders. Measures, against the issue's targets:

- balance: from a 5 deg lean, time until |lean| < 1 deg, largest |lean| from 5 s to
  35 s, whether it toppled; the passive loop from the same start;
- heading: a 30 deg step at 2 s: time to within 3 deg, overshoot, steady error (the
  last 2 s); holding 20 deg off the fall line for 20 s;
- path: three waypoints over 40 m downhill and 8 m across, the closest approach to each;
- the kick threshold (50 ms half-sine at the top module after 1 s, toppled = 60 deg
  within 1.5 s) with the controller on and off, at the same spin;
- and, everywhere, the largest PID command before the drive's clamp and the latch's
  closure error.

Targets are recorded with `met` flags, not asserted: where one is not met the number
says how close it came. What is asserted (also in quick mode) are the invariants: the
commanded torque within the effort limit, the closure error under 1 mm. "Never" (never
settled, never toppled) is null."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cobra_drake.config import load_scenario
from cobra_drake.kinematics import loop_normal
from cobra_drake.run.runner import Run
from cobra_drake.station.steering import settle_time
from cobra_drake.studies.topple import find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = REPO_ROOT / "scenarios"
QUIET = ["output.recording=false", "output.figures=false"]
LIMIT = 10.6


def _tilt_deg(run) -> float:
    station = run.station
    context = station.plant.GetMyContextFromRoot(run.root)
    p = np.array(
        [station.plant.EvalBodyPoseInWorld(context, b).translation() for b in station.bodies]
    )
    return math.degrees(math.asin(loop_normal(p) @ station.X_WG.rotation().col(2)))


def _run(name: str, overrides=(), stop_deg: float = 60.0):
    """The scenario, stopped 0.5 s after |lean| passes `stop_deg` (a fallen loop lying
    on the slope tells nothing more)."""
    config = load_scenario(SCENARIOS / name, [*QUIET, *overrides])
    run = Run(config)
    t = 0.0
    while t < config.duration - 1e-9:
        t = min(t + 0.5, config.duration)
        run.advance(t)
        if abs(_tilt_deg(run)) > stop_deg:
            run.advance(min(t + 0.5, config.duration))
            break
    result = run.collect()
    df = result.timeseries
    if "commanded_torque" in df:
        assert df.commanded_torque.max() <= config.model.effort_limit + 1e-9
    assert df.latch_error.max() < 1e-3
    return df, result


def _invariants(df) -> dict:
    return {
        "peak_commanded_torque_Nm": float(df.commanded_torque.max()),
        "peak_predicted_torque_Nm": float(df.predicted_torque.max()),
        "max_closure_error_m": float(df.latch_error.max()),
    }


def _toppled(df, deg=45.0):
    over = np.flatnonzero(np.abs(df.tilt_deg.to_numpy()) > deg)
    return (True, float(df.t.iloc[over[0]])) if len(over) else (False, math.nan)


def balance(quick: bool) -> dict:
    T = 1.0 if quick else 35.0
    out = {"from_5deg": {}, "from_2deg": {}}
    for lean0, key in ((5.0, "from_5deg"), (2.0, "from_2deg")):
        for seed in (1,) if quick else (1, 2, 3):
            out[key][f"seed_{seed}"] = _balance_one(T, lean0, seed)
        passive, _ = _run(
            "balance_tumble.yaml",
            [
                f"duration={min(T, 10.0)}",
                "kicks=[]",
                "steering.enabled=false",
                f"initial.lateral_tilt_deg={lean0}",
            ],
        )
        out[key]["passive_toppled"], out[key]["passive_topple_time_s"] = _toppled(passive)
    runs = list(out["from_5deg"].values())
    out["target_met"] = bool(all(r["target_met"] for r in runs if isinstance(r, dict)))
    return out


def _balance_one(T: float, lean0: float, seed: int) -> dict:
    df, _ = _run(
        "balance_tumble.yaml",
        [
            f"duration={T}",
            "kicks=[]",
            f"initial.lateral_tilt_deg={lean0}",
            f"steering.imu.seed={seed}",
        ],
    )
    t, lean = df.t.to_numpy(), df.lean_deg.to_numpy()
    toppled, when = _toppled(df)
    later = np.abs(lean[t >= 5.0]) if t[-1] > 5 else np.abs(lean)
    out = {
        "simulated_s": float(t[-1]),
        "settle_below_1deg_s": settle_time(t, lean, 1.0),
        "first_below_1deg_s": float(t[np.argmax(np.abs(lean) < 1.0)])
        if (np.abs(lean) < 1.0).any()
        else math.nan,
        "max_abs_lean_after_5s_deg": float(later.max()) if len(later) else math.nan,
        "rms_lean_deg": float(np.sqrt(np.mean(lean**2))),
        "toppled": toppled,
        "topple_time_s": when,
        **_invariants(df),
    }
    out["target_met"] = bool(
        not toppled
        and t[-1] >= 34.9
        and out["first_below_1deg_s"] <= 5.0
        and out["max_abs_lean_after_5s_deg"] < 2.0
    )
    return out


def heading(quick: bool) -> dict:
    T = 1.0 if quick else 12.0
    df, _ = _run("steer_tumble.yaml", [f"duration={T}"])
    t = df.t.to_numpy()
    error = df.heading_deg.to_numpy() - df.heading_command_deg.to_numpy()
    after = t >= 2.0
    reach = settle_time(t, error, 3.0, after=2.0)
    overshoot = float(max(0.0, (df.heading_deg[after] - 30.0).max())) if after.any() else math.nan
    last = t >= t[-1] - 2.0
    toppled, when = _toppled(df)
    out = {
        "simulated_s": float(t[-1]),
        "reach_within_3deg_s": reach,
        "overshoot_deg": overshoot,
        "steady_error_deg": float(np.abs(error[last]).mean()),
        "toppled": toppled,
        "topple_time_s": when,
        **_invariants(df),
    }
    out["target_met"] = bool(
        not toppled and reach <= 8.0 and overshoot < 10.0 and out["steady_error_deg"] < 3.0
    )
    T2 = 1.0 if quick else 22.0
    hold, _ = _run(
        "steer_tumble.yaml",
        [f"duration={T2}", "steering.heading_steps=[]", "steering.heading_deg=20.0"],
    )
    e2 = hold.heading_deg.to_numpy() - 20.0
    window = hold.t.to_numpy() >= min(2.0, T2 / 2)
    toppled2, when2 = _toppled(hold)
    out["hold_20deg"] = {
        "simulated_s": float(hold.t.iloc[-1]),
        "mean_abs_error_deg": float(np.abs(e2[window]).mean()),
        "max_abs_error_deg": float(np.abs(e2[window]).max()),
        "toppled": toppled2,
        "topple_time_s": when2,
        **_invariants(hold),
    }
    return out


def path(quick: bool) -> dict:
    T = 1.0 if quick else 45.0
    df, result = _run("waypoints.yaml", [f"duration={T}"])
    toppled, when = _toppled(df)
    misses = result.summary.get("waypoint_miss_m", [])
    return {
        "simulated_s": float(df.t.iloc[-1]),
        "waypoint_miss_m": misses,
        "path_end_m": result.summary["path_end"],
        "toppled": toppled,
        "topple_time_s": when,
        "target_met": bool(not toppled and len(misses) == 3 and max(misses) <= 1.0),
        **_invariants(df),
    }


def thresholds(quick: bool) -> dict:
    overrides = ["initial.spin_rate=3.2"]
    if quick:
        overrides += ["topple.kick_time=0.2", "topple.horizon=0.2", "topple.rel_tol=0.5"]
    out = {}
    for label, extra in (
        ("passive", []),
        (
            "controlled",
            [
                "steering.enabled=true",
                "steering.u_max_deg=60.0",
                "steering.gains=[12.0,5.0,0.0,0.0,0.0]",
                "steering.imu.seed=1",
            ],
        ),
    ):
        config, topple = load_topple(SCENARIOS / "topple_paper.yaml", overrides + extra)
        r = find_threshold(config, topple)
        out[label] = {
            "spin_at_kick_rad_s": r.spin_at_kick,
            "threshold_N": r.threshold,
            "status": r.status,
            "n_simulations": r.n_simulations,
        }
    p, c = out["passive"]["threshold_N"], out["controlled"]["threshold_N"]
    out["ratio"] = c / p if p and p == p and c == c else math.nan
    out["target_met"] = bool(out["ratio"] >= 3.0) if out["ratio"] == out["ratio"] else False
    return out


def _none_for_nan(value):
    """NaN ("never": never settled, never toppled) as null in the JSON."""
    if isinstance(value, dict):
        return {k: _none_for_nan(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_none_for_nan(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def run(quick: bool = False) -> dict:
    return _none_for_nan(
        {
            "settings": {
                "slope_deg": 10.0,
                "contact": "point, SAP 1 ms",
                "imu": "L01, 0.5 deg attitude noise, 0.02 rad/s gyro noise, 200 Hz, seed 1",
                "encoders": "4096 counts/rev, 0.229 rev/min velocity",
                "family": "lateral_shift (J02/J06/J10), |bend| <= 60 deg",
                "quick": quick,
            },
            "balance": balance(quick),
            "heading": heading(quick),
            "path": path(quick),
            "kick_thresholds": thresholds(quick),
        }
    )
