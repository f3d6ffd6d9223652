"""Runs every benchmark (benchmarks/bench_*.py), writes benchmarks/results/<name>.json
and a readable benchmarks/results/README.md.

Each bench_<name>.py module has `run(quick: bool = False) -> dict`: a flat or nested
dict of measured numbers with their settings. `quick=True` is a tiny run the test suite
uses so the code cannot rot; it asserts no times.

    python benchmarks/run_all.py [NAME ...] [--quick]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
sys.path.insert(0, str(HERE))  # shared benchmark modules (convergence.py, mujoco_peer.py)


def machine() -> dict:
    import numpy
    import pydrake

    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "drake": getattr(pydrake, "__version__", "1.58.0"),
        "numpy": numpy.__version__,
        "platform": platform.platform(),
    }


def discover() -> dict[str, Path]:
    return {p.stem.removeprefix("bench_"): p for p in sorted(HERE.glob("bench_*.py"))}


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    # Registered, so that a bench's own functions can be sent to its spawned workers.
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def physical_results(result: dict) -> dict:
    """A case's numeric results without its timings: what must not depend on the
    workers or the runner that ran it (booleans count as numbers)."""
    return {
        k: v
        for k, v in result.items()
        if isinstance(v, (int, float)) and not any(t in k for t in ("wall", "cpu", "realtime"))
    }


def timed_record(name: str, compute, quick: bool = False, **extra) -> dict:
    """The record of a results file: `compute()`'s results with the machine, the date,
    the elapsed time and the load average (1, 5, 15 min) before and after it (the
    machine is shared); `extra` fields go before the results. With COBRA_BENCH_RESUME=1
    the record says it resumed: its elapsed time is then only that of the cases run."""
    start, before = time.perf_counter(), os.getloadavg()
    results = compute()
    return {
        "benchmark": name,
        "quick": quick,
        "machine": machine(),
        "resumed": os.environ.get("COBRA_BENCH_RESUME") == "1",
        **extra,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "elapsed_s": time.perf_counter() - start,
        "load_average": {"before": list(before), "after": list(os.getloadavg())},
        "results": results,
    }


def run(names: list[str] | None = None, quick: bool = False, write: bool = True) -> dict:
    found = discover()
    names = names or list(found)
    unknown = [n for n in names if n not in found]
    if unknown:
        raise SystemExit(f"unknown benchmark(s): {', '.join(unknown)} (have: {', '.join(found)})")
    results = {}
    for name in names:
        print(f"[bench] {name} ...", flush=True)
        data = timed_record(name, lambda n=name: load(found[n]).run(quick=quick), quick)
        results[name] = data
        print(f"[bench] {name} done in {data['elapsed_s']:.0f} s", flush=True)
        if write:
            RESULTS.mkdir(exist_ok=True)
            (RESULTS / f"{name}.json").write_text(json.dumps(data, indent=2, default=float) + "\n")
    if write:
        write_readme()
    return results


def _rows(prefix, value):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _rows(f"{prefix}.{k}" if prefix else k, v)
    elif isinstance(value, list) and value and isinstance(value[0], dict):
        for i, v in enumerate(value):
            yield from _rows(f"{prefix}[{i}]", v)
    else:
        yield prefix, value


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def write_readme() -> Path:
    """The results table, from every results/*.json."""
    lines = [
        "# Benchmark results",
        "",
        "Written by `make bench` (`python benchmarks/run_all.py`); medians over "
        "repeated runs where a benchmark repeats. Re-run to reproduce.",
        "",
    ]
    for path in sorted(RESULTS.glob("*.json")):
        data = json.loads(path.read_text())
        m = data["machine"]
        lines += [
            f"## {data['benchmark']}",
            "",
            f"{data['date']}; {m['cpu']}, {m['cores']} cores; Python {m['python']}, "
            f"drake {m['drake']}{'; QUICK settings' if data['quick'] else ''}; "
            f"took {data['elapsed_s']:.1f} s"
            + (" (resumed: the cases run then)" if data.get("resumed") else "")
            + (
                "; load average {:.2f} before, {:.2f} after".format(
                    data["load_average"]["before"][0], data["load_average"]["after"][0]
                )
                if "load_average" in data
                else "; load average not recorded"
            ),
            "",
            "| quantity | value |",
            "|---|---|",
        ]
        lines += [f"| {k} | {_fmt(v)} |" for k, v in _rows("", data["results"])]
        lines.append("")
    out = RESULTS / "README.md"
    out.write_text("\n".join(lines))
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    # quick settings only check that the code runs: they never replace measured results
    run(args.names, quick=args.quick, write=not args.quick)
    sys.exit(0)
