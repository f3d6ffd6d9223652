"""Each benchmark runs on tiny settings so it cannot rot. Times are not asserted."""

import importlib.util
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


BENCH = REPO_ROOT / "benchmarks"
spec = importlib.util.spec_from_file_location("run_all", BENCH / "run_all.py")
run_all = importlib.util.module_from_spec(spec)
spec.loader.exec_module(run_all)


@pytest.mark.parametrize("name", list(run_all.discover()))
def test_benchmark_runs_quick(name):
    results = run_all.run([name], quick=True, write=False)
    assert results[name]["results"], f"benchmark {name} returned nothing"
