"""The tumbling controller on IMU seeds it was not tuned on, and the observers' contact
phase in closed loop (issue 14; docs/steering.md, "Held-out seeds", "The observers'
contact phase in closed loop").

- held_out: the scenarios' default (the curvature law on the closed bend; its gains
  were chosen on IMU seeds 1-3) on seeds 4-11: the balance from 5 deg (35 s), the 30 deg
  heading step (12 s), the 20 deg hold (22 s), the waypoint course (45 s); per seed and
  across seeds (median, range, counts, the Wilson 95 % interval of the topple fraction).
- phase_source: the phase-scheduled closed bend (sides_1_3_5) timed by the estimator's
  contact phase or by the centroidal observer's, IMU seeds 1-3, 12 s; both phases'
  agreement with the plant's lowest module and their lag.

The cases run on the sweep runner (studies/steering_runs.py, 2 workers) into
out/bench_steering_seeds/cases.jsonl, which a full run empties first (a case's id does not
change with the code, so resuming would report an older code's numbers); set
COBRA_BENCH_RESUME=1 to resume an interrupted run of the same code. Quick mode asserts
invariants, not times: a seed's run repeats exactly in another process, the seed changes
the run, and the metrics and the truth column agree with a direct computation from the
plant's states.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from cobra_drake.analysis import steering_metrics as SM
from cobra_drake.kinematics import loop_normal
from cobra_drake.studies import direct_turn as DT
from cobra_drake.studies import steering_runs as SR
from cobra_drake.studies import sweeps

REPO_ROOT = Path(__file__).resolve().parents[1]
CASES = REPO_ROOT / "out" / "bench_steering_seeds" / "cases.jsonl"
HELD_OUT = tuple(range(4, 12))
TUNED = (1, 2, 3)
TARGET_TASKS = ("balance", "heading_step", "hold_20deg", "waypoints")
PHASE_TASKS = ("phased_sensors", "phased_observer")
WORKERS = 2
# The direct turn (studies/direct_turn.py): each family at three bends, the lean held at
# 0; the checks at no bend: from upright (the symmetric run: exactly nothing), from a
# 1 deg lean the servo removes, and held at 3 deg; two servo stiffnesses (N m/rad).
FAMILIES = ("closed_bend", "lateral_shift", "fold")
BENDS = (10.0, 20.0, 30.0)
CHECKS = (
    ("closed_bend", 0.0, 0.0, 0.0),
    ("closed_bend", 0.0, 0.0, 1.0),
    ("closed_bend", 0.0, 3.0, 0.0),
)
STIFFNESS = (100.0, 300.0)


def direct_turn_rows():
    """(family, bend deg, held lean deg, initial tilt deg) of the direct-turn cases."""
    return [(f, b, 0.0, 0.0) for f in FAMILIES for b in BENDS] + list(CHECKS)


def measured_kappas(turns, family: str = "closed_bend") -> dict:
    """A family's measured kappa (deg/m per deg; the stiff servo, at 20 and 30 deg, the
    law's working range: it saturates at 45), as the turn and as the roll moment
    (studies/direct_turn.py), each the mean of the two, to 2 decimals."""
    rows = [
        r["result"]
        for r in turns
        if r.get("status") == "ok"
        and r["params"]["steering.family"] == family
        and r["params"]["steering.bend_deg"] in (20.0, 30.0)
        and r["params"]["servo_kp"] == max(STIFFNESS)
    ]
    return {
        k: round(float(np.mean([r[f"kappa_{k}_deg_per_m_per_deg"] for r in rows])), 2)
        for k in ("raw", "moment")
    }


def _direct_turn(records) -> dict:
    out = {}
    for r in records:
        p = r["params"]
        key = (
            f"{p['steering.family']}/bend_{p['steering.bend_deg']:g}/lean_{p['lean_hold_deg']:g}"
            f"/tilt_{p['initial.lateral_tilt_deg']:g}/kp_{p['servo_kp']:g}"
        )
        out[key] = r.get("result") if r.get("status") == "ok" else {"error": r.get("error")}
    return out


def _by_task(records) -> dict:
    out = {}
    for r in records:
        task, seed = r["params"]["task"], r["params"]["steering.imu.seed"]
        out.setdefault(task, {})[f"seed_{seed}"] = r
    return out


def _section(records, tasks) -> dict:
    grouped = _by_task(records)
    out = {}
    for task in tasks:
        runs = grouped.get(task, {})
        out[task] = {
            "per_seed": {
                k: r.get("result") if r.get("status") == "ok" else {"error": r.get("error")}
                for k, r in runs.items()
            },
            "summary": SR.seed_summary(list(runs.values())),
            "cpu_s": float(sum(r.get("cpu_time") or 0.0 for r in runs.values())),
        }
    return out


def _sweep(cases, path) -> list[dict]:
    records = sweeps.run_sweep(cases, path, workers=WORKERS, fn=SR.run_steering_case)
    failed = [r.get("error") for r in records if r.get("status") != "ok"]
    assert not failed, failed
    return records


def _lean_from_states(config, states) -> np.ndarray:
    """The lean (deg) at each logged state, computed afresh: the module centres from the
    plant's own poses, the normal of their plane against the slope's."""
    from cobra_drake.run.runner import Run

    station = Run(config, record=False).station
    plant = station.plant
    context = plant.CreateDefaultContext()
    z = station.X_WG.rotation().col(2)
    lean, lowest = [], []
    for x in states:
        plant.SetPositionsAndVelocities(context, x)
        p = np.array([plant.EvalBodyPoseInWorld(context, b).translation() for b in station.bodies])
        lean.append(math.degrees(math.asin(loop_normal(p) @ z)))
        lowest.append(int(np.argmin(p @ z)) + 1)
    return np.array(lean), np.array(lowest)


def invariants() -> dict:
    """Invariants on 1 s runs (asserted): seed 4's balance case repeats exactly in a
    worker process and in this one; seed 5's differs (the IMU's noise drives the bend);
    the RMS lean and the truth's lowest module agree with a direct computation from the
    plant's logged states; the phased case's agreements are fractions."""
    short = ["duration=1.0"]  # at 0.6 s seeds 4 and 5 still gave the same numbers
    cases = SR.task_cases(["balance"], (4, 5), short) + SR.task_cases(
        ["phased_observer"], (1,), short
    )
    with tempfile.TemporaryDirectory() as tmp:
        records = _sweep(cases, Path(tmp) / "cases.jsonl")
    by = _by_task(records)
    in_worker = by["balance"]["seed_4"]["result"]
    here = SR.run_steering_case(cases[0])["result"]
    assert here == in_worker, "a seed's run did not repeat exactly"
    assert by["balance"]["seed_5"]["result"] != in_worker, "the IMU seed changed nothing"
    config = SR.case_config(cases[0])
    result = SR.run_until_fallen(config)
    lean, lowest = _lean_from_states(config, result.states)
    rms = float(np.sqrt(np.mean(lean**2)))
    assert abs(rms - in_worker["rms_lean_deg"]) < 1e-9, (rms, in_worker["rms_lean_deg"])
    assert (lowest == result.timeseries.lowest_module.to_numpy()).all()
    phased = by["phased_observer"]["seed_1"]["result"]
    fractions = [v for k, v in phased.items() if k.endswith("_agreement")]
    assert fractions and all(0.0 <= f <= 1.0 for f in fractions), phased
    return {
        "repeats_exactly": True,
        "direct_rms_lean_deg": rms,
        "metric_rms_lean_deg": in_worker["rms_lean_deg"],
        "phased_observer": phased,
    }


def run(quick: bool = False) -> dict:
    if quick:
        return {"quick": True, "invariants": invariants()}
    if os.environ.get("COBRA_BENCH_RESUME") != "1":
        CASES.unlink(missing_ok=True)
    cases = SR.task_cases(TARGET_TASKS, HELD_OUT) + SR.task_cases(PHASE_TASKS, TUNED)
    records = _sweep(cases, CASES)
    turn_cases = DT.direct_turn_cases(direct_turn_rows(), STIFFNESS)
    turns = sweeps.run_sweep(turn_cases, CASES, workers=WORKERS, fn=DT.run_direct_turn_case)
    # The default law with each measured kappa, on the tuning seeds 1-3.
    kappas = measured_kappas(turns)
    law = {}
    for kind, kappa in kappas.items():
        cases = SR.task_cases(["balance"], TUNED, [f"steering.curvature_per_deg={kappa}"])
        law[f"{kind}_{kappa}"] = _section(_sweep(cases, CASES), ["balance"])["balance"]
    # The law on the other families with their own measured turn (more roll moment per
    # degree than the closed bend's at a held lean).
    for family in FAMILIES[1:]:
        kappa = measured_kappas(turns, family)["raw"]
        cases = SR.task_cases(
            ["balance"],
            TUNED,
            [f"steering.family={family}", f"steering.curvature_per_deg={kappa}"],
        )
        law[f"{family}_raw_{kappa}"] = _section(_sweep(cases, CASES), ["balance"])["balance"]
    return {
        "settings": {
            "slope_deg": 10.0,
            "contact": "point, SAP 1 ms",
            "imu": "L01, 0.5 deg attitude noise, 0.02 rad/s gyro noise, 200 Hz",
            "law": "the scenarios' (curvature law, closed bend, kappa_u 0.25, K [0.5, 0.3])",
            "held_out_seeds": list(HELD_OUT),
            "phase_seeds": list(TUNED),
            "phased_bend": SR.PHASED_BEND,
            "workers": WORKERS,
            "topple_deg": SM.TOPPLE_DEG,
            "stop_deg": SR.STOP_DEG,
        },
        "held_out": _section(records, TARGET_TASKS),
        "phase_source": _section(records, PHASE_TASKS),
        "direct_turn": _direct_turn(turns),
        "measured_kappa": kappas,
        "law_with_measured_kappa": law,
        "law_on_tuning_seeds": _section(
            _sweep(SR.task_cases(["balance"], TUNED), CASES), ["balance"]
        )["balance"],
    }
