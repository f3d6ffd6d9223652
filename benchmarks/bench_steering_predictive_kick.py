"""The kick threshold with the predictive bend on, beside the passive one, on each
variant's IMU SEEDS (issue 14's target: at least 3x; docs/steering-predictive.md, "The
kick").

The topple study's question (scenarios/topple_paper.yaml: 10 deg, point contact, SAP
1 ms; a 50 ms half-sine sideways kick at the top module after 1 s; toppled = the loop
plane 60 deg from upright within 1.5 s of the kick), from the upright hexagon at
3.2 rad/s, as bench_steering.py asks it of the curvature law. Controlled: the predictive
bend of scenarios/balance_predictive.yaml (lateral shift, |bend| <= 60 deg, 13 held
bends over 1.2 s every 0.15 s; IMU on L01, 0.5 deg, 0.02 rad/s, 200 Hz; 12-bit
encoders), in the VARIANTS: held bends, and two-segment candidates (TWO_SEGMENT: each
held bend also switching after 0.3 s to 0 or +-half the bend limit) tried only while
the lean is 5 deg or more (SCHEDULED), so that the state at the kick is the held
bends'. (The unscheduled two-segment variant, whose switches before the kick change
that state, was measured from side +1 only, in the record of commit 1614978.) Every
search is run from both SIDES (topple.side: along the loop normal at the kick and
against it), the passive one too: a loop leaning at the kick has less room on one side,
so a threshold of one side measures the lean the IMU's noise drew as much as the
controller. A seed's threshold is its weaker side's; the ratio is that over the
passive loop's weaker side's (and each side's over the passive same side's, beside).
Each seed's state at the kick (the tilt there and its rate over the 0.1 s before: which
way the loop is going) is recorded from its own run up to the kick (`state_at_kick`).
A DIAGNOSTICS variant (held bends with exact attitude and gyro) is recorded beside,
not counted for the target: what the weave the IMU's noise leaves before the kick costs.
The held bends with the lateral shift up to 85 deg (`predictive_u85`, IMU seeds 1-3,
its own state at the kick) ask whether more bend buys the threshold the oracle found
with it (bench_steering_bound_kick.py); the same with exact attitude and gyro (a second
diagnostic) splits the noise's share of the gap, and fed the plant's true state
(`state_source: plant`; with the controller every 1 ms too) the rebuilt state's and the
10 ms to the command's (two more).
Every probe of a search starts from the same pre-kick state (a cloned Context: the
planner's decisions repeat), so a controlled threshold is exact for that run up to the
kick; the IMU's noise makes that state, so each seed is its own question. About 10 min
of CPU for a held search, 25-30 with the switches. On the sweep runner (WORKERS
processes) into out/bench_steering_predictive_kick/cases.jsonl, which a full run
empties first unless COBRA_BENCH_RESUME=1 (then only the cases not in it run; a side +1
case of the one-sided bench keeps its id).

Quick mode: the kick at 0.2 s, a 0.2 s horizon, rel_tol 0.5, the planner with 3
candidates over 0.3 s; it asserts that both searches bracket a threshold and that the
planner decided during the controlled probes, also with two segments (switching at
0.15 s), that the passive search from side -1 brackets one too, and that the run up
to the kick on its own (`state_at_kick`: the tilt there and its rate before, for
the record) reaches the search's state.
"""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import numpy as np
import steering_bench

