"""The kick threshold with the predictive bend on, beside the passive one, on IMU seeds
SEEDS (issue 14's target: at least 3x; docs/steering-predictive.md, "The kick").

The topple study's question (scenarios/topple_paper.yaml: 10 deg, point contact, SAP
1 ms; a 50 ms half-sine sideways kick at the top module after 1 s; toppled = the loop
plane 60 deg from upright within 1.5 s of the kick), from the upright hexagon at
3.2 rad/s, as bench_steering.py asks it of the curvature law. Controlled: the predictive
bend of scenarios/balance_predictive.yaml (lateral shift, |bend| <= 60 deg, 13 held
bends over 1.2 s every 0.15 s; IMU on L01, 0.5 deg, 0.02 rad/s, 200 Hz; 12-bit
encoders), in the VARIANTS: held bends, two-segment candidates (TWO_SEGMENT: each held
bend also switching after 0.3 s to 0 or +-half the bend limit), and the same switches
only while the lean is large (SCHEDULED). The passive threshold has no IMU, so it is
searched once. Every probe of a search starts from the same pre-kick state (a cloned
Context: the planner's decisions repeat), so a controlled threshold is exact for that
run up to the kick; the IMU's noise makes that state, so each seed is its own question.
About 10 min of CPU for a held search, 25 with two segments. On the sweep runner
(WORKERS processes) into out/bench_steering_predictive_kick/cases.jsonl, which a full
run empties first unless COBRA_BENCH_RESUME=1 (then only the cases not in it run).

Quick mode: the kick at 0.2 s, a 0.2 s horizon, rel_tol 0.5, the planner with 3
candidates over 0.3 s; it asserts that both searches bracket a threshold and that the
planner decided during the controlled probes, also with two segments (switching at
0.15 s).
"""

from __future__ import annotations

import math
import os
import statistics
import time
from pathlib import Path

from cobra_drake.studies import sweeps
from cobra_drake.studies.topple import KickProbe, find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO = REPO_ROOT / "scenarios" / "topple_paper.yaml"
CASES = REPO_ROOT / "out" / "bench_steering_predictive_kick" / "cases.jsonl"
SEEDS = (1, 2, 3)
WORKERS = 2
START = ["initial.spin_rate=3.2"]
# scenarios/balance_predictive.yaml's controller, for a scenario with no steering: group
PREDICTIVE = [
    "steering.enabled=true",
    "steering.mode=predictive",
    "steering.family=lateral_shift",
    "steering.u_max_deg=60",
    "steering.imu.module=L01",
    "steering.imu.orientation_noise_deg=0.5",
    "steering.imu.rate_noise=0.02",
    "steering.imu.seed=1",
    "steering.predictive.horizon=1.2",
    "steering.predictive.decision_period=0.15",
    "observer.enabled=false",
]
# Two-segment candidates (docs/steering-predictive.md, "Two-segment candidates")
TWO_SEGMENT = [
    "steering.predictive.switch_fractions=[0, 0.5, -0.5]",
    "steering.predictive.switch_after=0.3",
]
# The same switches only at decisions where the lean is 5 deg or more: before the kick
# (upright, noise about 0.5 deg) the plans are held bends, after it they may switch.
SCHEDULED = [*TWO_SEGMENT, "steering.predictive.switch_above_deg=5"]
# The controlled searches: the overrides after START + PREDICTIVE
VARIANTS = {
    "predictive": [],
    "predictive_two_segment": TWO_SEGMENT,
    "predictive_scheduled": SCHEDULED,
}
QUICK = [
    "topple.kick_time=0.2",
    "topple.horizon=0.2",
    "topple.rel_tol=0.5",
    "steering.predictive.horizon=0.3",
    "steering.predictive.bend_fractions=[0, 1, -1]",
]


def threshold(overrides: list[str]) -> dict:
    """The kick threshold of topple_paper.yaml with `overrides`, with its probes."""
    config, topple = load_topple(SCENARIO, overrides)
    probes = []
    cpu = time.process_time()
    r = find_threshold(config, topple, progress=probes.append)
    return {
        "threshold_N": r.threshold,
        "below_N": r.below,
        "status": r.status,
        "spin_at_kick_rad_s": r.spin_at_kick,
        "tilt_at_kick_deg": r.tilt_at_kick_deg,
        "n_simulations": r.n_simulations,
        "probes": [
            {"magnitude_N": p.magnitude, "toppled": p.toppled, "max_tilt_deg": p.max_tilt_deg}
            for p in probes
        ],
        "cpu_s": time.process_time() - cpu,
    }


