"""The oracle's smallest toppling kick on a grid of magnitudes (docs/steering-bound.md,
"The kick", and docs/steering-predictive.md, "Is there a threshold? The outcome on a
grid"): the question of bench_steering_bound_kick.py (scenarios/topple_paper.yaml at
3.2 rad/s, a 50 ms half-sine sideways kick at the top module after 1 s, toppled = the
loop plane 60 deg from upright within 1.5 s of the kick), its blind oracle (the true
state and plant, rollouts that carry no kick; 13 held lateral shifts, the graded
fractions of the limit, over 1.2 s every 0.15 s), read as the predictive bend's is on
the robot (bench_steering_predictive_kick_scan_seeds.py): every magnitude of a grid
kicked from the one start, from below, until the first that topples. The bisections'
thresholds (318.75 N from either side at 60 deg, 358.59 N at 85) are single flips of
the outcome, upper bounds of this one.

CASES: the oracle's path with the single candidate 0 (its passive loop) on the passive
grid, the blind oracle at 60 deg from both sides and at 85 deg (side +1) on the
controlled grid, the grids and caps of the predictive bend's scan; beside them the
topple study's passive loop (KickProbe, no steering) on its grid from both sides,
the ratios' denominator as in the other kick benches. About 40-80 s of CPU a blind
probe (bench_steering_bound_kick.py's), 4-6 s a passive one by the oracle's path; a
blind scan that stays upright to 315 N takes 36 probes, 25-50 min. On the sweep runner
(WORKERS processes) into out/bench_steering_bound_kick_scan/cases.jsonl, which a full
run empties first unless COBRA_BENCH_RESUME=1.

Quick mode: bench_steering_bound_kick.py's QUICK (the kick at 0.2 s, 0.3 s horizon) and
its 3-bend search; it asserts that each scan stops at its first toppling magnitude with
every smaller one upright, and that a fresh search probed there topples with the same
largest tilt, bit for bit (nothing a probe does carries to the next).
"""

from __future__ import annotations

import dataclasses as dc
import math
import time
from pathlib import Path

import steering_bench
from bench_steering_bound_kick import (
    OPEN_LOOP,
    QUICK,
    QUICK_SEARCH,
    SCENARIO,
    SEARCH,
    START,
    bends,
    settings_record,
)
from bench_steering_predictive_kick import both_sides
from bench_steering_predictive_kick_scan_seeds import (
    CONTROLLED_GRID,
    PASSIVE_GRID,
    SIDES,
    SMALLEST,
    case_overrides,
)
from bench_steering_predictive_kick_scan_seeds import scan_up as kick_probe_scan

from cobra_drake.studies import sweeps
from cobra_drake.studies.kick_bound import KickOracleSearch
from cobra_drake.studies.steering_bound import OracleSettings
from cobra_drake.studies.topple import load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
CASES_FILE = REPO_ROOT / "out" / "bench_steering_bound_kick_scan" / "cases.jsonl"
WORKERS = 2
# (case, oracle settings, side, grid, overrides after OPEN_LOOP); the longest first
CASES = [
    ("blind", SEARCH, 1, CONTROLLED_GRID, ()),
    ("blind", SEARCH, -1, CONTROLLED_GRID, ()),
    (
        "blind_u85",
        dc.replace(SEARCH, bends_deg=bends(85.0)),
        1,
        CONTROLLED_GRID,
        ("steering.u_max_deg=85",),
    ),
    ("passive", dc.replace(SEARCH, bends_deg=(0.0,)), 1, PASSIVE_GRID, ()),
]


