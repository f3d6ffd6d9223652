"""How much faster topple thresholds are than on main (issue 16; docs/performance.md).

- `single`: one threshold, the paper's tumble on 10 deg from a 4 rad/s start, a 50 ms
  half-sine sideways kick at the top module after 1 s, toppled = 60 deg within 1.5 s,
  2 % tolerance; and how many simulations it took. One process.
- `map`: the README's 12-case map (spins 0, 2, ..., 10 rad/s at the start; pulses of 50
  and 200 ms) on 2 local workers, searched as on main (the probes sampling the spin
  too), as now by default (the same bisection, the probes sampling the tilt alone), and
  with `topple.search: interpolate` (fewer probes), the three alternating in this one
  process run so that all see the same machine load. The thresholds are compared case
  by case with main's; where the time went (the build and run up to the kick, upright
  and toppled probes) and how the cases shared the two workers are recorded.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from bench_topple import threshold_record
from topple_as_on_main import mains_case, timed_case  # importable by spawned workers

from cobra_drake.config import read_tree
from cobra_drake.studies import sweeps
from cobra_drake.studies.topple import KickProbe, find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO = REPO_ROOT / "scenarios" / "topple_paper.yaml"


def single(quick: bool) -> dict:
    overrides = ["initial.spin_rate=4.0"]
    if quick:
        overrides += ["topple.kick_time=0.2", "topple.horizon=0.3", "topple.rel_tol=0.3"]
    config, topple = load_topple(SCENARIO, overrides)
    r = find_threshold(config, topple)
    return threshold_record(r, topple)


def probe_cost(quick: bool, repeats: int) -> dict:
    """CPU time of single probes as on main (sampling the spin, integrating the kick
    force to the end) and now (the tilt alone), alternating on one KickProbe's saved
    state in this process: the same simulations (the results are compared), so the
    ratio is that of the probes' own work."""
    overrides = ["initial.spin_rate=4.0"]
    if quick:
        overrides += ["topple.kick_time=0.2", "topple.horizon=0.3"]
    config, topple = load_topple(SCENARIO, overrides)
    runner = KickProbe(config, topple)
    forces = [40.0] if quick else [40.0, 120.0, 160.0]  # upright, upright, toppled
    cpu = {"main": [], "now": []}
    same = True
    for _ in range(repeats):
        for force in forces:
            got = {}
            for name, spin in (("main", True), ("now", False)):
                runner.spin_in_probes = spin
                start = time.process_time()
                got[name] = runner.probe(force)
                cpu[name].append(time.process_time() - start)
            same = same and got["main"] == got["now"]
    total = {n: sum(v) for n, v in cpu.items()}
    return {
        "forces_N": forces,
        "repeats": repeats,
        "cpu_s": cpu,
        "cpu_ratio_now_over_main": total["now"] / total["main"],
        "same_probes": same,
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
    variants = {
        # as on main: every case from initial_force, the probes sampling the spin
        "main": (sweeps.make_cases(base, grid, "topple", overrides), mains_case),
        # the default now: the same searches, the probes sampling the tilt alone
        "now": (sweeps.make_cases(base, grid, "topple", overrides), timed_case),
        # the interpolating search (topple.search: interpolate)
        "interpolate": (
            sweeps.make_cases(base, grid, "topple", overrides + ["topple.search=interpolate"]),
            timed_case,
        ),
    }
    walls = {name: [] for name in variants}
    cpus = {name: [] for name in variants}
    breakdowns: dict[str, list] = {}
    records = {}
    for _ in range(repeats):
        for name, (cases, fn) in variants.items():
            wall, records[name] = map_once(cases, fn, workers=2)
            walls[name].append(wall)
            # CPU time of the worker processes, summed over the cases: the work itself,
            # steadier than wall time on a machine shared with other work.
            cpus[name].append(sum(r.get("cpu_time") or 0.0 for r in records[name]))
            breakdowns.setdefault(name, []).append(breakdown(records[name]))
    rel_tol = 0.3 if quick else 0.02
    cases = []
    for rows in zip(*(records[n] for n in variants)):
        row = {"params": rows[0]["params"]}
        results = {n: r.get("result") or {} for n, r in zip(variants, rows)}
        main = results["main"].get("threshold_force")
        for name, result in results.items():
            force = result.get("threshold_force")
            row[f"threshold_{name}_N"] = force
            row[f"status_{name}"] = result.get("status")
            row[f"simulations_{name}"] = result.get("n_simulations")
            # Every probe (N, toppled): all start from the same saved state, so the
            # outcomes of the variants' probes can be put side by side.
            row[f"probes_{name}"] = [
                [round(p["magnitude"], 4), p["toppled"]]
                for p in (result.get("costs") or {}).get("probes", [])
            ]
            if name != "main":
                both = isinstance(main, float) and isinstance(force, float)
                row[f"{name}_within_tolerance"] = (
                    abs(force - main) <= rel_tol * max(force, main) if both else force == main
                )
        cases.append(row)
    median = {n: statistics.median(v) for n, v in walls.items()}
    median_cpu = {n: statistics.median(v) for n, v in cpus.items()}
    return {
        "settings": {
            "grid": grid,
            "overrides": overrides,
            "workers": 2,
            "repeats": repeats,
            "rel_tol": rel_tol,
            "order": "main, now, interpolate, main, ... in one process run",
        },
        "wall_s": walls,
        "worker_cpu_s": cpus,
        "wall_ratio_over_main": {n: median[n] / median["main"] for n in variants},
        "cpu_ratio_over_main": {n: median_cpu[n] / median_cpu["main"] for n in variants},
        "target_ratio_max": 1 / 3,
        "simulations": {n: sum(c[f"simulations_{n}"] or 0 for c in cases) for n in variants},
        "now_same_thresholds_as_main": all(
            c["threshold_now_N"] == c["threshold_main_N"] for c in cases
        ),
        "interpolate_all_within_tolerance": all(c["interpolate_within_tolerance"] for c in cases),
        "interpolate_within_tolerance_count": sum(
            bool(c["interpolate_within_tolerance"]) for c in cases
        ),
        "breakdown": breakdowns,
        "target_met": {
            n: median[n] / median["main"] <= 1 / 3
            and all(c.get(f"{n}_within_tolerance", True) for c in cases)
            for n in variants
            if n != "main"
        },
        "cases": cases,
    }


def breakdown(records: list[dict]) -> dict:
    """Where one map's time went, from the cases' costs: the builds and runs up to the
    kick, the upright and the toppled probes (count, simulated s, CPU s); and the load
    balance, each worker process's summed case CPU and wall time against the longest
    case (with 2 workers the wall cannot be less than either)."""
    setup_cpu, probes = 0.0, {"upright": [], "toppled": []}
    workers: dict[int, dict] = {}
    longest = 0.0
    for r in records:
        costs = (r.get("result") or {}).get("costs") or {}
        setup_cpu += (costs.get("setup") or {}).get("cpu_s", 0.0)
        for p in costs.get("probes", []):
            probes["toppled" if p["toppled"] else "upright"].append(p)
        w = workers.setdefault(r.get("pid"), {"cases": 0, "cpu_s": 0.0, "wall_s": 0.0})
        w["cases"] += 1
        w["cpu_s"] += r.get("cpu_time") or 0.0
        w["wall_s"] += r.get("wall_time") or 0.0
        longest = max(longest, r.get("wall_time") or 0.0)
    out = {"setup_cpu_s": setup_cpu}
    for kind, ps in probes.items():
        out[f"{kind}_probes"] = len(ps)
        out[f"{kind}_simulated_s"] = sum(p["simulated_s"] for p in ps)
        out[f"{kind}_cpu_s"] = sum(p["cpu_s"] for p in ps)
    out["workers"] = list(workers.values())
    out["longest_case_wall_s"] = longest
    return out


def run(quick: bool = False) -> dict:
    return {
        "single": single(quick),
        "probe_cost": probe_cost(quick, repeats=1 if quick else 3),
        # One round: on this shared machine a 12-case map takes about 10 minutes.
        "map": threshold_map(quick, repeats=1),
    }
