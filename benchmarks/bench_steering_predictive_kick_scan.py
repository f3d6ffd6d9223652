"""The kick's outcome on a grid of magnitudes, not a bisection (docs/steering-predictive.md,
"The kick": "Is there a threshold?"): the passive loop and the predictive bend without
the IMU's noise, each from its one saved state at the kick.

The question of bench_steering_predictive_kick.py (scenarios/topple_paper.yaml: 10 deg,
point contact, SAP 1 ms, from the upright hexagon at 3.2 rad/s; a 50 ms half-sine
sideways kick at the top module after 1 s, side +1; toppled = the loop plane 60 deg
from upright within 1.5 s of the kick), its overrides (the passive loop, and
`predictive_exact_sensors`: the held lateral shifts to 60 deg, exact attitude and
gyro, 12-bit encoders; a still loop at the kick, its own mirror, so one side). A
bisection reports one flip of the outcome; where the outcome flips more than once it
is not "the smallest toppling force". Here every magnitude of a grid is simulated:
PASSIVE_GRID and CONTROLLED_GRID (N), the controlled grid cut in CHUNKS so that both
workers have work (every chunk saves the same state at the kick: the same run). Per
loop: every probe, the smallest magnitude that toppled, the largest below which none
did, the magnitudes that toppled and the flips; and the controlled loop's smallest
toppling magnitude over the passive loop's (the issue's 3x read conservatively).
About 44 s of CPU per controlled probe, 0.5 per passive one (2026-12-25, load 3-5).

Asserted (also in quick mode): a scan's probe at a magnitude the bisection tried is
that probe, bit for bit (each probe starts from the saved state; nothing a probe did
carries to the next), and every chunk's state at the kick is the same.
Quick mode: the kick at 0.2 s, 0.2 s horizon, 3 candidates over 0.3 s (the kick
bench's QUICK); the bisection's magnitudes scanned in reverse order.
"""

from __future__ import annotations

import importlib
import math
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from bench_steering_predictive_kick import (
    QUICK,
    SCENARIO,
    START,
    controlled_overrides,
    probe_record,
)

from cobra_drake.studies.topple import KickProbe, find_threshold, load_topple

WORKERS = 2
PASSIVE_GRID = tuple(float(f) for f in np.arange(80.0, 160.0 + 1e-9, 2.5))
CONTROLLED_GRID = tuple(float(f) for f in np.arange(100.0, 300.0 + 1e-9, 5.0))
CHUNKS = 3  # the controlled grid's share per job: three jobs and the passive one
CONTROLLED = "predictive_exact_sensors"
SEED = 1


def overrides_of(loop: str, quick: bool = False) -> list[str]:
    """The kick bench's overrides of `loop` ("passive" or CONTROLLED at SEED)."""
    base = list(START) if loop == "passive" else controlled_overrides(CONTROLLED, SEED)
    return base + (QUICK if quick else [])


def scan(overrides: list[str], magnitudes) -> dict:
    """Every magnitude (N) of `magnitudes` simulated from one saved state at the kick."""
    config, topple = load_topple(SCENARIO, overrides)
    cpu = time.process_time()
    runner = KickProbe(config, topple)
    probes = [runner.probe(float(f)) for f in magnitudes]
    return {
        "tilt_at_kick_deg": runner.tilt_at_kick,
        "spin_at_kick_rad_s": runner.spin_at_kick,
        "probes": [probe_record(p) for p in probes],
        "cpu_s": time.process_time() - cpu,
    }


def outcome(probes: list[dict]) -> dict:
    """What a grid's probes say (ascending magnitudes): the smallest toppling magnitude
    (N, NaN if none), the largest below which none toppled (the grid point before it),
    the magnitudes that toppled, how often the outcome flips along the grid, and the
    share toppled from the smallest toppling one up."""
    probes = sorted(probes, key=lambda p: p["magnitude_N"])
    toppled = [p["magnitude_N"] for p in probes if p["toppled"]]
    first = toppled[0] if toppled else math.nan
    below = [p["magnitude_N"] for p in probes if p["magnitude_N"] < first]
    upper = [p for p in probes if p["magnitude_N"] >= first]
    flags = [p["toppled"] for p in probes]
    return {
        "smallest_toppling_N": first,
        "none_toppled_below_N": below[-1] if below else math.nan,
        "toppled_at_N": toppled,
        "flips": sum(a != b for a, b in zip(flags, flags[1:])),
        "share_toppled_from_smallest": (
            sum(p["toppled"] for p in upper) / len(upper) if upper else math.nan
        ),
        "largest_upright_N": max(
            (p["magnitude_N"] for p in probes if not p["toppled"]), default=math.nan
        ),
    }


