"""Each benchmark runs on tiny settings so it cannot rot. Times are not asserted."""

import importlib.util
import json
import math
from pathlib import Path

import pytest

from cobra_drake.studies import sweeps

REPO_ROOT = Path(__file__).resolve().parents[1]


BENCH = REPO_ROOT / "benchmarks"
spec = importlib.util.spec_from_file_location("run_all", BENCH / "run_all.py")
run_all = importlib.util.module_from_spec(spec)
spec.loader.exec_module(run_all)


def _leaves(value, path=""):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, f"{path}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, value


@pytest.mark.parametrize("name", list(run_all.discover()))
def test_benchmark_runs_quick(name):
    """Every benchmark runs on tiny settings; nothing in its results was skipped, no case
    raised, every number is finite (times are not asserted: they are the benchmark's)."""
    results = run_all.run([name], quick=True, write=False)[name]["results"]
    assert results, f"benchmark {name} returned nothing"
    leaves = list(_leaves(results))
    assert not [p for p, _ in leaves if p.endswith(".skipped")], leaves
    assert not [(p, v) for p, v in leaves if p.endswith(".error") and v], leaves
    bad = [
        (p, v)
        for p, v in leaves
        if isinstance(v, float) and not math.isfinite(v) and "threshold" not in p
    ]  # a threshold search may find none (NaN)
    assert not bad, bad


def _half(case):
    if case["params"]["x"] < 0:
        raise ValueError("a negative x")
    return {"half": case["params"]["x"] / 2}


def run_half(case):  # a sweep's case function (importable by the spawned worker)
    return sweeps.run_case(case, fn=_half)


def test_case_results_resumes_only_when_asked(tmp_path, monkeypatch):
    """steering_bench.case_results: with COBRA_BENCH_RESUME=1 a case already in the file
    keeps its record (a planted 99, not x / 2), without it the file is emptied and the case
    rerun; a failed case and one never run read as errors, not as results."""
    import steering_bench  # benchmarks/ is on sys.path since run_all

    cases = [{"id": f"c{x}", "kind": "half", "params": {"x": x}} for x in (2, -1)]
    path = tmp_path / "cases.jsonl"
    kept = {**cases[0], "status": "ok", "result": {"half": 99}}
    path.write_text(json.dumps(kept) + "\n")
    monkeypatch.setenv("COBRA_BENCH_RESUME", "1")
    result = steering_bench.case_results(cases, path, 1, run_half)
    assert result(cases[0]) == {"half": 99}
    assert result(cases[1])["error"] == "ValueError: a negative x"
    assert result({"id": "never"}) == {"error": "not run"}
    monkeypatch.delenv("COBRA_BENCH_RESUME")
    result = steering_bench.case_results(cases, path, 1, run_half)
    assert result(cases[0]) == {"half": 1.0}


def test_scan_up_stops_at_the_first_toppling_magnitude():
    """steering_bench.scan_up on a hand-built outcome that is not monotone (upright below
    12 N and at 16 N, toppled at 12, 14 and from 18 N): the scan probes 10, 12 N only and
    reports 12 N; one starting at 13 N reports 14 N; with none toppling up to the cap,
    NaN and every grid point probed, the cap included."""
    import steering_bench

    def probe(m):
        return {"magnitude_N": m, "toppled": m in (12.0, 14.0) or m >= 18.0}

    scanned = steering_bench.scan_up(probe, 10.0, 2.0, 40.0)
    assert [p["magnitude_N"] for p in scanned["probes"]] == [10.0, 12.0]
    assert (scanned["smallest_toppling_N"], scanned["largest_upright_below_N"]) == (12.0, 10.0)
    assert steering_bench.scan_up(probe, 13.0, 1.0, 40.0)["smallest_toppling_N"] == 14.0
    first = steering_bench.scan_up(probe, 12.0, 2.0, 40.0)
    assert first["smallest_toppling_N"] == 12.0 and math.isnan(first["largest_upright_below_N"])
    none = steering_bench.scan_up(lambda m: {"magnitude_N": m, "toppled": False}, 1.0, 0.5, 3.0)
    assert math.isnan(none["smallest_toppling_N"]) and none["largest_upright_below_N"] == 3.0
    assert len(none["probes"]) == 5
