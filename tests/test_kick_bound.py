"""The kick under the oracle (cobra_drake/studies/kick_bound.py): what its rollouts know
of the kick, and that the committed run gets it. Quick settings: the kick at 0.2 s, the
oracle with three bends over 0.3 s every 0.1 s."""

import dataclasses as dc
import math
from pathlib import Path

import pytest

from cobra_drake.errors import ConfigError
from cobra_drake.studies.kick_bound import KickOracle, KickOracleSearch
from cobra_drake.studies.steering_bound import OracleSettings
from cobra_drake.studies.topple import KickProbe, load_topple

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "topple_paper.yaml"
OVERRIDES = [
    "initial.spin_rate=3.2",
    "steering.enabled=true",
    "steering.mode=open_loop",
    "steering.start=0",
    "steering.family=lateral_shift",
    "steering.u_max_deg=60",
    "topple.kick_time=0.2",
    "topple.horizon=0.3",
]
SETTINGS = OracleSettings(
    bends_deg=(-60.0, 0.0, 60.0), horizon=0.3, decision_period=0.1, sample_period=0.05
)


@pytest.fixture(scope="module")
def question():
    return load_topple(SCENARIO, OVERRIDES)


def scores_at_start(search: KickOracleSearch, magnitude: float) -> list[float]:
    """The candidates' scores of a decision at the search's start, kicked at `magnitude`."""
    run = search.start.fork()
    oracle = KickOracle(run, search.settings, search.foresee)
    oracle.set_magnitude(run, magnitude)
    return [c.score for c in oracle.decide().candidates]


def test_the_blind_oracle_foresees_no_kick_and_the_clairvoyant_one_does(question):
    config, topple = question
    blind = KickOracleSearch(config, topple, SETTINGS, foresee=False)
    # its start: the last decision a period before the kick; its rollouts cross the kick
    assert blind.start.time == pytest.approx(0.1)
    assert scores_at_start(blind, 0.0) == scores_at_start(blind, 300.0)
    clairvoyant = KickOracleSearch(config, topple, SETTINGS, foresee=True)
    assert clairvoyant.start.time == 0.0
    kicked, unkicked = scores_at_start(clairvoyant, 300.0), scores_at_start(clairvoyant, 0.0)
    # a 300 N kick tilts the loop tens of degrees within the rollouts: every score grows
    assert all(k > u + 1.0 for k, u in zip(kicked, unkicked, strict=True)), (kicked, unkicked)


@pytest.mark.parametrize("foresee", [False, True])
def test_the_committed_run_is_kicked_with_the_half_sine_s_impulse(question, foresee):
    config, topple = question
    search = KickOracleSearch(config, topple, SETTINGS, foresee)
    p = search.probe(100.0)
    # a half sine of peak F over T: 2 F T / pi (N s), the log's trapezoids within 2 %
    assert p.probe.applied_impulse == pytest.approx(2 * 100.0 * 0.05 / math.pi, rel=0.02)
    # the kick tilts the loop: more than the unkicked run
    still = search.probe(0.0)
    assert p.probe.max_tilt_deg > still.probe.max_tilt_deg + 5.0
    assert still.probe.applied_impulse == 0.0
    # after the pulse the blind rollouts carry no kick and the run none either: every
    # commit there, and every commit of the clairvoyant oracle, replays its rollout
    assert p.replayed and still.replayed


def test_the_oracle_judges_a_topple_as_the_topple_study_does(question):
    """With the single candidate 0 the oracle holds the posture, so its committed run is
    the topple study's run: each probe must be KickProbe's to the bit (the same
    ToppleWatch checks, every 2 ms from the kick's start). At 200 N the loop passes 60
    deg between the oracle's 0.05 s samples: judged at its samples alone it stood."""
    config, topple = question
    passive = dc.replace(SETTINGS, bends_deg=(0.0,))
    search = KickOracleSearch(config, topple, passive, foresee=False)
    study = KickProbe(config, topple)
    for magnitude in (150.0, 200.0):
        mine, theirs = search.probe(magnitude), study.probe(magnitude)
        assert mine.probe.toppled == theirs.toppled
        assert mine.probe.max_tilt_deg == theirs.max_tilt_deg
        assert mine.probe.topple_time == pytest.approx(theirs.topple_time, abs=1e-12, nan_ok=True)
    # the 200 N probe: toppled, between samples that stay below the angle
    assert theirs.toppled
    assert max(map(abs, mine.lean_after_kick_deg)) < topple.tilt_deg


def test_the_kick_oracle_refuses_a_search_it_cannot_run(question):
    config, topple = question
    with pytest.raises(ConfigError, match="topple.search must be bisect"):
        KickOracleSearch(config, dc.replace(topple, search="interpolate"), SETTINGS, False)
    closed_loop = dc.replace(config, steering=dc.replace(config.steering, mode="closed_loop"))
    with pytest.raises(ConfigError, match="steering.mode: open_loop"):
        KickOracleSearch(closed_loop, topple, SETTINGS, False)
