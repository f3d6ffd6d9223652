"""The predictive bend on issue 14's heading targets (docs/steering-predictive.md,
"Heading"): the 30 deg step at 2 s (12 s) at IMU seeds STEP_SEEDS and the 20 deg hold
(22 s) at HOLD_SEEDS, from the upright hexagon at 3.2 rad/s on 10 deg, the planner's
lean from the vertical measured from the lean that turns the loop to the command
(studies/steering_runs.py, PREDICTIVE_HEADING). Scenario scenarios/balance_predictive.yaml
otherwise (lateral shift, |bend| <= 60 deg, 13 held bends over 1.2 s every 0.15 s; IMU
on L01, 0.5 deg, 0.02 rad/s, 200 Hz). On the sweep runner (2 workers) into
out/bench_steering_predictive_heading/cases.jsonl, which a full run empties first
unless COBRA_BENCH_RESUME=1 (then only the cases not in it run, and the elapsed time
is theirs). The rollouts are pruned (predictive.prune, the default): 18-29 s of CPU per
simulated second (the 2026-12-25 results; 45-63 unpruned).

Quick mode asserts on a 0.45 s run of each task with 3 candidates over 0.3 s that the
effort limit and the latch hold and that the planner's heading command is the task's.
"""

from __future__ import annotations

import os
from pathlib import Path

from steering_bench import PREDICTIVE_SETTINGS

from cobra_drake.analysis import steering_metrics as SM
from cobra_drake.studies import steering_runs as SR

REPO_ROOT = Path(__file__).resolve().parents[1]
CASES = REPO_ROOT / "out" / "bench_steering_predictive_heading" / "cases.jsonl"
STEP_SEEDS = (1, 2, 3, 4, 5)
# The 20 deg hold is 22 s, 7-11 min of CPU a seed.
HOLD_SEEDS = (1, 2, 3, 4, 5)
WORKERS = 2
QUICK = SR.PREDICTIVE_QUICK


def invariants() -> dict:
    """Asserted on short runs (module docstring)."""
    out = {}
    for task, command in (("predictive_heading_step", 0.0), ("predictive_hold_20deg", 20.0)):
        case = SR.task_cases([task], (1,), QUICK)[0]
        config = SR.case_config(case)
        df = SR.run_until_fallen(config).timeseries
        assert df.heading_command_deg.iloc[-1] == command, task
        checks = SM.invariants(df, config.model.effort_limit)
        assert checks["within_effort_limit"], (task, checks)
        assert checks["max_closure_error_m"] < 1e-3, (task, checks)
        out[task] = checks
    return out


def heading_settings(case: dict) -> str:
    """The lean reference of a task case, as its config has it (not a copy to go stale)."""
    p = SR.case_config(case).steering.predictive
    return (
        f"lean reference: turn_gain {p.turn_gain:g} /s, turn_per_lean {p.turn_per_lean:g} "
        f"deg/s per deg, within {p.turn_lean_max_deg:g} deg"
    )


def run(quick: bool = False) -> dict:
    if quick:
        return {"quick": True, "invariants": invariants()}
    if os.environ.get("COBRA_BENCH_RESUME") != "1":
        CASES.unlink(missing_ok=True)
    step = SR.task_cases(["predictive_heading_step"], STEP_SEEDS)
    hold = SR.task_cases(["predictive_hold_20deg"], HOLD_SEEDS)
    records = SR.run_task_cases(hold + step, CASES, WORKERS)  # the longest first
    by_task = {
        name: [r for r in records if r["params"]["task"] == name]
        for name in ("predictive_heading_step", "predictive_hold_20deg")
    }
    return {
        "settings": {
            **PREDICTIVE_SETTINGS,
            "heading_step": SR.HEADING_STEP,
            "heading": heading_settings(step[0]),
            "workers": WORKERS,
            "step_seeds": list(STEP_SEEDS),
            "hold_seeds": list(HOLD_SEEDS),
        },
        "heading_step": {
            "per_seed": SR.results_by_seed(by_task["predictive_heading_step"]),
            "across_seeds": SR.seed_summary(by_task["predictive_heading_step"]),
        },
        "hold_20deg": {
            "per_seed": SR.results_by_seed(by_task["predictive_hold_20deg"]),
            "across_seeds": SR.seed_summary(by_task["predictive_hold_20deg"]),
        },
    }
