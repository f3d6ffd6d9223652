"""How well the momentum observers estimate the contact on a run: the run (through the
runner) and its scores (cobra_drake/analysis/observer_metrics.py)."""

from __future__ import annotations

import copy
import dataclasses

from cobra_drake.analysis.observer_metrics import (
    contact_metrics,
    generalized_metrics,
    kick_metrics,
)
from cobra_drake.run.runner import RunResult, run_scenario


def run_observed(config, latched: bool = True, extra=()) -> RunResult:
    """Runs a scenario headless (no recording) with its observers and returns its
    RunResult; `latched=False` opens the head-tail latch at t = 0 (`initial.latched`:
    the open chain the joint-space observer is meant for; the posture controller still
    holds the hexagon's joint angles)."""
    config = copy.deepcopy(config)
    config.initial.latched = latched and config.initial.latched
    return run_scenario(config, record=False, extra=extra)


def observe(config, latched: bool = True, skip: float = 0.0, extra=()):
    """Runs `config` with its observers and scores them. Returns (RunResult, metrics):
    metrics has "settings" (the observer config), "contact" (`contact_metrics`),
    "generalized" (`generalized_metrics`), "kicks" (`kick_metrics`) and "latched"."""
    result = run_observed(config, latched=latched, extra=extra)
    df = result.timeseries
    n = result.station.X_WG.rotation().col(2)
    threshold = config.observer.contact_threshold
    metrics = {
        "scenario": config.name,
        "latched": latched,
        "simulated_time": result.summary["simulated_time"],
        "settings": dataclasses.asdict(config.observer),
        "contact": contact_metrics(df, n, threshold, skip),
        "generalized": generalized_metrics(df[df["t"] >= skip]),
        "kicks": kick_metrics(df, config.kicks, skip),
        "wall_time": result.summary["wall_time"],
        "diverged": result.summary["diverged"],
        "interrupted": result.summary["interrupted"],
        "error": result.error,
    }
    return result, metrics
