"""What a run of the tumbling controller (steering:) did, against the targets of issue 14
(docs/steering.md): numbers from a run's time series, in one place for the benchmarks
(bench_steering.py, bench_steering_seeds.py) and the seed study (studies/steering_runs.py).

Every function reads the columns the steering add-on writes (lean_deg, heading_deg,
heading_command_deg, path_x/y, commanded_torque, predicted_torque) and the station's
(t, tilt_deg, latch_error). "Never" (never settled, never toppled) is NaN.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import savgol_filter

from cobra_drake.station.steering import settle_time

# |lean| past this counts as toppled (deg); the benchmarks stop a run past STOP_DEG.
TOPPLE_DEG = 45.0


def toppled(df, deg: float = TOPPLE_DEG) -> tuple[bool, float]:
    """(toppled, time s): whether |tilt| passed `deg` (deg), and when first (NaN if not)."""
    over = np.flatnonzero(np.abs(df.tilt_deg.to_numpy()) > deg)
    return (True, float(df.t.iloc[over[0]])) if len(over) else (False, math.nan)


def invariants(df, effort_limit: float = 10.6) -> dict:
    """Recorded, not asserted (a law may ask the PID for more than the drive has between
    two of its updates): the PID's largest command before the clamp (N m), the
    controller's prediction (N m), whether the command stayed within `effort_limit`
    (N m), the latch's closure error (m)."""
    return {
        "within_effort_limit": bool(df.commanded_torque.max() <= effort_limit + 1e-9),
        "peak_commanded_torque_Nm": float(df.commanded_torque.max()),
        "peak_predicted_torque_Nm": float(df.predicted_torque.max()),
        "max_closure_error_m": float(df.latch_error.max()),
    }


def balance_metrics(df, duration: float, after: float = 5.0) -> dict:
    """Balance from a lean: toppled and when (s); RMS lean over the run and after
    `after` s (deg, up to a topple); largest |lean| after `after` s (deg); the first time
    |lean| < 1 deg (s) and whether it then stays below 2 deg to the end; the time from
    which it stays within 1 deg (s). The target (issue 14): up for `duration` s, below
    1 deg within 5 s, below 2 deg after 5 s."""
    t, lean = df.t.to_numpy(), df.lean_deg.to_numpy()
    fell, when = toppled(df)
    later = np.abs(lean[t >= after]) if t[-1] > after else np.abs(lean)
    up = t < when if fell else np.ones(len(t), bool)
    late_up = lean[up & (t >= after)]
    below = np.abs(lean) < 1.0
    first = float(t[np.argmax(below)]) if below.any() else math.nan
    out = {
        "simulated_s": float(t[-1]),
        "settle_below_1deg_s": settle_time(t, lean, 1.0),
        "first_below_1deg_s": first,
        "stays_below_2deg_after_first_1deg": bool(
            not fell and below.any() and (np.abs(lean[t >= first]) < 2.0).all()
        ),
        "max_abs_lean_after_5s_deg": float(later.max()) if len(later) else math.nan,
        "rms_lean_deg": float(np.sqrt(np.mean(lean**2))),
        "rms_lean_after_5s_deg": float(np.sqrt(np.mean(late_up**2))) if len(late_up) else math.nan,
        "toppled": fell,
        "topple_time_s": when,
        **invariants(df),
    }
    out["target_met"] = bool(
        not fell
        and t[-1] >= duration - 0.1
        and out["first_below_1deg_s"] <= 5.0
        and out["max_abs_lean_after_5s_deg"] < 2.0
    )
    return out


def heading_step_metrics(df, step_deg: float = 30.0, at: float = 2.0) -> dict:
    """A heading step to `step_deg` (deg) at `at` s: the time from the step until the
    error stays within 3 deg (s), and until it is first within 3 deg (s), the overshoot
    past the step (deg), the mean |error| over the last 2 s (deg), the RMS error after
    `at` + 2 s (deg), toppled and when. The target (issue 14): "reached within 8 s",
    read as within 3 deg to stay by 8 s (the first entry is the looser reading, recorded
    beside), overshoot < 10 deg, steady error < 3 deg."""
    t = df.t.to_numpy()
    error = df.heading_deg.to_numpy() - df.heading_command_deg.to_numpy()
    after = t >= at
    reach = settle_time(t, error, 3.0, after=at)
    inside = after & (np.abs(error) <= 3.0)
    first = float(t[np.argmax(inside)] - at) if inside.any() else math.nan
    overshoot = (
        float(max(0.0, (df.heading_deg[after] - step_deg).max())) if after.any() else math.nan
    )
    last = t >= t[-1] - 2.0
    fell, when = toppled(df)
    late = t >= at + 2.0
    out = {
        "simulated_s": float(t[-1]),
        "reach_within_3deg_s": reach,
        "first_within_3deg_s": first,
        "overshoot_deg": overshoot,
        "steady_error_deg": float(np.abs(error[last]).mean()),
        "rms_error_after_4s_deg": float(np.sqrt(np.mean(error[late] ** 2)))
        if late.any()
        else math.nan,
        "toppled": fell,
        "topple_time_s": when,
        **invariants(df),
    }
    out["target_met"] = bool(
        not fell and reach <= 8.0 and overshoot < 10.0 and out["steady_error_deg"] < 3.0
    )
    return out


