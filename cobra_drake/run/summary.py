"""The run's key numbers (summary.json): the station's, then each add-on's."""

from __future__ import annotations

import numpy as np
import pandas as pd

from cobra_drake.robot.model import JOINT_NAMES


def lean_growth(
    df: pd.DataFrame, start: float = 1.0, max_tilt_deg: float = 20.0, smooth: float = 0.5
) -> dict:
    """How the loop's lean grows or decays: the exponential rate (1/s) of its |tilt|,
    smoothed over `smooth` s (the impacts shake it at every sixth of a turn), fitted by
    least squares on the log from `start` s until |tilt| first passes `max_tilt_deg`
    (the linear regime), and the mean spin (rad/s) over the same window. NaN when the
    window is shorter than 1 s."""
    t, tilt, spin = (df[c].to_numpy() for c in ("t", "tilt_deg", "spin"))
    nan = {
        "lean_growth_rate": float("nan"),
        "lean_window_start": float("nan"),
        "lean_window_end": float("nan"),
        "spin_in_lean_window": float("nan"),
    }
    over = np.flatnonzero((t >= start) & (np.abs(tilt) > max_tilt_deg))
    end = t[over[0]] if over.size else t[-1] if len(t) else 0.0
    window = (t >= start) & (t <= end)
    if end - start < 1.0 or window.sum() < 10:
        return nan
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(smooth / dt)))
    smoothed = np.convolve(np.abs(tilt), np.ones(k) / k, mode="same")
    w = window & (smoothed > 0)
    rate = float(np.polyfit(t[w], np.log(smoothed[w]), 1)[0])
    return {
        "lean_growth_rate": rate,
        "lean_window_start": float(start),
        "lean_window_end": float(end),
        "spin_in_lean_window": float(spin[window].mean()),
    }


def integrator_text(config) -> str:
    """How time advanced, in words."""
    i = config.integrator
    if i.scheme == "discrete":
        return f"discrete {i.discrete_contact_approximation}, time_step {i.time_step} s"
    return f"cenic, accuracy {i.accuracy}, max step {i.max_step} s"


def summarize(station, root, df: pd.DataFrame, wall_time: float, error: str | None) -> dict:
    """The run's key numbers (SI units; angles in degrees where named).
    `max_posture_error_deg` is measured against the set-points the controller was given
    (logged), skipping the first 0.2 s while the controller takes up the landing."""
    config = station.config
    sim_time = float(df["t"].iloc[-1]) if len(df) else 0.0
    q = df[[f"q_{j}" for j in JOINT_NAMES]].to_numpy()
    q_desired = station.log_data("setpoint_log", root, len(df))[: len(JOINT_NAMES)].T
    posture_error = np.abs(q - q_desired)
    settled = df["t"].to_numpy() >= min(0.2, sim_time)
    max_tilt = float(np.abs(df["tilt_deg"]).max())
    summary = {
        "scenario": config.name,
        "simulated_time": sim_time,
        "wall_time": wall_time,
        "realtime_factor": sim_time / wall_time if wall_time > 0 else float("nan"),
        "downhill_distance": float(df["downhill"].iloc[-1]),
        "mean_speed": float(df["downhill"].iloc[-1] / sim_time) if sim_time > 0 else 0.0,
        "mean_spin_rate": float(df["spin"].mean()),
        "max_tilt_deg": max_tilt,
        "toppled": bool(max_tilt > config.output.topple_tilt_deg),
        "max_latch_error": float(df["latch_error"].max()),
        "max_penetration": float(df["penetration"].max()),  # m, the deepest lowest point
        "max_posture_error_deg": float(np.degrees(posture_error[settled].max()))
        if settled.any()
        else 0.0,
        "max_abs_torque": float(np.abs(df[[f"tau_{j}" for j in JOINT_NAMES]].to_numpy()).max()),
        "posture_closure_error": station.posture.position_error,
        "contact_model": config.contact.model,
        "integrator": integrator_text(config),
        **lean_growth(df),
        "addons": [a.name for a in station.addons],
        "diverged": error is not None,
        "error": error,
    }
    for addon in station.addons:
        summary.update(addon.summary(station, root, df))
    return summary
