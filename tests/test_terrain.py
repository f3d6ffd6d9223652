"""Rough ground (environment.terrain, docs/terrain.md): the layout is the seed's, the
run over it repeats exactly, rocks and cracks show in the contact forces, bad values
are one-line errors."""

import math

import numpy as np
import pytest
from conftest import SCENARIOS

from cobra_drake.config import load_scenario
from cobra_drake.errors import ConfigError
from cobra_drake.robot.terrain import terrain_layout
from cobra_drake.run.runner import run_scenario

QUIET = [
    "output.recording=false",
    "output.figures=false",
    "observer.enabled=false",
    "output.log_period=0.005",
    "environment.slope_deg=16",
]
ROCKY = [
    "environment.terrain.length=20",
    "environment.terrain.width=1.5",
    "environment.terrain.rocks.density=4",
]
# One crack 0.3 m wide and 5 cm deep, 1.5 m downhill of the start (1000 m to the next).
ONE_CRACK = [
    "environment.terrain.length=20",
    "environment.terrain.cracks.enabled=true",
    "environment.terrain.cracks.first=1.5",
    "environment.terrain.cracks.width={mean: 0.3, law: fixed}",
    "environment.terrain.cracks.depth={mean: 0.05, law: fixed}",
    "environment.terrain.cracks.spacing={mean: 1000, law: fixed}",
]


def _config(*overrides, duration=2.0):
    return load_scenario(
        SCENARIOS / "paper_tumble.yaml", [f"duration={duration}", *QUIET, *overrides]
    )


# ---------------------------------------------------------------- the layout


def test_layout_is_the_seeds():
    a = terrain_layout(_config(*ROCKY, "environment.terrain.seed=3").environment.terrain)
    b = terrain_layout(_config(*ROCKY, "environment.terrain.seed=3").environment.terrain)
    c = terrain_layout(_config(*ROCKY, "environment.terrain.seed=4").environment.terrain)
    assert [r.centre for r in a.rocks] == [r.centre for r in b.rocks]
    assert [r.centre for r in a.rocks] != [r.centre for r in c.rocks]


def test_rock_count_is_poisson_with_the_density():
    """Sparse rocks (overlaps, which are dropped, are rare): the count over 20 seeds
    is within 4 standard deviations of density x area, and every rock lies in the lane
    outside the cleared start."""
    density, length, width = 0.2, 100.0, 3.0
    counts = []
    for seed in range(20):
        terrain = _config(
            f"environment.terrain.rocks.density={density}", f"environment.terrain.seed={seed}"
        ).environment.terrain
        layout = terrain_layout(terrain)
        counts.append(len(layout.rocks))
        x, y, _ = np.array([r.centre for r in layout.rocks]).T
        assert np.all((x >= terrain.start) & (x <= terrain.start + length))
        assert np.all(np.abs(y) <= width / 2)
        assert np.all(np.hypot(x, y) >= terrain.rocks.clear_start)
    mean = density * length * width
    assert abs(np.mean(counts) - mean) < 4 * math.sqrt(mean / len(counts))


def test_bumps_have_the_asked_rms_and_footprint():
    """Cap heights: half-normal with the given RMS (within 4 standard errors); each
    mound meets the plane in a circle the cell's size across (the ellipsoid's section
    at z = 0, computed from its semi-axes and centre)."""
    rms, cell = 0.02, 0.5
    layout = terrain_layout(
        _config(
            f"environment.terrain.bumps.height_rms={rms}",
            f"environment.terrain.bumps.correlation_length={cell}",
        ).environment.terrain
    )
    tops = np.array([b.top() for b in layout.bumps])
    # Caps under 1 mm are left out: compare the RMS of the kept ones against the
    # half-normal's conditional RMS above 1 mm (numerically, independent of the code).
    h = np.abs(np.random.default_rng(0).normal(0.0, rms, 2_000_000))
    expected = math.sqrt(np.mean(h[h >= 1e-3] ** 2))
    assert abs(math.sqrt(np.mean(tops**2)) - expected) < 4 * expected / math.sqrt(len(tops))
    for b in layout.bumps[:50]:
        a, _, c = b.half
        z0 = b.centre[2]
        assert math.isclose(a * math.sqrt(1 - (z0 / c) ** 2), cell / 2, rel_tol=1e-9)


# ---------------------------------------------------------------- runs