from cobra_drake.studies import steering_runs as SR
from cobra_drake.studies import sweeps
from cobra_drake.studies.topple import KickProbe, find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO = REPO_ROOT / "scenarios" / "topple_paper.yaml"
CASES = REPO_ROOT / "out" / "bench_steering_predictive_kick" / "cases.jsonl"
# IMU seeds by variant: the held bends' searches cost a third of the switches'.
SEEDS = {
    "predictive": (1, 2, 3, 4, 5),
    "predictive_scheduled": (1, 2, 3),
    "predictive_exact_sensors": (1,),
    "predictive_u85": (1, 2, 3),
    "predictive_u85_exact_sensors": (1,),
    "predictive_u85_plant_state": (1,),
    "predictive_u85_plant_state_1ms": (1,),
}
SIDES = (1, -1)  # topple.side: the kick along the loop normal, and against it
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
# The 85 deg bend with exact attitude and gyro, and the planner fed the true state
U85_EXACT = [
    "steering.u_max_deg=85",
    "steering.imu.orientation_noise_deg=0",
    "steering.imu.rate_noise=0",
]
# The controlled searches: the overrides after START + PREDICTIVE
VARIANTS = {
    "predictive": [],
    "predictive_scheduled": SCHEDULED,
    # A diagnostic, not the target's settings: the held bends with exact attitude and
    # gyro (no IMU noise, the seed then draws nothing; 12-bit encoders still), to see
    # what the weave the noise leaves before the kick costs.
    "predictive_exact_sensors": [
        "steering.imu.orientation_noise_deg=0",
        "steering.imu.rate_noise=0",
    ],
    # More authority: the lateral shift up to 85 deg (the joints' limit is 90), the same
    # fractions of it; the oracle (bench_steering_bound_kick.py) held 2.56x with it,
    # 2.28x at 60 deg.
    "predictive_u85": ["steering.u_max_deg=85"],
    # A diagnostic: the 85 deg bend with exact attitude and gyro, to split the IMU
    # noise's share of its gap to the oracle's 85 deg threshold from that of its model
    # rebuilt from the sensors and its 10 ms to the command.
    "predictive_u85_exact_sensors": U85_EXACT,
    # Diagnostics: the same with the planner fed the plant's TRUE state
    # (steering.predictive.state_source: plant), and so with the controller every 1 ms
    # (1 ms from the state to the command, as the oracle's bend takes effect at once):
    # what the rebuilt state and the 10 ms to the command cost against the oracle.
    "predictive_u85_plant_state": [*U85_EXACT, *SR.PLANT_STATE],
    "predictive_u85_plant_state_1ms": [*U85_EXACT, *SR.PLANT_STATE, *SR.COMMAND_1MS],
}
DIAGNOSTICS = (  # not the target
    "predictive_exact_sensors",
    "predictive_u85_exact_sensors",
    "predictive_u85_plant_state",
    "predictive_u85_plant_state_1ms",
)
# Variants whose state at the kick is their own (the others' is the held bends')
OWN_STATES = (*DIAGNOSTICS, "predictive_u85")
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
        "probes": [probe_record(p) for p in probes],
        "cpu_s": time.process_time() - cpu,
    }


def probe_record(p) -> dict:
    """A topple probe as the results record it: its magnitude (N), whether it toppled,
    its largest tilt (deg)."""
    return {"magnitude_N": p.magnitude, "toppled": p.toppled, "max_tilt_deg": p.max_tilt_deg}


def state_at_kick(overrides: list[str]) -> dict:
    """The loop's tilt at the kick (deg) and its rate (deg/s, a line fitted to the watch's
    samples over the 0.1 s before), and the tilt every 0.1 s up to it: the run up to the
    kick of the search with `overrides` (the same for both sides)."""
    config, topple = load_topple(SCENARIO, overrides)
    cpu = time.process_time()
    runner = KickProbe(config, topple)
    samples = np.array([(t, tilt) for t, tilt, _ in runner.watch.samples])
    last = samples[samples[:, 0] >= topple.kick_time - 0.1]
    return {
        "tilt_at_kick_deg": runner.tilt_at_kick,
        "tilt_rate_before_kick_deg_s": float(np.polyfit(last[:, 0], last[:, 1], 1)[0]),
        "tilt_every_0.1s_deg": [
            float(np.interp(t, samples[:, 0], samples[:, 1]))
            for t in np.arange(1, round(topple.kick_time / 0.1)) * 0.1
        ],
        "cpu_s": time.process_time() - cpu,
    }


def _case_result(case: dict) -> dict:
    fn = state_at_kick if case["kind"] == "state_at_kick" else threshold
    return fn(case["overrides"])


def run_kick_case(case: dict) -> dict:
    """One case's record (sweeps.run_case): `threshold` of its overrides as the result, or
    `state_at_kick` for a case of that kind."""
    return sweeps.run_case(case, fn=_case_result)


def controlled_overrides(variant: str, seed: int) -> list[str]:
    """The overrides of a VARIANTS entry at IMU seed `seed`."""
    return START + PREDICTIVE + VARIANTS[variant] + [f"steering.imu.seed={seed}"]


def kick_case(variant: str, seed: int | None, side: int = 1) -> dict:
    """The case of one threshold search: passive (`seed` None) or a VARIANTS entry at
    IMU seed `seed`, kicked from `side` (topple.side). Its id hashes its overrides (side
    -1 among them) and its variant and seed, so a resumed run finds it, also a case the
    one-sided bench ran."""
    overrides = list(START) if seed is None else controlled_overrides(variant, seed)
    if side != 1:
        overrides.append(f"topple.side={side}")
    named = {"variant": variant, "seed": seed}
    cid = sweeps.case_id("kick", {"overrides": overrides}, named)
    return {"id": cid, "kind": "kick", "params": {**named, "side": side}, "overrides": overrides}


