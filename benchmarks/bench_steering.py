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

from cobra_drake.analysis.steering_metrics import (
    balance_metrics,
    heading_step_metrics,
    hold_metrics,
    path_metrics,
    short_balance_metrics,
    toppled,
)
from cobra_drake.config import load_scenario
from cobra_drake.studies.steering_runs import STOP_DEG, run_until_fallen
from cobra_drake.studies.topple import find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = REPO_ROOT / "scenarios"
QUIET = ["output.recording=false", "output.figures=false"]
# The scenarios' balance law (for the topple scenario, which has no steering: group).
BEST_LAW = [
    "steering.family=closed_bend",
    "steering.u_max_deg=45",
    "steering.curvature_per_deg=0.25",
    "steering.gains=[0.5,0.3,0,0,0]",
]


def _run(name: str, overrides=(), stop_deg: float = STOP_DEG):
    """The scenario, stopped 0.5 s after |lean| passes `stop_deg` (a fallen loop lying
    on the slope tells nothing more)."""
    config = load_scenario(SCENARIOS / name, [*QUIET, *overrides])
    result = run_until_fallen(config, stop_deg)
    df = result.timeseries
    assert df.latch_error.max() < 1e-3
    return df, result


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
        out[key]["passive_toppled"], out[key]["passive_topple_time_s"] = toppled(passive)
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
    return balance_metrics(df, T)


def _heading_step(T: float, seed: int) -> dict:
    df, _ = _run("steer_tumble.yaml", [f"duration={T}", f"steering.imu.seed={seed}"])
    return heading_step_metrics(df, 30.0, 2.0)


def heading(quick: bool) -> dict:
    T = 1.0 if quick else 12.0
    out = {f"seed_{k}": _heading_step(T, k) for k in ((1,) if quick else (1, 2, 3))}
    out["target_met"] = all(r["target_met"] for r in list(out.values()))
    T2 = 1.0 if quick else 22.0
    hold, _ = _run(
        "steer_tumble.yaml",
        [f"duration={T2}", "steering.heading_steps=[]", "steering.heading_deg=20.0"],
    )
    out["hold_20deg"] = hold_metrics(hold, 20.0)
    return out


def path(quick: bool) -> dict:
    T = 1.0 if quick else 45.0
    df, result = _run("waypoints.yaml", [f"duration={T}"])
    s = result.config.steering
    return path_metrics(df, s.waypoints, s.waypoint_radius)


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
    return short_balance_metrics(df)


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
