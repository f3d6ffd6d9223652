"""The waypoint course with the predictive bend (docs/steering-predictive.md, "The
waypoint course along a path"): scenarios/waypoints.yaml's three waypoints, (13, 4),
(27, 0), (40, 8) m, each to be passed within 1 m, 45 s, at IMU seeds, steered
along a natural cubic spline through them at the point SPLINE_LOOKAHEAD m ahead on it
(studies/steering_runs.py, SPLINE_PATH; task predictive_waypoints_spline), and the same
with the heading command's rate fed forward (COMMAND_RATE; task
predictive_waypoints_spline_rate), and with it on a spline that leaves the start along
the loop's initial heading (HEADING_START; task predictive_waypoints_spline_start_rate),
and with the lean asked for to turn within 3 deg (WIDE_TURN; task
predictive_waypoints_spline_wide_rate) or with the rate's lean on top of the 2 deg
(RATE_OUTSIDE; task predictive_waypoints_spline_outside_rate), each at its seeds in
SEEDS. The lookahead was chosen on seed 1, which is not among them, and both ways to
turn harder from seed 1's run (its lean reference at the 2 deg limit 41 % of the time,
through both turns).
The bend's heading settings are the heading tasks' (PREDICTIVE_HEADING). Scenario
scenarios/balance_predictive.yaml otherwise (lateral shift, |bend| <= 60 deg, 13 held
bends over 1.2 s every 0.15 s, pruned; IMU on L01, 0.5 deg, 0.02 rad/s, 200 Hz). On
the sweep runner (2 workers) into out/bench_steering_predictive_course/cases.jsonl,
which a full run empties first unless COBRA_BENCH_RESUME=1. About 30 s of CPU per simulated second.

Quick mode asserts on a 0.45 s run with 3 candidates over 0.3 s that every task follows
its spline (the command at the start within 2 deg of the bearing of the spline's point
SPLINE_LOOKAHEAD m along), the rate fed forward, the heading start, the wider turn
lean and the rate's lean outside the limit only where the task says, within the
effort limit and the latch.
"""

from __future__ import annotations

import math
from pathlib import Path

import steering_bench

from cobra_drake.station.steering import planned_path
from cobra_drake.studies import steering_runs as SR

REPO_ROOT = Path(__file__).resolve().parents[1]
CASES = REPO_ROOT / "out" / "bench_steering_predictive_course" / "cases.jsonl"
# The rate's task, the best, on more seeds than the spline alone; first, so that a run
# stopped early (and resumed with COBRA_BENCH_RESUME=1) has it.
SEEDS = {
    "predictive_waypoints_spline_rate": (2, 3, 4, 5),
    "predictive_waypoints_spline": (2, 3),
    "predictive_waypoints_spline_start_rate": (2, 3, 4, 5),
    "predictive_waypoints_spline_wide_rate": (3, 5, 2, 4),
    "predictive_waypoints_spline_outside_rate": (3, 5),  # stopped there: both worse
}
TASKS = tuple(SEEDS)
WORKERS = 2


def invariants() -> dict:
    """Asserted on short runs (module docstring)."""
    out = {}
    for task in TASKS:
        case = SR.task_cases([task], (1,), SR.PREDICTIVE_QUICK)[0]
        config = SR.case_config(case)
        df = SR.run_until_fallen(config).timeseries
        s = config.steering
        path = planned_path(config)
        ahead = path.at(s.waypoint_lookahead)
        start = math.degrees(math.atan2(ahead[1], ahead[0]))
        assert abs(df.heading_command_deg.iloc[1] - start) < 2.0, (task, start)
        assert s.predictive.command_rate_feedforward == task.endswith("_rate"), task
        assert (s.waypoint_start == "heading") == ("_start" in task), task
        assert (s.predictive.turn_lean_max_deg == 3.0) == ("_wide" in task), task
        outside = s.predictive.command_rate_outside_limit
        assert outside == ("_outside" in task), task
        out[task] = steering_bench.checked_invariants(df, config, task)
    return out


def run(quick: bool = False) -> dict:
    if quick:
        return {"quick": True, "invariants": invariants()}
    records = steering_bench.run_tasks(TASKS, SEEDS, CASES, WORKERS)
    out = {
        "settings": {
            **steering_bench.PREDICTIVE_SETTINGS,
            "course": list(SR.COURSE),
            "path": list(SR.SPLINE_PATH),
            "command_rate": list(SR.COMMAND_RATE),
            "heading_start": list(SR.HEADING_START),
            "wide_turn": list(SR.WIDE_TURN),
            "rate_outside": list(SR.RATE_OUTSIDE),
            "duration_s": 45.0,
            "workers": WORKERS,
            "seeds": {task: list(seeds) for task, seeds in SEEDS.items()},
        }
    }
    return out | SR.task_summaries(records, TASKS)
