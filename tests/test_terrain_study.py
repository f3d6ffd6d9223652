"""The terrain study (cobra-drake terrain-study): its intervals against textbook
values, one toppling case, and a tiny grid end to end (resumed without rerunning)."""

import json

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import SCENARIOS

from cobra_drake.cli.main import main
from cobra_drake.studies import sweeps
from cobra_drake.studies.terrain_study import median_interval, run_terrain_case, wilson_interval


@pytest.mark.parametrize(
    "k, n, low, high",
    [
        # Newcombe (1998), Statistics in Medicine 17:857, Table I, method 3 (Wilson score).
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ],
)
def test_wilson_interval_matches_newcombe(k, n, low, high):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(low, abs=1e-4) and b == pytest.approx(high, abs=1e-4)


@pytest.mark.parametrize("n, j, k", [(10, 2, 9), (20, 6, 15), (50, 18, 33)])
def test_median_interval_is_the_textbook_order_statistics(n, j, k):
    """95 % distribution-free intervals for the median, x_(j) to x_(k) (1-based), as
    tabulated (e.g. Hollander & Wolfe, Nonparametric Statistical Methods)."""
    values = np.random.default_rng(1).permutation(np.arange(1.0, n + 1))
    assert median_interval(values) == (float(j), float(k))


def test_median_interval_too_few_cases_is_nan():
    assert all(np.isnan(median_interval([1.0, 2.0, 3.0, 4.0, 5.0])))


TINY = {
    "name": "tiny_rocks",
    "duration": 1.0,
    "environment": {
        "slope_deg": 16,
        "terrain": {"length": 15, "width": 2, "rocks": {"density": 3}},
    },
    "output": {"log_period": 0.01, "recording": False},
    "observer": {"enabled": False},
}


def test_a_toppling_case_says_when_and_on_what():
    """Leaning 40 deg and barely spinning, the loop falls: the run stops at the topple,
    before its end, and names the feature under it then."""
    tree = dict(TINY, initial={"lateral_tilt_deg": 40.0, "spin_rate": 0.5}, duration=3.0)
    (case,) = sweeps.make_cases(tree, {"seed": [0]})
    record = run_terrain_case(case)
    assert record["status"] == "ok", record.get("error")
    r = record["result"]
    assert r["toppled"] and 0 < r["topple_time"] < 3.0
    assert 0 <= r["topple_onset_time"] < r["topple_time"]
    assert r["topple_feature"] in ("plane", "rock")
    assert r["peak_joint_torque"] > 0


def test_tiny_study_end_to_end_and_resumed(tmp_path, capsys):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "study"
    args = ["terrain-study", str(scenario), "--grid", "slope=8,24", "--seeds", "2"]
    args += ["--out", str(out), "--workers", "2"]
    assert main(args) == 0
    table = pd.read_csv(out / "study.csv")
    summary = pd.read_csv(out / "summary.csv")
    assert len(table) == 4 and sorted(table["seed"].unique()) == [0, 1]
    assert list(summary["slope"]) == [8, 24] and list(summary["ran"]) == [2, 2]
    for _, row in summary.iterrows():
        cases = table[table["slope"] == row["slope"]]
        assert row["topple_fraction"] == cases["toppled"].mean()
        assert row["distance_median"] == pytest.approx(cases["distance"].median())
        assert row["topple_fraction_low"] <= row["topple_fraction"] <= row["topple_fraction_high"]
    # Each seed its own ground, the same at every slope.
    rocks = table.groupby("seed")["terrain_rocks"]
    assert rocks.nunique().max() == 1 and rocks.first().nunique() == 2
    for name in ("topple_fraction.png", "distance.png"):
        assert (out / "figures" / name).stat().st_size > 1000
    lines = (out / "results.jsonl").read_text().splitlines()
    assert main(args) == 0  # resumed: nothing runs again
    assert (out / "results.jsonl").read_text().splitlines() == lines
    assert "4 case(s) already in the results file" in capsys.readouterr().err
    assert all(json.loads(line)["status"] == "ok" for line in lines)


def test_bad_seeds_is_a_one_line_error(tmp_path, capsys):
    scenario = SCENARIOS / "paper_tumble.yaml"
    code = main(
        [
            "terrain-study",
            str(scenario),
            "--grid",
            "slope=8",
            "--seeds",
            "0",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 2
    assert "--seeds: must be >= 1" in capsys.readouterr().err


def test_a_rock_knocks_over_a_loop_the_smooth_plane_keeps_upright():
    """On 8 deg (Earth) the loop rolls below its lateral stability limit (about 2 of
    2.7 rad/s, docs/terrain.md) but on the smooth plane nothing disturbs its symmetry
    and it stays upright; over dense rocks a rock's knock starts the lean that
    topples it, and the study names the rock."""
    base = yaml.safe_load((SCENARIOS / "crater_slope.yaml").read_text())
    overrides = [
        "duration=4",
        "environment.gravity=earth",
        "environment.slope_deg=8",
        "environment.terrain.length=40",
        "output.recording=false",
        "output.log_period=0.01",
        "observer.enabled=false",
    ]
    rocky, smooth = sweeps.make_cases(
        base, {"environment.terrain.rocks.density": [5, 0]}, "simulate", overrides
    )
    r = run_terrain_case(rocky)["result"]
    assert r["toppled"] and r["topple_feature"] == "rock", r
    assert not run_terrain_case(smooth)["result"]["toppled"]
