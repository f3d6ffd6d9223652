"""Throughput of a sweep of plain simulations (cases per second) with 1 and with 2
local worker processes, and the ratio (target: at least 1.8x with 2 on a 2-core
machine). The wall time includes starting the spawned workers (each imports Drake) and
writing every result, as a user sees it. The machine may be shared: the ratio is the
measured one."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import yaml
from run_all import physical_results

from cobra_drake.studies import sweeps

REPO_ROOT = Path(__file__).resolve().parents[1]


def _cases(n: int, duration: float) -> list[dict]:
    base = yaml.safe_load((REPO_ROOT / "scenarios" / "paper_tumble.yaml").read_text())
    slopes = [round(4.0 + 8.0 * i / max(n - 1, 1), 3) for i in range(n)]
    overrides = [
        f"duration={duration}",
        "output.log_period=0.01",
        "output.recording=false",
        "output.figures=false",
        "observer.enabled=false",
    ]
    return sweeps.make_cases(base, {"slope": slopes}, "simulate", overrides)


def _throughput(cases, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        records = sweeps.run_sweep(cases, Path(tmp) / "results.jsonl", workers=workers)
        wall = time.perf_counter() - start
    assert all(r["status"] == "ok" for r in records), [r.get("error") for r in records]
    physics = {r["id"]: physical_results(r["result"]) for r in records}
    per_case = [r["wall_time"] for r in records]
    cpu = [r["cpu_time"] for r in records]
    # The runner's own cost: wall time beyond the cases' own, spread over the workers
    # (spawning, importing Drake, writing results).
    return {
        "workers": workers,
        "cases": len(cases),
        "wall_s": wall,
        "cases_per_s": len(cases) / wall,
        "mean_case_wall_s": sum(per_case) / len(per_case),
        "mean_case_cpu_s": sum(cpu) / len(cpu),
        "runner_overhead_s": wall - sum(per_case) / workers,
        "physics": physics,
    }


def _compare(n: int, duration: float) -> dict:
    cases = _cases(n, duration)
    one = _throughput(cases, 1)
    two = _throughput(cases, 2)
    # Invariant (quick and full): a discrete plant is deterministic, so the workers
    # change only the time, never a result.
    assert one.pop("physics") == two.pop("physics"), "1 and 2 workers gave different results"
    return {
        "cases": n,
        "simulated_s_per_case": duration,
        "one_worker": one,
        "two_workers": two,
        "speedup_2_over_1": two["cases_per_s"] / one["cases_per_s"],
        # > 1 when the two workers slow each other (or others share the cores).
        "case_slowdown_with_2": two["mean_case_wall_s"] / one["mean_case_wall_s"],
    }


def run(quick: bool = False) -> dict:
    # Two sizes: a small sweep, where the pool's start and each case's diagram build
    # weigh most, and one the size of a small study (the target's).
    sizes = {"small": (2, 0.1)} if quick else {"small": (8, 2.0), "study": (16, 3.0)}
    results = {name: _compare(n, duration) for name, (n, duration) in sizes.items()}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    results["settings"] = {
        "scenario": "paper_tumble, point contact, SAP 1 ms, no observers",
        "cores": os.cpu_count(),
        "load_average_1min_at_end": load,
    }
    results["target_speedup"] = 1.8
    results["target_checked_on"] = "study" if "study" in results else "small"
    return results