def hold_metrics(df, heading_deg: float = 20.0, after: float = 2.0) -> dict:
    """Holding `heading_deg` (deg) off the fall line: mean and largest |error| from
    `after` s (or half the run, if shorter) (deg), toppled and when. Met: up, mean error
    within the step's steady 3 deg."""
    t = df.t.to_numpy()
    error = df.heading_deg.to_numpy() - heading_deg
    window = t >= min(after, t[-1] / 2)
    fell, when = toppled(df)
    out = {
        "simulated_s": float(t[-1]),
        "mean_abs_error_deg": float(np.abs(error[window]).mean()),
        "max_abs_error_deg": float(np.abs(error[window]).max()),
        "toppled": fell,
        "topple_time_s": when,
        **invariants(df),
    }
    out["target_met"] = bool(not fell and out["mean_abs_error_deg"] < 3.0)
    return out


def path_metrics(df, waypoints, radius: float = 1.0) -> dict:
    """A waypoint course ([[x, y]] m on the slope plane from the start): each waypoint's
    closest approach of the CoM's path (m) and when (s); the dead reckoning's error
    there (m, the controller's position estimate est_x, est_y against the CoM's) and the
    closest approach of the estimate itself (m, the miss the controller saw); the path's
    end (m), toppled and when. Met: up, every waypoint within `radius` m."""
    p = df[["path_x", "path_y"]].to_numpy()
    est = df[["est_x", "est_y"]].to_numpy()
    t = df.t.to_numpy()
    closest = [int(np.argmin(np.linalg.norm(p - np.asarray(w), axis=1))) for w in waypoints]
    misses = [float(np.linalg.norm(p[k] - np.asarray(w))) for k, w in zip(closest, waypoints)]
    fell, when = toppled(df)
    return {
        "simulated_s": float(df.t.iloc[-1]),
        "waypoint_miss_m": misses,
        "waypoint_miss_time_s": [float(t[k]) for k in closest],
        "reckoning_error_at_miss_m": [float(np.linalg.norm(est[k] - p[k])) for k in closest],
        "estimated_miss_m": [
            float(np.linalg.norm(est - np.asarray(w), axis=1).min()) for w in waypoints
        ],
        "path_end_m": [float(p[-1, 0]), float(p[-1, 1])],
        "toppled": fell,
        "topple_time_s": when,
        "target_met": bool(not fell and len(misses) == len(waypoints) and max(misses) <= radius),
        **invariants(df),
    }


def short_balance_metrics(df, after: float = 5.0) -> dict:
    """A law's short balance run: toppled and when, RMS |lean| up to a topple and the
    largest |lean| after `after` s (deg)."""
    fell, when = toppled(df)
    t, lean = df.t.to_numpy(), df.lean_deg.to_numpy()
    up = t < when if fell else np.ones(len(t), bool)
    late = np.abs(lean[up & (t >= after)])
    return {
        "toppled": fell,
        "topple_time_s": when,
        "rms_lean_deg": float(np.sqrt(np.mean(lean[up] ** 2))),
        "max_abs_lean_after_5s_deg": float(late.max()) if len(late) else math.nan,
        **invariants(df),
    }


def module_agreement(t, estimate, truth, max_lag: float = 0.1) -> dict:
    """How well a contacting-module estimate (1..12, 0 none) follows the truth, sampled
    at times `t` (s, uniform): `agreement`, the fraction of samples where they are
    equal; `lag_s`, the delay d in [0, max_lag] (s, whole samples) for which
    estimate(t) = truth(t - d) holds most often, and `agreement_at_lag` then; `none`,
    the fraction of samples where the estimate is 0 (no contact seen)."""
    t, est, true = np.asarray(t, float), np.asarray(estimate), np.asarray(truth)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    shifts = range(0, max(int(round(max_lag / dt)), 0) + 1)
    # est[k:] against true[:-k]: the estimate k samples behind the truth.
    agree = [float((est[k:] == true[: len(true) - k]).mean()) for k in shifts]
    best = int(np.argmax(agree))
    return {
        "agreement": agree[0],
        "lag_s": best * dt,
        "agreement_at_lag": agree[best],
        "none": float((est == 0).mean()),
    }


