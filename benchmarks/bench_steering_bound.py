"""An ORACLE bound for issue 14 (docs/steering-bound.md): what posture can do at best.

The receding-horizon oracle of cobra_drake/studies/steering_bound.py sees the TRUE state
and uses the TRUE plant as its model (it is not a controller the robot could run): every
decision period it forks the running simulation and rolls out each candidate bend of one
family (constant, or two segments) over a horizon through the tumbling controller's
open-loop path (rate limit, torque budget), the posture PID, the gearmotor and the effort
limit; it commits the best candidate's first period. Scenario: scenarios/balance_tumble.yaml
(10 deg, point contact, SAP 1 ms, default robot and actuators, 3.2 rad/s, a 5 deg lean;
its kick at 6 s removed) and scenarios/steer_tumble.yaml (the 30 deg heading step at 2 s).

Measures, against the issue's targets (recorded with `met` flags, not asserted):

- balance: for each (family, candidate bends, horizon, decision period, segments) setting the
  lean against time, when |lean| first drops below 1 deg, from when it stays below 1
  deg and 2 deg, the largest |lean| after 5 s, the PID's largest command, the latch's
  closure error; beside it the passive loop and the scenarios' controller (IMU seed 1,
  and noise-free) from the same start;
- heading: the 30 deg step, time to within 3 deg, overshoot, the last 2 s's error;
- what the oracle did: a least-squares fit of its committed bend on the true lean and
  lean rate (a law a sensor-based controller could imitate) with its R^2.

Asserted (also in quick mode): every decision's best is the argmin of its scored
rollouts; a fork of the decision's Context replays the best rollout bit for bit; the
committed period reaches the best rollout's state exactly; closure under 1 mm."""

from __future__ import annotations

import importlib
import math
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from cobra_drake.config import load_scenario
from cobra_drake.kinematics import loop_normal
from cobra_drake.run.runner import Run
from cobra_drake.station.steering import settle_time
from cobra_drake.studies.steering_bound import BendOracle, OracleSettings, run_oracle

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = REPO_ROOT / "scenarios"
QUIET = ["output.recording=false", "output.figures=false", "kicks=[]"]
OPEN_LOOP = ["steering.mode=open_loop", "steering.start=0"]
FAMILY_LIMIT = {"closed_bend": 45.0, "lateral_shift": 60.0, "fold": 45.0}
NOISE_FREE = ["steering.imu.orientation_noise_deg=0", "steering.imu.rate_noise=0"]

# Candidate bends as fractions of the family's |bend| limit: graded (finer near 0, where
# a small lean wants a small bend), 13 of them, or a coarse 5.
GRADED = (0.0, 1 / 16, 1 / 8, 1 / 4, 1 / 2, 3 / 4, 1.0)
COARSE_5 = (0.0, 1 / 4, 1.0)


def bends(fractions, u_max: float) -> tuple[float, ...]:
    """Symmetric candidate bends (deg) from fractions of `u_max`."""
    return tuple(sorted({s * f * u_max + 0.0 for f in fractions for s in (-1.0, 1.0)}))


# (label, family, fractions, horizon s, decision period s, segments, duration s). The
# base is the closed bend with a 1.2 s horizon (a 0.6 s one was measured weaker: the
# wrong-way start fills most of it); then the horizon halved; the decision period
# doubled, and from there the horizon doubled and two segments (kept at 0.3 s for CPU);
# the other families.
BALANCE_SETTINGS = [
    ("closed_bend_base", "closed_bend", GRADED, 1.2, 0.15, 1, 10.0),
    ("closed_bend_H0.6", "closed_bend", GRADED, 0.6, 0.15, 1, 8.0),
    ("closed_bend_P0.3", "closed_bend", GRADED, 1.2, 0.3, 1, 8.0),
    ("closed_bend_P0.3_H2.4", "closed_bend", GRADED, 2.4, 0.3, 1, 8.0),
    ("closed_bend_P0.3_two_segment", "closed_bend", COARSE_5, 1.2, 0.3, 2, 8.0),
    ("lateral_shift_base", "lateral_shift", GRADED, 1.2, 0.15, 1, 8.0),
    ("fold_coarse", "fold", COARSE_5, 1.2, 0.15, 1, 8.0),
]
HEADING_SETTING = ("closed_bend", GRADED, 1.2, 0.3, 12.0)
# The oracle runs are independent: two worker processes (the machine has 2 cores).
WORKERS = 2


