"""The ORACLE's 30 deg heading step within 4 deg of lean, from several starts
(docs/steering-bound.md, "Heading by a lean reference"): is its step met within 8 s
from one start only, or from every one?

The oracle of bench_steering_bound_heading.py (the true state, the true plant, the
predictive bend's heading score: the lateral shift to 60 deg, 13 graded held bends,
horizon 1.2 s, a decision every 0.15 s, the lean from the vertical less the lean that
turns the loop to its command at 1 /s by -6 deg/s per deg of lean, the error against
the command at the decision's time, no heading term) with that lean within +-4 deg
instead of +-2 (`turn_lean_max_deg`). scenarios/steer_tumble.yaml in open-loop mode
(10 deg, point contact, SAP 1 ms, from upright at 3.2 rad/s), 12 s, the step at 2.0,
2.2, 2.3 or 2.5 s. Decisions fall every 0.15 s from 0, so the first decision to see the
step is at 2.10, 2.25, 2.40 and 2.55 s (a step at 2.1 s is the 2.0 s run, to the bit):
four different phases of the tumble at the step.

Measured with the predictive bench's metrics (analysis/steering_metrics.py:
heading_step_metrics, from the step's time). Two worker processes (the machine has 2
cores), 47-57 s of CPU per simulated second (566-683 s a run, 2026-12-25).

Asserted (also in quick mode): every decision's best is the argmin of its scores and
every commit reached its best rollout's state (bench_steering_bound.oracle_invariants).
Quick mode: a 0.45 s run with the step at 0.2 s, three candidates over 0.3 s; also that
the logged command steps at 0.2 s, not at the scenario's 2 s.
"""

from __future__ import annotations

import importlib
import math
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from bench_steering_bound import oracle_invariants
from bench_steering_bound_heading import (
    every_half_second,
    quick_step,
    scenario,
    settings,
    settings_record,
)

from cobra_drake.analysis import steering_metrics as SM
from cobra_drake.studies import steering_runs as SR
from cobra_drake.studies.steering_bound import run_oracle

WORKERS = 2
LEAN_MAX_DEG = 4.0
STEP_AT_S = (2.0, 2.2, 2.3, 2.5)
DURATION_S = 12.0


def first_decision_after(at: float, period: float) -> float:
    """The first decision time (s, on the 0, period, 2 period, ... grid) at or after `at`."""
    return round(math.ceil(at / period - 1e-9) * period, 9)


def starts_settings():
    """The heading bench's oracle settings with the lean to turn within LEAN_MAX_DEG."""
    return settings(False, turn_lean_max_deg=LEAN_MAX_DEG)


def label(at: float) -> str:
    """The results key of the step at `at` s."""
    return f"step_at_{at:g}s"


def step_case(at: float) -> tuple[str, dict]:
    """One oracle run (in a worker): the step at `at` s; its metrics, invariants, traces."""
    config = scenario("step", DURATION_S, f"steering.heading_steps={SR.heading_step(at)}")
    s = starts_settings()
    wall = time.perf_counter()
    result = run_oracle(config, s)
    df = result.result.timeseries
    out = {
        "step_at_s": at,
        "first_decision_to_see_it_s": first_decision_after(at, s.decision_period),
        **SM.heading_step_metrics(df, 30.0, at),
        **oracle_invariants(result, config),
        "max_abs_lean_deg": float(df["lean_deg"].abs().max()),
        "heading_every_0.5s_deg": every_half_second(df, "heading_deg"),
        "lean_every_0.5s_deg": every_half_second(df, "lean_deg"),
        "cpu_s": result.cpu_s,
        "wall_s": time.perf_counter() - wall,
    }
    print(f"[steering_bound_heading_starts] {label(at)}: {out}", flush=True)
    return label(at), out


def run_quick() -> dict:
    at = 0.2
    step = f"steering.heading_steps={SR.heading_step(at)}"
    df, s, checks = quick_step(step, turn_lean_max_deg=LEAN_MAX_DEG)
    command = df["heading_command_deg"].to_numpy()
    t = df["t"].to_numpy()
    assert abs(command[t < at - 1e-6]).max() < 1e-9, command
    assert abs(command[t > at + 1e-6] - 30.0).max() < 1e-9, command
    return {**checks, "first_decision_to_see_it_s": first_decision_after(at, s.decision_period)}


def run(quick: bool = False) -> dict:
    if quick:
        return run_quick()
    # By its importable name, so the spawned workers can unpickle the job function.
    worker = importlib.import_module(Path(__file__).stem)
    with ProcessPoolExecutor(WORKERS, mp_context=get_context("spawn")) as pool:
        done = dict(pool.map(worker.step_case, STEP_AT_S))
    s = starts_settings()
    met = [at for at in STEP_AT_S if done[label(at)]["target_met"]]
    return {
        "settings": {
            "scenario": "scenarios/steer_tumble.yaml, open loop, lateral_shift to 60 deg, 12 s",
            **settings_record(s),
            "preview_command": s.preview_command,
            "workers": WORKERS,
        },
        "target_met_from_steps_at_s": met,
        **{label(at): done[label(at)] for at in STEP_AT_S},
    }