def oracle_scan(overrides: list[str], settings: OracleSettings, grid) -> dict:
    """The blind oracle's probes of topple_paper.yaml with START + OPEN_LOOP + `overrides`
    on `grid` (start, step, cap; N) up to the first that topples (steering_bench.scan_up),
    with the loop's tilt (deg) and spin (rad/s) at the kick and the scan's CPU time (s)."""
    config, topple = load_topple(SCENARIO, START + OPEN_LOOP + overrides)
    cpu = time.process_time()
    search = KickOracleSearch(config, topple, settings, foresee=False)

    def probe(magnitude: float) -> dict:
        p = search.probe(magnitude)
        return {
            "magnitude_N": p.probe.magnitude,
            "toppled": p.probe.toppled,
            "max_tilt_deg": p.probe.max_tilt_deg,
            "replayed": p.replayed,
            "cpu_s": p.cpu_s,
        }

    scanned = steering_bench.scan_up(probe, *grid)
    return {
        **scanned,
        "replayed": search.replayed_before and all(p["replayed"] for p in scanned["probes"]),
        "tilt_at_kick_deg": float(search.tilt_at_kick_deg),
        "spin_at_kick_rad_s": float(search.spin_at_kick),
        "cpu_s": time.process_time() - cpu,
    }


def case_of(name, settings: OracleSettings, side: int, grid, overrides=()) -> dict:
    """A CASES entry's case: its id hashes the overrides, the oracle's settings, the grid
    and the params, so a resumed run finds it."""
    overrides = [f"topple.side={side}", *overrides]
    params = {"case": name, "side": side}
    spec = {"overrides": overrides, "settings": dc.asdict(settings), "grid": list(grid)}
    return {
        "id": sweeps.case_id("oracle_kick_scan", spec, params),
        "kind": "oracle_kick_scan",
        "params": params,
        "overrides": overrides,
        "settings": dc.asdict(settings),
        "grid": list(grid),
    }


def _case_result(case: dict) -> dict:
    s = case["settings"]
    settings = OracleSettings(**{**s, "bends_deg": tuple(s["bends_deg"])})
    return oracle_scan(case["overrides"], settings, case["grid"])


def run_scan_case(case: dict) -> dict:
    """One case's record (sweeps.run_case)."""
    return sweeps.run_case(case, fn=_case_result)


def run_quick() -> dict:
    out = {}
    for name, bends_deg, grid in (
        ("passive", (0.0,), (20.0, 20.0, 400.0)),
        ("blind", QUICK_SEARCH.bends_deg, (20.0, 40.0, 800.0)),
    ):
        settings = dc.replace(QUICK_SEARCH, bends_deg=bends_deg)
        scanned = oracle_scan(QUICK, settings, grid)
        probes = scanned["probes"]
        assert probes[-1]["toppled"] and not any(p["toppled"] for p in probes[:-1]), probes
        assert scanned["replayed"], scanned
        config, topple = load_topple(SCENARIO, START + OPEN_LOOP + QUICK)
        again = KickOracleSearch(config, topple, settings, foresee=False)
        again = again.probe(scanned["smallest_toppling_N"]).probe
        assert (again.toppled, again.max_tilt_deg) == (True, probes[-1]["max_tilt_deg"]), again
        out[name] = scanned
    return out


def run(quick: bool = False) -> dict:
    if quick:
        return run_quick()
    cases = [case_of(*c) for c in CASES]
    result = steering_bench.case_results(cases, CASES_FILE, WORKERS, run_scan_case)
    out = {
        "settings": settings_record(
            passive_grid_N=list(PASSIVE_GRID), controlled_grid_N=list(CONTROLLED_GRID)
        )
    }
    for case in cases:
        out[f"{case['params']['case']}_side_{case['params']['side']:+d}"] = result(case)
    # the topple study's passive loop on its grid (0.5 s of CPU a probe, so not a case)
    passive = both_sides(
        {side: kick_probe_scan(case_overrides(None, side), *PASSIVE_GRID) for side in SIDES},
        SMALLEST,
    )
    out["passive_kick_probe"] = passive
    blind = both_sides({s: out[f"blind_side_{s:+d}"] for s in SIDES}, SMALLEST)
    smallest = {
        "blind": blind[SMALLEST],
        "blind_u85_side_+1": out["blind_u85_side_+1"].get(SMALLEST, math.nan),
        "passive_side_+1": out["passive_side_+1"].get(SMALLEST, math.nan),
    }
    out["blind_weaker_side"] = blind["weaker_side"]
    denominator = passive[SMALLEST]
    out["ratio"] = {k: v / denominator for k, v in smallest.items()}
    out["target_3x_met"] = {k: r >= 3.0 for k, r in out["ratio"].items()}
    return out