def scan_job(loop: str, magnitudes: tuple[float, ...]) -> tuple[str, dict]:
    """One worker's scan of `loop` over `magnitudes`."""
    out = scan(overrides_of(loop), magnitudes)
    print(f"[steering_predictive_kick_scan] {loop} {magnitudes[0]}-{magnitudes[-1]} N", flush=True)
    return loop, out


def merged(chunks: list[dict]) -> dict:
    """The chunks of one loop's scan as one: the same state at the kick (asserted)."""
    states = {(c["tilt_at_kick_deg"], c["spin_at_kick_rad_s"]) for c in chunks}
    assert len(states) == 1, f"the chunks saved different states at the kick: {states}"
    probes = sorted((p for c in chunks for p in c["probes"]), key=lambda p: p["magnitude_N"])
    return {
        "tilt_at_kick_deg": chunks[0]["tilt_at_kick_deg"],
        "spin_at_kick_rad_s": chunks[0]["spin_at_kick_rad_s"],
        **outcome(probes),
        "probes": probes,
        "cpu_s": sum(c["cpu_s"] for c in chunks),
    }


def run_quick() -> dict:
    out = {}
    for loop in ("passive", CONTROLLED):
        config, topple = load_topple(SCENARIO, overrides_of(loop, quick=True))
        tried = []
        r = find_threshold(config, topple, progress=tried.append)
        assert r.status == "ok", r
        scanned = scan(overrides_of(loop, quick=True), [p.magnitude for p in tried][::-1])
        by_force = {p["magnitude_N"]: p for p in scanned["probes"]}
        for p in tried:  # the same probe, bit for bit, in any order
            q = by_force[p.magnitude]
            assert (q["toppled"], q["max_tilt_deg"]) == (p.toppled, p.max_tilt_deg), (loop, p, q)
        out[loop] = {"bisection_N": r.threshold, **outcome(scanned["probes"])}
        assert out[loop]["smallest_toppling_N"] <= r.threshold, out[loop]
    return out


def span(grid: tuple[float, ...]) -> list[float]:
    """A grid as [first, last, step] (N)."""
    return [grid[0], grid[-1], grid[1] - grid[0]]


def run(quick: bool = False) -> dict:
    if quick:
        return run_quick()
    # By its importable name, so the spawned workers can unpickle the job function.
    worker = importlib.import_module(Path(__file__).stem)
    chunks = [tuple(c) for c in np.array_split(CONTROLLED_GRID, CHUNKS)]
    jobs = [(CONTROLLED, c) for c in chunks] + [("passive", PASSIVE_GRID)]
    with ProcessPoolExecutor(WORKERS, mp_context=get_context("spawn")) as pool:
        done = list(pool.map(worker.scan_job, *zip(*jobs)))
    passive = merged([r for loop, r in done if loop == "passive"])
    controlled = merged([r for loop, r in done if loop == CONTROLLED])
    ratio = controlled["smallest_toppling_N"] / passive["smallest_toppling_N"]
    return {
        "settings": {
            "scenario": "scenarios/topple_paper.yaml, spin 3.2 rad/s, kick at 1 s, side +1",
            "controlled": f"{CONTROLLED}, seed {SEED} (bench_steering_predictive_kick.py)",
            "passive_grid_N": span(PASSIVE_GRID),
            "controlled_grid_N": span(CONTROLLED_GRID),
            "workers": WORKERS,
        },
        "passive": passive,
        CONTROLLED: controlled,
        "smallest_toppling_ratio": ratio,
    }
