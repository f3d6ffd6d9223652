"""The lateral stability study: how fast a small lean grows or decays against the steady
spin, over slopes and gravities, beside the rolling-body law (analysis/stability.py).

Each case is a plain simulation (the sweep runner: local workers or Dask, resumable)
of the scenario on one slope and gravity, started leaning by `lean_deg`; its summary's
`lean_growth_rate` and `spin_in_lean_window` (run/summary.py, `lean_growth`) are the
measurement. Per gravity, the boundary is the spin where the rate changes sign.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from cobra_drake.analysis.stability import boundary_spin, critical_spin, rolling_body
from cobra_drake.config import config_from_tree
from cobra_drake.config.schema import GRAVITY_PRESETS
from cobra_drake.studies import sweeps

DEFAULT_GRID = "slope=4,8,10,12,14,16,20,24;gravity=earth,moon"
# What every case runs: leaning, no observers (they change no physics), no outputs.
CASE_SETTINGS = [
    "observer.enabled=false",
    "output.recording=false",
    "output.figures=false",
    "output.log_period=0.01",
]


def gravity_value(value) -> float:
    """m/s^2 of a grid's gravity value ("earth", "moon" or a number)."""
    return GRAVITY_PRESETS[value.lower()] if isinstance(value, str) else float(value)


def stability_cases(
    base: dict, grid: dict, overrides=(), lean_deg: float = 2.0, duration: float = 8.0
) -> list[dict]:
    """The sweep's cases: `base` (a scenario tree) leaning by `lean_deg` for `duration` s
    on every combination of `grid` (names as for `cobra-drake sweep`)."""
    settings = CASE_SETTINGS + [f"initial.lateral_tilt_deg={lean_deg}", f"duration={duration}"]
    return sweeps.make_cases(base, grid, "simulate", list(settings) + list(overrides))


def stability_table(records: list[dict], base: dict) -> pd.DataFrame:
    """One row per finished case: slope (deg), gravity (m/s^2), the measured lean growth
    rate (1/s) and mean spin in its window (rad/s), whether it toppled, and Omega_c
    (rad/s) of the scenario's robot on that slope and gravity."""
    table = sweeps.records_table(records)
    ok = table[table["status"] == "ok"].copy()
    body = rolling_body(
        config_from_tree(
            sweeps.case_tree({"kind": "simulate", "scenario": base, "params": {}})
        ).model
    )
    ok["slope_deg"] = (
        ok["slope"].astype(float)
        if "slope" in ok
        else float(base.get("environment", {}).get("slope_deg", 10.0))
    )
    ok["gravity_m_s2"] = [gravity_value(g) for g in ok["gravity"]] if "gravity" in ok else 9.81
    ok["omega_c"] = [critical_spin(body, g, s) for g, s in zip(ok["gravity_m_s2"], ok["slope_deg"])]
    return ok


def boundaries(table: pd.DataFrame) -> list[dict]:
    """Per gravity: the measured boundary spin, Omega_c (on the flat: the slopes change
    it by cos(slope), under 5 % up to 24 deg) and their ratio."""
    out = []
    for g, rows in table.groupby("gravity_m_s2"):
        measured = boundary_spin(rows["spin_in_lean_window"], rows["lean_growth_rate"])
        omega_c = float(rows["omega_c"].max())
        out.append(
            {
                "gravity": float(g),
                "boundary_spin": measured,
                "omega_c_flat": omega_c,
                "ratio": measured / omega_c if math.isfinite(measured) else math.nan,
            }
        )
    return out


def stability_figure(table: pd.DataFrame, path) -> Path:
    """Lean growth rate against the spin it was measured at, per gravity, with Omega_c."""
    import matplotlib.pyplot as plt

    from cobra_drake.run.figures import save_figure

    fig, ax = plt.subplots(figsize=(8, 5))
    for i, (g, rows) in enumerate(table.groupby("gravity_m_s2")):
        omega_c = float(rows["omega_c"].max())
        # a case too short or too upright to fit a growth rate has none: not plotted
        for column in ("spin_in_lean_window", "lean_growth_rate"):
            rows = rows.assign(**{column: pd.to_numeric(rows[column], errors="coerce")})
        rows = rows.dropna(subset=["spin_in_lean_window", "lean_growth_rate"])
        rows = rows.sort_values("spin_in_lean_window")
        color = f"C{i}"
        ax.plot(
            rows["spin_in_lean_window"],
            rows["lean_growth_rate"],
            "o-",
            color=color,
            label=f"g = {g:.2f} m/s^2 (labels: slope, deg)",
        )
        for _, r in rows.iterrows():
            ax.annotate(
                f"{r['slope_deg']:g}",
                (r["spin_in_lean_window"], r["lean_growth_rate"]),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
            )
        ax.axvline(
            omega_c,
            color=color,
            ls="--",
            lw=1,
            label=f"Omega_c, rolling-body law, g = {g:.2f}",
        )
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("mean spin while the lean is measured (rad/s)")
    ax.set_ylabel("lean growth rate (1/s); > 0 grows")
    ax.set_title("Lateral stability of the tumbling loop against the rolling-body law")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def run_stability(
    base: dict,
    grid: dict,
    out: Path,
    overrides=(),
    lean_deg: float = 2.0,
    duration: float = 8.0,
    workers=None,
    scheduler=None,
    retry_failed: bool = False,
) -> tuple[pd.DataFrame, list[dict], int]:
    """The study: runs the cases (results.jsonl, resumable), writes stability.csv and
    figures/lean_growth.png, returns (table, boundaries, number of failed cases)."""
    cases = stability_cases(base, grid, overrides, lean_deg, duration)
    out.mkdir(parents=True, exist_ok=True)
    records = sweeps.run_sweep(
        cases,
        out / "results.jsonl",
        scheduler=scheduler,
        workers=workers,
        retry_failed=retry_failed,
    )
    table = stability_table(records, base)
    table.to_csv(out / "stability.csv", index=False, float_format="%.6g")
    if len(table):
        stability_figure(table, out / "figures" / "lean_growth.png")
    return (
        table,
        boundaries(table),
        np.count_nonzero([r.get("status") == "failed" for r in records]),
    )
