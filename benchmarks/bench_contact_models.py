"""The paper scenario under each ground contact model (Drake point, Drake
hydroelastic, the paper's law) and the paper's stiffness as printed: distance, spin,
L10 loads, penetration and cost (wall time per simulated second); per run also the
distance at half time, when the lean first passes 15 deg and the spin over the first
and last second; and the paper's law under the bare clamp (`clamp_paper`), the actuator
before issue 13."""

from __future__ import annotations

from pathlib import Path

from cobra_drake.config import load_scenario
from cobra_drake.run.runner import run_scenario
from cobra_drake.studies.contact_comparison import compare

REPO_ROOT = Path(__file__).resolve().parents[1]

SCENARIOS = REPO_ROOT / "scenarios"
KEYS = (
    "downhill_distance",
    "mean_speed",
    "mean_spin_rate",
    "peak_fn_L10",
    "mean_fn_L10",
    "mean_contact_duration",
    "max_penetration",
    "max_tilt_deg",
    "wall_time",
    "realtime_factor",
    "integrator",
)


def _timeline(result, at: float) -> dict:
    """From a run's time series: the downhill distance at `at` s, the first time the
    lean passes 15 deg (None if never) and the spin over the first and last second."""
    import numpy as np

    df = result.timeseries
    t = df["t"].to_numpy()
    over = np.flatnonzero(np.abs(df["tilt_deg"].to_numpy()) > 15.0)
    return {
        f"downhill_at_{at:g}s": float(np.interp(at, t, df["downhill"].to_numpy())),
        "lean_past_15deg_s": float(t[over[0]]) if over.size else None,
        "spin_first_second": float(df["spin"][t <= t[0] + 1.0].mean()),
        "spin_last_second": float(df["spin"][t >= t[-1] - 1.0].mean()),
    }


def _law_log_period(duration: float, quick: bool) -> dict:
    """The paper's law's downhill distance after `duration` s at the scenario's CENIC
    accuracy 1e-3 and at 1e-4, logging (and so stopping the simulator) every 1 and
    0.5 ms: whether the run is converged in the bound the log puts on the step; and
    Drake point contact's over the same time."""
    from cobra_drake.studies.contact_comparison import config_for

    quiet = [f"duration={duration}", "output.recording=false", "output.figures=false"]
    quiet.append("observer.enabled=false")
    out = {}
    for accuracy in (1e-3,) if quick else (1e-3, 1e-4):
        row = {}
        for log in (1e-3, 5e-4):
            c = load_scenario(SCENARIOS / "paper_tumble.yaml", [*quiet, f"output.log_period={log}"])
            c = config_for(c, "paper")
            c.integrator.accuracy = accuracy
            row[f"log_{log:g}"] = run_scenario(c, record=False).summary["downhill_distance"]
        out[f"accuracy_{accuracy:g}"] = row
    point = load_scenario(SCENARIOS / "paper_tumble.yaml", quiet)
    out["point"] = run_scenario(point, record=False).summary["downhill_distance"]
    return out


def run(quick: bool = False) -> dict:
    duration = 0.2 if quick else 10.0
    at = duration / 2
    config = load_scenario(SCENARIOS / "paper_tumble.yaml", [f"duration={duration}"])
    config.output.figures = False
    comparison = compare(config)
    models = {row["model"]: {k: row[k] for k in KEYS} for _, row in comparison.table.iterrows()}
    for model, result in comparison.results.items():
        models[model].update(_timeline(result, at))
    paper = load_scenario(SCENARIOS / "paper_ground.yaml", [f"duration={duration}"])
    paper.output.figures = False
    sunk_run = run_scenario(paper, record=False)
    sunk = sunk_run.summary
    # The paper's law (measured preset) under the bare clamp, the actuator before issue 13
    clamp = load_scenario(
        SCENARIOS / "paper_tumble.yaml",
        [f"duration={duration}", "model.actuator.preset=clamp"],
    )
    clamp.output.figures = False
    clamp_law = compare(clamp, models=("paper",))
    (row,) = [r for _, r in clamp_law.table.iterrows()]
    out = {
        "duration_s": duration,
        "law_log_period": _law_log_period(0.1 if quick else 1.0, quick),
        "models": models,
        "downhill_spread": comparison.downhill_spread(),
        "paper_preset": {
            **{
                k: sunk[k]
                for k in (
                    "downhill_distance",
                    "mean_spin_rate",
                    "max_penetration",
                    "max_tilt_deg",
                    "wall_time",
                )
            },
            **_timeline(sunk_run, at),
        },
        "clamp_paper": {
            **{k: row[k] for k in KEYS},
            **_timeline(clamp_law.results["paper"], at),
        },
    }
    if not quick:
        check(out)
    return out


def check(out: dict) -> None:
    """What the docs conclude from this comparison (The paper's ground model), in full
    mode: every model completes 10 s; hydroelastic contact, softer at the vertex impacts,
    rolls further and spins faster than point contact; point contact and the paper's law
    (the same stiffness and damping) agree within 10 % on the distance at 5 s and 10 s
    and stay upright with the gearmotor; the law's 1 s distance moves by less than 1 %
    when the log period (the bound on its step) is halved; the paper's stiffness as
    printed sinks the loop by decimetres (> 0.3 m) while its spin rises (the last
    second's over three times the first's), the measured preset keeps it within 5 mm;
    under the bare clamp the law's lean grows past 15 deg."""
    m = out["models"]
    assert m["hydroelastic"]["downhill_distance"] > m["point"]["downhill_distance"], m
    assert m["hydroelastic"]["mean_spin_rate"] > m["point"]["mean_spin_rate"], m
    for key in ("downhill_at_5s", "downhill_distance"):
        point, law = m["point"][key], m["paper"][key]
        assert abs(law - point) / point < 0.10, (key, point, law)
    assert m["point"]["max_tilt_deg"] < 1.0 and m["paper"]["max_tilt_deg"] < 1.0, m
    for accuracy, row in out["law_log_period"].items():
        if accuracy.startswith("accuracy_"):
            coarse, fine = row["log_0.001"], row["log_0.0005"]
            assert abs(fine - coarse) / coarse < 0.01, (accuracy, row)
    assert m["paper"]["max_penetration"] < 5e-3, m["paper"]
    preset = out["paper_preset"]
    assert preset["max_penetration"] > 0.3, preset
    assert preset["spin_last_second"] > 3 * preset["spin_first_second"], preset
    assert out["clamp_paper"]["lean_past_15deg_s"] is not None, out["clamp_paper"]
