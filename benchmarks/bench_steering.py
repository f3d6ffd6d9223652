"""Steering and balancing the tumble by posture (issue 14; docs/steering.md): on 10 deg,
point contact, SAP 1 ms, default robot, the tumbling controller (steering:, the
scenarios' law: the curvature law on the closed bend, BEST_LAW) seeing an IMU on L01
with 0.5 deg attitude noise and 0.02 rad/s gyro noise, and 12-bit encoders. Measures:

- identification: the lean model of each bend family from PRBS runs, its open-loop
  poles and the rate-law LQR designed on it;
- laws: each balance law (lean shift, curvature, phase-scheduled fold, rate LQR) from a
  5 deg lean over IMU seeds 1-3;
- the phase-scheduled bends open loop (each family, timed by the contacting module);

and against the issue's targets:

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
says how close it came. What is asserted (also in quick mode) is the closure error under
1 mm; the commanded torque against the effort limit is recorded (`within_effort_limit`;
the budget is checked at the controller's updates, the command between them is the
PID's). "Never" (never settled, never toppled) is null."""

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
# The scenarios' balance law (for the topple scenario, which has no steering: group).
BEST_LAW = [
    "steering.family=closed_bend",
    "steering.u_max_deg=45",
    "steering.curvature_per_deg=0.25",
    "steering.gains=[0.5,0.3,0,0,0]",
]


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
    assert df.latch_error.max() < 1e-3
    return df, result


def _invariants(df) -> dict:
    """Recorded, not asserted (a compared law may ask the PID for more than the drive
    has between two of its updates): the PID's largest command before the clamp, the
    controller's prediction, whether the command stayed within the effort limit, the
    latch's closure error."""
    return {
        "within_effort_limit": bool(df.commanded_torque.max() <= LIMIT + 1e-9),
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


def _heading_step(T: float, seed: int) -> dict:
    df, _ = _run("steer_tumble.yaml", [f"duration={T}", f"steering.imu.seed={seed}"])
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
        "rms_error_after_4s_deg": float(np.sqrt(np.mean(error[t >= 4.0] ** 2)))
        if (t >= 4.0).any()
        else math.nan,
        "toppled": toppled,
        "topple_time_s": when,
        **_invariants(df),
    }
    out["target_met"] = bool(
        not toppled and reach <= 8.0 and overshoot < 10.0 and out["steady_error_deg"] < 3.0
    )
    return out


