"""`compare-contact` and the three ground models on the paper scenario (short runs).

Stated tolerances, on the first second of the paper scenario (10 deg, 4 rad/s start):
the paper's law with its measured defaults (same stiffness and damping as Drake's
point contact) and Drake point contact roll the same distance within 10 % (the law's
run at accuracy 1e-3 moves by 6 % when its step bound is halved: docs/ground-models.md); Drake
hydroelastic contact (a compliant 5 MPa ground under rigid shells: a contact patch,
not points) loses less energy at each vertex impact and rolls further, within 20 %
of the others (docs/ground-models.md has the 10 s numbers).
"""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cobra_drake.cli.main import main
from cobra_drake.config import ModelConfig
from cobra_drake.robot.model import total_mass

REPO_ROOT = Path(__file__).resolve().parents[1]

SCENARIOS = REPO_ROOT / "scenarios"


@pytest.fixture(scope="module")
def comparison_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    code = main(
        [
            "compare-contact",
            str(SCENARIOS / "paper_tumble.yaml"),
            "--out",
            str(out),
            "--set",
            "duration=1.0",
            "--set",
            "output.log_period=0.0005",
            "--no-recording",
        ]
    )
    assert code == 0
    return out


def test_compare_contact_writes_the_table_figures_and_runs(comparison_dir):
    table = pd.read_csv(comparison_dir / "comparison.csv")
    assert list(table["model"]) == ["point", "hydroelastic", "paper"]
    for column in (
        "downhill_distance",
        "mean_speed",
        "mean_spin_rate",
        "peak_fn_L10",
        "mean_fn_L10",
        "mean_contact_duration",
        "max_penetration",
        "wall_time",
    ):
        assert table[column].notna().all(), column
    assert not table["diverged"].any()
    # In 1 s no model has L10 on the ground yet (it first lands near 1.26 s): every
    # model says so, while other modules carry impacts of hundreds of newtons.
    assert (table["peak_fn_L10"] == 0).all()
    for model in ("point", "hydroelastic", "paper"):
        df = pd.read_csv(comparison_dir / model / "timeseries.csv")
        assert df[[f"fn_L{i:02d}" for i in range(1, 13)]].max().max() > 200, model
    assert (comparison_dir / "figures" / "compare_J10_L10.png").stat().st_size > 10_000
    durations = pd.read_csv(comparison_dir / "contact_durations.csv", index_col="module")
    assert list(durations.columns) == ["point", "hydroelastic", "paper"]
    assert (durations.to_numpy() <= 1.0 + 1e-9).all()
    assert "Spread of downhill distance" in (comparison_dir / "comparison.md").read_text()
    for model in ("point", "hydroelastic", "paper"):
        summary = json.loads((comparison_dir / model / "summary.json").read_text())
        assert summary["contact_model"] == model
        assert (comparison_dir / model / "timeseries.csv").is_file()
        assert (
            comparison_dir / model / "figures" / "torque_and_ground_force_J10_L10.png"
        ).is_file()
    assert "cenic" in table.loc[table.model == "paper", "integrator"].item()


def test_the_three_models_agree_on_downhill_distance(comparison_dir):
    table = pd.read_csv(comparison_dir / "comparison.csv").set_index("model")
    d = table["downhill_distance"]
    assert d.min() > 1.0  # m in 1 s: all three roll
    assert abs(d["paper"] - d["point"]) / d["point"] < 0.10
    assert (d.max() - d.min()) / d.mean() < 0.20
    # Peak loads are of the same order (the same stiffness: point and the paper's law).
    assert table["max_penetration"]["paper"] < 2 * table["max_penetration"]["point"] + 1e-3


def test_every_model_balances_momentum_along_the_ground_normal(comparison_dir):
    """The normal forces' impulse equals M g cos(slope) T plus the change of the CoM's
    momentum along the normal (friction has no normal component), for every model;
    the paper's law never pulls. The impulse is integrated from the log samples, so
    the log is at 0.5 ms: at 1 ms, sampling the paper's law's impact peaks (a few ms
    long, under CENIC's variable steps) misses 5 % of the impulse."""
    mass = total_mass(ModelConfig())
    slope = math.radians(10.0)
    n = np.array([math.sin(slope), 0.0, math.cos(slope)])  # ground normal, world
    for model in ("point", "hydroelastic", "paper"):
        df = pd.read_csv(comparison_dir / model / "timeseries.csv")
        df = df[df["t"] > 0.1]  # after the landing
        fn = df[[f"fn_L{i:02d}" for i in range(1, 13)]].sum(axis=1).to_numpy()
        t = df["t"].to_numpy()
        impulse = np.trapezoid(fn, t)
        v_n = df[["vcom_x", "vcom_y", "vcom_z"]].to_numpy() @ n
        expected = mass * 9.81 * math.cos(slope) * (t[-1] - t[0]) + mass * (v_n[-1] - v_n[0])
        assert impulse == pytest.approx(expected, rel=0.03), model
        if model == "paper":
            assert (fn >= 0).all()


def test_paper_scenario_writes_every_output(tmp_path):
    """The paper's preset and integration settings: it sinks, completes, and writes
    what every simulation writes, recording included."""
    out = tmp_path / "paper"
    assert (
        main(
            [
                "simulate",
                str(SCENARIOS / "paper_ground.yaml"),
                "--out",
                str(out),
                "--set",
                "duration=0.3",
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["contact_model"] == "paper" and not summary["diverged"]
    for name in (
        "timeseries.csv",
        "scenario.yaml",
        "recording.html",
        "figures/torque_and_ground_force_J10_L10.png",
        "figures/rolling.png",
    ):
        assert (out / name).is_file(), name
    df = pd.read_csv(out / "timeseries.csv")
    assert df[[f"fn_L{i:02d}" for i in range(1, 13)]].to_numpy().max() > 1.0
    assert df[["grf_x", "grf_y", "grf_z"]].abs().to_numpy().max() > 1.0


def test_compare_contact_rejects_an_unknown_model(tmp_path, capsys):
    code = main(
        [
            "compare-contact",
            str(SCENARIOS / "paper_tumble.yaml"),
            "--out",
            str(tmp_path),
            "--models",
            "point,soft",
        ]
    )
    assert code == 2
    assert "unknown 'soft'" in capsys.readouterr().err


def test_paper_law_with_a_discrete_plant_is_a_config_error(tmp_path, capsys):
    code = main(
        [
            "simulate",
            str(SCENARIOS / "paper_tumble.yaml"),
            "--out",
            str(tmp_path),
            "--set",
            "contact.model=paper",
        ]
    )
    assert code == 2
    assert "integrator.scheme: cenic" in capsys.readouterr().err
