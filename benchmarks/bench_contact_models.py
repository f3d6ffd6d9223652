"""The paper scenario under each ground contact model (Drake point, Drake
hydroelastic, the paper's law) and the paper's stiffness as printed: distance, spin,
L10 loads, penetration and cost (wall time per simulated second)."""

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


def run(quick: bool = False) -> dict:
    duration = 0.2 if quick else 10.0
    config = load_scenario(SCENARIOS / "paper_tumble.yaml", [f"duration={duration}"])
    config.output.figures = False
    comparison = compare(config)
    models = {row["model"]: {k: row[k] for k in KEYS} for _, row in comparison.table.iterrows()}
    paper = load_scenario(SCENARIOS / "paper_ground.yaml", [f"duration={duration}"])
    paper.output.figures = False
    sunk = run_scenario(paper, record=False).summary
    out = {
        "duration_s": duration,
        "models": models,
        "downhill_spread": comparison.downhill_spread(),
        "paper_preset": {
            k: sunk[k]
            for k in (
                "downhill_distance",
                "mean_spin_rate",
                "max_penetration",
                "max_tilt_deg",
                "wall_time",
            )
        },
    }
    if not quick:
        check(out)
    return out


def check(out: dict) -> None:
    """What the README concludes from this comparison (The paper's ground model), in full
    mode: every model completes 10 s; hydroelastic contact, softer at the vertex impacts,
    rolls further and spins faster than point contact; the paper's stiffness as printed
    sinks the loop by decimetres (> 0.3 m), the measured preset keeps it within 5 mm."""
    m = out["models"]
    assert m["hydroelastic"]["downhill_distance"] > m["point"]["downhill_distance"], m
    assert m["hydroelastic"]["mean_spin_rate"] > m["point"]["mean_spin_rate"], m
    assert m["paper"]["max_penetration"] < 5e-3, m["paper"]
    assert out["paper_preset"]["max_penetration"] > 0.3, out["paper_preset"]
