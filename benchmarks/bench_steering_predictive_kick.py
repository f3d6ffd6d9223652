"""The kick threshold with the predictive bend on, beside the passive one (issue 14's
target: at least 3x; docs/steering-predictive.md, "The kick").

The topple study's question (scenarios/topple_paper.yaml: 10 deg, point contact, SAP
1 ms; a 50 ms half-sine sideways kick at the top module after 1 s; toppled = the loop
plane 60 deg from upright within 1.5 s of the kick), from the upright hexagon at
3.2 rad/s, as bench_steering.py asks it of the curvature law. Controlled: the predictive
bend of scenarios/balance_predictive.yaml (lateral shift, |bend| <= 60 deg, 13 held
bends over 1.2 s every 0.15 s; IMU on L01, 0.5 deg, 0.02 rad/s, 200 Hz, seed 1; 12-bit
encoders). Every probe of the threshold search starts from the same pre-kick state (a
cloned Context: the planner's decisions repeat), so the controlled threshold is exact
for that run up to the kick. About 50 s of CPU per simulated second with the bend on,
unpruned (the results'), about 30 pruned (measured on the heading step): a controlled
threshold (1 s of run-up, about 12 probes of 1.5 s) is 10-15 min of CPU. Then the same
with two-segment candidates (TWO_SEGMENT: each held bend also switching after 0.3 s
to 0 or +-half the bend limit; about 2.3x the CPU).

Quick mode: the kick at 0.2 s, a 0.2 s horizon, rel_tol 0.5, the planner with 3
candidates over 0.3 s; it asserts that both searches bracket a threshold and that the
planner decided during the controlled probes, also with two segments (switching at
0.15 s).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from cobra_drake.studies.topple import KickProbe, find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO = REPO_ROOT / "scenarios" / "topple_paper.yaml"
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


def planner_decides(overrides: list[str]) -> int:
    """How many decisions the predictive bend made in one probe from the kick (quick)."""
    config, topple = load_topple(SCENARIO, overrides)
    runner = KickProbe(config, topple)
    planner = runner.station.addon("predictive").planner
    before = planner.decisions
    runner.probe(topple.initial_force)
    return planner.decisions - before


def run(quick: bool = False) -> dict:
    extra = QUICK if quick else []
    out = {
        "settings": {
            "scenario": "scenarios/topple_paper.yaml",
            "overrides": START + extra,
            "controlled_overrides": PREDICTIVE,
        },
        "passive": threshold(START + extra),
        "predictive": threshold(START + PREDICTIVE + extra),
    }
    if not quick:
        out["settings"]["two_segment_overrides"] = TWO_SEGMENT
        out["predictive_two_segment"] = threshold(START + PREDICTIVE + TWO_SEGMENT)
    p = out["passive"]["threshold_N"]
    for key, name in (("predictive", "ratio"), ("predictive_two_segment", "ratio_two_segment")):
        if key in out:
            c = out[key]["threshold_N"]
            ok = p > 0 and math.isfinite(p) and math.isfinite(c)
            out[name] = c / p if ok else math.nan
    out["target_met"] = bool(max(out["ratio"], out.get("ratio_two_segment", 0.0)) >= 3.0)
    if quick:
        for key in ("passive", "predictive"):
            assert out[key]["status"] == "ok", out[key]
        out["decisions_in_a_probe"] = planner_decides(START + PREDICTIVE + extra)
        assert out["decisions_in_a_probe"] >= 1, out
        # the two-segment plans, switching inside quick mode's 0.3 s horizon
        two = [TWO_SEGMENT[0], "steering.predictive.switch_after=0.15"]
        out["decisions_in_a_probe_two_segment"] = planner_decides(START + PREDICTIVE + extra + two)
        assert out["decisions_in_a_probe_two_segment"] >= 1, out
    return out
