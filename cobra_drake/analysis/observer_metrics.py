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

from cobra_drake.model import MODULE_NAMES
from cobra_drake.systems import contact_forces as CF
from cobra_drake.systems import observers as OB

XYZ = "xyz"
# The hexagon's sides, as 1-based module numbers (README, "The latch and the closed hexagon").
HEXAGON_SIDES = [(2, 3), (4, 5), (6, 7), (8, 9), (10, 11), (12, 1)]
SIDE_OF_MODULE = {m: s for s, side in enumerate(HEXAGON_SIDES) for m in side}


def _velocity_names(plant, instance) -> list[str]:
    prefix = plant.GetModelInstanceName(instance) + "_"
    return [n.removeprefix(prefix) for n in plant.GetVelocityNames()]


def observer_columns(parts, root, n: int, columns: dict, seen) -> dict:
    """The observers' columns of `simulate.timeseries` (empty if the diagram has none),
    given the first `n` log samples, the truth columns already built and `seen`, the
    kinematics of the state the observers saw (CoM (n, 3), module centres and axes
    (n, 12, 3)), from which the centroidal observer's geometry is computed:
    est_grf_x/y/z (N) and est_moment_x/y/z (N m, about the CoM): the estimated contact
    wrench; true_moment_x/y/z, the true one about the CoM; est_cop_x/y/z (m, NaN without
    contact); est_contact_module and true_contact_module (1..12, 0 for none; the true
    one carries the largest normal force); with the joint-space observer, gm_est_<v>
    and gm_true_<v> per generalised velocity v (the estimate and the plant's
    generalised contact forces)."""
    diagram = parts.diagram
    if not diagram.HasSubsystemNamed("observer_log"):
        return {}
    out = {}
    est = diagram.GetSubsystemByName("observer_log").FindLog(root).data()[:, :n]
    observer = diagram.GetSubsystemByName("centroidal_observer")
    threshold = observer.contact_threshold
    cop, module = observer.estimates_from(est.T, *seen)
    for i, a in enumerate(XYZ):
        out[f"est_grf_{a}"] = est[OB.FORCE][i]
    for i, a in enumerate(XYZ):
        out[f"est_moment_{a}"] = est[OB.MOMENT][i]
    force = np.column_stack([columns[f"grf_{a}"] for a in XYZ])
    com = np.column_stack([columns[f"com_{a}"] for a in XYZ])
    contact = diagram.GetSubsystemByName("contact_log").FindLog(root).data()[:, :n]
    true_moment = contact[CF.MOMENT].T - np.cross(com, force)
    for i, a in enumerate(XYZ):
        out[f"true_moment_{a}"] = true_moment[:, i]
    for i, a in enumerate(XYZ):
        out[f"est_cop_{a}"] = cop[:, i]
    fn = contact[CF.FN]
    out["est_contact_module"] = module.astype(int)
    out["true_contact_module"] = np.where(fn.max(axis=0) > threshold, fn.argmax(axis=0) + 1, 0)
    if diagram.HasSubsystemNamed("gm_observer_log"):
        names = _velocity_names(parts.plant, parts.instance)
        gm = diagram.GetSubsystemByName("gm_observer_log").FindLog(root).data()[:, :n]
        truth = diagram.GetSubsystemByName("generalized_contact_log").FindLog(root).data()[:, :n]
        for i, name in enumerate(names):
            out[f"gm_est_{name}"] = gm[i]
        for i, name in enumerate(names):
            out[f"gm_true_{name}"] = truth[i]
    return out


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


def contact_metrics(df: pd.DataFrame, n_ground, threshold: float = 2.0,
                    skip: float = 0.0) -> dict:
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
        if len(t) else float("nan"),
        "cop_error_median": float(np.percentile(err, 50, method="higher")) if err.size else float("nan"),
        "cop_error_p95": float(np.percentile(err, 95, method="higher")) if err.size else float("nan"),
        "cop_missing": float(np.mean(~np.isfinite(err))) if err.size else float("nan"),
        "module_correct": float(named[c].mean()) if c.any() else float("nan"),
        "module_correct_single_side": float(named[single].mean()) if single.any() else float("nan"),
        "module_is_largest": float((est_module[c] == df["true_contact_module"].to_numpy()[c]).mean())
        if c.any() else float("nan"),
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
    return {"samples": int(on.sum()),
            "generalized_rel_rms": _rel_rms(est[on], true[on]),
            "joint_rel_rms": _rel_rms(est[on][:, joints], true[on][:, joints])}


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
        out.append({
            "start": kick.start, "duration": kick.duration, "magnitude": kick.magnitude,
            "applied_impulse": impulse, "applied_peak": float(applied.max()),
            "estimated_impulse": float(seen @ dt[w]),
            "estimated_peak": float(seen.max()),
            "impulse_rel_error": float(abs(seen @ dt[w] - impulse) / impulse),
            "peak_rel_error": float(abs(seen.max() - applied.max()) / applied.max()),
            "total_force_impulse": float(total_seen @ dt[w]),
            "ground_impulse_along_kick": float((F[w] @ d) @ dt[w]),
        })
    return out


# ---------------------------------------------------------------- runs

def run_observed(config, latched: bool = True):
    """Runs a scenario headless like `simulate.run_scenario` (no recording) and returns
    its RunResult; `latched=False` opens the head-tail latch at t = 0 (the open chain
    the joint-space observer is meant for; the posture controller still holds the
    hexagon's joint angles)."""
    import time

    from cobra_drake.diagram import build_tumbling_parts, set_initial_state
    from cobra_drake.simulate import RunResult, make_simulator, summarize, timeseries

    parts = build_tumbling_parts(config)
    simulator = make_simulator(config, parts.diagram)
    root = simulator.get_mutable_context()
    plant_context = parts.plant.GetMyMutableContextFromRoot(root)
    set_initial_state(config, parts, plant_context)
    parts.plant.SetConstraintActiveStatus(plant_context, parts.latch_id, latched)
    monitor = parts.diagram.GetSubsystemByName("divergence_monitor")
    error = None
    wall = time.perf_counter()
    try:
        simulator.Initialize()
        simulator.AdvanceTo(config.duration)
    except RuntimeError as e:
        error = monitor.message or f"solver failure at t = {root.get_time():.4f} s: {e}"
    wall = time.perf_counter() - wall
    df = timeseries(parts, root)
    return RunResult(config, df, summarize(config, parts, df, wall, error), None, error, parts)


def observe(config, latched: bool = True, skip: float = 0.0):
    """Runs `config` with its observers and scores them. Returns (RunResult, metrics):
    metrics has "settings" (the observer config), "contact" (`contact_metrics`),
    "generalized" (`generalized_metrics`), "kicks" (`kick_metrics`) and "latched"."""
    import dataclasses

    result = run_observed(config, latched=latched)
    df = result.timeseries
    n = result.parts.X_WG.rotation().col(2)
    threshold = config.observer.contact_threshold
    metrics = {
        "scenario": config.name,
        "latched": latched,
        "simulated_time": result.summary["simulated_time"],
        "settings": dataclasses.asdict(config.observer),
        "contact": contact_metrics(df, n, threshold, skip),
        "generalized": generalized_metrics(df[df["t"] >= skip]),
        "kicks": kick_metrics(df, config.kicks, skip),
        "wall_time": result.summary["wall_time"],
    }
    return result, metrics
