"""The kick threshold with the ORACLE balancing the loop (issue 14's kick target, at least
3x passive; docs/steering-bound.md, "The kick"): what the lateral shift at |bend| <= 60
deg (and 85) can do against the kick with the TRUE state and the TRUE plant, beside what the
predictive bend did on the robot's sensors (bench_steering_predictive_kick.py: 1.25-2.75x
on IMU seeds 1-5 from the weaker side, 1.82x with exact sensors).

The topple study's question of scenarios/topple_paper.yaml (10 deg, point contact, SAP
1 ms; a 50 ms half-sine sideways kick at the top module after 1 s; toppled = the loop
plane 60 deg from upright within 1.5 s of the kick, checked every 2 ms on the committed
run as the topple study's), from the upright hexagon at 3.2 rad/s, the steering
controller in open-loop mode (its rate limit and torque budget,
the closed postures' table, the PID, the gearmotor, the effort limit), asked of
cobra_drake/studies/kick_bound.py's oracles with the predictive bend's search (13 held
lateral shifts, the graded fractions of 60 deg, over 1.2 s every 0.15 s; samples every
0.05 s), in the CASES:
- passive: the single candidate 0 (the posture held): the passive loop by the oracle's
  path, beside the topple study's own search (KickProbe, no steering: 140 N);
- blind: the rollouts carry no kick (no controller knows it is coming), from both
  sides; the decisions after the kick see the state it left, exactly;
- blind_P0.05: the same deciding every 0.05 s (three times as often);
- clairvoyant: the rollouts carry the kick, so the bends before it may prepare: what
  foreknowledge, which no controller has, is worth to this search (a heuristic: it may
  do worse than blind);
- clairvoyant_H1.5 and clairvoyant_two_segment: richer clairvoyant searches (a 1.5 s
  horizon; two 0.6 s segments of the coarse 5 bends, 25 sequences);
- blind_u85: more authority, the lateral shift up to 85 deg (the joints' limit is 90);
- blind_two_segment and blind_u85_two_segment: the clairvoyant two segments' search
  (counter-bends), blind, at 60 and 85 deg.
The ratio is each case's threshold over the topple study's passive one (also over the
oracle path's passive, beside). 1-17 min of CPU a search (measured: the passive 35 s,
a blind 335-376 s, deciding every 0.05 s 1030 s, the richer clairvoyant ones 948-994
s); on the sweep runner (WORKERS processes) into
out/bench_steering_bound_kick/cases.jsonl, which a full run empties first unless
COBRA_BENCH_RESUME=1 (then only the cases not in it run).

Quick mode: the kick at 0.2 s, a 0.3 s horizon, rel_tol 0.1, the blind oracle with 3
bends over 0.3 s every 0.1 s; it asserts that both searches bracket a threshold, that
every checked commit replayed its rollout, and that the topple study's prober kicked at
each of the passive oracle's magnitudes topples where it did (the clairvoyant oracle:
tests/test_kick_bound.py).
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import steering_bench

from cobra_drake.studies import sweeps
from cobra_drake.studies.kick_bound import find_oracle_threshold
from cobra_drake.studies.steering_bound import OracleSettings
from cobra_drake.studies.topple import KickProbe, find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO = REPO_ROOT / "scenarios" / "topple_paper.yaml"
CASES_FILE = REPO_ROOT / "out" / "bench_steering_bound_kick" / "cases.jsonl"
WORKERS = 2
START = ["initial.spin_rate=3.2"]
OPEN_LOOP = [
    "steering.enabled=true",
    "steering.mode=open_loop",
    "steering.start=0",
    "steering.family=lateral_shift",
    "steering.u_max_deg=60",
    "observer.enabled=false",
]
U_MAX = 60.0
# The predictive bend's candidates (PredictiveConfig.bend_fractions) as bends in deg
GRADED = (0.0, 1 / 16, 1 / 8, 1 / 4, 1 / 2, 3 / 4, 1.0)


def bends(u_max: float) -> tuple[float, ...]:
    """The graded fractions of `u_max` (deg), both signs."""
    return tuple(sorted({s * f * u_max + 0.0 for f in GRADED for s in (-1.0, 1.0)}))


BENDS = bends(U_MAX)
# the steering bound's coarse 5: 0, +-1/4 and +-1 of the limit
COARSE_5 = (-U_MAX, -U_MAX / 4, 0.0, U_MAX / 4, U_MAX)
SEARCH = OracleSettings(bends_deg=BENDS, horizon=1.2, decision_period=0.15, sample_period=0.05)
# (case, oracle settings, foresee, side, seed N for the bracket): seeds from the
# predictive bend's searches (140 N passive, 255 N with exact sensors). The longest first.
CASES = [
    ("blind_P0.05", dc.replace(SEARCH, decision_period=0.05), False, 1, 255.0),
    ("clairvoyant", SEARCH, True, 1, 255.0),
    ("blind", SEARCH, False, 1, 255.0),
    ("blind", SEARCH, False, -1, 255.0),
    ("passive", dc.replace(SEARCH, bends_deg=(0.0,)), False, 1, 140.0),
    # richer clairvoyant searches: a horizon to the end of the topple window from the
    # kick on, and two segments of 0.6 s (the coarse 5 bends in each)
    ("clairvoyant_H1.5", dc.replace(SEARCH, horizon=1.5), True, 1, 255.0),
    ("clairvoyant_two_segment", dc.replace(SEARCH, bends_deg=COARSE_5, segments=2), True, 1, 255.0),
    # more authority: the lateral shift up to 85 deg (the joints' limit is 90), the
    # same graded fractions of it
    (
        "blind_u85",
        dc.replace(SEARCH, bends_deg=bends(85.0)),
        False,
        1,
        255.0,
        ["steering.u_max_deg=85"],
    ),
    # counter-bends without foreknowledge: the clairvoyant two segments' search, blind
    # (at 60 deg, and the coarse 5 of 85 deg)
    ("blind_two_segment", dc.replace(SEARCH, bends_deg=COARSE_5, segments=2), False, 1, 255.0),
    (
        "blind_u85_two_segment",
        dc.replace(SEARCH, bends_deg=tuple(85.0 / U_MAX * b for b in COARSE_5), segments=2),
        False,
        1,
        255.0,
        ["steering.u_max_deg=85"],
    ),
]
QUICK = ["topple.kick_time=0.2", "topple.horizon=0.3", "topple.rel_tol=0.1"]
QUICK_SEARCH = OracleSettings(
    bends_deg=(-U_MAX, 0.0, U_MAX), horizon=0.3, decision_period=0.1, sample_period=0.05
)


def oracle_threshold(
    overrides: list[str], settings: OracleSettings, foresee: bool, seed: float | None
) -> dict:
    """The oracle's kick threshold of topple_paper.yaml with `overrides`, with its probes."""
    config, topple = load_topple(SCENARIO, START + OPEN_LOOP + overrides)
    r = find_oracle_threshold(config, topple, settings, foresee=foresee, seed=seed)
    return {
        "threshold_N": r.threshold,
        "below_N": r.below,
        "status": r.status,
        "tilt_at_kick_deg": r.tilt_at_kick_deg,
        "spin_at_kick_rad_s": r.spin_at_kick,
        "replayed": r.replayed,
        "probes": [
            {
                "magnitude_N": p.probe.magnitude,
                "toppled": p.probe.toppled,
                "max_tilt_deg": p.probe.max_tilt_deg,
                "applied_impulse_Ns": p.probe.applied_impulse,
                "decision_times_s": p.decision_times,
                "bends_deg": p.bends_deg,
                "cpu_s": p.cpu_s,
            }
            for p in r.probes
        ],
        "cpu_s": r.cpu_s,
    }