@pytest.fixture(scope="module")
def rocky_runs():
    return {
        "seed0": run_scenario(_config(*ROCKY, "environment.terrain.seed=0")),
        "seed0_again": run_scenario(_config(*ROCKY, "environment.terrain.seed=0")),
        "seed1": run_scenario(_config(*ROCKY, "environment.terrain.seed=1")),
        "smooth": run_scenario(_config()),
    }


def test_same_seed_same_run_other_seed_other_run(rocky_runs):
    a, b, c = (rocky_runs[k].timeseries for k in ("seed0", "seed0_again", "seed1"))
    assert rocky_runs["seed0"].error is None
    assert a.equals(b)  # bit for bit
    assert not np.allclose(a["com_y"], c["com_y"])


def test_rocks_are_touched_at_their_heights(rocky_runs):
    """The loop rolls into rocks: force on rock geometry, at contact points above the
    plane and no higher than the tallest rock's top; the smooth plane has none."""
    result = rocky_runs["seed0"]
    df = result.timeseries
    layout = terrain_layout(result.config.environment.terrain)
    touching = df["terrain_f_rock"] > 0
    assert touching.sum() >= 5, "no rock was touched"
    assert df["terrain_n_rock"][touching].min() >= 1
    heights = df["terrain_rock_height"][touching]
    assert heights.max() <= max(r.top() for r in layout.rocks) + 1e-3
    assert heights.max() > 0.005  # on the rock's side, not at its foot
    assert "terrain_f_rock" not in rocky_runs["smooth"].timeseries
    # A rock's push is part of the ground force: per-kind magnitudes add up to at
    # least the total (the triangle inequality), never less.
    grf = np.linalg.norm(df[["grf_x", "grf_y", "grf_z"]].to_numpy(), axis=1)
    parts = df[[f"terrain_f_{k}" for k in ("plane", "rock", "crack", "bump")]].sum(axis=1)
    assert np.all(parts >= grf - 1e-6 * (1 + grf))


def test_crack_shows_in_the_contact_forces():
    """Rolling over a 0.3 m crack (wider than the hexagon's vertex span on a side's
    end): the ground force on the crack appears only while the loop is at the crack,
    and the lowest module then sinks below the plane, by no more than the crack's
    depth (its floor holds it)."""
    result = run_scenario(_config(*ONE_CRACK, duration=3.0))
    df = result.timeseries
    assert result.error is None
    x0, x1, depth = terrain_layout(result.config.environment.terrain).cracks[0]
    assert (x0, x1, depth) == (1.5, 1.8, 0.05)
    at_crack = df["terrain_f_crack"] > 0
    assert at_crack.sum() >= 3, "the crack is not in the contact forces"
    # The CoM is within the loop's circumradius plus a module radius of the crack.
    com_x = df[["com_x", "com_y", "com_z"]].to_numpy() @ result.station.X_WG.rotation().col(0)
    reach = 0.45 + 0.07
    assert np.all((com_x[at_crack] > x0 - reach) & (com_x[at_crack] < x1 + reach))
    assert df["downhill"].iloc[-1] > x1 + reach  # it got past
    sunk = df["penetration"] > 0.005
    assert sunk.any()
    assert df["penetration"].max() < depth + 0.005
    assert np.all((com_x[sunk] > x0 - reach) & (com_x[sunk] < x1 + reach))


def test_rocks_under_hydroelastic_contact():
    """The same rocks with compliant terrain against the rigid shells (hydroelastic):
    touched too, and the run is unchanged by a repeat."""
    config = _config(*ROCKY, "contact.model=hydroelastic", duration=1.5)
    a, b = run_scenario(config), run_scenario(config)
    assert a.error is None
    assert (a.timeseries["terrain_f_rock"] > 0).sum() >= 3
    assert a.timeseries.equals(b.timeseries)


