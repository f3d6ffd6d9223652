"""Shared pieces of the convergence benchmarks: run the paper scenario at one setting
and compare its outputs with a reference."""

from __future__ import annotations

import time
from pathlib import Path

from cobra_drake.config import load_scenario
from cobra_drake.run.runner import run_scenario

REPO_ROOT = Path(__file__).resolve().parents[1]

# The convergence criterion. The instantaneous peak of a vertex impact is set by the
# step that resolves it and does not converge (it is reported beside, as
# `peak_normal_L10`); its mean over a 5 ms window, an impulse, does.
OUTPUTS = ("downhill_distance", "mean_spin_rate", "peak_normal_L10_5ms")
TOLERANCE = 0.02  # relative, on every output
WINDOW = 5e-3  # s


def windowed_peak(t, f, window: float = WINDOW) -> float:
    """The largest mean of f over any `window` s (trapezoids on the samples)."""
    import numpy as np

    t, f = np.asarray(t, float), np.asarray(f, float)
    area = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
    end = np.interp(t + window, t, area, right=np.nan)
    means = (end - area) / window
    return float(np.nanmax(means)) if np.isfinite(means).any() else float(f.max())


def paper_config(duration: float, overrides=()):
    config = load_scenario(
        REPO_ROOT / "scenarios" / "paper_tumble.yaml",
        [f"duration={duration}", "output.recording=false", "output.figures=false", *overrides],
    )
    return config


def drake_outputs(config) -> dict:
    """Runs `config`, logging at every step so no impact peak falls between samples.
    The observers are off: they change no output, and at fine steps they would update
    at the plant's rate (10 kHz at 0.1 ms) for nothing."""
    config.observer.enabled = False
    if config.integrator.scheme == "discrete":
        config.output.log_period = config.integrator.time_step
    start = time.perf_counter()
    result = run_scenario(config)
    wall = time.perf_counter() - start
    s = result.summary
    return {
        "downhill_distance": s["downhill_distance"],
        "mean_spin_rate": s["mean_spin_rate"],
        "peak_normal_L10": float(result.timeseries["fn_L10"].max()),
        "peak_normal_L10_5ms": windowed_peak(result.timeseries["t"], result.timeseries["fn_L10"]),
        "wall_time": s["wall_time"],
        "wall_time_with_postprocessing": wall,
        "error": s["error"],
    }


def relative_errors(outputs: dict, reference: dict) -> dict:
    return {k: abs(outputs[k] - reference[k]) / max(abs(reference[k]), 1e-12) for k in OUTPUTS}


def fastest_within(rows: list[dict], tolerance: float = TOLERANCE):
    """The row with the smallest wall time whose outputs are all within `tolerance`."""
    good = [
        r for r in rows if r.get("error") is None and max(r["relative_error"].values()) <= tolerance
    ]
    return min(good, key=lambda r: r["wall_time"]) if good else None
