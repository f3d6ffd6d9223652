"""How well the momentum observers estimate the contact: log columns and metrics.

Ground truth is the plant's own contact (systems/contact_forces.py): the total ground
force `grf_*`, its normal-force-weighted contact point `cop_*` and the normal force
per module `fn_Lxx`. A sample is "in contact" when the true normal force exceeds the
observer's `contact_threshold`.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from cobra_drake.robot.model import MODULE_NAMES

XYZ = "xyz"
# The hexagon's sides, as 1-based module numbers (docs/model.md).
HEXAGON_SIDES = [(2, 3), (4, 5), (6, 7), (8, 9), (10, 11), (12, 1)]
SIDE_OF_MODULE = {m: s for s, side in enumerate(HEXAGON_SIDES) for m in side}


# ---------------------------------------------------------------- metrics


def _rel_rms(est: np.ndarray, true: np.ndarray) -> float:
    """sqrt(sum |est - true|^2 / sum |true|^2) over rows."""
    den = float(np.sum(true**2))
    return math.sqrt(float(np.sum((est - true) ** 2)) / den) if den > 0 else float("nan")


def _window_means(values: np.ndarray, t: np.ndarray, window: float) -> np.ndarray:
    bins = np.floor((t - t[0]) / window + 1e-9).astype(int)
    sums = np.zeros((bins.max() + 1,) + values.shape[1:])
    np.add.at(sums, bins, values)
    return sums / np.bincount(bins)[:, None]


def contact_metrics(df: pd.DataFrame, n_ground, threshold: float = 2.0, skip: float = 0.0) -> dict:
    """Accuracy of the centroidal observer on a run's timeseries (SI units):

    - force_rel_rms: relative RMS error of the contact force over contact samples;
      moment_rel_rms the same for its moment about the CoM; force_rel_rms_10ms the
      same on 10 ms means of all samples (how well the impulse is tracked).
    - cop_error_median / cop_error_p95 (m): distance from the estimated to the true
      centre of pressure over contact samples (an estimate missing there counts as
      infinitely wrong); cop_missing: the fraction of them without an estimate.
    - module_correct: fraction of contact samples whose estimated module is touching
      (normal force > threshold); module_correct_single_side: the same over samples
      whose touching modules all lie on one hexagon side (the target);
      module_is_largest: fraction naming the module with the largest normal force.
    Samples before `skip` s are left out (e.g. the observer's start-up)."""
    df = df[df["t"] >= skip]
    t = df["t"].to_numpy()
    F = df[[f"grf_{a}" for a in XYZ]].to_numpy()
    F_est = df[[f"est_grf_{a}" for a in XYZ]].to_numpy()
    M = df[[f"true_moment_{a}" for a in XYZ]].to_numpy()
    M_est = df[[f"est_moment_{a}" for a in XYZ]].to_numpy()
    contact = F @ np.asarray(n_ground) > threshold
    fn = df[[f"fn_{m}" for m in MODULE_NAMES]].to_numpy()
    touching = fn > threshold
    est_module = df["est_contact_module"].to_numpy().astype(int)
    cop = df[[f"cop_{a}" for a in XYZ]].to_numpy()
    cop_est = df[[f"est_cop_{a}" for a in XYZ]].to_numpy()

    c = contact
    err = np.linalg.norm(cop_est[c] - cop[c], axis=1)
    err = np.where(np.isfinite(err), err, np.inf)
    named = np.zeros(len(df), dtype=bool)
    ok = est_module > 0
    named[ok] = touching[ok, est_module[ok] - 1]
    sides = [{SIDE_OF_MODULE[m + 1] for m in np.flatnonzero(row)} for row in touching]
    single = c & np.array([len(s) == 1 for s in sides])
    out = {
        "samples": int(len(df)),
        "contact_samples": int(c.sum()),
        "single_side_samples": int(single.sum()),
        "force_rel_rms": _rel_rms(F_est[c], F[c]),
        "moment_rel_rms": _rel_rms(M_est[c], M[c]),
        "force_rel_rms_10ms": _rel_rms(_window_means(F_est, t, 0.01), _window_means(F, t, 0.01))
        if len(t)
        else float("nan"),
        "cop_error_median": float(np.percentile(err, 50, method="higher"))
        if err.size
        else float("nan"),
        "cop_error_p95": float(np.percentile(err, 95, method="higher"))
        if err.size
        else float("nan"),
        "cop_missing": float(np.mean(~np.isfinite(err))) if err.size else float("nan"),
        "module_correct": float(named[c].mean()) if c.any() else float("nan"),
        "module_correct_single_side": float(named[single].mean()) if single.any() else float("nan"),
        "module_is_largest": float(
            (est_module[c] == df["true_contact_module"].to_numpy()[c]).mean()
        )
        if c.any()
        else float("nan"),
        "false_contact": float((est_module[~c] > 0).mean()) if (~c).any() else float("nan"),
    }
    return out


def generalized_metrics(df: pd.DataFrame, threshold: float = 1e-9) -> dict:
    """Accuracy of the joint-space observer against the plant's generalised contact
    forces: relative RMS error over samples where the truth is non-zero, for all
    velocities and for the joints alone."""
    est_cols = [c for c in df.columns if c.startswith("gm_est_")]
    if not est_cols:
        return {}
    true_cols = [c.replace("gm_est_", "gm_true_") for c in est_cols]
    est, true = df[est_cols].to_numpy(), df[true_cols].to_numpy()
    joints = [i for i, c in enumerate(est_cols) if c.startswith("gm_est_J")]
    on = np.linalg.norm(true, axis=1) > threshold
    return {
        "samples": int(on.sum()),
        "generalized_rel_rms": _rel_rms(est[on], true[on]),
        "joint_rel_rms": _rel_rms(est[on][:, joints], true[on][:, joints]),
    }


def kick_metrics(df: pd.DataFrame, kicks, skip: float = 0.0) -> list[dict]:
    """How the centroidal estimate shows each kick (meaningful when the kicks are not
    told to the observer). Over the kick's pulse: the applied impulse and peak (N s,
    N, from the kick_* columns); the estimate's excess over the true ground force
    along the kick's direction (the observer's view of the kick: est - true contact),
    its impulse and peak, and the relative errors; and the impulse of the true ground
    force along that direction (lateral friction resisting the kick), which an
    observer of the total wrench cannot tell apart from the kick."""
    t = df["t"].to_numpy()
    dt = np.gradient(t) if len(t) > 1 else np.ones_like(t)
    K = df[[f"kick_{a}" for a in XYZ]].to_numpy()
    F = df[[f"grf_{a}" for a in XYZ]].to_numpy()
    F_est = df[[f"est_grf_{a}" for a in XYZ]].to_numpy()
    out = []
    for kick in kicks:
        w = (t >= kick.start) & (t < kick.start + kick.duration) & (t >= skip)
        if not w.any() or kick.magnitude <= 0:
            continue
        total = K[w].sum(axis=0)
        d = total / np.linalg.norm(total)
        applied = K[w] @ d
        seen = (F_est[w] - F[w]) @ d
        total_seen = F_est[w] @ d
        impulse = float(applied @ dt[w])
        out.append(
            {
                "start": kick.start,
                "duration": kick.duration,
                "magnitude": kick.magnitude,
                "applied_impulse": impulse,
                "applied_peak": float(applied.max()),
                "estimated_impulse": float(seen @ dt[w]),
                "estimated_peak": float(seen.max()),
                "impulse_rel_error": float(abs(seen @ dt[w] - impulse) / impulse),
                "peak_rel_error": float(abs(seen.max() - applied.max()) / applied.max()),
                "total_force_impulse": float(total_seen @ dt[w]),
                "ground_impulse_along_kick": float((F[w] @ d) @ dt[w]),
            }
        )
    return out
