"""What rough ground costs (docs/terrain.md).

- `cost`: the crater slope (Moon, 30 deg, standing start) over the smooth plane and
  over 500 rocks on its 100 m x 3 m lane (and the rocky hill's rocks and cracks), the
  same scenario otherwise; wall and CPU time of the simulation (median of repeats,
  interleaved) and of building the diagram. Target: 500 rocks <= 2x the smooth plane.
- `study`: the terrain study of 5 slopes x 2 gravities x 20 seeds (200 runs of 10 s) on
  2 local workers (target < 30 min on 2 cores), and the same subset of cases on 1 and
  on 2 workers, local processes and a local Dask cluster (target >= 1.8x).
The machine may be shared: the load average is reported; CPU time is the fairer cost.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

import yaml
from run_all import physical_results

from cobra_drake.config import load_scenario
from cobra_drake.run.runner import Run
from cobra_drake.studies import sweeps
from cobra_drake.studies.terrain_study import aggregate, case_table, run_terrain_case, study_cases

REPO_ROOT = Path(__file__).resolve().parents[1]
QUIET = [
    "output.recording=false",
    "output.figures=false",
    "observer.enabled=false",
    "output.log_period=0.01",
]
VARIANTS = {
    "smooth": ("crater_slope", ["environment.terrain.rocks.density=0"]),
    "rocks_500": ("crater_slope", []),
    "rocks_and_cracks": ("rocky_hill", []),
}


def _time_run(scenario: str, overrides: list[str], duration: float) -> dict:
    config = load_scenario(
        REPO_ROOT / "scenarios" / f"{scenario}.yaml", [f"duration={duration}", *QUIET, *overrides]
    )
    start = time.perf_counter()
    run = Run(config, record=False)
    build = time.perf_counter() - start
    cpu = time.process_time()
    run.advance(config.duration)
    cpu = time.process_time() - cpu
    result = run.collect()
    return {
        "build_s": build,
        "wall_s": run.wall_time,
        "cpu_s": cpu,
        "error": result.error or "",
        "distance_m": result.summary["downhill_distance"],
        "rocks": result.summary.get("terrain_rocks", 0),
        "rock_contact_s": result.summary.get("terrain_rock_contact_time", 0.0),
    }


def cost(duration: float, repeats: int) -> dict:
    samples = {name: [] for name in VARIANTS}
    for _ in range(repeats):  # interleaved: a change in the machine's load hits all
        for name, (scenario, overrides) in VARIANTS.items():
            samples[name].append(_time_run(scenario, overrides, duration))
    out = {}
    for name, runs in samples.items():
        out[name] = {
            key: statistics.median(r[key] for r in runs)
            for key in ("build_s", "wall_s", "cpu_s", "distance_m", "rock_contact_s")
        }
        out[name]["rocks"] = runs[0]["rocks"]
        out[name]["error"] = "; ".join(r["error"] for r in runs if r["error"])
    for name in ("rocks_500", "rocks_and_cracks"):
        out[f"{name}_over_smooth_wall"] = out[name]["wall_s"] / out["smooth"]["wall_s"]
        out[f"{name}_over_smooth_cpu"] = out[name]["cpu_s"] / out["smooth"]["cpu_s"]
    out["simulated_s"] = duration
    out["repeats"] = repeats
    out["target_ratio"] = 2.0
    return out


def _study(
    grid: dict,
    seeds: int,
    duration: float,
    workers: int,
    limit: int | None = None,
    scheduler=None,
):
    base = yaml.safe_load((REPO_ROOT / "scenarios" / "crater_slope.yaml").read_text())
    overrides = [f"duration={duration}", *QUIET]
    cases = study_cases(base, grid, seeds, overrides)[:limit]
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        records = sweeps.run_sweep(
            cases,
            Path(tmp) / "results.jsonl",
            scheduler=scheduler,
            workers=workers,
            fn=run_terrain_case,
        )
        wall = time.perf_counter() - start
    failed = [r.get("error") for r in records if r["status"] != "ok"]
    table = case_table(records)
    return cases, records, table, wall, failed


def _dask_study(grid, seeds, duration, workers, subset) -> tuple[float, list, list]:
    """Wall time of `subset` cases on a local Dask cluster of `workers` single-threaded
    worker processes (started before the clock starts)."""
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        client.wait_for_workers(workers)
        _, records, _, wall, failed = _study(
            grid, seeds, duration, workers, limit=subset, scheduler=client
        )
    return wall, failed, records


def study(quick: bool) -> dict:
    if quick:
        grid, seeds, duration, subset = {"slope": [16], "gravity": ["moon"]}, 2, 0.3, 2
    else:
        grid = {"slope": [4, 8, 16, 24, 30], "gravity": ["earth", "moon"]}
        seeds, duration, subset = 20, 10.0, 8
    cases, records, table, wall, failed = _study(grid, seeds, duration, workers=2)
    summary = aggregate(table, list(grid))
    scaling = {}
    reruns = []
    for workers in (1, 2):
        _, again, _, w, f = _study(grid, seeds, duration, workers, limit=subset)
        scaling[f"workers_{workers}_wall_s"] = w
        failed += f
        reruns.append(again)
    for workers in (1, 2):  # the same cases on a Dask cluster of `workers` processes
        w, f, again = _dask_study(grid, seeds, duration, workers, subset)
        scaling[f"dask_workers_{workers}_wall_s"] = w
        failed += f
        reruns.append(again)
    # Invariant (quick and full): a seeded terrain and a discrete plant repeat a case
    # exactly, however many workers or whichever runner ran it.
    first = {r["id"]: physical_results(r.get("result", {})) for r in records}
    for again in reruns:
        for r in again:
            assert physical_results(r.get("result", {})) == first[r["id"]], r["id"]
    return {
        "cases": len(cases),
        "simulated_s_per_case": duration,
        "wall_s": wall,
        "wall_min": wall / 60,
        "mean_case_wall_s": statistics.mean(r["wall_time"] for r in records),
        "target_min": 30.0,
        "error": "; ".join(str(e) for e in failed),
        "per_grid_point": [
            {
                "slope": float(row["slope"]),
                "gravity": str(row["gravity"]),
                "ran": int(row["ran"]),
                "topple_fraction": float(row["topple_fraction"]),
                "topple_fraction_low": float(row["topple_fraction_low"]),
                "topple_fraction_high": float(row["topple_fraction_high"]),
                "distance_median_m": float(row["distance_median"]),
            }
            for _, row in summary.iterrows()
        ],
        "scaling_cases": subset,
        **scaling,
        "speedup_2_over_1": scaling["workers_1_wall_s"] / scaling["workers_2_wall_s"],
        "dask_speedup_2_over_1": scaling["dask_workers_1_wall_s"]
        / scaling["dask_workers_2_wall_s"],
        "target_speedup": 1.8,
    }


def run(quick: bool = False) -> dict:
    results = {
        "cost": cost(duration=0.3 if quick else 10.0, repeats=1 if quick else 3),
        "study": study(quick),
    }
    results["settings"] = {
        "scenarios": "crater_slope (Moon, 30 deg, 500 rocks, standing start), rocky_hill",
        "contact": "point, SAP 1 ms, no observers, log every 10 ms",
        "cores": os.cpu_count(),
        "load_average_1min_at_end": os.getloadavg()[0] if hasattr(os, "getloadavg") else -1.0,
    }
    return results