def predictive_metrics(df) -> dict:
    """The predictive bend's own numbers (steering.mode predictive): how far the state
    it rebuilt from the sensors was from the plant's (RMS and largest lean error, deg;
    RMS CoM speed error, m/s, up to a topple), and the fraction of its decisions at
    which some candidate fell within the horizon (with `prune`, one simulated until it
    fell: a pruned rollout stops before its fall)."""
    fell, when = toppled(df)
    up = (df.t < when).to_numpy() if fell else np.ones(len(df), bool)
    error = (df.est_state_lean_deg - df.lean_deg).to_numpy()[up]
    decided = df.plan_cost.to_numpy()[up] > 0
    return {
        "est_lean_rms_error_deg": float(np.sqrt(np.mean(error**2))),
        "est_lean_max_error_deg": float(np.abs(error).max()),
        "est_vcom_rms_error": float(np.sqrt(np.mean(df.est_state_vcom_error.to_numpy()[up] ** 2))),
        "samples_with_a_falling_candidate": float(
            np.mean(df.plan_fallen.to_numpy()[up][decided] > 0)
        ),
    }


def turn_limit_metrics(df, limit_deg: float) -> dict:
    """How often the turn law asked for its whole lean limit `limit_deg` (deg;
    steering.predictive.turn_lean_max_deg): the fraction of the samples up to a topple
    from the first decision on whose plan_turn_lean is at +-limit_deg (or past it, by
    the rate's lean with command_rate_outside_limit). There the loop was asked to turn
    as fast as the limit lets it, so what it asked for did not follow the heading error
    any more."""
    fell, when = toppled(df)
    up = (df.t < when).to_numpy() if fell else np.ones(len(df), bool)
    decided = up & (df.plan_cost.to_numpy() > 0)
    at_limit = np.abs(df.plan_turn_lean.to_numpy()) >= limit_deg * (1 - 1e-9)
    return {"turn_lean_at_limit": float(np.mean(at_limit[decided])) if decided.any() else 0.0}


def turn_fit(df, slope_deg: float, after: float = 1.5, window: int = 31) -> dict:
    """How the loop's turn follows its lean: the least-squares fit, over t >= `after` s
    (up to a topple), of the turn rate r (deg/s, the Savitzky-Golay slope of the
    unwrapped heading over `window` samples) = a lean + b lean rate + c sin(heading)
    + d (lean in deg from the slope's normal, lean rate deg/s). If the loop turns by its
    lean from the VERTICAL, about lean + slope x sin(heading) (deg), c / a is the slope
    (`slope_deg`, reported beside it). Returns a (1/s), b, c (deg/s), d (deg/s), R^2 and
    c / a (deg); NaN with fewer than 2 windows of samples."""
    fell, when = toppled(df)
    keep = (df.t >= after) & ((df.t < when) if fell else True)
    t = df.t.to_numpy()[keep]
    keys = ("turn_per_lean", "turn_per_lean_rate", "turn_per_sin_heading", "turn_offset")
    if len(t) < 2 * window:
        return {f"fit_{k}": math.nan for k in (*keys, "r2", "lean_shift_deg")} | {
            "fit_slope_deg": slope_deg
        }
    dt = float(np.median(np.diff(t)))
    lean = df.lean_deg.to_numpy()[keep]
    heading = np.degrees(np.unwrap(np.radians(df.heading_deg.to_numpy()[keep])))
    rate = savgol_filter(heading, window, 2, deriv=1, delta=dt)
    lean_rate = savgol_filter(lean, window, 2, deriv=1, delta=dt)
    A = np.column_stack([lean, lean_rate, np.sin(np.radians(heading)), np.ones_like(lean)])
    coef = np.linalg.lstsq(A, rate, rcond=None)[0]
    r2 = 1.0 - np.var(rate - A @ coef) / np.var(rate)
    out = {f"fit_{k}": float(c) for k, c in zip(keys, coef)}
    return out | {
        "fit_r2": float(r2),
        "fit_lean_shift_deg": float(coef[2] / coef[0]),
        "fit_slope_deg": slope_deg,
    }
