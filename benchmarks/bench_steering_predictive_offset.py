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

from pathlib import Path

import steering_bench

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
        out[task] = steering_bench.checked_invariants(df, config, task)
    return out


def run(quick: bool = False) -> dict:
    if quick:
        return {"quick": True, "invariants": invariants()}
    records = steering_bench.run_tasks(TASKS, SEEDS, CASES, WORKERS)
    out = {
        "settings": {
            **steering_bench.PREDICTIVE_SETTINGS,
            "offset_estimate": list(SR.OFFSET_ESTIMATE),
            "heading_step": SR.HEADING_STEP,
            "workers": WORKERS,
            "seeds": list(SEEDS),
        }
    }
    return out | SR.task_summaries(records, TASKS)