def case_of(
    name: str,
    settings: OracleSettings,
    foresee: bool,
    side: int,
    seed: float,
    overrides: tuple[str, ...] = (),
) -> dict:
    """A CASES entry's case: its id hashes the overrides (the side's, then `overrides`
    after OPEN_LOOP), the oracle's settings and the params."""
    overrides = [f"topple.side={side}", *overrides]
    params = {"case": name, "side": side, "foresee": foresee, "seed_N": seed}
    spec = {"overrides": overrides, "settings": dc.asdict(settings)}
    return {
        "id": sweeps.case_id("oracle_kick", spec, params),
        "kind": "oracle_kick",
        "params": params,
        "overrides": overrides,
        "settings": dc.asdict(settings),
    }


def _case_result(case: dict) -> dict:
    s = case["settings"]
    settings = OracleSettings(**{**s, "bends_deg": tuple(s["bends_deg"])})
    p = case["params"]
    return oracle_threshold(case["overrides"], settings, p["foresee"], p["seed_N"])


def run_oracle_case(case: dict) -> dict:
    """One case's record (sweeps.run_case)."""
    return sweeps.run_case(case, fn=_case_result)


def passive_kick_probe(overrides: list[str]) -> dict:
    """The topple study's passive threshold (KickProbe, no steering) with `overrides`."""
    config, topple = load_topple(SCENARIO, START + overrides)
    r = find_threshold(config, topple)
    probes = [(p.magnitude, p.toppled, p.max_tilt_deg) for p in r.probes]
    return {"threshold_N": r.threshold, "below_N": r.below, "probes": probes}


