"""The predictive bend against issue 14's balance target (docs/steering-predictive.md).

The robot rebuilds its state from its own sensors (a noisy IMU on L01: 0.5 deg attitude,
0.02 rad/s gyro, 200 Hz; 12-bit encoders), simulates 13 held lateral shifts for 1.2 s on
its own model every 0.15 s, and commands the least costly (scenarios/balance_predictive.yaml).
Full mode: the 35 s balance from a 5 deg lean at IMU seeds SEEDS on the sweep runner
(studies/steering_runs.py, 2 workers) into out/bench_steering_predictive/cases.jsonl,
which a full run empties first unless COBRA_BENCH_RESUME=1; per seed and across seeds.
The target: below 1 deg within 5 s, below 2 deg from then to 35 s. The rollouts are
pruned (predictive.prune, the default): 25-27 s of CPU per simulated second (the
2026-12-25 results; about 50 unpruned), a seed 15-16 min of CPU on this machine.

Quick mode asserts invariants on a 0.45 s run with 3 candidates over 0.3 s: the state
rebuilt from the noisy sensors leans within 0.5 deg of the plant (the attitude filter's
theory gives 0.06 deg; the rest is the rebuilt velocity's), the effort limit and the
latch hold, and a seed's run repeats exactly in a worker process.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from steering_bench import PREDICTIVE_SETTINGS

from cobra_drake.analysis import steering_metrics as SM
from cobra_drake.studies import steering_runs as SR

REPO_ROOT = Path(__file__).resolve().parents[1]
CASES = REPO_ROOT / "out" / "bench_steering_predictive" / "cases.jsonl"
SEEDS = (1, 2, 3)
WORKERS = 2
QUICK = SR.PREDICTIVE_QUICK


def invariants() -> dict:
    """Asserted on short runs (module docstring)."""
    cases = SR.task_cases(["predictive_balance"], (1,), QUICK)
    with tempfile.TemporaryDirectory() as tmp:
        in_worker = SR.run_task_cases(cases, Path(tmp) / "cases.jsonl", WORKERS)[0]
    assert in_worker["status"] == "ok", in_worker
    here = SR.run_steering_case(cases[0])
    assert here["result"] == in_worker["result"], "a seed's run did not repeat exactly"
    config = SR.case_config(cases[0])
    df = SR.run_until_fallen(config).timeseries
    checks = SM.invariants(df, config.model.effort_limit) | SM.predictive_metrics(df)
    assert checks["within_effort_limit"], checks
    assert checks["max_closure_error_m"] < 1e-3, checks
    assert checks["est_lean_max_error_deg"] < 0.5, checks
    return checks


def run(quick: bool = False) -> dict:
    if quick:
        return {"quick": True, "invariants": invariants()}
    if os.environ.get("COBRA_BENCH_RESUME") != "1":
        CASES.unlink(missing_ok=True)
    records = SR.run_task_cases(SR.task_cases(["predictive_balance"], SEEDS), CASES, WORKERS)
    return {
        "settings": {
            **{k: v for k, v in PREDICTIVE_SETTINGS.items() if k != "overrides"},
            "seeds": list(SEEDS),
            "workers": WORKERS,
            "topple_deg": SM.TOPPLE_DEG,
            "stop_deg": SR.STOP_DEG,
        },
        "per_seed": SR.results_by_seed(records),
        "across_seeds": SR.seed_summary(records),
    }
