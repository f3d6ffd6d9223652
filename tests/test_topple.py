"""Topple thresholds by full contact simulation (cobra_drake/analysis/topple.py)."""

import dataclasses
import math

import pytest
from conftest import SCENARIOS

from cobra_drake.errors import ConfigError
from cobra_drake.studies import sweeps
from cobra_drake.studies.topple import (
    KickProbe,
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


def test_a_scan_of_the_still_loop_agrees_with_the_bisection_and_whole_runs(still):
    """topple.search: scan on the still loop, from 1 N by 1 N: every probe below its
    smallest toppling force stands, and whole runs from t = 0 (recheck, independent of
    the saved state) stand at the one below and topple at it; where the bisection's
    probes are monotone (one flip), the scan's flip lies within a step of the
    bisection's bracket."""
    config, topple, bisected = still
    assert all(p.toppled == (p.magnitude >= bisected.threshold) for p in bisected.probes)
    scan = dataclasses.replace(topple, search="scan", initial_force=1.0, scan_step=1.0)
    r = find_threshold(config, scan)
    assert r.status == "ok" and r.threshold - r.below == pytest.approx(1.0)
    assert [p.toppled for p in r.probes] == [False] * (len(r.probes) - 1) + [True]
    assert not recheck(config, topple, r.below).toppled
    assert recheck(config, topple, r.threshold).toppled
    assert bisected.below - 1.0 < r.threshold <= bisected.threshold + 1.0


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
        ("topple.side=0", "topple.side"),
        ("topple.side=2", "topple.side"),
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


def test_the_topple_command_kicks_from_both_sides_and_the_upright_loop_is_its_own_mirror(
    tmp_path, capsys
):
    """`--grid "side=1,-1"`: a row per side, each naming its kick_side. The upright loop
    rolling down the fall line is its own mirror image in its plane (the mirror turns the
    kick along its normal into the kick against it), so both sides are one threshold:
    every probe the same, to round-off (the search's bracket is exact: 1e-9 N)."""
    import pandas as pd

    from cobra_drake.cli.main import main

    argv = ["topple", str(SCENARIOS / "topple_paper.yaml"), "--out", str(tmp_path)]
    overrides = ["initial.spin_rate=3.2", "topple.kick_time=0.5", "topple.horizon=0.6"]
    sets = [a for o in overrides + ["topple.rel_tol=0.1"] for a in ("--set", o)]
    assert main(argv + sets + ["--grid", "side=1,-1"]) == 0
    capsys.readouterr()
    table = pd.read_csv(tmp_path / "thresholds.csv").set_index("kick_side")
    assert sorted(table.index) == [-1, 1] and (table["side"] == table.index).all()
    plus, minus = table.loc[1], table.loc[-1]
    assert plus["status"] == "ok" and 20 < plus["threshold_force"] < 1000
    for column in ("threshold_force", "force_below", "tilt_below_deg", "n_simulations"):
        assert minus[column] == pytest.approx(plus[column], abs=1e-9), column
    assert abs(plus["tilt_at_kick_deg"]) < 1e-9


# ---------------------------------------------------------------- faster searches


@pytest.mark.parametrize("rel_tol", [0.2, 0.02])
@pytest.mark.parametrize("true", [0.37, 37.3, 4321.0])
@pytest.mark.parametrize("off", [0.9, 1.1, 40.0])
def test_seeded_bisection_honours_tolerance_and_a_near_seed_saves_probes(rel_tol, true, off):
    def search(seed):
        calls = []

        def probe(f):
            calls.append(f)
            return Probe(f, f >= true, 0.0, math.nan, 0.0)

        lower, upper, status, _ = bracket_and_bisect(probe, ToppleConfig(rel_tol=rel_tol), seed)
        assert status == "ok"
        assert lower.magnitude < true <= upper.magnitude
        assert upper.magnitude - lower.magnitude <= rel_tol * upper.magnitude
        return len(calls)

    unseeded, seeded = search(None), search(off * true)
    # A seed within 10 % of the threshold: bracketed in two probes by seed_factor (1.25),
    # then about log2(0.25 / rel_tol) halvings.
    if off in (0.9, 1.1):
        assert seeded <= 2 + math.ceil(math.log2(0.25 / rel_tol)) + 1
        assert seeded < unseeded or unseeded <= 5
    else:  # far off: the unseeded bound with the seed in place of initial_force
        bracketing = abs(math.log2(true / (off * true))) + 3
        assert seeded <= bracketing + math.ceil(math.log2(1 / rel_tol)) + 1


def test_probes_sampling_the_tilt_alone_are_the_same_simulations():
    """The probes no longer sample the spin nor integrate the kick force after the
    pulse: every number of every probe is the same as before, to the bit."""
    config, topple = load_topple(
        SCENARIOS / "topple_paper.yaml",
        SHORT + ["initial.spin_rate=4", "topple.horizon=0.4", "topple.shape=constant"],
    )
    fast = KickProbe(config, topple)
    full = KickProbe(config, topple, spin_in_probes=True)
    for force in (15.0, 60.0, 400.0):  # upright, upright, toppled
        assert fast.probe(force) == full.probe(force)
    assert [p.toppled for p in fast.probes] == [False, False, True]
    assert all(math.isnan(s) for _, _, s in fast.watch.samples)


def test_a_sweep_seeds_a_case_from_its_finished_neighbour_one_field_apart():
    def record(params, force, status="ok"):
        result = {"status": status, "threshold_force": force}
        return {"id": str(params), "status": "ok", "params": params, "result": result}

    finished = {
        r["id"]: r
        for r in (
            record({"spin": 0.0, "duration": 0.05}, 1.3),
            record({"spin": 4.0, "duration": 0.05}, 160.0),
            record({"spin": 6.0, "duration": 0.05}, None, "no_topple_up_to_max_force"),
            record({"spin": 8.0, "duration": 0.2}, 70.0),  # two fields apart
            record({"spin": 6.0, "duration": 0.2}, 40.0),  # 0.15 s apart: 75 % of 0.2 s
        )
    }
    case = {"id": "x", "kind": "topple", "params": {"spin": 6.0, "duration": 0.05}}
    # The nearest finished neighbour with a threshold, relatively (4 rad/s: 33 % of 6
    # apart), not the one without a threshold.
    assert sweeps.seed_case(case, finished)["seed_force"] == 160.0
    assert "seed_force" not in sweeps.seed_case(dict(case, kind="simulate"), finished)
    lone = dict(case, params={"spin": 5.0, "duration": 0.1})  # two fields from each
    assert "seed_force" not in sweeps.seed_case(lone, finished)
    # Not from a standing loop to a spinning one.
    moving = dict(case, params={"spin": 2.0, "duration": 0.05})
    assert "seed_force" not in sweeps.seed_case(
        moving, {"0": finished[str({"spin": 0.0, "duration": 0.05})]}
    )
