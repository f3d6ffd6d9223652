"""One scenario under each ground contact model: Drake point contact, Drake
hydroelastic contact and the paper's law (systems/paper_ground.py).

`compare(config)` runs them and returns the runs and a table; `write_comparison`
writes the table (comparison.csv, comparison.md, contact_durations.csv), the overlaid
figures of the J10 torque and the L10 forces, and each run's own outputs.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cobra_drake.config import CONTACT_MODELS, ScenarioConfig
from cobra_drake.errors import ConfigError
from cobra_drake.kinematics import depths
from cobra_drake.robot.model import MODULE_NAMES, modules
from cobra_drake.robot.state_kinematics import state_kinematics
from cobra_drake.run.runner import run_scenario

MODELS = CONTACT_MODELS  # ("point", "hydroelastic", "paper")
LABELS = {"point": "Drake point", "hydroelastic": "Drake hydroelastic", "paper": "paper's law"}


def config_for(config: ScenarioConfig, model: str, integrator: str = "scenario") -> ScenarioConfig:
    """A copy of `config` with `contact.model = model`. The paper's law needs CENIC
    (continuous plant, error control), so it gets `integrator.scheme: cenic` with the
    scenario's `accuracy` and `max_step`; with `integrator="cenic"` every model does."""
    if model not in MODELS:
        raise ConfigError(f"contact model: unknown '{model}' (choose from {', '.join(MODELS)})")
    if integrator not in ("scenario", "cenic"):
        raise ConfigError(f"integrator: unknown '{integrator}' (choose from scenario, cenic)")
    c = copy.deepcopy(config)
    c.contact.model = model
    if model == "paper" or integrator == "cenic":
        c.integrator.scheme = "cenic"
    c.name = f"{config.name}[{model}]"
    c.validate()
    return c


def penetration(result) -> np.ndarray:
    """Depth (m, >= 0) of each module's lowest point below the ground plane, one row per
    log sample: the same geometric measure for every contact model."""
    station = result.station
    kin = state_kinematics(station.plant, station.instance, result.states.T)
    mods = modules(result.config.model)
    lengths = np.array([m.length for m in mods])
    radii = np.array([m.diameter / 2 for m in mods])
    return depths(
        kin.long_axes,
        kin.positions,
        lengths,
        radii,
        station.X_WG.rotation().col(2),
        station.X_WG.translation(),
    )


def contacts(df: pd.DataFrame, module: str, threshold: float = 0.0) -> tuple[float, int]:
    """(total time in contact, s; number of separate contacts) of `module`, counting a
    log sample as contact when its normal force exceeds `threshold` N."""
    t = df["t"].to_numpy()
    touching = df[f"fn_{module}"].to_numpy() > threshold
    if len(t) < 2:
        return 0.0, 0
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    starts = np.count_nonzero(np.diff(np.concatenate([[0], touching.astype(int)])) == 1)
    return float(dt[touching].sum()), int(starts)


def metrics(result, module: str = "L10") -> dict:
    """The comparison's numbers for one run (SI units)."""
    df, s = result.timeseries, result.summary
    fn = df[f"fn_{module}"].to_numpy()
    time_in_contact, count = contacts(df, module)
    depth = penetration(result) if result.states is not None else np.full((1, 1), np.nan)
    durations = [contacts(df, m) for m in MODULE_NAMES]
    events = sum(c for _, c in durations)
    return {
        "model": result.config.contact.model,
        "integrator": s["integrator"],
        "simulated_time": s["simulated_time"],
        "downhill_distance": s["downhill_distance"],
        "mean_speed": s["mean_speed"],
        "mean_spin_rate": s["mean_spin_rate"],
        f"peak_fn_{module}": float(fn.max()),
        f"mean_fn_{module}": float(fn.mean()),  # time average over the run
        f"mean_fn_{module}_in_contact": float(fn[fn > 0].mean()) if (fn > 0).any() else 0.0,
        f"contacts_{module}": count,
        "mean_contact_duration": (sum(d for d, _ in durations) / events) if events else 0.0,
        "max_penetration": float(np.nanmax(depth)),
        "max_tilt_deg": s["max_tilt_deg"],
        "wall_time": s["wall_time"],
        "realtime_factor": s["realtime_factor"],
        "diverged": s["diverged"],
        "error": s["error"],
    }


