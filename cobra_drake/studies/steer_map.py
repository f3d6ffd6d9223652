"""The steer map: what each posture family does to the rolling loop, open loop
(`cobra-drake steer-map`; docs/steering.md).

Each case is a plain simulation (studies/sweeps.py, so it runs on local workers or a
Dask cluster and resumes): the loop rolls in its hexagon for `steering.start` s, then the
tumbling controller, in open-loop mode, ramps in one family's closed bend and holds it.
The case's summary carries the settled motion (station/steering.py, `settled_motion`):
turn rate (deg/s, deg/m), settled lean, speed, peak joint torque, and whether it fell.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cobra_drake.run.figures import save_figure  # noqa: E402

# The default grid: families, amplitudes (deg) and slopes (deg).
DEFAULT_GRID = (
    "steering.family=lateral_shift,closed_bend,fold;"
    "steering.bend_deg=-30,-15,-5,5,15,30;"
    "slope=10,20"
)
# The phase-scheduled grid (`steer-map --phased`): the bend timed by which module
# touches (steering.phase_pattern; config/schema.py, STEERING_PHASE_PATTERNS), on 10 deg,
# switched at 200 deg/s (one side rolls in about 0.3 s: the map's 30 deg/s ramp would
# not reach 10 deg before the next side touches).
PHASED_GRID = (
    "steering.family=lateral_shift,closed_bend,fold;"
    "steering.phase_pattern=none,sides_1_4,sides_1_4_alt,sides_1_3_5,alternate;"
    "steering.bend_deg=-10,10;"
    "steering.u_rate_max_deg=200;"
    "slope=10"
)
# What every case sets: the controller in open-loop mode after a second of plain
# rolling, the bend ramped in over about a second (the wrong-way start of a fast change),
# no observers (unused), a 0.01 s log.
OPEN_LOOP = [
    "steering.enabled=true",
    "steering.mode=open_loop",
    "steering.start=1.0",
    "steering.u_rate_max_deg=30.0",
    "steering.u_max_deg=45.0",
    "observer.enabled=false",
    "output.log_period=0.01",
    "output.recording=false",
]
COLUMNS = [
    "family",
    "phase_pattern",
    "bend_deg",
    "slope_deg",
    "turn_rate_deg_s",
    "turn_deg_per_m",
    "settled_lean_deg",
    "speed",
    "peak_joint_torque",
    "toppled",
    "topple_time",
    "status",
]


def steer_map_table(table: pd.DataFrame) -> pd.DataFrame:
    """The sweep's table (studies/sweeps.py, `records_table`) as the steer map: one row
    per family, amplitude and slope, COLUMNS."""
    out = table.rename(
        columns={
            "steering.family": "family",
            "steering.phase_pattern": "phase_pattern",
            "steering.bend_deg": "bend_deg",
            "slope": "slope_deg",
        }
    )
    if "phase_pattern" not in out:
        out["phase_pattern"] = "none"
    for c in COLUMNS:
        if c not in out:
            out[c] = np.nan
    order = ["family", "phase_pattern", "slope_deg", "bend_deg"]
    return out[COLUMNS].sort_values(order).reset_index(drop=True)


def steer_map_figure(table: pd.DataFrame, path):
    """Turn rate (deg/m) and settled lean (deg) against bend amplitude, one line per
    family and slope; a cross marks a case that toppled."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for (family, pattern, slope), rows in table.groupby(["family", "phase_pattern", "slope_deg"]):
        rows = rows.sort_values("bend_deg")
        label = f"{family}, {slope:g} deg" + ("" if pattern == "none" else f", {pattern}")
        line = axes[0].plot(rows.bend_deg, rows.turn_deg_per_m, "o-", label=label)[0]
        axes[1].plot(rows.bend_deg, rows.settled_lean_deg, "o-", color=line.get_color())
        fell = rows[rows.toppled.astype(bool)]
        axes[0].plot(fell.bend_deg, fell.turn_deg_per_m, "x", color="k", ms=9)
    axes[0].set_ylabel("turn (deg per metre rolled)")
    axes[1].set_ylabel("settled lean (deg)")
    for ax in axes:
        ax.set_xlabel("bend amplitude (deg)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title("open loop; x: toppled (numbers up to the fall)")
    fig.tight_layout()
    return save_figure(fig, path)
