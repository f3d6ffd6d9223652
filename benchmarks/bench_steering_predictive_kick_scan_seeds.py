"""The smallest toppling kick on a grid of magnitudes for the predictive bend on its noisy
IMU seeds, from both sides, beside the passive loop's (docs/steering-predictive.md, "Is
there a threshold? The outcome on a grid").

The question of bench_steering_predictive_kick.py (scenarios/topple_paper.yaml: 10 deg,
point contact, SAP 1 ms, from the upright hexagon at 3.2 rad/s; a 50 ms half-sine
sideways kick at the top module after 1 s; toppled = the loop plane 60 deg from upright
within 1.5 s of the kick) and its controlled loop (`predictive`: the target's held
lateral shifts to 60 deg; IMU on L01, 0.5 deg, 0.02 rad/s, 200 Hz; 12-bit encoders).
The controlled outcome is not monotone in the kick's magnitude (the still loop's flips
14 times from 185 to 300 N, bench_steering_predictive_kick_scan.py), so a bisection's
threshold is one flip, an upper bound of the smallest toppling force. Here each loop,
IMU seed and side (topple.side +1 and -1) is kicked at every magnitude of a grid from
below, from one saved state at the kick, until the first that topples: the smallest
toppling magnitude on that grid, every smaller one upright (the issue's 3x read
conservatively). The grids: the passive loop from PASSIVE_START by PASSIVE_STEP, the
controlled one from CONTROLLED_START (the passive threshold) by CONTROLLED_STEP, each to
its CAP (N). A seed's smallest toppling force is its weaker side's; the ratio is that
over the passive loop's weaker side's. About 40-48 s of CPU per controlled probe, 0.5
per passive one (the exploratory scans of 2026-12-25, load 3-5); the controlled scans
stop at 140-385 N, so 1-40 min of CPU each. On the sweep runner (WORKERS processes) into
out/bench_steering_predictive_kick_scan_seeds/cases.jsonl, which a full run empties
first unless COBRA_BENCH_RESUME=1.

Quick mode: the kick bench's QUICK (the kick at 0.2 s, 0.2 s horizon, 3 candidates over
0.3 s), coarse grids; it asserts that a scan stops at its first toppling magnitude with
every smaller one upright, and that probing that magnitude on a fresh run up to the kick
gives the same largest tilt, bit for bit (nothing a probe does carries to the next).
"""

from __future__ import annotations

import time
from pathlib import Path

import steering_bench
from bench_steering_predictive_kick import (
    QUICK,
    SCENARIO,
    START,
    both_sides,
    controlled_overrides,
    probe_record,
    ratios,
)

from cobra_drake.studies import sweeps
from cobra_drake.studies.topple import KickProbe, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
CASES = REPO_ROOT / "out" / "bench_steering_predictive_kick_scan_seeds" / "cases.jsonl"
SEEDS = (1, 2, 3, 4, 5)
SIDES = (1, -1)
CONTROLLED = "predictive"
WORKERS = 2
PASSIVE_START, PASSIVE_STEP, PASSIVE_CAP = 80.0, 2.5, 300.0  # N
CONTROLLED_START, CONTROLLED_STEP, CONTROLLED_CAP = 140.0, 5.0, 600.0  # N
PASSIVE_GRID = (PASSIVE_START, PASSIVE_STEP, PASSIVE_CAP)
CONTROLLED_GRID = (CONTROLLED_START, CONTROLLED_STEP, CONTROLLED_CAP)
SMALLEST = "smallest_toppling_N"  # a seed's is its weaker side's (both_sides)