def _case_threshold(case: dict) -> dict:
    return threshold(case["overrides"])


def run_kick_case(case: dict) -> dict:
    """One case's record (sweeps.run_case) with `threshold` of its overrides as the result."""
    return sweeps.run_case(case, fn=_case_threshold)


def kick_case(variant: str, seed: int | None) -> dict:
    """The case of one threshold search: passive (`seed` None) or a VARIANTS entry at
    IMU seed `seed`; its id hashes its overrides, so a resumed run finds it."""
    if seed is None:
        overrides = list(START)
    else:
        overrides = START + PREDICTIVE + VARIANTS[variant] + [f"steering.imu.seed={seed}"]
    params = {"variant": variant, "seed": seed}
    cid = sweeps.case_id("kick", {"overrides": overrides}, params)
    return {"id": cid, "kind": "kick", "params": params, "overrides": overrides}


def ratios(passive: float, records: list[dict]) -> dict:
    """Each seed's controlled threshold over the passive one, and their spread."""
    per_seed = {}
    for r in records:
        c = (r.get("result") or {}).get("threshold_N", math.nan)
        ok = passive > 0 and math.isfinite(passive) and math.isfinite(c)
        per_seed[f"seed_{r['params']['seed']}"] = c / passive if ok else math.nan
    values = [v for v in per_seed.values() if math.isfinite(v)]
    spread = (
        {"min": min(values), "median": statistics.median(values), "max": max(values)}
        if values
        else {}
    )
    return {"per_seed": per_seed, **spread, "n": len(values), "of": len(per_seed)}


def planner_decides(overrides: list[str]) -> int:
    """How many decisions the predictive bend made in one probe from the kick (quick)."""
    config, topple = load_topple(SCENARIO, overrides)
    runner = KickProbe(config, topple)
    planner = runner.station.addon("predictive").planner
    before = planner.decisions
    runner.probe(topple.initial_force)
    return planner.decisions - before


def run_quick() -> dict:
    out = {
        "passive": threshold(START + QUICK),
        "predictive": threshold(START + PREDICTIVE + QUICK),
    }
    for key in ("passive", "predictive"):
        assert out[key]["status"] == "ok", out[key]
    out["decisions_in_a_probe"] = planner_decides(START + PREDICTIVE + QUICK)
    assert out["decisions_in_a_probe"] >= 1, out
    # the two-segment plans, switching inside quick mode's 0.3 s horizon
    two = [TWO_SEGMENT[0], "steering.predictive.switch_after=0.15"]
    out["decisions_in_a_probe_two_segment"] = planner_decides(START + PREDICTIVE + QUICK + two)
    assert out["decisions_in_a_probe_two_segment"] >= 1, out
    return out


def run(quick: bool = False) -> dict:
    if quick:
        return run_quick()
    if os.environ.get("COBRA_BENCH_RESUME") != "1":
        CASES.unlink(missing_ok=True)
    # The two-segment searches first: the longest.
    order = ["predictive_two_segment", "predictive_scheduled", "predictive"]
    controlled = [kick_case(v, s) for v in order for s in SEEDS]
    passive_case = kick_case("passive", None)
    records = sweeps.run_sweep(
        [*controlled, passive_case], CASES, workers=WORKERS, fn=run_kick_case
    )
    by_id = {r["id"]: r for r in records}
    for c in [*controlled, passive_case]:  # a case that never finished (its workers died)
        by_id.setdefault(c["id"], {"params": c["params"], "error": "not run"})
    passive = (by_id[passive_case["id"]].get("result") or {}).get("threshold_N", math.nan)
    out = {
        "settings": {
            "scenario": "scenarios/topple_paper.yaml",
            "overrides": START,
            "controlled_overrides": PREDICTIVE,
            "variants": VARIANTS,
            "imu_seeds": list(SEEDS),
            "workers": WORKERS,
        },
        "passive": by_id[passive_case["id"]].get("result")
        or {"error": by_id[passive_case["id"]].get("error")},
    }
    met = False
    for variant in VARIANTS:
        mine = [by_id[c["id"]] for c in controlled if c["params"]["variant"] == variant]
        out[variant] = {
            "per_seed": {
                f"seed_{r['params']['seed']}": r.get("result") or {"error": r.get("error")}
                for r in mine
            },
            "ratio": ratios(passive, mine),
        }
        met = met or out[variant]["ratio"].get("min", 0.0) >= 3.0
    out["target_met_on_every_seed"] = met
    return out
