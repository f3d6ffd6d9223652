"""Topple thresholds by full contact simulation (cobra_drake/analysis/topple.py)."""

import math

import pytest
from conftest import SCENARIOS

from cobra_drake.errors import ConfigError
from cobra_drake.studies.topple import (
    Probe,
    ToppleConfig,
    bracket_and_bisect,
    find_threshold,
    load_topple,
    recheck,
)

# Short settings: 0.5 s of tumbling, a 0.2 s pulse, a 1 s horizon. A 0.2 s pulse lasts
# over a quarter turn at 9 rad/s, so the fast loop does topple below max_force.
SHORT = [
    "topple.kick_time=0.5",
    "topple.horizon=1.0",
    "topple.duration=0.2",
    "output.log_period=0.005",
]


def _search(spin):
    config, topple = load_topple(
        SCENARIOS / "topple_paper.yaml", SHORT + [f"initial.spin_rate={spin}"]
    )
    return config, topple, find_threshold(config, topple)


@pytest.fixture(scope="module")
def fast():
    return _search(10.0)


@pytest.fixture(scope="module")
def still():
    return _search(0.0)


def test_standing_loop_topples_far_more_easily_than_a_fast_one(fast, still):
    _, _, f = fast
    _, _, s = still
    assert f.status == s.status == "ok"
    # Spin measured at the kick: the fast loop has slowed on the way (impacts).
    assert abs(s.spin_at_kick) < 0.1
    assert 7.0 < f.spin_at_kick < 10.0
    # No lateral margin at rest on a cylinder's side: a few newtons; the spinning loop
    # turns a sideways push into steering (gyroscopic) and needs far more.
    assert s.threshold < 20.0
    assert f.threshold > 10 * s.threshold
    # Impulse of a half-sine pulse: F T 2 / pi.
    assert f.threshold_impulse == pytest.approx(f.threshold * 0.2 * 2 / math.pi)


def test_threshold_honours_its_tolerance_and_counts_simulations(fast, still):
    for _, topple, r in (fast, still):
        assert r.below < r.threshold
        assert r.threshold - r.below <= topple.rel_tol * r.threshold
        assert r.n_simulations == len(r.probes) + 1  # the run up to the kick, then probes
        assert all(p.toppled == (p.magnitude >= r.threshold) for p in r.probes)
        below = [p for p in r.probes if p.magnitude == r.below][0]
        assert below.max_tilt_deg == pytest.approx(r.tilt_below_deg)
        assert below.max_tilt_deg < topple.tilt_deg


def test_just_below_stays_upright_and_just_above_topples_resimulated(fast):
    """Whole runs from t = 0 (run_scenario), independent of the saved pre-kick state."""
    config, topple, r = fast
    below = recheck(config, topple, r.below)
    above = recheck(config, topple, r.threshold)
    assert not below.toppled and above.toppled
    # The saved-state probe and the full run are the same simulation.
    probe = [p for p in r.probes if p.magnitude == r.below][0]
    assert below.max_tilt_deg == pytest.approx(probe.max_tilt_deg, abs=0.3)
    assert below.applied_impulse == pytest.approx(r.below * 0.2 * 2 / math.pi, rel=0.02)


@pytest.mark.parametrize("rel_tol", [0.2, 0.02, 0.001])
@pytest.mark.parametrize("true", [0.01, 0.37, 37.3, 4321.0])
def test_bisection_honours_tolerance_on_a_known_step(rel_tol, true):
    calls = []

    def probe(f):
        calls.append(f)
        return Probe(f, f >= true, 0.0, math.nan, 0.0)

    topple = ToppleConfig(rel_tol=rel_tol)
    lower, upper, status, _ = bracket_and_bisect(probe, topple)
    assert status == "ok"
    assert lower.magnitude < true <= upper.magnitude
    assert upper.magnitude - lower.magnitude <= rel_tol * upper.magnitude
    # Bracketing by factors of 2 from 20 N, then halving to the tolerance.
    bracketing = abs(math.log2(true / topple.initial_force)) + 3
    assert len(calls) <= bracketing + math.ceil(math.log2(1 / rel_tol)) + 1


def test_no_threshold_up_to_max_force_is_reported_not_invented():
    topple = ToppleConfig(max_force=500.0)
    lower, upper, status, note = bracket_and_bisect(
        lambda f: Probe(f, False, 1.0, math.nan, 0.0), topple
    )
    assert status == "no_topple_up_to_max_force" and upper is None
    assert lower.magnitude == 500.0 and "500" in note


@pytest.mark.parametrize(
    "override, field",
    [
        ("topple.horizon=0.01", "topple.horizon"),
        ("topple.tilt_deg=95", "topple.tilt_deg"),
        ("topple.rel_tol=0", "topple.rel_tol"),
        ("topple.shape=square", "topple.shape"),
        ("topple.module=L13", "topple.module"),
        ("topple.horizn=1", "topple.horizn"),
        ("topple.direction=[0,0,0]", "topple.direction"),
    ],
)
def test_bad_topple_settings_name_the_field(override, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_topple(SCENARIOS / "topple_paper.yaml", [override])


@pytest.mark.parametrize(
    "args, message",
    [
        (["--grid", "spn=0,1"], "unknown field 'spn'"),
        (["--workers", "0"], "--workers: must be >= 1"),
        (["--set", "topple.horizon=-1"], "topple.horizon"),
    ],
)
def test_topple_command_reports_bad_arguments_in_one_line(args, message, tmp_path, capsys):
    from cobra_drake.cli.main import main

    code = main(["topple", str(SCENARIOS / "topple_paper.yaml"), "--out", str(tmp_path)] + args)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and message in err