def _tilt(run) -> float:
    plant = run.station.plant
    context = plant.GetMyContextFromRoot(run.root)
    p = np.array([plant.EvalBodyPoseInWorld(context, b).translation() for b in run.station.bodies])
    n = loop_normal(p) @ run.station.X_WG.rotation().col(2)
    return math.degrees(math.asin(float(np.clip(n, -1.0, 1.0))))


def _plain(name: str, overrides, duration: float, stop_deg: float = 60.0):
    """A plain run (no oracle), stopped 0.5 s after |lean| passes `stop_deg`."""
    config = load_scenario(SCENARIOS / name, [*QUIET, f"duration={duration}", *overrides])
    run = Run(config, record=False)
    t = 0.0
    while t < duration - 1e-9:
        t = min(t + 0.5, duration)
        run.advance(t)
        if abs(_tilt(run)) > stop_deg:
            run.advance(min(t + 0.5, duration))
            break
    return run.collect().timeseries


def _none_for_nan(x):
    return None if isinstance(x, float) and not math.isfinite(x) else x


def balance_metrics(df, duration: float) -> dict:
    """The issue's balance numbers from a run's table (true lean, deg)."""
    t, lean = df["t"].to_numpy(), df["tilt_deg"].to_numpy()  # the lean, with or without steering
    over = np.flatnonzero(np.abs(lean) > 45.0)
    below = np.flatnonzero(np.abs(lean) < 1.0)
    late = t >= 5.0
    ran = t[-1] >= duration - 1e-6 and not len(over)
    settle1 = settle_time(t, lean, 1.0) if ran else math.nan
    settle2 = settle_time(t, lean, 2.0) if ran else math.nan
    trace_t = np.arange(0.0, t[-1] + 1e-9, 0.5)
    rows = [int(np.argmin(np.abs(t - s))) for s in trace_t]
    out = {
        "duration_s": float(t[-1]),
        "toppled": bool(len(over)),
        "topple_time_s": float(t[over[0]]) if len(over) else None,
        "first_below_1deg_s": float(t[below[0]]) if len(below) else None,
        "stays_below_1deg_from_s": _none_for_nan(settle1),
        "stays_below_2deg_from_s": _none_for_nan(settle2),
        "peak_abs_lean_deg": float(np.abs(lean).max()),
        "max_abs_lean_after_5s_deg": float(np.abs(lean[late]).max()) if late.any() else None,
        "rms_lean_after_5s_deg": float(np.sqrt((lean[late] ** 2).mean())) if late.any() else None,
        "met_below_1deg_within_5s_and_after": bool(settle1 <= 5.0),
        "met_below_2deg_after_5s": bool(ran and late.any() and np.abs(lean[late]).max() < 2.0),
        "max_closure_error_m": float(df["latch_error"].max()),
        "lean_every_0.5s_deg": [round(float(lean[i]), 2) for i in rows],
    }
    if "commanded_torque" in df:
        out["peak_commanded_torque"] = float(df["commanded_torque"].max())
        out["rms_bend_deg"] = float(np.sqrt((df["bend_deg"] ** 2).mean()))
    assert out["max_closure_error_m"] < 1e-3
    return out


def heading_metrics(df, step_at: float = 2.0, target: float = 30.0) -> dict:
    """The heading step's numbers (true heading, deg): time after the step to within 3
    deg, the time from which it stays within 3 deg, overshoot, the last 2 s's mean
    |error|, the largest |lean|."""
    t = df["t"].to_numpy()
    error = df["heading_deg"].to_numpy() - df["heading_command_deg"].to_numpy()
    # the log's sample at the step's instant still holds the old command (the logger
    # reads before the controller's update), so the step counts from the next one
    after = t > step_at + 1e-9
    within = np.flatnonzero(after & (np.abs(error) < 3.0))
    last = t >= t[-1] - 2.0
    lean = df["lean_deg"].to_numpy()
    return {
        "duration_s": float(t[-1]),
        "toppled": bool((np.abs(lean) > 45.0).any()),
        "first_within_3deg_after_step_s": float(t[within[0]] - step_at) if len(within) else None,
        "stays_within_3deg_after_step_s": _none_for_nan(settle_time(t, error, 3.0, step_at)),
        "overshoot_deg": float(max(0.0, (df["heading_deg"].to_numpy()[after] - target).max())),
        "final_2s_mean_abs_error_deg": float(np.abs(error[last]).mean()),
        "peak_abs_lean_deg": float(np.abs(lean).max()),
        "max_closure_error_m": float(df["latch_error"].max()),
        "peak_commanded_torque": float(df["commanded_torque"].max()),
        "heading_every_0.5s_deg": [
            round(float(df["heading_deg"].iloc[int(np.argmin(np.abs(t - s)))]), 1)
            for s in np.arange(0.0, t[-1] + 1e-9, 0.5)
        ],
    }


