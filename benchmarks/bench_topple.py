"""Wall time of topple thresholds (cobra_drake.studies.topple).

- `single`: one threshold, the paper's tumble on 10 deg from a 4 rad/s start, a 50 ms
  half-sine sideways kick at the top module after 1 s, toppled = 60 deg within 1.5 s,
  2 % tolerance; and how many simulations it took. One process.
- `map`: the README's 12-case map (spins 0, 2, ..., 10 rad/s at the start; pulses of 50
  and 200 ms) on 2 local workers, searched as main searched it (every case from
  `initial_force`, the probes sampling the spin) and as the sweep searches it now (each
  case from a finished neighbour's threshold; the probes sample the tilt alone), the two
  alternating in this one process run so that both see the same machine load. The
  thresholds of the two are compared case by case against the search tolerance.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from topple_as_on_main import mains_case  # importable by the spawned workers

from cobra_drake.config import read_tree
from cobra_drake.studies import sweeps
from cobra_drake.studies.topple import find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO = REPO_ROOT / "scenarios" / "topple_paper.yaml"


def single(quick: bool) -> dict:
    overrides = ["initial.spin_rate=4.0"]
    if quick:
        overrides += ["topple.kick_time=0.2", "topple.horizon=0.3", "topple.rel_tol=0.3"]
    config, topple = load_topple(SCENARIO, overrides)
    r = find_threshold(config, topple)
    sims = r.n_simulations
    simulated = topple.kick_time + sum(
        (p.topple_time if p.toppled and p.topple_time == p.topple_time else topple.horizon)
        for p in r.probes
    )
    return {
        "settings": {
            "kick_time_s": topple.kick_time,
            "pulse_s": topple.duration,
            "horizon_s": topple.horizon,
            "rel_tol": topple.rel_tol,
        },
        "spin_at_kick_rad_s": r.spin_at_kick,
        "threshold_N": r.threshold,
        "threshold_impulse_Ns": r.threshold_impulse,
        "status": r.status,
        "n_simulations": sims,
        "simulated_s_total": simulated,
        "wall_s": r.wall_time,
        "wall_per_simulated_s": r.wall_time / simulated,
    }


def map_once(cases, fn, workers: int) -> tuple[float, list[dict]]:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        records = sweeps.run_sweep(cases, Path(tmp) / "results.jsonl", workers=workers, fn=fn)
        return time.perf_counter() - start, records


def threshold_map(quick: bool, repeats: int) -> dict:
    grid = {"spin": [0.0, 4.0] if quick else [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]}
    grid["duration"] = [0.05, 0.2]
    overrides = (
        ["topple.kick_time=0.2", "topple.horizon=0.3", "topple.rel_tol=0.3"] if quick else []
    )
    base = read_tree(SCENARIO)
    old_cases = sweeps.make_cases(
        base, grid, "topple", overrides + ["topple.seed_from_neighbours=false"]
    )
    new_cases = sweeps.make_cases(base, grid, "topple", overrides)
    walls = {"main": [], "now": []}
    records = {}
    for _ in range(repeats):
        for name, cases, fn in (
            ("main", old_cases, mains_case),
            ("now", new_cases, sweeps.run_case),
        ):
            wall, records[name] = map_once(cases, fn, workers=2)
            walls[name].append(wall)
    rel_tol = 0.3 if quick else 0.02
    cases = []
    for old, new in zip(records["main"], records["now"]):
        a, b = old.get("result") or {}, new.get("result") or {}
        ta, tb = a.get("threshold_force"), b.get("threshold_force")
        both = isinstance(ta, float) and isinstance(tb, float)
        cases.append(
            {
                "params": old["params"],
                "status_main": a.get("status", old.get("status")),
                "status_now": b.get("status", new.get("status")),
                "threshold_main_N": ta,
                "threshold_now_N": tb,
                "seed_N": b.get("seed_force"),
                "rel_difference": abs(tb - ta) / ta if both and ta else None,
                "within_tolerance": (abs(tb - ta) <= rel_tol * max(ta, tb)) if both else ta == tb,
                "simulations_main": a.get("n_simulations"),
                "simulations_now": b.get("n_simulations"),
            }
        )
    main_wall, now_wall = statistics.median(walls["main"]), statistics.median(walls["now"])
    return {
        "settings": {
            "grid": grid,
            "overrides": overrides,
            "workers": 2,
            "repeats": repeats,
            "rel_tol": rel_tol,
            "order": "main, now, main, now, ... in one process run",
        },
        "wall_main_s": walls["main"],
        "wall_now_s": walls["now"],
        "wall_ratio_now_over_main": now_wall / main_wall,
        "target_ratio_max": 1 / 3,
        "simulations_main": sum(c["simulations_main"] or 0 for c in cases),
        "simulations_now": sum(c["simulations_now"] or 0 for c in cases),
        "all_within_tolerance": all(c["within_tolerance"] for c in cases),
        "cases": cases,
    }


def run(quick: bool = False) -> dict:
    return {
        "single": single(quick),
        "map": threshold_map(quick, repeats=1 if quick else 2),
    }
