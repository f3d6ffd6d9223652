"""Each benchmark runs on tiny settings so it cannot rot. Times are not asserted."""

import importlib.util
import math
from pathlib import Path

import pytest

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