def state_case(seed: int, variant: str = "predictive") -> dict:
    """The case of the run up to the kick of a VARIANTS entry at IMU seed `seed`
    (`state_at_kick`); its id hashes its overrides and seed."""
    overrides = controlled_overrides(variant, seed)
    named = {"seed": seed}
    cid = sweeps.case_id("state_at_kick", {"overrides": overrides}, named)
    return {
        "id": cid,
        "kind": "state_at_kick",
        "params": {**named, "variant": variant},
        "overrides": overrides,
    }


def side_key(side: int) -> str:
    return f"side_{side:+d}"


def both_sides(results: dict[int, dict], key: str = "threshold_N") -> dict:
    """The searches from each side (results by side) and the weaker side's `key` (N):
    the smaller (NaN if a side has none)."""
    values = {side: (r or {}).get(key, math.nan) for side, r in results.items()}
    weaker = min(values, key=lambda side: values[side])
    finite = all(math.isfinite(v) for v in values.values())
    return {
        **{side_key(side): r for side, r in results.items()},
        key: values[weaker] if finite else math.nan,
        "weaker_side": weaker if finite else None,
    }


def ratios(passive: float, thresholds: dict[str, float]) -> dict:
    """Each seed's controlled threshold (N, by "seed_N") over the passive one, and their
    spread."""
    per_seed = {
        key: c / passive
        if passive > 0 and math.isfinite(passive) and math.isfinite(c)
        else math.nan
        for key, c in thresholds.items()
    }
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
    out["passive_side_-1"] = threshold(START + QUICK + ["topple.side=-1"])
    for key in ("passive", "predictive", "passive_side_-1"):
        assert out[key]["status"] == "ok", out[key]
    # the run up to the kick again, on its own: the search's state, to the digit
    out["state_at_kick"] = state_at_kick(START + PREDICTIVE + QUICK)
    assert out["state_at_kick"]["tilt_at_kick_deg"] == out["predictive"]["tilt_at_kick_deg"]
    assert math.isfinite(out["state_at_kick"]["tilt_rate_before_kick_deg_s"]), out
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
    # The passive searches and the target's variant first (VARIANTS' order), the
    # scheduled ones (the longest) last: a run stopped partway keeps what the ratio
    # needs, and COBRA_BENCH_RESUME=1 finishes the rest.
    order = sorted(VARIANTS, key=lambda v: v == "predictive_scheduled")
    controlled = [kick_case(v, s, side) for v in order for s in SEEDS[v] for side in SIDES]
    passive_cases = [kick_case("passive", None, side) for side in SIDES]
    # the state at the kick, the held bends' also the scheduled ones' (no switches
    # below 5 deg); the diagnostic's own
    states = [state_case(s) for s in SEEDS["predictive"]] + [
        state_case(s, v) for v in OWN_STATES for s in SEEDS[v]
    ]
    cases = [*passive_cases, *states, *controlled]
    result = steering_bench.case_results(cases, CASES, WORKERS, run_kick_case)

    def states_of(variant: str) -> dict:
        return {
            f"seed_{c['params']['seed']}": result(c)
            for c in states
            if c["params"]["variant"] == variant
        }

    passive = both_sides({c["params"]["side"]: result(c) for c in passive_cases})
    out = {
        "settings": {
            "scenario": "scenarios/topple_paper.yaml",
            "overrides": START,
            "controlled_overrides": PREDICTIVE,
            "variants": VARIANTS,
            "diagnostics": list(DIAGNOSTICS),
            "imu_seeds": {v: list(seeds) for v, seeds in SEEDS.items()},
            "sides": list(SIDES),
            "workers": WORKERS,
        },
        "passive": passive,
        "state_at_kick": states_of("predictive"),
    }
    met = False
    for variant in VARIANTS:
        per_seed = {}
        mine = [c for c in controlled if c["params"]["variant"] == variant]
        for seed in SEEDS[variant]:
            per_seed[f"seed_{seed}"] = both_sides(
                {c["params"]["side"]: result(c) for c in mine if c["params"]["seed"] == seed}
            )
        out[variant] = {
            "per_seed": per_seed,
            # the weaker side's threshold over the passive loop's weaker side's
            "ratio": ratios(
                passive["threshold_N"], {k: v["threshold_N"] for k, v in per_seed.items()}
            ),
            # one side's over the passive loop's same side, for each side
            **{
                f"ratio_{side_key(side)}": ratios(
                    passive[side_key(side)].get("threshold_N", math.nan),
                    {
                        k: v[side_key(side)].get("threshold_N", math.nan)
                        for k, v in per_seed.items()
                    },
                )
                for side in SIDES
            },
        }
        if variant in OWN_STATES:
            out[variant]["state_at_kick"] = states_of(variant)
        if variant not in DIAGNOSTICS:
            met = met or out[variant]["ratio"].get("min", 0.0) >= 3.0
    out["target_met_on_every_seed"] = met
    return out