def run_quick() -> dict:
    out = {"passive_kick_probe": passive_kick_probe(QUICK)}
    for name, bends in [("passive", (0.0,)), ("blind", QUICK_SEARCH.bends_deg)]:
        settings = dc.replace(QUICK_SEARCH, bends_deg=bends)
        out[name] = oracle_threshold(QUICK, settings, False, None)
        assert out[name]["status"] == "ok", out[name]
        assert out[name]["replayed"], out[name]
    # the oracle's path with the candidate 0 is the passive loop: the topple study's
    # prober kicked at each of its magnitudes topples where it did
    prober = KickProbe(*load_topple(SCENARIO, START + QUICK))
    for p in out["passive"]["probes"]:
        assert prober.probe(p["magnitude_N"]).toppled == p["toppled"], p
    return out


def settings_record(**more) -> dict:
    """The settings every oracle kick bench records (and `more`)."""
    return {
        "scenario": "scenarios/topple_paper.yaml",
        "overrides": START + OPEN_LOOP,
        "search": dc.asdict(SEARCH),
        "workers": WORKERS,
        **more,
    }


def run(quick: bool = False) -> dict:
    if quick:
        return run_quick()
    cases = [case_of(*c) for c in CASES]
    result = steering_bench.case_results(cases, CASES_FILE, WORKERS, run_oracle_case)
    out = {"settings": settings_record()}
    for case in cases:
        key = f"{case['params']['case']}_side_{case['params']['side']:+d}"
        out[key] = result(case)
    searched = [k for k in out if k not in ("settings", "passive_side_+1")]
    # The target's passive threshold is the topple study's (140 N, as the other kick
    # benches'); the oracle's own passive search beside it. Near 135-140 N the outcome is
    # not monotone in the force, so the two searches' brackets may differ.
    out["passive_kick_probe"] = passive_kick_probe([])
    for key, passive in [
        ("ratio", out["passive_kick_probe"]["threshold_N"]),
        ("ratio_over_the_oracle_passive", out["passive_side_+1"].get("threshold_N", math.nan)),
    ]:
        out[key] = {k: out[k].get("threshold_N", math.nan) / passive for k in searched}
    out["target_3x_met"] = {k: r >= 3.0 for k, r in out["ratio"].items()}
    return out
