"""The lateral stability law (analysis/stability.py) and the loop's lean against it
(studies/stability.py, the summary's lean_growth)."""

import math

import pytest
from conftest import SCENARIOS

from cobra_drake.analysis.stability import (
    RollingBody,
    boundary_spin,
    critical_spin,
    rolling_body,
)
from cobra_drake.config import load_scenario, read_tree
from cobra_drake.run.runner import run_scenario
from cobra_drake.run.summary import lean_growth
from cobra_drake.studies import sweeps
from cobra_drake.studies.stability import (
    boundaries,
    stability_cases,
    stability_figure,
    stability_table,
)

G = 9.81


@pytest.mark.parametrize(
    "shape, A, C, expected",
    [
        ("hoop", 0.5, 1.0, 1 / 4),  # A = m a^2 / 2, C = m a^2: Omega_c^2 = g / (4 a)
        ("disk", 0.25, 0.5, 1 / 3),  # A = m a^2 / 4, C = m a^2 / 2: Omega_c^2 = g / (3 a)
    ],
)
def test_law_has_the_textbook_limits(shape, A, C, expected):
    m, a = 2.0, 0.3
    body = RollingBody(m, A * m * a**2, C * m * a**2, a)
    assert critical_spin(body, G) == pytest.approx(math.sqrt(expected * G / a), rel=1e-12)
    # On a slope only the normal part of gravity holds the lean up.
    assert critical_spin(body, G, 30.0) == pytest.approx(
        math.sqrt(expected * G * math.cos(math.radians(30)) / a), rel=1e-12
    )


def test_the_hexagon_from_the_plant():
    """The issue's numbers, worked out by hand from the paper's table: A about 0.364,
    C 0.721 kg m^2, m 6 kg, a = 2.61 m / 2 pi; Omega_c about 2.65 rad/s on Earth."""
    body = rolling_body()
    assert body.mass == pytest.approx(6.0, rel=1e-12)
    assert body.transverse == pytest.approx(0.364, rel=0.005)
    assert body.axial == pytest.approx(0.721, rel=0.005)
    # six sides of two body modules, plus the shells' rounding of the corners
    assert body.rolling_radius == pytest.approx(
        (6 * 0.382 + 2 * math.pi * 0.05) / (2 * math.pi), rel=1e-6
    )
    assert critical_spin(body, G) == pytest.approx(2.65, rel=0.01)
    assert critical_spin(body, 1.62) == pytest.approx(2.65 * math.sqrt(1.62 / G), rel=0.01)


def test_boundary_is_where_growth_turns_to_decay():
    assert boundary_spin([1, 2, 3, 4], [0.4, 0.2, -0.2, -0.3]) == pytest.approx(2.5)
    assert math.isnan(boundary_spin([1, 2], [0.1, 0.2]))


def _lean(slope, spin, lean, duration=3.0):
    config = load_scenario(
        SCENARIOS / "paper_tumble.yaml",
        [
            f"duration={duration}",
            "output.recording=false",
            "output.figures=false",
            "observer.enabled=false",
            "output.log_period=0.01",
            f"environment.slope_deg={slope}",
            f"initial.spin_rate={spin}",
            f"initial.lateral_tilt_deg={lean}",
        ],
    )
    return lean_growth(run_scenario(config).timeseries, start=0.3)


def test_a_lean_grows_well_below_omega_c_and_decays_well_above():
    omega_c = critical_spin(rolling_body(), G, 8.0)
    slow = _lean(8.0, 2.0, 0.05)
    assert slow["spin_in_lean_window"] < 0.8 * omega_c
    assert slow["lean_growth_rate"] > 1.0  # 1/s: it falls over within two seconds
    fast = _lean(20.0, 5.0, 2.0)
    assert fast["spin_in_lean_window"] > 1.6 * omega_c
    assert fast["lean_growth_rate"] < -0.05  # 1/s


def test_simulated_boundary_lies_within_a_factor_of_omega_c():
    """The hexagon needs more spin than the disk of the law: between vertex impacts its
    spin varies about the mean measured here, and every impact kicks the lean. On Earth,
    2 deg of lean, 6 s: the boundary lies between 1.0 and 1.6 Omega_c (1.37 measured in
    the study in docs/actuators.md)."""
    base = read_tree(SCENARIOS / "paper_tumble.yaml")
    cases = stability_cases(base, {"slope": [10, 12, 14, 16]}, duration=6.0)
    table = stability_table([sweeps.run_case(c) for c in cases], base)
    (found,) = boundaries(table)
    assert 1.0 < found["ratio"] < 1.6, table[
        ["slope_deg", "spin_in_lean_window", "lean_growth_rate"]
    ]


def test_stability_command_writes_its_table_figure_and_boundaries(tmp_path):
    from cobra_drake.cli.main import main

    out = tmp_path / "study"
    assert (
        main(
            [
                "stability",
                str(SCENARIOS / "paper_tumble.yaml"),
                "--out",
                str(out),
                "--grid",
                "slope=12,16",
                "--duration",
                "3",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    for name in ("stability.csv", "stability.json", "results.jsonl", "figures/lean_growth.png"):
        assert (out / name).exists(), name


def test_figure_is_drawn_when_no_case_has_a_growth_rate(tmp_path):
    """A study too short to fit any growth rate still gets its figure (Omega_c alone)."""
    import pandas as pd

    table = pd.DataFrame(
        {
            "gravity_m_s2": [9.81, 9.81],
            "slope_deg": [4.0, 8.0],
            "spin_in_lean_window": [None, None],
            "lean_growth_rate": [None, None],
            "omega_c": [2.65, 2.65],
        }
    )
    assert stability_figure(table, tmp_path / "lean.png").stat().st_size > 0
