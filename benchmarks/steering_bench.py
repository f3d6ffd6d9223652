"""Shared by the predictive steering benches that run tasks on seeds
(bench_steering_predictive.py, _heading, _heading_lean4, _offset, _course), by the
kick benches that run their cases on the sweep runner (case_results) and by those that
scan a grid of magnitudes up to the first that topples (scan_up)."""

from __future__ import annotations

import math
import os

from cobra_drake.analysis import steering_metrics as SM
from cobra_drake.studies import steering_runs as SR
from cobra_drake.studies import sweeps

# What the tasks run on (scenarios/balance_predictive.yaml with PREDICTIVE_HEADING).
PREDICTIVE_SETTINGS = {
    "scenario": "scenarios/balance_predictive.yaml",
    "overrides": list(SR.PREDICTIVE_HEADING),
    "slope_deg": 10.0,
    "contact": "point, SAP 1 ms",
    "imu": "L01, 0.5 deg attitude noise, 0.02 rad/s gyro noise, 200 Hz",
    "family": "lateral_shift, |bend| <= 60 deg",
    "planner": "13 held bends, 1.2 s horizon, every 0.15 s, pruned",
}


def checked_invariants(df, config, task: str) -> dict:
    """The run's invariants (analysis/steering_metrics.invariants), asserted: the PID's
    command within the effort limit, the latch's closure error under 1 mm."""
    checks = SM.invariants(df, config.model.effort_limit)
    assert checks["within_effort_limit"], (task, checks)
    assert checks["max_closure_error_m"] < 1e-3, (task, checks)
    return checks


def run_tasks(tasks, seeds, cases, workers: int) -> list[dict]:
    """The records of `tasks` at `seeds` (IMU seeds, or {task: its seeds}) on the sweep
    runner into `cases` (a JSON-lines file), emptied first unless COBRA_BENCH_RESUME=1
    (then a rerun resumes from it)."""
    if os.environ.get("COBRA_BENCH_RESUME") != "1":
        cases.unlink(missing_ok=True)
    if not isinstance(seeds, dict):
        seeds = dict.fromkeys(tasks, seeds)
    todo = [case for task in tasks for case in SR.task_cases([task], seeds[task])]
    return SR.run_task_cases(todo, cases, workers)


def case_results(cases: list[dict], path, workers: int, fn):
    """Runs `cases` on the sweep runner with `fn` into `path` (a JSON-lines file), emptied
    first unless COBRA_BENCH_RESUME=1 (then only the cases not in it run). Returns the
    function from a case to its result: {"error": ...} for a case that failed or never
    finished (its workers died)."""
    if os.environ.get("COBRA_BENCH_RESUME") != "1":
        path.unlink(missing_ok=True)
    by_id = {r["id"]: r for r in sweeps.run_sweep(cases, path, workers=workers, fn=fn)}

    def result(case: dict) -> dict:
        r = by_id.get(case["id"], {"error": "not run"})
        return r.get("result") or {"error": r.get("error")}

    return result


def scan_up(probe, start: float, step: float, cap: float) -> dict:
    """`probe(magnitude)` (a record with "magnitude_N" and "toppled") at start, start +
    step, ... <= cap (N), in that order, until the first that topples: the probes, the
    smallest toppling magnitude (N; NaN if none up to `cap`) and the largest upright one
    below it (N; NaN if the first topples)."""
    probes = []
    for k in range(math.floor((cap - start) / step + 1e-9) + 1):
        probes.append(probe(start + k * step))
        if probes[-1]["toppled"]:
            break
    return {
        "smallest_toppling_N": probes[-1]["magnitude_N"] if probes[-1]["toppled"] else math.nan,
        "largest_upright_below_N": max(
            (p["magnitude_N"] for p in probes if not p["toppled"]), default=math.nan
        ),
        "probes": probes,
    }