def contact_durations(results: dict) -> pd.DataFrame:
    """Total time in contact (s) per module (rows) and model (columns)."""
    return pd.DataFrame(
        {
            model: [contacts(r.timeseries, m)[0] for m in MODULE_NAMES]
            for model, r in results.items()
        },
        index=MODULE_NAMES,
    )


@dataclass
class Comparison:
    """The runs (by model), the table (one row per model) and the durations table."""

    results: dict
    table: pd.DataFrame
    durations: pd.DataFrame

    def downhill_spread(self) -> float:
        """(max - min) / mean of the downhill distances of the runs that finished."""
        d = self.table.loc[~self.table["diverged"], "downhill_distance"].to_numpy()
        return float((d.max() - d.min()) / d.mean()) if len(d) else float("nan")


def compare(
    config: ScenarioConfig,
    models=MODELS,
    integrator: str = "scenario",
    record: bool = False,
    progress=None,
) -> Comparison:
    """Runs `config` under each contact model in `models`. `progress(model, config)`,
    if given, is called before each run."""
    configs = {model: config_for(config, model, integrator) for model in models}  # checks first
    results = {}
    for model, c in configs.items():
        if progress:
            progress(model, c)
        results[model] = run_scenario(c, record=record)
    table = pd.DataFrame([metrics(r) for r in results.values()])
    return Comparison(results, table, contact_durations(results))


# ---------------------------------------------------------------- output


def markdown_table(table: pd.DataFrame) -> str:
    """The table as GitHub markdown, numbers to 4 significant digits."""

    def fmt(v):
        if isinstance(v, (float, np.floating)):
            return f"{v:.4g}"
        return "" if v is None else str(v)

    cols = [c for c in table.columns if c != "error"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(row[c]) for c in cols) + " |" for _, row in table.iterrows()]
    return "\n".join(lines) + "\n"


def plot_overlay(results: dict, path, joint: str = "J10", module: str = "L10"):
    """J10 torque, L10 normal force and L10 friction magnitude of every run, overlaid:
    around one contact of `module` (left; that of the first run) and the whole run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cobra_drake.run.figures import contact_period, save_figure

    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex="col")
    first = next(iter(results.values())).timeseries
    window = contact_period(first, module)
    rows = [
        (f"tau_{joint}", f"{joint} torque (N m)"),
        (f"fn_{module}", f"normal force on {module} (N)"),
        (f"ft_{module}", f"friction on {module} (N)"),
    ]
    for col, span in enumerate([window, None]):
        for model, r in results.items():
            d = r.timeseries
            if span is not None:
                d = d[(d.t >= span[0]) & (d.t <= span[1])]
            for row, (name, _) in enumerate(rows):
                axes[row, col].plot(d.t, d[name], label=LABELS.get(model, model), alpha=0.8)
        for row, (_, label) in enumerate(rows):
            axes[row, col].set_ylabel(label)
            axes[row, col].grid(alpha=0.3)
        axes[-1, col].set_xlabel("time (s)")
    axes[0, 0].set_title("one contact period" if window else f"{module} never touches")
    axes[0, 1].set_title("whole run")
    axes[0, 1].legend(loc="upper right")
    fig.tight_layout()
    return save_figure(fig, path)


def write_comparison(comparison: Comparison, out_dir, runs: bool = True) -> dict[str, Path]:
    """Writes comparison.csv, comparison.md, contact_durations.csv,
    figures/compare_J10_L10.png and (with `runs`) each run's outputs in <model>/."""
    from cobra_drake.run.outputs import write_run

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "table": out / "comparison.csv",
        "markdown": out / "comparison.md",
        "durations": out / "contact_durations.csv",
    }
    comparison.table.to_csv(paths["table"], index=False, float_format="%.6g")
    spread = comparison.downhill_spread()
    paths["markdown"].write_text(
        markdown_table(comparison.table)
        + f"\nSpread of downhill distance (max - min) / mean: {spread:.1%}\n\n"
        + "Time in contact per module (s):\n\n"
        + markdown_table(comparison.durations.reset_index(names="module"))
    )
    comparison.durations.to_csv(paths["durations"], index_label="module", float_format="%.6g")
    paths["figure"] = plot_overlay(comparison.results, out / "figures" / "compare_J10_L10.png")
    if runs:
        for model, r in comparison.results.items():
            write_run(r, out / model)
    return paths