def imitation_fit(df, decisions) -> dict:
    """Least squares of the committed bend (deg) on the true lean (deg) and lean rate
    (deg/s) at the decision times: the linear law closest to what the oracle did."""
    t, lean = df["t"].to_numpy(), df["tilt_deg"].to_numpy()  # the lean, with or without steering
    rate = np.gradient(lean, t)
    rows = [int(np.argmin(np.abs(t - d.t))) for d in decisions]
    u = np.degrees([d.candidates[d.best].bends[0] for d in decisions])
    A = np.column_stack([lean[rows], rate[rows], np.ones(len(rows))])
    coef, *_ = np.linalg.lstsq(A, u, rcond=None)
    residual = u - A @ coef
    r2 = 1.0 - residual.var() / u.var() if u.var() > 0 else math.nan
    return {
        "bend_per_lean": float(coef[0]),
        "bend_per_lean_rate_s": float(coef[1]),
        "offset_deg": float(coef[2]),
        "r2": _none_for_nan(float(r2)),
        "committed_bend_deg": [round(float(x), 1) for x in u],
    }


def oracle_invariants(result, config) -> dict:
    """The oracle's own invariants, checked: every best is the argmin of its scores,
    every commit replayed its best rollout's state, and (from the last decision's
    Context, re-forked) a rollout repeats bit for bit."""
    decisions = result.decisions
    assert all(d.best == int(np.argmin([c.score for c in d.candidates])) for d in decisions)
    replayed = [d.replayed for d in decisions if d.replayed is not None]
    assert replayed and all(replayed), "a commit did not reach its best rollout's state"
    return {"decisions": len(decisions), "commits_replayed": len(replayed)}


def _replay_check(config, settings: OracleSettings, at: float) -> dict:
    """Decides twice from the same Context (at `at` s): the two decisions' rollouts are
    identical (a cloned Context repeats a rollout bit for bit)."""
    run = Run(config, record=False)
    run.advance(at)
    oracle = BendOracle(run, settings)
    first, second = oracle.decide(), oracle.decide()
    same = all(
        a.lean_deg == b.lean_deg and a.score == b.score
        for a, b in zip(first.candidates, second.candidates)
    )
    assert same, "a rollout from a cloned Context did not repeat"
    return {"replay_identical": same, "candidates": len(first.candidates)}


def _oracle_scenario(name: str, family: str, duration: float):
    """The scenario `name` in open-loop mode for the oracle, quiet, with `family` at its
    bend limit."""
    overrides = [f"duration={duration}", f"steering.family={family}"]
    overrides.append(f"steering.u_max_deg={FAMILY_LIMIT[family]}")
    return load_scenario(SCENARIOS / name, [*QUIET, *OPEN_LOOP, *overrides])


def oracle_balance(label, family, fractions, horizon, period, segments, duration) -> dict:
    config = _oracle_scenario("balance_tumble.yaml", family, duration)
    candidates = bends(fractions, FAMILY_LIMIT[family])
    settings = OracleSettings(
        bends_deg=candidates, horizon=horizon, decision_period=period, segments=segments
    )
    wall = time.perf_counter()
    result = run_oracle(config, settings)
    df = result.result.timeseries
    out = {
        "family": family,
        "u_max_deg": FAMILY_LIMIT[family],
        "bends_deg": [round(b, 2) for b in candidates],
        "horizon_s": horizon,
        "decision_period_s": period,
        "segments": segments,
        "effort_weight": settings.effort_weight,
        "candidates": len(candidates) ** segments,
        **balance_metrics(df, duration),
        **oracle_invariants(result, config),
        "imitation": imitation_fit(df, result.decisions),
        "cpu_s": result.cpu_s,
        "wall_s": time.perf_counter() - wall,
        "rollout_sim_s": result.rollout_sim_s,
    }
    print(f"[steering_bound] {label}: {_short(out)}", flush=True)
    return out


def _short(out: dict) -> dict:
    keys = (
        "first_below_1deg_s",
        "stays_below_1deg_from_s",
        "stays_below_2deg_from_s",
        "max_abs_lean_after_5s_deg",
        "peak_abs_lean_deg",
        "toppled",
        "cpu_s",
    )
    return {k: out.get(k) for k in keys}