def scan_up(overrides: list[str], start: float, step: float, cap: float) -> dict:
    """The magnitudes start, start + step, ... <= cap (N) kicked from one saved state at
    the kick, in that order, until the first that topples (steering_bench.scan_up), with
    the loop's tilt (deg) and spin (rad/s) at the kick and the scan's CPU time (s)."""
    config, topple = load_topple(SCENARIO, overrides)
    cpu = time.process_time()
    runner = KickProbe(config, topple)
    scanned = steering_bench.scan_up(lambda m: probe_record(runner.probe(m)), start, step, cap)
    return {
        **scanned,
        "tilt_at_kick_deg": runner.tilt_at_kick,
        "spin_at_kick_rad_s": runner.spin_at_kick,
        "cpu_s": time.process_time() - cpu,
    }


def case_overrides(seed: int | None, side: int) -> list[str]:
    """The passive loop's overrides (`seed` None) or the controlled one's at IMU seed
    `seed`, kicked from `side`."""
    base = list(START) if seed is None else controlled_overrides(CONTROLLED, seed)
    return base + ([] if side == 1 else [f"topple.side={side}"])


def scan_case(seed: int | None, side: int) -> dict:
    """The case of one scan; its id hashes its overrides and grid, so a resumed run finds it."""
    overrides = case_overrides(seed, side)
    grid = PASSIVE_GRID if seed is None else CONTROLLED_GRID
    named = {"seed": seed, "side": side}
    cid = sweeps.case_id("kick_scan", {"overrides": overrides, "grid": list(grid)}, named)
    return {"id": cid, "kind": "kick_scan", "params": named, "overrides": overrides, "grid": grid}


def _case_result(case: dict) -> dict:
    return scan_up(case["overrides"], *case["grid"])


def run_scan_case(case: dict) -> dict:
    """One case's record (sweeps.run_case) with `scan_up` of its overrides and grid."""
    return sweeps.run_case(case, fn=_case_result)


def run_quick() -> dict:
    out = {}
    for name, overrides, grid in (
        ("passive", START + QUICK, (20.0, 20.0, 400.0)),
        (CONTROLLED, controlled_overrides(CONTROLLED, 1) + QUICK, (20.0, 40.0, 800.0)),
    ):
        scanned = scan_up(overrides, *grid)
        probes = scanned["probes"]
        assert probes[-1]["toppled"] and not any(p["toppled"] for p in probes[:-1]), probes
        config, topple = load_topple(SCENARIO, overrides)
        again = KickProbe(config, topple).probe(scanned["smallest_toppling_N"])
        assert (again.toppled, again.max_tilt_deg) == (True, probes[-1]["max_tilt_deg"]), again
        out[name] = scanned
    return out


def run(quick: bool = False) -> dict:
    if quick:
        return run_quick()
    passive_cases = [scan_case(None, side) for side in SIDES]
    controlled = [scan_case(seed, side) for seed in SEEDS for side in SIDES]
    result = steering_bench.case_results(
        [*passive_cases, *controlled], CASES, WORKERS, run_scan_case
    )
    passive = both_sides({c["params"]["side"]: result(c) for c in passive_cases}, SMALLEST)
    per_seed = {
        f"seed_{seed}": both_sides(
            {c["params"]["side"]: result(c) for c in controlled if c["params"]["seed"] == seed},
            SMALLEST,
        )
        for seed in SEEDS
    }
    ratio = ratios(
        passive["smallest_toppling_N"], {k: v["smallest_toppling_N"] for k, v in per_seed.items()}
    )
    return {
        "settings": {
            "scenario": "scenarios/topple_paper.yaml, spin 3.2 rad/s, kick at 1 s",
            "controlled": f"{CONTROLLED} (bench_steering_predictive_kick.py), IMU seeds",
            "imu_seeds": list(SEEDS),
            "sides": list(SIDES),
            "passive_grid_N": list(PASSIVE_GRID),
            "controlled_grid_N": list(CONTROLLED_GRID),
            "workers": WORKERS,
        },
        "passive": passive,
        CONTROLLED: {"per_seed": per_seed, "ratio": ratio},
        "target_met_on_every_seed": ratio.get("min", 0.0) >= 3.0,
    }
