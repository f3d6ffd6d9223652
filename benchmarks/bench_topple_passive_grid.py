"""The passive loop's kick outcome on a fine grid of magnitudes, and the topple study's
`topple.search: scan` against it (docs/topple.md, "Where the outcome flips").

The question of scenarios/topple_paper.yaml from the upright hexagon at 3.2 rad/s (10
deg, point contact, SAP 1 ms; a 50 ms half-sine sideways kick at the top module after
1 s; toppled = the loop plane 60 deg from upright within 1.5 s of the kick). Every
magnitude of GRID (N) is kicked from the one saved state at the kick, from both sides
(the upright loop is its own mirror: asserted, probe for probe). Recorded per side:
every probe, the smallest toppling magnitude, the flips along the grid and the windows
of upright magnitudes above the smallest toppling one; beside them the bisection's
threshold (the default search) and the scan search's (initial_force the grid's first
point, scan_step its step), which must be the grid's smallest toppling magnitude, with
the point before it as the largest upright one (asserted). About 0.5 s of CPU a probe,
so about 5 min for both sides.

Quick mode: the kick at 0.2 s, a 0.2 s horizon (the kick bench's QUICK), a coarse grid;
the same assertions.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from bench_steering_predictive_kick import QUICK, SCENARIO, START
from bench_steering_predictive_kick_scan import outcome, scan, span

from cobra_drake.studies.topple import find_threshold, load_topple

GRID = tuple(float(f) for f in np.arange(120.0, 270.0 + 1e-9, 0.5))
QUICK_GRID = tuple(float(f) for f in np.arange(20.0, 400.0 + 1e-9, 20.0))
SIDES = (1, -1)


def upright_windows(probes: list[dict]) -> list[list[float]]:
    """The runs of upright magnitudes above the smallest toppling one (ascending probes),
    each as [first, last] (N)."""
    windows, run, seen_topple = [], [], False
    for p in sorted(probes, key=lambda p: p["magnitude_N"]):
        if p["toppled"]:
            seen_topple = True
            if run:
                windows.append([run[0], run[-1]])
            run = []
        elif seen_topple:
            run.append(p["magnitude_N"])
    if run:
        windows.append([run[0], run[-1]])
    return windows


def side_overrides(side: int, quick: bool) -> list[str]:
    return list(START) + ([] if side == 1 else [f"topple.side={side}"]) + (QUICK if quick else [])


def searched(overrides: list[str], grid: tuple[float, ...]) -> dict:
    """The bisection's threshold and the scan search's from the grid's first point by its
    step (N), with the CPU time (s) of each."""
    config, topple = load_topple(SCENARIO, overrides)
    out = {}
    for name, t in (
        ("bisect", topple),
        (
            "scan",
            dc.replace(topple, search="scan", initial_force=grid[0], scan_step=grid[1] - grid[0]),
        ),
    ):
        cpu = time.process_time()
        r = find_threshold(config, t)
        out[name] = {
            "threshold_N": r.threshold,
            "below_N": r.below,
            "status": r.status,
            "probes": len(r.probes),
            "cpu_s": time.process_time() - cpu,
        }
    return out


def run(quick: bool = False) -> dict:
    grid = QUICK_GRID if quick else GRID
    out = {
        "settings": {
            "scenario": "scenarios/topple_paper.yaml",
            "overrides": list(START) + (QUICK if quick else []),
            "grid_N": span(grid),
        }
    }
    for side in SIDES:
        overrides = side_overrides(side, quick)
        scanned = scan(overrides, grid)
        found = outcome(scanned["probes"])
        searches = searched(overrides, grid)
        # the scan search and the grid agree: its threshold is the grid's first topple
        scan_search = searches["scan"]
        assert scan_search["status"] == "ok", scan_search
        assert scan_search["threshold_N"] == found["smallest_toppling_N"], (scan_search, found)
        assert scan_search["below_N"] == found["none_toppled_below_N"], (scan_search, found)
        out[f"side_{side:+d}"] = {
            **{k: v for k, v in scanned.items() if k != "probes"},
            **found,
            "upright_windows_N": upright_windows(scanned["probes"]),
            "searches": searches,
            "probes": scanned["probes"],
        }
    plus, minus = out["side_+1"]["probes"], out["side_-1"]["probes"]
    out["mirror_max_tilt_difference_deg"] = max(
        abs(p["max_tilt_deg"] - m["max_tilt_deg"]) for p, m in zip(plus, minus)
    )
    # the upright loop is its own mirror: each side's outcome alike, the tilts to round-off
    assert [p["toppled"] for p in plus] == [m["toppled"] for m in minus]
    assert out["mirror_max_tilt_difference_deg"] < 1e-6, out["mirror_max_tilt_difference_deg"]
    return out