def comparisons(duration: float) -> dict:
    """The passive loop and the scenarios' controller from the same 5 deg lean."""
    out = {
        "passive": balance_metrics(
            _plain("balance_tumble.yaml", ["steering.enabled=false"], duration), duration
        ),
        "default_controller_imu_seed_1": balance_metrics(
            _plain("balance_tumble.yaml", [], duration), duration
        ),
        "default_controller_noise_free": balance_metrics(
            _plain("balance_tumble.yaml", NOISE_FREE, duration), duration
        ),
    }
    for k, v in out.items():
        print(f"[steering_bound] {k}: {_short(v)}", flush=True)
    return out


def oracle_heading(family, fractions, horizon: float, period: float, duration: float) -> dict:
    config = _oracle_scenario("steer_tumble.yaml", family, duration)
    candidates = bends(fractions, FAMILY_LIMIT[family])
    settings = OracleSettings(
        bends_deg=candidates, horizon=horizon, decision_period=period, heading_weight=1.0
    )
    wall = time.perf_counter()
    result = run_oracle(config, settings)
    out = {
        "family": config.steering.family,
        "bends_deg": [round(b, 2) for b in candidates],
        "horizon_s": horizon,
        "decision_period_s": period,
        "heading_weight": 1.0,
        "effort_weight": settings.effort_weight,
        **heading_metrics(result.result.timeseries),
        **oracle_invariants(result, config),
        "cpu_s": result.cpu_s,
        "wall_s": time.perf_counter() - wall,
    }
    default = heading_metrics(_plain("steer_tumble.yaml", [], duration))
    print(f"[steering_bound] heading oracle: {out}", flush=True)
    return {"oracle": out, "default_controller_imu_seed_1": default}


def quick_invariants() -> dict:
    """A tiny run: three bends, 0.3 s; only the invariants."""
    config = load_scenario(SCENARIOS / "balance_tumble.yaml", [*QUIET, *OPEN_LOOP, "duration=0.3"])
    settings = OracleSettings(bends_deg=(-20.0, 0.0, 20.0), horizon=0.2, decision_period=0.1)
    result = run_oracle(config, settings)
    df = result.result.timeseries
    return {
        "oracle": oracle_invariants(result, config),
        "replay": _replay_check(config, settings, 0.1),
        "max_closure_error_m": float(df["latch_error"].max()),
        "peak_commanded_torque": float(df["commanded_torque"].max()),
    }


def _rollout_seconds(kind: str, setting) -> float:
    """About how many seconds a run's rollouts simulate (for the order of the jobs)."""
    if kind == "heading":
        setting = ("heading", *setting[:4], 1, setting[4])
    _, _, fractions, horizon, period, segments, duration = setting
    n = 2 * len(fractions) - 1
    per_decision = sum(n**d for d in range(1, segments + 1)) * horizon / segments
    return duration / period * per_decision


def _job(kind: str, setting) -> tuple[str, dict]:
    """One oracle run in a worker: ("balance", label) or ("heading", "heading_step")."""
    if kind == "heading":
        return "heading_step", oracle_heading(*setting)
    return setting[0], oracle_balance(*setting)


def run(quick: bool = False) -> dict:
    if quick:
        return quick_invariants()
    base = BALANCE_SETTINGS[0]
    config = load_scenario(SCENARIOS / "balance_tumble.yaml", [*QUIET, *OPEN_LOOP, "duration=2"])
    out = {
        "scenario": "balance_tumble.yaml without its kick: 10 deg, point contact, 3.2 rad/s, "
        "5 deg lean; score integral of lean^2 + 0.001 bend^2 (deg^2 s), samples every 0.05 s",
        "workers": WORKERS,
        "comparisons": comparisons(10.0),
        "replay_at_1s": _replay_check(
            config,
            OracleSettings(
                bends_deg=bends(base[2], FAMILY_LIMIT[base[1]]),
                horizon=0.6,
                decision_period=base[4],
            ),
            1.0,
        ),
        "balance": {},
    }
    jobs = [("balance", s) for s in BALANCE_SETTINGS] + [("heading", HEADING_SETTING)]
    # The costliest first (simulated seconds per run), so the two workers end together.
    jobs.sort(key=lambda job: -_rollout_seconds(*job))
    # By its importable name (run_all loads this file without registering it), so the
    # workers can unpickle the job function.
    worker = importlib.import_module(Path(__file__).stem)
    with ProcessPoolExecutor(WORKERS, mp_context=get_context("spawn")) as pool:
        done = dict(pool.map(worker._job, *zip(*jobs)))
    out["balance"] = {s[0]: done[s[0]] for s in BALANCE_SETTINGS}
    out["heading_step"] = done["heading_step"]
    return out
