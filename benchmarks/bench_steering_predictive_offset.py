"""The lean reference's steady error against the turn law's offset (docs/steering-
predictive.md, "An estimate of the turn's offset"): the 30 deg heading step at 2 s
(12 s) at IMU seeds SEEDS, with the proportional lean reference of the heading tasks
(studies/steering_runs.py, PREDICTIVE_HEADING; task predictive_heading_step) and with
the offset estimated online beside it (OFFSET_ESTIMATE; task
predictive_heading_step_offset), the same seeds for both. The seeds are not the five the
heading bench (bench_steering_predictive_heading.py) ran when the estimate was written.
Scenario scenarios/balance_predictive.yaml otherwise (lateral shift, |bend| <= 60 deg,
13 held bends over 1.2 s every 0.15 s, pruned; IMU on L01, 0.5 deg, 0.02 rad/s, 200
Hz). On the sweep runner (2 workers) into out/bench_steering_predictive_offset/
cases.jsonl, which a full run empties first unless COBRA_BENCH_RESUME=1. About 30 s of
CPU per simulated second.

Quick mode asserts on a 0.45 s run with 3 candidates over 0.3 s that the offset task
logs its estimate and the proportional one none, within the effort limit and the latch.
"""

from __future__ import annotations

import os
from pathlib import Path

from cobra_drake.analysis import steering_metrics as SM
from cobra_drake.studies import steering_runs as SR

REPO_ROOT = Path(__file__).resolve().parents[1]
CASES = REPO_ROOT / "out" / "bench_steering_predictive_offset" / "cases.jsonl"
SEEDS = tuple(range(6, 14))
TASKS = ("predictive_heading_step", "predictive_heading_step_offset")
WORKERS = 2


def invariants() -> dict:
    """Asserted on short runs (module docstring)."""
    out = {}
    for task in TASKS:
        case = SR.task_cases([task], (1,), SR.PREDICTIVE_QUICK)[0]
        config = SR.case_config(case)
        df = SR.run_until_fallen(config).timeseries
        estimated = config.steering.predictive.turn_offset_time_constant > 0
        assert (df.plan_turn_offset.abs().max() > 0) == estimated, task
        checks = SM.invariants(df, config.model.effort_limit)
        assert checks["within_effort_limit"], (task, checks)
        assert checks["max_closure_error_m"] < 1e-3, (task, checks)
        out[task] = checks
    return out


def run(quick: bool = False) -> dict:
    if quick:
        return {"quick": True, "invariants": invariants()}
    if os.environ.get("COBRA_BENCH_RESUME") != "1":
        CASES.unlink(missing_ok=True)
    cases = SR.task_cases(TASKS, SEEDS)
    records = SR.run_task_cases(cases, CASES, WORKERS)
    out = {
        "settings": {
            "scenario": "scenarios/balance_predictive.yaml",
            "overrides": list(SR.PREDICTIVE_HEADING),
            "offset_estimate": list(SR.OFFSET_ESTIMATE),
            "heading_step": SR.HEADING_STEP,
            "slope_deg": 10.0,
            "contact": "point, SAP 1 ms",
            "imu": "L01, 0.5 deg attitude noise, 0.02 rad/s gyro noise, 200 Hz",
            "family": "lateral_shift, |bend| <= 60 deg",
            "planner": "13 held bends, 1.2 s horizon, every 0.15 s, pruned",
            "workers": WORKERS,
            "seeds": list(SEEDS),
        }
    }
    return out | SR.task_summaries(records, TASKS)
