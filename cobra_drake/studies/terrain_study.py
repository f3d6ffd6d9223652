"""How far and how reliably the loop tumbles over rough ground: many seeds of a terrain
per grid point (slope, gravity, ...), on the sweep runner (studies/sweeps.py: local
workers or Dask, resumable, nothing lost), aggregated with confidence intervals.

Per case (`run_terrain_case`): the distance downhill in the scenario's duration (until
a topple, when the run stops), mean and peak spin, whether and when it toppled
(|tilt| > output.topple_tilt_deg), the terrain feature it was on when the tilt started
growing (station/terrain.py, `topple_onset`), peak joint torque. Per grid point
(`aggregate`): the topple fraction with its Wilson score interval, and the distance's
quartiles with a distribution-free interval for the median (order statistics).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from scipy import stats

from cobra_drake.config.loading import config_from_tree
from cobra_drake.config.schema import ToppleConfig
from cobra_drake.errors import ConfigError
from cobra_drake.robot.model import JOINT_NAMES
from cobra_drake.run.runner import DIVERGED, TERMINATED, Run
from cobra_drake.station.terrain import topple_onset
from cobra_drake.studies import sweeps
from cobra_drake.studies.topple import ToppleWatch

CONFIDENCE = 0.95
# The per-case numbers, in study.csv's order.
CASE_FIELDS = (
    "distance",
    "mean_spin",
    "peak_spin",
    "toppled",
    "topple_time",
    "topple_onset_time",
    "topple_feature",
    "peak_joint_torque",
    "rock_contact_time",
    "crack_contact_time",
    "bump_contact_time",
    "terrain_rocks",
    "diverged",
    "error",
    "wall_time_run",
)


# ---------------------------------------------------------------- intervals


def wilson_interval(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The Wilson score interval of a proportion, k successes of n (Wilson 1927):
    (low, high); (0, 1) when n = 0."""
    if n == 0:
        return 0.0, 1.0
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = k / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z / d * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def median_interval(values, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """A distribution-free interval for the median: the order statistics x_(j), x_(k)
    with P(j <= B < k) >= confidence, B ~ Binomial(n, 1/2). NaN when n is too small
    for that confidence (n < 6 at 95 %)."""
    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    if n == 0:
        return math.nan, math.nan
    j = int(stats.binom.ppf((1 - confidence) / 2, n, 0.5))  # 0-based index of x_(j+1)...
    # Coverage of [x_(j), x_(n+1-j)] (1-based) is 1 - 2 P(B <= j - 1).
    while j >= 1 and 1 - 2 * stats.binom.cdf(j - 1, n, 0.5) < confidence:
        j -= 1
    if j < 1:
        return math.nan, math.nan
    return float(x[j - 1]), float(x[n - j])


# ---------------------------------------------------------------- one case


def run_terrain_case(case: dict) -> dict:
    """Runs one case (a sweeps case dict) and returns its record, as
    `sweeps.run_case` does, with the per-case numbers as its result. Stops the run when
    the loop topples. Never raises for the case's own failure."""
    return sweeps.run_case(case, fn=_terrain_result)


def _terrain_result(case: dict) -> dict:
    config = config_from_tree(sweeps.case_tree(case))
    config.output.recording = False
    config.output.figures = False
    config.observer.enabled = False
    config.output.log_period = max(config.output.log_period, 0.01)
    watch = ToppleWatch(ToppleConfig(tilt_deg=config.output.topple_tilt_deg, check_period=0.01))
    start = time.perf_counter()
    run = Run(config, extra=[watch], record=False)
    status = run.advance(config.duration)
    result = run.collect()
    df, s = result.timeseries, result.summary
    toppled = status == TERMINATED or bool(s["toppled"])
    tau = np.abs(df[[f"tau_{j}" for j in JOINT_NAMES]].to_numpy())
    tilt = np.abs(df["tilt_deg"].to_numpy())
    over = np.flatnonzero(tilt > config.output.topple_tilt_deg)
    topple_time = float(df["t"].iloc[over[0]]) if over.size else (run.time if toppled else math.nan)
    # The watch stops the run between log samples: the log may end just short of the angle.
    onset, feature = topple_onset(df, config.output.topple_tilt_deg, status == TERMINATED)
    out = {
        "distance": float(df["downhill"].iloc[-1]),
        "mean_spin": float(df["spin"].mean()),
        "peak_spin": float(df["spin"].abs().max()),
        "toppled": toppled,
        "topple_time": topple_time,
        "topple_onset_time": onset,
        "topple_feature": feature,
        "peak_joint_torque": float(tau.max()),
        "rock_contact_time": s.get("terrain_rock_contact_time", 0.0),
        "crack_contact_time": s.get("terrain_crack_contact_time", 0.0),
        "bump_contact_time": s.get("terrain_bump_contact_time", 0.0),
        "terrain_rocks": s.get("terrain_rocks", 0),
        "diverged": status == DIVERGED,
        "error": result.error,
        "wall_time_run": time.perf_counter() - start,
    }
    return sweeps.jsonable(out)


# ---------------------------------------------------------------- cases and tables


def study_cases(
    scenario: dict, grid: dict[str, list], seeds: int, overrides=(), first_seed: int = 0
) -> list[dict]:
    """The study's cases: every grid point for each terrain seed (seed varying
    fastest)."""
    if seeds < 1:
        raise ConfigError(f"--seeds: must be >= 1, got {seeds}")
    full = dict(grid)
    full["seed"] = list(range(first_seed, first_seed + seeds))
    return sweeps.make_cases(scenario, full, "simulate", overrides)


def aggregate(table, grid_names: list[str], confidence: float = CONFIDENCE):
    """One row per grid point from the per-case `table` (study.csv's rows): cases, how
    many ran (ok, not diverged), topple fraction and its Wilson interval, distance
    quartiles and the median's interval, mean and peak spin, the topple features'
    counts, peak joint torque."""
    import pandas as pd

    rows = []
    groups = table.groupby(grid_names, sort=False, dropna=False) if grid_names else [((), table)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        ran = g[(g["status"] == "ok") & ~g["diverged"].fillna(True).astype(bool)]
        n, k = len(ran), int(ran["toppled"].astype(bool).sum())
        low, high = wilson_interval(k, n, confidence)
        d = ran["distance"].to_numpy(dtype=float)
        m_low, m_high = median_interval(d, confidence)
        row = dict(zip(grid_names, key))
        row.update(
            cases=len(g),
            ran=n,
            toppled=k,
            topple_fraction=k / n if n else math.nan,
            topple_fraction_low=low,
            topple_fraction_high=high,
            distance_median=float(np.median(d)) if n else math.nan,
            distance_median_low=m_low,
            distance_median_high=m_high,
            distance_q25=float(np.quantile(d, 0.25)) if n else math.nan,
            distance_q75=float(np.quantile(d, 0.75)) if n else math.nan,
            mean_spin=float(ran["mean_spin"].mean()) if n else math.nan,
            peak_spin=float(ran["peak_spin"].max()) if n else math.nan,
            peak_joint_torque=float(ran["peak_joint_torque"].max()) if n else math.nan,
            topple_time_median=float(ran["topple_time"].dropna().median()) if k else math.nan,
        )
        features = ran["topple_feature"].dropna().value_counts()
        for feature in ("plane", "rock", "crack", "bump"):
            row[f"topples_on_{feature}"] = int(features.get(feature, 0))
        rows.append(row)
    return pd.DataFrame(rows)


def case_table(records: list[dict]):
    """study.csv's per-case rows: the grid parameters (seed included), status, the
    case's numbers."""
    table = sweeps.records_table(records)
    for name in CASE_FIELDS:
        if name not in table:
            table[name] = math.nan if name not in ("toppled", "diverged") else False
    return table


# ---------------------------------------------------------------- figures


def _series(summary, grid_names):
    """(x name, [(label, rows)]): the first grid name on the x axis, one series per
    combination of the others."""
    x = grid_names[0]
    others = grid_names[1:]
    if not others:
        return x, [("", summary)]
    out = []
    for key, g in summary.groupby(others, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        out.append((", ".join(f"{n}={v}" for n, v in zip(others, key)), g))
    return x, out


def _finish(fig, ax, series, xlabel: str, ylabel: str, title: str) -> None:
    """Labels, grid and (when the series have labels) the legend of a study figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if any(label for label, _ in series):
        ax.legend()
    fig.tight_layout()


def study_figures(summary, table, grid_names: list[str], out: Path) -> dict:
    """figures/topple_fraction.png (with Wilson intervals) and figures/distance.png
    (every case, the median with its interval)."""
    import matplotlib.pyplot as plt

    from cobra_drake.run.figures import save_figure

    paths = {}
    x, series = _series(summary, grid_names)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (label, g) in enumerate(series):
        g = g.sort_values(x)
        p = g["topple_fraction"].to_numpy(dtype=float)
        err = [p - g["topple_fraction_low"], g["topple_fraction_high"] - p]
        ax.errorbar(g[x], p, yerr=err, marker="o", capsize=4, color=f"C{i}", label=label or None)
    ax.set_ylim(-0.02, 1.02)
    n = int(summary["ran"].max()) if len(summary) else 0
    title = f"Toppled within the run ({n} terrains a point, {CONFIDENCE:.0%} Wilson)"
    _finish(fig, ax, series, x, "topple fraction", title)
    paths["topple_fraction"] = save_figure(fig, out / "figures" / "topple_fraction.png")

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (label, g) in enumerate(series):
        g = g.sort_values(x)
        m = g["distance_median"].to_numpy(dtype=float)
        low = np.nan_to_num(m - g["distance_median_low"].to_numpy(dtype=float))
        high = np.nan_to_num(g["distance_median_high"].to_numpy(dtype=float) - m)
        ax.errorbar(
            g[x], m, yerr=[low, high], marker="s", capsize=4, color=f"C{i}", label=label or None
        )
        mask = np.ones(len(table), bool)
        if grid_names[1:]:
            for name, value in zip(grid_names[1:], g.iloc[0][grid_names[1:]]):
                mask &= (table[name] == value).to_numpy()
        cases = table[mask]
        jitter = 0.01 * (np.ptp(summary[x]) if len(summary) > 1 else 1.0)
        ax.scatter(
            cases[x] + jitter * (i - len(series) / 2),
            cases["distance"],
            s=10,
            alpha=0.35,
            color=f"C{i}",
            marker=".",
        )
    title = f"Distance in the run (dots: cases; bars: median, {CONFIDENCE:.0%} interval)"
    _finish(fig, ax, series, x, "distance downhill (m)", title)
    paths["distance"] = save_figure(fig, out / "figures" / "distance.png")
    return paths
