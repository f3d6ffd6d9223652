"""Are the topple map's flips numerical noise? (docs/performance.md, "Threshold
search"): the 12-case map searched by the default bisection with the kick started 1 ns
early (`topple.kick_time=0.999999999`: every force of the pulse changes by about 1e-8
of its peak, the step grid and the latch do not), against the thresholds of
results/topple_speed.json (the same bisection, unperturbed).

    python benchmarks/topple_perturbed.py [OUT.json]   (default results/topple_perturbed.json)
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from topple_as_on_main import timed_case  # noqa: E402

from cobra_drake.config import read_tree  # noqa: E402
from cobra_drake.studies import sweeps  # noqa: E402

GRID = {"spin": [0.0, 2.0, 4.0, 6.0, 8.0, 10.0], "duration": [0.05, 0.2]}
SHIFT = ["topple.kick_time=0.999999999"]


def run() -> dict:
    base = read_tree(HERE.parent / "scenarios" / "topple_paper.yaml")
    cases = sweeps.make_cases(base, GRID, "topple", SHIFT)
    with tempfile.TemporaryDirectory() as tmp:
        records = sweeps.run_sweep(cases, Path(tmp) / "results.jsonl", workers=2, fn=timed_case)
    reference = json.loads((HERE / "results" / "topple_speed.json").read_text())
    rows = []
    for record, ref in zip(records, reference["results"]["map"]["cases"]):
        result = record.get("result") or {}
        probes = [[round(p["magnitude"], 4), p["toppled"]] for p in result["costs"]["probes"]]
        rows.append(
            {
                "params": record["params"],
                "threshold_unperturbed_N": ref["threshold_now_N"],
                "threshold_perturbed_N": result.get("threshold_force"),
                "same_probe_outcomes": probes == ref["probes_now"],
            }
        )
    # The perturbation does reach the simulation: one probe each way, the largest tilt.
    from cobra_drake.studies.topple import KickProbe, load_topple

    scenario = HERE.parent / "scenarios" / "topple_paper.yaml"
    tilts = {}
    for name, extra in (("unperturbed", []), ("perturbed", SHIFT)):
        config, topple = load_topple(scenario, ["initial.spin_rate=4.0"] + extra)
        tilts[name] = KickProbe(config, topple).probe(150.0).max_tilt_deg
    return {
        "overrides": SHIFT,
        "probe_4rad_s_50ms_150N_max_tilt_deg": tilts,
        "reference": f"results/topple_speed.json of {reference['date']}",
        "all_thresholds_identical": all(
            r["threshold_perturbed_N"] == r["threshold_unperturbed_N"] for r in rows
        ),
        "all_probe_outcomes_identical": all(r["same_probe_outcomes"] for r in rows),
        "cases": rows,
    }


if __name__ == "__main__":
    from run_all import timed_record

    out = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "results" / "topple_perturbed.json"
    record = timed_record("topple_perturbed", run, script="benchmarks/topple_perturbed.py")
    out.write_text(json.dumps(record, indent=2) + "\n")
    results = record["results"]
    print(json.dumps(results["all_thresholds_identical"]), results["all_probe_outcomes_identical"])