# ---------------------------------------------------------------- bad values


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "environment.terrain.rocks.density=-1",
            r"environment\.terrain\.rocks\.density: must be >= 0",
        ),
        (
            "environment.terrain.rocks.shape=cone",
            r"environment\.terrain\.rocks\.shape: unknown 'cone'",
        ),
        (
            "environment.terrain.rocks.buried=1",
            r"environment\.terrain\.rocks\.buried: must be in \[0, 1\)",
        ),
        (
            "environment.terrain.cracks.width.mean=0",
            r"environment\.terrain\.cracks\.width\.mean: must be > 0",
        ),
        (
            "environment.terrain.cracks.depth={mean: 0.05, spread: 0.1, law: uniform}",
            r"environment\.terrain\.cracks\.depth\.spread: a uniform spread must be < mean",
        ),
        ("environment.terrain.cracks.spacing.law=gauss", r"spacing\.law: unknown 'gauss'"),
        (
            "environment.terrain.bumps.height_rms=0.3",
            r"bumps\.height_rms: must be < correlation_length",
        ),
        ("environment.terrain.length=0", r"environment\.terrain\.length: must be > 0"),
        ("environment.terrain.start=2", r"environment\.terrain\.start: the lane must hold"),
        ("environment.terrain.rocks.density=1e4", r"environment\.terrain\.: about \d+ rocks"),
        ("environment.terrain.seed=-1", r"environment\.terrain\.seed: must be >= 0"),
        (
            "environment.terrain.rocks.colour=red",
            r"unknown field 'environment\.terrain\.rocks\.colour'",
        ),
    ],
)
def test_bad_terrain_is_a_one_line_error(override, message):
    with pytest.raises(ConfigError, match=message) as info:
        _config(override)
    assert "\n" not in str(info.value)


def test_paper_ground_law_refuses_terrain():
    with pytest.raises(
        ConfigError, match="environment.terrain: rough ground needs Drake's contact"
    ):
        _config(
            "environment.terrain.rocks.density=1", "contact.model=paper", "integrator.scheme=cenic"
        )


# ---------------------------------------------------------------- topple thresholds


def test_topple_threshold_on_rough_ground_is_confirmed_from_the_start():
    """A threshold search over rocks (`cobra-drake topple` with a terrain): every probe
    restarts from the saved pre-kick state; re-simulating the whole run from t = 0 at
    the threshold and just below gives the same verdicts (the terrain holds no state
    the snapshot could miss)."""
    from cobra_drake.studies.topple import find_threshold, load_topple, recheck

    config, topple = load_topple(
        SCENARIOS / "topple_paper.yaml",
        [
            *ROCKY,
            "environment.terrain.rocks.clear_start=0.3",
            "topple.kick_time=0.6",
            "topple.horizon=0.6",
            "topple.rel_tol=0.1",
        ],
    )
    result = find_threshold(config, topple)
    assert result.status == "ok", result.note
    assert recheck(config, topple, result.threshold).toppled
    assert not recheck(config, topple, result.below).toppled


def test_terrain_is_drawn_in_meshcat():
    """Every rock and each crack's opening is in the Meshcat scene of a recorded run."""
    from cobra_drake.run.runner import Run

    config = load_scenario(
        SCENARIOS / "rocky_hill.yaml",
        [
            "duration=0.02",
            "output.figures=false",
            "observer.enabled=false",
            "environment.terrain.length=10",
        ],
    )
    run = Run(config, record=True)
    run.advance(config.duration)
    assert run.collect().recording_html
    layout = terrain_layout(config.environment.terrain)
    assert layout.rocks and layout.cracks
    # Visual names: rocks keep their feature index (rocks come first), cracks their own.
    for k in range(len(layout.rocks)):
        assert run.meshcat.HasPath(f"/drake/visualizer/terrain_rock_{k}")
    for k in range(len(layout.cracks)):
        assert run.meshcat.HasPath(f"/drake/visualizer/terrain_crack_{k}")


def test_topple_onset_names_the_knock_that_started_the_lean():
    """A synthetic log: upright until a rock knock at 2.0 s leaves 3 deg of lean that
    grows exponentially (1/s) past 60 deg; the onset is the knock and the feature the
    rock. Without the knock's force the same lean is the plane's; never past 60 deg,
    no onset."""
    import pandas as pd

    from cobra_drake.station.terrain import topple_onset

    t = np.arange(0.0, 6.0, 0.01)
    tilt = np.where(t < 2.0, 0.0, 3.0 * np.exp(t - 2.0))
    rock = np.where((t >= 2.0) & (t < 2.05), 150.0, 0.0)
    df = pd.DataFrame({"t": t, "tilt_deg": tilt, "terrain_f_plane": 60.0, "terrain_f_rock": rock})
    for kind in ("crack", "bump"):
        df[f"terrain_f_{kind}"] = 0.0
    onset, feature = topple_onset(df, 60.0)
    assert onset == pytest.approx(1.99) and feature == "rock"
    df["terrain_f_rock"] = 0.0
    assert topple_onset(df, 60.0)[1] == "plane"
    df["tilt_deg"] = np.minimum(tilt, 30.0)
    onset, feature = topple_onset(df, 60.0)
    assert math.isnan(onset) and feature is None