def heading(quick: bool) -> dict:
    T = 1.0 if quick else 12.0
    out = {f"seed_{k}": _heading_step(T, k) for k in ((1,) if quick else (1, 2, 3))}
    out["target_met"] = all(r["target_met"] for r in list(out.values()))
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
    # Held: up for the 20 s, its mean error within the step's steady 3 deg.
    out["hold_20deg"]["target_met"] = bool(
        not toppled2 and out["hold_20deg"]["mean_abs_error_deg"] < 3.0
    )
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
    controlled = ["steering.enabled=true", "steering.imu.seed=1", *BEST_LAW]
    for label, extra in (
        ("passive", []),
        ("controlled", controlled),
        # The same law, off below 2 deg of lean and blended in up to 5 deg: from
        # upright the noisy IMU no longer drives the loop into its weave before the kick.
        (
            "controlled_deadband",
            controlled + ["steering.gains_near=[0,0,0,0,0]", "steering.schedule_lean_deg=[2,5]"],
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
    p = out["passive"]["threshold_N"]
    c = max(out["controlled"]["threshold_N"], out["controlled_deadband"]["threshold_N"])
    out["ratio"] = c / p if p and p == p and c == c else math.nan
    out["target_met"] = bool(out["ratio"] >= 3.0) if out["ratio"] == out["ratio"] else False
    return out


def _balance_short(overrides, T: float, seed: int) -> dict:
    """From a 5 deg lean for T s: topple time, RMS |lean| up to it, the largest |lean|
    after 5 s, the invariants."""
    overrides = [f"duration={T}", "kicks=[]", f"steering.imu.seed={seed}", *overrides]
    df, _ = _run("balance_tumble.yaml", overrides)
    toppled, when = _toppled(df)
    t, lean = df.t.to_numpy(), df.lean_deg.to_numpy()
    up = t < when if toppled else np.ones(len(t), bool)
    late = np.abs(lean[up & (t >= 5.0)])
    return {
        "toppled": toppled,
        "topple_time_s": when,
        "rms_lean_deg": float(np.sqrt(np.mean(lean[up] ** 2))),
        "max_abs_lean_after_5s_deg": float(late.max()) if len(late) else math.nan,
        **_invariants(df),
    }


# The balance laws compared (docs/steering.md, "Balance laws"): overrides of the
# balance scenario (whose own is the first).
LAWS = {
    "lean_shift_lateral_12_5": [
        "steering.family=lateral_shift",
        "steering.u_max_deg=60",
        "steering.curvature_per_deg=0",
        "steering.gains=[12,5,0,0,0]",
    ],
    "lean_shift_closed_bend_12_5": [
        "steering.family=closed_bend",
        "steering.u_max_deg=45",
        "steering.curvature_per_deg=0",
        "steering.gains=[12,5,0,0,0]",
    ],
    "curvature_closed_bend_0.5_0.3": BEST_LAW,
    "phased_fold_sides_1_4_alt": [
        "steering.family=fold",
        "steering.u_max_deg=45",
        "steering.curvature_per_deg=0",
        "steering.phase_pattern=sides_1_4_alt",
        "steering.gains=[-6,-3,0,0,0]",
    ],
}


def laws(quick: bool, rate_gains=None) -> dict:
    """Each balance law from a 5 deg lean, 12 s, IMU seeds 1-3 (quick: 0.5 s, seed 1);
    with `rate_gains`, also the rate-law LQR designed on the identified model."""
    T, seeds = (0.5, (1,)) if quick else (12.0, (1, 2, 3))
    cases = dict(LAWS)
    if rate_gains is not None:
        cases["rate_lqr_lateral"] = [
            "steering.family=lateral_shift",
            "steering.u_max_deg=60",
            "steering.curvature_per_deg=0",
            "steering.rate_gains=[" + ",".join(f"{g:.6g}" for g in rate_gains) + "]",
        ]
    out = {}
    for name, overrides in cases.items():
        runs = {f"seed_{k}": _balance_short(overrides, T, k) for k in seeds}
        times = [r["topple_time_s"] if r["toppled"] else T for r in runs.values()]
        out[name] = {
            "overrides": overrides,
            "runs": runs,
            "upright_of": f"{sum(not r['toppled'] for r in runs.values())}/{len(runs)}",
            "mean_time_up_s": float(np.mean(times)),
        }
    return out


def identification(quick: bool) -> dict:
    """The lean model of each family (analysis/lean_model.py, with the bend's rate),
    from PRBS runs on the rolling hexagon (upright start, 3.2 rad/s, 10 deg): two open
    loop (+-15 deg, 0.3 s), three with lean-rate damping K = [0, 2] (+-10 deg, 0.25 s);
    the fit's coefficients, R^2, the open-loop poles of (lean, lean rate, turn) and the
    rate-law LQR's gains."""
    import pandas as pd

    from cobra_drake.analysis.lean_model import identify_lean_model, rate_lqr_gains

    families = ("lateral_shift",) if quick else ("lateral_shift", "closed_bend", "fold")
    plan = [("open", 15.0, 0.3, 5.0, s) for s in (1, 2)] + [
        ("damped", 10.0, 0.25, 8.0, s) for s in (3, 4, 5)
    ]
    if quick:
        plan = [("open", 15.0, 0.3, 1.5, 1)]
    out = {}
    for family in families:
        runs = []
        for kind, amplitude, period, T, seed in plan:
            overrides = [
                f"duration={T}",
                "kicks=[]",
                "initial.lateral_tilt_deg=0",
                f"steering.family={family}",
                "steering.u_max_deg=45",
                "steering.curvature_per_deg=0",
                "steering.start=0.5",
                f"steering.excitation_deg={amplitude}",
                f"steering.excitation_period={period}",
                f"steering.excitation_seed={seed}",
                f"steering.imu.seed={seed}",
            ]
            overrides += (
                ["steering.mode=open_loop", "steering.bend_deg=0"]
                if kind == "open"
                else ["steering.gains=[0,2,0,0,0]"]
            )
            df, _ = _run("balance_tumble.yaml", overrides)
            runs.append(df[df.t >= 0.5].reset_index(drop=True)[list(pd.Index(COLUMNS_ID))])
        model = identify_lean_model(runs, max_lean_deg=20.0, window=33, with_rate=True)
        A, _ = model.matrices()
        poles = np.linalg.eigvals(A[np.ix_([0, 1, 3], [0, 1, 3])])
        K = rate_lqr_gains(model, RATE_Q, 1.0)
        out[family] = {
            "model": {k: float(v) for k, v in model.__dict__.items()},
            "open_loop_poles": [[float(p.real), float(p.imag)] for p in poles],
            "rate_lqr_gains": [float(k) for k in K],
        }
    return out


# The identification's columns and the rate law's LQR weights on [lean, lean rate,
# heading error, heading rate, integral, u] (R = 1 on the bend's rate).
COLUMNS_ID = ["t", "lean_deg", "heading_deg", "bend_deg"]
RATE_Q = [100.0, 10.0, 0.01, 0.01, 0.001, 1.0]


def phased_map(quick: bool) -> dict:
    """Open loop from upright on 10 deg: each family at +10 deg, always on and timed by
    the contacting module (steering.phase_pattern), lean and heading 1.5 s after the
    bend starts (0.5 s), RMS bend: a fast, scheduled bend moves the lean far more per
    degree than a held one."""
    T = 0.6 if quick else 3.5
    patterns = ("none", "sides_1_4") if quick else STEERING_PATTERNS
    out = {}
    for family in ("fold",) if quick else ("lateral_shift", "closed_bend", "fold"):
        for pattern in patterns:
            df, _ = _run(
                "balance_tumble.yaml",
                [
                    f"duration={T}",
                    "kicks=[]",
                    "initial.lateral_tilt_deg=0",
                    "steering.mode=open_loop",
                    "steering.bend_deg=10",
                    f"steering.family={family}",
                    f"steering.phase_pattern={pattern}",
                    "steering.curvature_per_deg=0",
                    "steering.start=0.5",
                    "steering.u_max_deg=45",
                ],
            )
            t = df.t.to_numpy()
            at = min(2.0, t[-1])
            out[f"{family}/{pattern}"] = {
                "lean_at_2s_deg": float(np.interp(at, t, df.lean_deg)),
                "heading_at_2s_deg": float(np.interp(at, t, df.heading_deg)),
                "max_abs_lean_deg": float(df.lean_deg.abs().max()),
                "rms_bend_deg": float(np.sqrt(np.mean(df.bend_deg**2))),
            }
    return out


STEERING_PATTERNS = ("none", "sides_1_4", "sides_1_4_alt", "sides_1_3_5", "alternate")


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
    ident = identification(quick)
    return _none_for_nan(
        {
            "settings": {
                "slope_deg": 10.0,
                "contact": "point, SAP 1 ms",
                "imu": "L01, 0.5 deg attitude noise, 0.02 rad/s gyro noise, 200 Hz, seed 1",
                "encoders": "4096 counts/rev, 0.229 rev/min velocity",
                "law": "the scenarios' (BEST_LAW): the curvature law on the closed bend",
                "best_law": BEST_LAW,
                "quick": quick,
            },
            "identification": ident,
            "laws": laws(quick, ident["lateral_shift"]["rate_lqr_gains"]),
            "phased_open_loop": phased_map(quick),
            "balance": balance(quick),
            "heading": heading(quick),
            "path": path(quick),
            "kick_thresholds": thresholds(quick),
        }
    )
