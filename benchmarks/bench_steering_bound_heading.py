"""The ORACLE on the heading tasks with the predictive bend's cascade (docs/steering-bound.md,
"Heading by a lean reference"): what heading by posture reaches with the TRUE state and
the TRUE plant, scored as the robot's own search scores it.

The oracle of cobra_drake/studies/steering_bound.py with the predictive bend's heading
settings (studies/steering_runs.py, PREDICTIVE_HEADING; docs/steering-predictive.md): the
lateral shift, |bend| <= 60 deg, 13 held bends (the graded fractions), horizon 1.2 s, a
decision every 0.15 s, samples every 0.05 s; the score's lean from the vertical, less
the lean that turns the loop to its command at 1 /s by turn rate = -6 deg/s per deg of
lean, within +-2 deg; no heading term. Scenario scenarios/steer_tumble.yaml in
open-loop mode (10 deg, point contact, SAP 1 ms, from upright at 3.2 rad/s):

- step: the 30 deg step at 2 s, 12 s; the heading error against the command at the
  decision's time (as the robot's search has it) or, `preview`, at each sample's time
  (the oracle sees the step coming);
- hold: 20 deg off the fall line from the start, 22 s.

Measured with the predictive bench's metrics (analysis/steering_metrics.py:
heading_step_metrics, hold_metrics), so the rows stand beside
steering_predictive_heading.json's. Two worker processes (the machine has 2 cores),
the costliest first. About 45 s of CPU per simulated second.

Asserted (also in quick mode): every decision's best is the argmin of its scores and
every commit reached its best rollout's state (bench_steering_bound.oracle_invariants).
Quick mode: a 0.45 s step at 0.15 s with three candidates over 0.3 s; also that the
logged command is the step's.
"""

from __future__ import annotations

import importlib
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from bench_steering_bound import (
    FAMILY_LIMIT,
    GRADED,
    OPEN_LOOP,
    QUIET,
    SCENARIOS,
    bends,
    oracle_invariants,
)

from cobra_drake.analysis import steering_metrics as SM
from cobra_drake.config import load_scenario
from cobra_drake.studies.steering_bound import OracleSettings, run_oracle

FAMILY = "lateral_shift"
WORKERS = 2
# (label, task, preview, duration s)
CASES = [
    ("hold_20deg", "hold", False, 22.0),
    ("step", "step", False, 12.0),
    ("step_preview", "step", True, 12.0),
]
HOLD = ["steering.heading_steps=[]", "steering.heading_deg=20.0"]


def settings(preview: bool, **changes) -> OracleSettings:
    """The predictive bend's heading search as oracle settings (the module's docstring)."""
    base = dict(
        bends_deg=bends(GRADED, FAMILY_LIMIT[FAMILY]),
        horizon=1.2,
        decision_period=0.15,
        heading_weight=0.0,
        lean_from="vertical",
        turn_gain=1.0,
        turn_per_lean=-6.0,
        turn_lean_max_deg=2.0,
        preview_command=preview,
    )
    return OracleSettings(**(base | changes))


def settings_record(s: OracleSettings) -> dict:
    """The oracle settings `s` as a results file records them."""
    return {
        "bends_deg": [round(b, 2) for b in s.bends_deg],
        "horizon_s": s.horizon,
        "decision_period_s": s.decision_period,
        "sample_period_s": s.sample_period,
        "lean_from": s.lean_from,
        "turn_gain_per_s": s.turn_gain,
        "turn_per_lean": s.turn_per_lean,
        "turn_lean_max_deg": s.turn_lean_max_deg,
        "heading_weight": s.heading_weight,
        "effort_weight": s.effort_weight,
    }


def scenario(task: str, duration: float, *extra):
    overrides = [f"duration={duration}", f"steering.family={FAMILY}"]
    overrides += [f"steering.u_max_deg={FAMILY_LIMIT[FAMILY]}", *(HOLD if task == "hold" else [])]
    return load_scenario(SCENARIOS / "steer_tumble.yaml", [*QUIET, *OPEN_LOOP, *overrides, *extra])


def every_half_second(df, column: str) -> list[float]:
    t = df["t"].to_numpy()
    rows = [int(np.argmin(np.abs(t - s))) for s in np.arange(0.0, t[-1] + 1e-9, 0.5)]
    return [round(float(df[column].iloc[k]), 1) for k in rows]


def oracle_case(label: str, task: str, preview: bool, duration: float) -> tuple[str, dict]:
    """One oracle run (in a worker): its metrics, invariants and traces."""
    config = scenario(task, duration)
    s = settings(preview)
    wall = time.perf_counter()
    result = run_oracle(config, s)
    df = result.result.timeseries
    metrics = (
        SM.heading_step_metrics(df, 30.0, 2.0) if task == "step" else SM.hold_metrics(df, 20.0)
    )
    out = {
        "task": task,
        "preview_command": preview,
        **metrics,
        **oracle_invariants(result, config),
        "heading_every_0.5s_deg": every_half_second(df, "heading_deg"),
        "lean_every_0.5s_deg": every_half_second(df, "lean_deg"),
        "bend_every_0.5s_deg": every_half_second(df, "bend_deg"),
        "cpu_s": result.cpu_s,
        "wall_s": time.perf_counter() - wall,
    }
    print(f"[steering_bound_heading] {label}: {out}", flush=True)
    return label, out


def quick_step(step: str, **changes):
    """Quick mode's oracle run: 0.45 s with the heading steps `step` (an override), three
    bends over 0.3 s, `changes` to the settings; its time series, settings and checks
    (the oracle's invariants, the closure error, the PID's largest command)."""
    config = scenario("step", 0.45, step)
    s = settings(False, bends_deg=(-15.0, 0.0, 15.0), horizon=0.3, **changes)
    result = run_oracle(config, s)
    df = result.result.timeseries
    return (
        df,
        s,
        {
            "oracle": oracle_invariants(result, config),
            "max_closure_error_m": float(df["latch_error"].max()),
            "peak_commanded_torque": float(df["commanded_torque"].max()),
        },
    )


def run_quick() -> dict:
    df, _, checks = quick_step(
        "steering.heading_steps=[{at: 0, heading_deg: 0}, {at: 0.15, heading_deg: 30}]"
    )
    command = df["heading_command_deg"].to_numpy()
    assert abs(command[0]) < 1e-9 and abs(command[-1] - 30.0) < 1e-9, command
    return checks


def run(quick: bool = False) -> dict:
    if quick:
        return run_quick()
    # By its importable name, so the spawned workers can unpickle the job function.
    worker = importlib.import_module(Path(__file__).stem)
    with ProcessPoolExecutor(WORKERS, mp_context=get_context("spawn")) as pool:
        done = dict(pool.map(worker.oracle_case, *zip(*CASES)))
    s = settings(False)
    return {
        "settings": {
            "scenario": "scenarios/steer_tumble.yaml, open loop, lateral_shift to 60 deg",
            **settings_record(s),
            "workers": WORKERS,
        },
        **{label: done[label] for label, *_ in CASES},
    }
