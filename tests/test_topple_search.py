"""The threshold searches (`bracket_and_bisect`, `interpolate_search` and its
`tilt_score`) on synthetic outcomes whose threshold is known, so every branch runs in
microseconds: toppling above a step, at any force, never, diverging, a lean model whose
tilt tells where the step is, and an outcome that is not monotonic in the force. The
contract any search must keep: a toppling upper and an upright lower probe, `upper -
lower <= rel_tol * upper`, only magnitudes within [0, max_force], and no probe wasted on
a magnitude already known. Under mutation testing (`make mutate`): the simulated probes
are in test_topple_probe.py."""

import dataclasses
import math

import pytest
from conftest import SCENARIOS, twice_as_heavy

from cobra_drake.config import ToppleConfig
from cobra_drake.errors import ConfigError, SimulationDiverged
from cobra_drake.studies.topple import (
    Probe,
    ThresholdResult,
    bracket_and_bisect,
    interpolate_search,
    load_topple,
    monotonic_probes,
    scan_search,
    threshold_row,
)


class Outcome:
    """probe(magnitude) for a loop that topples where `topples(f)` says; records calls."""

    def __init__(self, topples, diverges_above=math.inf):
        self.topples, self.diverges_above, self.calls = topples, diverges_above, []

    def __call__(self, f):
        self.calls.append(f)
        if f > self.diverges_above:
            raise SimulationDiverged(f"diverged at {f} N", time=1.2)
        toppled = bool(self.topples(f))
        return Probe(f, toppled, 60.0 if toppled else 10.0, 0.3 if toppled else math.nan, f)


def check_contract(lower, upper, topple, probe):
    assert upper.toppled and not lower.toppled
    assert upper.magnitude - lower.magnitude <= topple.rel_tol * upper.magnitude
    assert all(0 <= f <= topple.max_force for f in probe.calls)
    assert len(set(probe.calls)) == len(probe.calls)  # no magnitude probed twice


@pytest.mark.parametrize("true", [0.01, 0.37, 0.7, 13.0, 20.0, 33.3, 140.0, 1999.0, 4321.0])
@pytest.mark.parametrize("rel_tol", [0.001, 0.02, 0.1, 0.2])
def test_a_step_is_found_to_the_tolerance_from_either_side(true, rel_tol):
    topple = ToppleConfig(rel_tol=rel_tol, initial_force=20.0, max_force=5000.0)
    probe = Outcome(lambda f: f >= true)
    lower, upper, status, _ = bracket_and_bisect(probe, topple)
    assert status == "ok"
    check_contract(lower, upper, topple, probe)
    assert lower.magnitude < true <= upper.magnitude
    # bracketing by a factor 2 then halving: a handful of probes, not a scan
    bound = abs(math.log2(true / 20.0)) + math.log2(1 / rel_tol) + 4
    assert len(probe.calls) <= bound


def test_a_loop_that_topples_unkicked_is_reported_so():
    topple = ToppleConfig(initial_force=20.0, min_force=0.5)
    probe = Outcome(lambda f: True)
    lower, upper, status, note = bracket_and_bisect(probe, topple)
    assert status == "topples_without_kick" and lower is None and upper.magnitude == 0.0
    assert probe.calls[-1] == 0.0 and min(f for f in probe.calls if f > 0) >= topple.min_force
    assert note


def test_below_min_force_the_lower_bound_is_the_zero_kick():
    topple = ToppleConfig(initial_force=20.0, min_force=0.5, rel_tol=0.05)
    probe = Outcome(lambda f: f >= 0.1)  # topples at 0.1 N, below min_force
    lower, upper, status, _ = bracket_and_bisect(probe, topple)
    assert status == "ok" and 0.0 in probe.calls
    check_contract(lower, upper, topple, probe)


def test_no_topple_up_to_max_force_is_not_a_threshold():
    topple = ToppleConfig(initial_force=20.0, max_force=300.0)
    probe = Outcome(lambda f: False)
    lower, upper, status, note = bracket_and_bisect(probe, topple)
    assert status == "no_topple_up_to_max_force" and upper is None
    assert max(probe.calls) == 300.0 and lower.magnitude == 300.0 and "300" in note


def test_a_divergence_while_growing_ends_the_search_below_it():
    topple = ToppleConfig(initial_force=20.0, max_force=2000.0)
    probe = Outcome(lambda f: f >= 500.0, diverges_above=100.0)
    lower, upper, status, note = bracket_and_bisect(probe, topple)
    assert status == "diverged_above" and upper is None
    assert lower.magnitude <= 100.0 and "diverged" in note


def test_a_non_monotonic_outcome_still_gives_a_bracketing_pair():
    """Topples in [137.5, 150) and from 160 on, not between: the search must still end
    with a toppling and an upright probe within the tolerance of each other."""
    topple = ToppleConfig(initial_force=20.0, rel_tol=0.02)
    probe = Outcome(lambda f: 137.5 <= f < 150.0 or f >= 160.0)
    lower, upper, status, _ = bracket_and_bisect(probe, topple)
    assert status == "ok"
    check_contract(lower, upper, topple, probe)


@pytest.mark.parametrize("seed", [25.0, 100.0, 400.0])
def test_a_seed_near_the_threshold_saves_probes_and_keeps_the_contract(seed):
    topple = ToppleConfig(initial_force=20.0, rel_tol=0.02)
    unseeded = Outcome(lambda f: f >= 101.0)
    bracket_and_bisect(unseeded, topple)
    seeded = Outcome(lambda f: f >= 101.0)
    lower, upper, status, _ = bracket_and_bisect(seeded, topple, seed=seed)
    assert status == "ok" and seeded.calls[0] == seed
    check_contract(lower, upper, topple, seeded)
    # the first step from a seed is by seed_factor, up from an upright seed or down from a
    # toppling one; after that the bracket grows by bracket_factor
    step = topple.seed_factor
    assert seeded.calls[1] == pytest.approx(seed * step if seed < 101.0 else seed / step)
    if seed == 100.0:
        assert len(seeded.calls) < len(unseeded.calls)


def test_a_row_reports_the_relative_gap_and_the_case():
    result = ThresholdResult(
        threshold=100.0,
        below=98.5,
        threshold_impulse=3.18,
        tilt_below_deg=40.0,
        spin_at_kick=3.0,
        mean_spin_before_kick=3.1,
        speed_at_kick=1.0,
        tilt_at_kick_deg=0.5,
        n_simulations=9,
        status="ok",
        note="",
        probes=[],
        wall_time=1.0,
    )
    topple = ToppleConfig(duration=0.2)
    row = threshold_row(result, topple, {"spin": 4.0})
    assert row["spin"] == 4.0 and row["pulse_duration"] == 0.2
    assert row["rel_gap"] == pytest.approx(0.015)
    none = threshold_row(ThresholdResult(**{**result.__dict__, "threshold": math.nan}), topple, {})
    assert math.isnan(none["rel_gap"])
    zero = threshold_row(ThresholdResult(**{**result.__dict__, "threshold": 0.0}), topple, {})
    assert math.isnan(zero["rel_gap"])


def test_probes_are_monotonic_unless_a_force_topples_below_an_upright_one():
    def probes(*outcomes):
        return [Probe(f, t, 60.0 if t else 10.0, math.nan, f) for f, t in outcomes]

    assert monotonic_probes(probes((10, False), (20, True), (30, True)))
    assert monotonic_probes(probes((10, False), (15, False)))  # no topple: nothing flips
    assert monotonic_probes(probes((20, True)))
    assert monotonic_probes(probes((20, False), (20, True)))  # the same force: no order
    assert not monotonic_probes(probes((10, False), (20, True), (25, False)))
    assert not monotonic_probes(probes((152.1, True), (155, False), (160, True)))


def test_the_search_note_is_text_when_there_is_nothing_to_say():
    lower, upper, status, note = bracket_and_bisect(Outcome(lambda f: f >= 50.0), ToppleConfig())
    assert status == "ok" and note == ""


def test_the_search_stops_at_a_bracket_exactly_the_tolerance_wide():
    """The contract is upper - lower <= rel_tol * upper: a bracket of exactly that width
    is done. Toppling from 20 N with rel_tol 1/8: 20, 10, 15, 17.5 leave [17.5, 20], 2.5
    N wide, 20 / 8 (all exact in binary)."""
    topple = ToppleConfig(initial_force=20.0, rel_tol=0.125, bracket_factor=2.0)
    probe = Outcome(lambda f: f >= 20.0)
    lower, upper, status, _ = bracket_and_bisect(probe, topple)
    assert status == "ok" and probe.calls == [20.0, 10.0, 15.0, 17.5]
    assert (lower.magnitude, upper.magnitude) == (17.5, 20.0)


def test_min_force_itself_is_probed_and_only_below_it_the_zero_kick():
    """Shrinking by 2 from 20 N reaches 0.625 N exactly: with min_force 0.625 N that force
    is still probed (it topples); the next, 0.3125 N, is below, so the zero kick is
    tried in its place."""
    topple = ToppleConfig(initial_force=20.0, min_force=0.625, bracket_factor=2.0, rel_tol=0.05)
    probe = Outcome(lambda f: f >= 0.3)
    lower, upper, status, _ = bracket_and_bisect(probe, topple)
    assert status == "ok" and probe.calls[:7] == [20.0, 10.0, 5.0, 2.5, 1.25, 0.625, 0.0]
    check_contract(lower, upper, topple, probe)


@pytest.mark.parametrize("first_topples", [True, False])
def test_the_bracket_asks_its_step_of_the_end_that_moves(first_topples):
    """_bracket, shared by both searches (the interpolating one predicts its step from
    the probe): shrink is asked about the smallest toppling probe so far, grow about the
    largest upright one."""
    from cobra_drake.studies.topple import _bracket

    topple = ToppleConfig(initial_force=20.0, max_force=2000.0)
    probe = Outcome(lambda f: f >= (5.0 if first_topples else 90.0))
    asked = []

    def step(p):
        asked.append((p.magnitude, p.toppled))
        return 2.0

    lower, upper, status, _ = _bracket(probe, topple, probe(20.0), step, step)
    assert status == "ok"
    if first_topples:  # 20, 10, 5 topple, 2.5 does not
        assert asked == [(20.0, True), (10.0, True), (5.0, True)]
    else:  # 20, 40, 80 stay upright, 160 topples
        assert asked == [(20.0, False), (40.0, False), (80.0, False)]


# ---------------------------------------------------------------- interpolating search


def _lean_model(true: float, k: float, rate: float, horizon: float = 1.5, tilt: float = 60.0):
    """A probe of a lean that grows as F^k below the threshold `true` (its largest tilt
    reaches `tilt` at F = true, at the horizon's end) and, above it, exponentially at
    `rate` 1/s, so that it passes `tilt` ln(F^k / true^k) / rate before the horizon's end."""

    def probe(f):
        if f < true:
            return Probe(f, False, tilt * (f / true) ** k, math.nan, 0.0)
        t = max(horizon - k * math.log(f / true) / rate, 0.0)
        return Probe(f, True, tilt * 1.01, t, 0.0, rate)

    return probe


class Recorded:
    """Any probe(magnitude) -> Probe, recording the magnitudes asked of it."""

    def __init__(self, probe):
        self.probe, self.calls = probe, []

    def __call__(self, f):
        self.calls.append(f)
        return self.probe(f)


def _checked(search, probe, topple, true):
    """The number of probes `search` needs to find the step at `true` on `probe`, the
    contract checked."""
    recorded = Recorded(probe)
    lower, upper, status, _ = search(recorded, topple)
    assert status == "ok"
    check_contract(lower, upper, topple, recorded)
    assert lower.magnitude < true <= upper.magnitude
    return len(recorded.calls)


@pytest.mark.parametrize("rel_tol", [0.2, 0.02, 0.001])
@pytest.mark.parametrize("true", [0.01, 0.37, 37.3, 4321.0])
def test_interpolating_search_honours_tolerance_on_a_step_with_no_tilt_to_go_by(rel_tol, true):
    """Every probe reports no tilt and no rate: the interpolation has nothing to go by, and
    the fallback to bisection must still close the bracket, in about the bisection's
    number of probes (the bracket halves at least every second probe)."""
    topple = ToppleConfig(rel_tol=rel_tol)
    n = _checked(
        interpolate_search, lambda f: Probe(f, f >= true, 0.0, math.nan, 0.0), topple, true
    )
    grow = abs(math.log(true / topple.initial_force)) / math.log(topple.bracket_factor**3) + 3
    assert n <= grow + 2 * math.ceil(math.log2(topple.bracket_factor**3 / rel_tol)) + 1


@pytest.mark.parametrize("true", [1.3, 37.3, 160.0, 1500.0])
@pytest.mark.parametrize("k", [1.0, 2.0, 4.0])
def test_interpolating_search_uses_the_tilt_to_save_probes(true, k):
    """On a lean model (the tilt grows as F^k to the threshold, then falls sooner the
    harder the kick) the tilts tell where the threshold is: the interpolating search
    keeps the tolerance and needs well under the bisection's probes (5 of 7 to 3 of 14)."""
    topple = ToppleConfig(rel_tol=0.02, max_force=5000.0)
    probe = _lean_model(true, k, rate=4.0)
    bisect = _checked(bracket_and_bisect, probe, topple, true)
    interpolate = _checked(interpolate_search, probe, topple, true)
    assert interpolate <= max(0.7 * bisect, 5)


@pytest.mark.parametrize("true", [1.3, 37.3, 1500.0])
@pytest.mark.parametrize("k", [1.0, 4.0])
@pytest.mark.parametrize("rate_error", [0.1, 10.0])
def test_interpolating_search_stays_bounded_when_the_fall_rate_misleads(true, k, rate_error):
    """The toppled probes report a fall rate 10 times too small or too large, so the
    interpolation aims wrong: the fallbacks (the bracket growing at least as the
    bisection's once a prediction failed, a bisection after every step that did not
    halve the bracket) keep it within twice the bisection's probes."""
    topple = ToppleConfig(rel_tol=0.02, max_force=5000.0)
    lean = _lean_model(true, k, rate=4.0)

    def probe(f):
        p = lean(f)
        return dataclasses.replace(p, tilt_rate=p.tilt_rate * rate_error) if p.toppled else p

    bisect = _checked(bracket_and_bisect, probe, topple, true)
    assert _checked(interpolate_search, probe, topple, true) <= 2 * bisect


def test_interpolating_search_keeps_the_tolerance_where_the_outcome_is_not_monotonic():
    """Topples in [100, 140) and from 150 N on (as measured at 10 rad/s, 200 ms): the
    search may find either flip, but always with a toppling and an upright probe within
    the tolerance."""
    topple = ToppleConfig(rel_tol=0.02)

    def probe(f):
        toppled = 100.0 <= f < 140.0 or f >= 150.0
        return Probe(f, toppled, 61.0 if toppled else 60.0 * min(f / 100.0, 0.99), 1.0, 0.0, 2.0)

    lower, upper, status, _ = interpolate_search(probe, topple)
    assert status == "ok" and upper.toppled and not lower.toppled
    assert upper.magnitude - lower.magnitude <= 0.02 * upper.magnitude
    assert upper.magnitude == pytest.approx(100.0, rel=0.02) or upper.magnitude == pytest.approx(
        150.0, rel=0.02
    )


def test_interpolating_search_reports_no_threshold_and_a_fall_without_kick():
    topple = ToppleConfig(max_force=500.0)
    lower, upper, status, note = interpolate_search(
        lambda f: Probe(f, False, 1.0, math.nan, 0.0), topple
    )
    assert status == "no_topple_up_to_max_force" and upper is None
    assert lower.magnitude == 500.0 and "500" in note
    _, upper, status, _ = interpolate_search(lambda f: Probe(f, True, 61.0, 0.1, 0.0), topple)
    assert status == "topples_without_kick" and upper.magnitude == 0.0


def test_the_search_setting_is_checked():
    match = r"topple\.search: must be one of bisect, interpolate, scan"
    with pytest.raises(ConfigError, match=match):
        load_topple(SCENARIOS / "topple_paper.yaml", ["topple.search=secant"])


def test_probes_that_topple_below_an_upright_one_are_flagged():
    """As measured at 2 rad/s with a 50 ms pulse: 55.2 N topples, 56.25 N does not,
    56.9 N does. Consistent probes (every toppled one above every upright one) are not
    flagged, whatever their order."""

    def probes(*pairs):
        return [Probe(f, t, 0.0, math.nan, 0.0) for f, t in pairs]

    assert monotonic_probes(probes((20, False), (80, True), (40, False), (60, True)))
    assert monotonic_probes(probes((20, True), (2.5, True))) and monotonic_probes([])
    assert not monotonic_probes(probes((55.16, True), (56.25, False), (56.875, True)))
    nan = math.nan
    result = ThresholdResult(
        *(56.875, 56.25, nan, nan, nan, nan, nan, nan, 4, "ok", ""),
        probes=probes((55.16, True), (56.25, False), (56.875, True)),
        wall_time=0.0,
    )
    assert threshold_row(result, ToppleConfig(), {})["probes_monotonic"] is False


# ---------------------------------------------------------------- under mutation
# Each of these pins one promise of the interpolating search or of tilt_score that the
# tests above leave free (the mutants of benchmarks/results/mutation.json they kill).


def test_a_topple_scenario_loads_alike_from_a_file_a_string_or_a_tree():
    """load_topple reads the file, the string or the dict it is given (the scenario's
    own max_force, 2000 N, not the 5000 N default) and applies the overrides to each."""
    import yaml

    path = SCENARIOS / "topple_paper.yaml"
    text = path.read_text()
    set_horizon = ["topple.horizon=2.5"]
    loaded = [
        load_topple(path, set_horizon),
        load_topple(data=text, overrides=set_horizon),
        load_topple(tree=yaml.safe_load(text), overrides=set_horizon),
    ]
    for config, topple in loaded:
        assert topple.max_force == yaml.safe_load(text)["topple"]["max_force"] == 2000.0
        assert topple.horizon == 2.5 and config == loaded[0][0]


@pytest.mark.parametrize("k", [1.0, 2.0])
def test_the_tilt_score_is_the_log_of_the_kick_the_lean_needs(k):
    """On the lean model (tilt 60 (F / true)^k below the threshold, a fall at 4/s above)
    a kick of e^-score times F tips the balance at the horizon's end: the score is
    k ln(F / true) on both sides, small upright tilts (0.3 deg at 0.5 N) included."""
    from cobra_drake.studies.topple import tilt_score

    topple = ToppleConfig()
    probe = _lean_model(100.0, k, rate=4.0, horizon=topple.horizon, tilt=topple.tilt_deg)
    for f in (0.5, 10.0, 60.0, 150.0, 400.0):
        assert tilt_score(probe(f), topple) == pytest.approx(k * math.log(f / 100.0), rel=1e-9)


def test_the_tilt_score_tells_the_outcome_and_invents_no_growth():
    """Its sign is the outcome (toppled > 0 even right at the criterion, with no time
    left; upright <= 0); a toppled probe that overshot to 120 deg with no time left
    would, if its lean is linear in the kick, have toppled at half the kick (ln 2); a
    fall rate or a topple time that was not measured adds no growth."""
    from cobra_drake.studies.topple import tilt_score

    topple = ToppleConfig()  # tilt_deg 60, horizon 1.5 s
    at_the_end = Probe(100.0, True, 60.0, topple.horizon, 0.0, 4.0)
    assert tilt_score(at_the_end, topple) > 0.0
    assert tilt_score(Probe(100.0, False, 60.0, math.nan, 0.0), topple) <= 0.0
    overshot = Probe(100.0, True, 120.0, topple.horizon, 0.0, 4.0)
    assert tilt_score(overshot, topple) == pytest.approx(math.log(2.0))
    no_rate = Probe(100.0, True, 60.0, 0.5, 0.0, math.nan)  # 1 s left, rate unknown
    no_time = Probe(100.0, True, 60.0, math.nan, 0.0, 4.0)
    assert tilt_score(no_rate, topple) < 1e-6 and tilt_score(no_time, topple) < 1e-6


def test_the_interpolating_bracket_follows_the_tilt_s_prediction_to_the_near_side():
    """The bracket's next force is the tilt's prediction, aimed to land past the
    threshold: on a linear lean (true 100 N) from an upright 20 N probe, the next
    topples within 10 % above 100 N; from a toppling 20 N probe (true 10 N, fall rate
    exact) the next stays upright within 10 % below 10 N."""
    up = Recorded(_lean_model(100.0, 1.0, rate=4.0))
    interpolate_search(up, ToppleConfig())
    assert 100.0 < up.calls[1] <= 110.0
    down = Recorded(_lean_model(10.0, 1.0, rate=4.0))
    interpolate_search(down, ToppleConfig())
    assert 9.0 <= down.calls[1] < 10.0


def test_the_interpolating_bracket_grows_by_at_most_bracket_factor_cubed():
    """An upright probe of 0.5 deg predicts a threshold 120 times higher; the growth is
    kept to bracket_factor**3 (64 with a factor 4) a probe, up to max_force."""
    topple = ToppleConfig(bracket_factor=4.0, max_force=5000.0)
    probe = Recorded(lambda f: Probe(f, f >= 3000.0, 61.0 if f >= 3000.0 else 0.5, 1.0, 0.0, 2.0))
    interpolate_search(probe, topple)
    assert probe.calls[:3] == [20.0, 20.0 * 4.0**3, 5000.0]


def test_without_a_fall_rate_the_interpolating_bracket_shrinks_by_bracket_factor():
    """Toppling probes with a topple time but no fall rate give nothing to predict from:
    the bracket shrinks by bracket_factor, as the bisection's does."""
    probe = Outcome(lambda f: f >= 3.0)  # toppled probes: topple time 0.3 s, no rate
    lower, upper, status, _ = interpolate_search(probe, ToppleConfig())
    assert status == "ok" and probe.calls[:4] == [20.0, 10.0, 5.0, 2.5]
    check_contract(lower, upper, ToppleConfig(), probe)


@pytest.mark.parametrize(("seed", "first"), [(30.0, 30.0), (1e5, 5000.0), (0.001, 0.05)])
def test_a_seeded_interpolating_search_starts_at_the_seed_within_the_force_range(seed, first):
    topple = ToppleConfig()  # min_force 0.05 N, max_force 5000 N
    probe = Outcome(lambda f: f >= 101.0)
    lower, upper, status, note = interpolate_search(probe, topple, seed=seed)
    assert status == "ok" and note == "" and probe.calls[0] == first
    check_contract(lower, upper, topple, probe)


def test_the_interpolating_search_stops_at_a_bracket_exactly_the_tolerance_wide():
    """20 N topples; 10 N is below min_force (15 N), so the zero kick is tried (upright);
    the bracket [0, 20] is bisected to [10, 20], exactly rel_tol = 0.5 of 20 N: done."""
    topple = ToppleConfig(min_force=15.0, rel_tol=0.5)
    probe = Recorded(lambda f: Probe(f, f >= 12.0, 0.0, math.nan, 0.0))
    lower, upper, status, _ = interpolate_search(probe, topple)
    assert status == "ok" and probe.calls == [20.0, 0.0, 10.0]
    assert (lower.magnitude, upper.magnitude) == (10.0, 20.0)


def test_a_step_that_exactly_halved_the_bracket_is_followed_by_an_interpolation():
    """As above with rel_tol 0.25: [0, 20] bisected to [10, 20] halved the bracket, so the
    next step interpolates (with no tilt to go by it aims at the toppling end), not the
    bisection's midpoint, 15 N."""
    topple = ToppleConfig(min_force=15.0, rel_tol=0.25)
    probe = Recorded(lambda f: Probe(f, f >= 12.0, 0.0, math.nan, 0.0))
    interpolate_search(probe, topple)
    assert probe.calls[:3] == [20.0, 0.0, 10.0] and probe.calls[3] > 15.0


def test_a_step_near_an_end_goes_where_a_flip_would_finish_the_search():
    """The interpolation aims next to an end (no tilt to go by: at the toppling 20 N;
    an upright 59.9 deg against a 600 deg fall: at the upright 20 N): the step goes just
    inside the tolerance from it, so that if the outcome flips there the search is done
    in that one probe (3 in all)."""
    topple = ToppleConfig()  # rel_tol 0.02
    near_upper = Recorded(lambda f: Probe(f, f >= 19.7, 0.0, math.nan, 0.0))
    lower, upper, _, _ = interpolate_search(near_upper, topple)
    assert near_upper.calls[:2] == [20.0, 10.0] and len(near_upper.calls) == 3

    def leaning(f):
        toppled = f >= 20.2
        return Probe(f, toppled, 600.0 if toppled else 59.9, math.nan, 0.0)

    near_lower = Recorded(leaning)
    lower, upper, status, _ = interpolate_search(near_lower, topple)
    assert status == "ok" and near_lower.calls[0] == 20.0 and len(near_lower.calls) == 3
    check_contract(lower, upper, topple, near_lower)


def test_a_violent_fall_far_above_the_threshold_does_not_overflow_the_search():
    """A toppled probe whose lean still had e^1500 of growth left (a fall rate of 1000 1/s
    with the whole 1.5 s horizon to go: a kick 40 times the threshold on a fast-falling
    loop) is a cut no float holds; the search must still close the bracket to the
    tolerance, cutting by at most bracket_factor^3 a probe as its contract says."""
    topple = ToppleConfig(rel_tol=0.02)
    true = 0.5  # N; the search starts at initial_force, 20 N
    lean = _lean_model(true, k=1.0, rate=1000.0)

    def probe(f):  # the fall rate of a violent topple, measured early in the horizon
        p = lean(f)
        return dataclasses.replace(p, topple_time=0.0) if p.toppled else p

    n = _checked(interpolate_search, probe, topple, true)
    grow = math.log(topple.initial_force / true) / math.log(topple.bracket_factor**3) + 3
    assert n <= grow + 2 * math.ceil(math.log2(topple.bracket_factor**3 / topple.rel_tol)) + 1


# ---------------------------------------------------------------- the Illinois rule
# The refinement's specification: Illinois regula falsi (Dowell and Jarratt 1971) on
# tilt_score against ln F, with the docstring's safeguards. The probes below have a score
# that is a known function g of ln F, so the textbook iterates can be written out here and
# compared, probe by probe, with the ones the search asks for.


def _scored(g, topple: ToppleConfig, rate: float = 50.0):
    """probe(F) whose tilt_score is g(ln F): upright (g < 0) with a largest tilt of
    tilt_deg e^g, toppled (g > 0) right at the criterion with g / rate s of the horizon
    left to fall at `rate` 1/s."""

    def probe(f):
        s = g(math.log(f))
        if s < 0.0:
            return Probe(f, False, topple.tilt_deg * math.exp(s), math.nan, 0.0)
        return Probe(f, True, topple.tilt_deg, topple.horizon - s / rate, 0.0, rate)

    return probe


class _Illinois:
    """Regula falsi on g against ln F from the bracket [lo, hi], written from the rule: the
    next ln F is where the chord through (ln lo, g_lo), (ln hi, g_hi) crosses zero; the
    new point replaces the end of its sign, with its g; when the same end was replaced
    twice in a row, the end kept has its g halved (Illinois; plain regula falsi with
    halve=False). The safeguards (safeguards=True): a bisection in F when the last step
    left more than half the bracket, the chord's point clamped to [lo / (1 - hop),
    hi (1 - hop)], hop = 0.999 rel_tol."""

    def __init__(self, g, lo, hi, rel_tol, halve=True, safeguards=True):
        self.g, self.lo, self.hi, self.rel_tol = g, lo, hi, rel_tol
        self.halve, self.safeguards = halve, safeguards
        self.g_lo, self.g_hi = g(math.log(lo)), g(math.log(hi))
        self.replaced = None  # "lo" or "hi": the end the last step replaced
        self.before = math.inf  # the bracket's width (N) before the last step

    def done(self):
        return self.hi - self.lo <= self.rel_tol * self.hi

    def chord(self):
        a, b = math.log(self.lo), math.log(self.hi)
        f = math.exp((a * self.g_hi - b * self.g_lo) / (self.g_hi - self.g_lo))
        if self.safeguards:
            hop = 0.999 * self.rel_tol
            f = min(max(f, self.lo / (1.0 - hop)), self.hi * (1.0 - hop))
        return f

    def candidates(self):
        """The next probe (N) the rule allows: the chord's, or bisection's after a step
        that left more than half the bracket. A bisection halves the bracket exactly, so
        after one round-off decides: there both are allowed."""
        if not self.safeguards:
            return [self.chord()]
        width, half = self.hi - self.lo, 0.5 * self.before
        mid = 0.5 * (self.lo + self.hi)
        if abs(width - half) <= 1e-9 * width:
            return [self.chord(), mid]
        return [mid] if width > half else [self.chord()]

    def take(self, f):
        """The bracket after probing f (N)."""
        self.before = self.hi - self.lo
        s = self.g(math.log(f))
        if s > 0.0:
            if self.halve and self.replaced == "hi":
                self.g_lo *= 0.5
            self.hi, self.g_hi, self.replaced = f, s, "hi"
        else:
            if self.halve and self.replaced == "lo":
                self.g_hi *= 0.5
            self.lo, self.g_lo, self.replaced = f, s, "lo"

    def run(self, limit=1000):
        """The probes (N) to the tolerance (at most `limit`), the chord's where round-off
        decides."""
        probes = []
        while not self.done() and len(probes) < limit:
            probes.append(self.candidates()[0])
            self.take(probes[-1])
        return probes


def _bracket_end(calls, probe):
    """How many of `calls` the bracket phase made: up to the first flip of the outcome."""
    first = probe(calls[0]).toppled
    return next(i for i, f in enumerate(calls) if probe(f).toppled != first) + 1


def _convex(true):  # g = F / true - 1: the chord undershoots, the upper end stays
    return lambda x: math.exp(x) / true - 1.0


def _concave(true):  # g = 1 - true / F: the chord overshoots, the lower end stays
    return lambda x: 1.0 - true / math.exp(x)


@pytest.mark.parametrize("shape", [_convex, _concave])
@pytest.mark.parametrize("true", [3.7, 15.4, 37.3, 150.0])
@pytest.mark.parametrize("rel_tol", [0.02, 1e-3, 1e-6])
def test_the_refinement_probes_where_the_illinois_rule_says(shape, true, rel_tol):
    """On a score curved in ln F (convex: plain regula falsi would keep the upper end for
    ever; concave: the lower end), every probe after the bracket is the textbook Illinois
    iterate with the docstring's safeguards, from the bracket the search found, and the
    search stops where the tolerance is first met. At 15.4 N the bracket (20 N shrunk by
    the score's prediction) closes just below the root, so the first chord halves it and
    the second uses the kept end's value as the rule leaves it."""
    topple = ToppleConfig(rel_tol=rel_tol)
    g = shape(true)
    probe = Recorded(_scored(g, topple))
    lower, upper, status, _ = interpolate_search(probe, topple)
    assert status == "ok"
    n = _bracket_end(probe.calls, probe.probe)
    rule = _Illinois(g, *sorted(probe.calls[n - 2 : n]), rel_tol)
    for f in probe.calls[n:]:  # each probe as the rule says, from the probes before it
        assert not rule.done()
        assert any(f == pytest.approx(c, rel=1e-9) for c in rule.candidates()), f
        rule.take(f)
    assert rule.done()
    assert lower.magnitude < true <= upper.magnitude


@pytest.mark.parametrize(("true", "k"), [(37.3, 1.0), (37.3, 2.0), (150.0, 0.5), (3.7, 1.0)])
def test_on_a_score_linear_in_ln_f_the_first_interpolation_lands_on_the_root(true, k):
    """The chord of a straight line is the line: the first interpolated probe is the
    threshold itself, to round-off."""
    topple = ToppleConfig()
    probe = Recorded(_scored(lambda x: k * (x - math.log(true)), topple))
    interpolate_search(probe, topple)
    n = _bracket_end(probe.calls, probe.probe)
    assert probe.calls[n] == pytest.approx(true, rel=1e-12)


def test_on_the_convex_score_the_halving_is_what_moves_the_kept_end():
    """The test input above is one where the halving matters: from the search's bracket
    to rel_tol 1e-6, plain regula falsi (no halving, no safeguards) keeps the upper end
    until its lower end has crept to the root's round-off, several times as many probes
    as Illinois needs (its order is 1.44: a handful)."""
    topple = ToppleConfig(rel_tol=1e-6)
    g = _convex(37.3)
    probe = Recorded(_scored(g, topple))
    interpolate_search(probe, topple)
    n = _bracket_end(probe.calls, probe.probe)
    lo, hi = sorted(probe.calls[n - 2 : n])
    illinois = _Illinois(g, lo, hi, 1e-6, safeguards=False).run()
    plain = _Illinois(g, lo, hi, 1e-6, halve=False, safeguards=False).run()
    assert len(illinois) <= 8 and len(plain) > 3 * len(illinois)
    assert all(f < 37.3 for f in plain[:-1])  # every probe but the last below the root


def test_threshold_figure_plots_the_tables_thresholds_bounds_and_the_paper_curve(
    tmp_path, monkeypatch
):
    """The figure's data, not its pixels: one solid curve per pulse duration through the
    found thresholds (sorted by spin), the lower bounds of the cases with no threshold as
    open triangles, failed cases left out, and one dashed curve per growth rate: the
    first-order moment of the paper's sigmoid tilt (1 deg) over the hand lever arm."""
    import matplotlib

    matplotlib.use("Agg")
    import numpy as np
    import pandas as pd

    from cobra_drake.analysis import kick as K
    from cobra_drake.run import figures
    from cobra_drake.studies.topple import threshold_figure

    table = pd.DataFrame(
        {
            "case_id": range(6),
            "status": ["ok", "ok", "ok", "ok", "error", "ok"],
            "search_status": ["ok", "ok", "no_topple_up_to_max_force", "ok", "ok", "ok"],
            "pulse_duration": [0.02, 0.02, 0.02, 0.05, 0.02, 0.05],
            "spin_at_kick": [6.0, 2.0, 9.0, -4.0, 3.0, 1.0],
            "threshold_force": [30.0, 10.0, np.nan, 50.0, 99.0, 20.0],
            "force_below": [25.0, 8.0, 70.0, 45.0, 90.0, 15.0],
            "horizon": [2.0] * 6,
            "topple_tilt_deg": [30.0] * 6,
        }
    )
    figs = []
    monkeypatch.setattr(figures, "save_figure", lambda fig, path: figs.append(fig) or path)
    path = tmp_path / "threshold.png"
    assert threshold_figure(table, path, growth_rates=(1.0, 20.0)) == path
    (ax,) = figs[0].axes
    lines = [
        (ln.get_xdata(), ln.get_ydata(), ln.get_linestyle(), ln.get_marker()) for ln in ax.lines
    ]
    solid = [(list(x), list(y)) for x, y, style, marker in lines if marker == "o"]
    assert solid == [([2.0, 6.0], [10.0, 30.0]), ([-4.0, 1.0], [50.0, 20.0])]
    (bound,) = [(list(x), list(y)) for x, y, style, marker in lines if marker == "^"]
    assert bound == ([9.0], [70.0])
    dashed = [(np.asarray(x), np.asarray(y)) for x, y, style, _ in lines if style == "--"]
    assert len(dashed) == 2
    loop = K.make_loop()
    arm = 2 * 0.191 * math.sqrt(3) / 2 + 0.07  # apothem of side 2 x 19.1 cm + 7 cm
    for (x, y), k in zip(dashed, (1.0, 20.0), strict=True):
        np.testing.assert_allclose(x, np.linspace(0.25, 10.0, 16))  # up to |spin| or 10
        for spin, force in zip(x[::5], y[::5], strict=True):
            settings = K.KickSettings(spin=float(spin), tilt_deg=1.0, k=[k])
            assert force == pytest.approx(K.first_order_peak(loop, settings, k) / arm, rel=0.035)
    assert ax.get_yscale() == "log"
    # What tells the curves apart: labels, the bound in its curve's colour, open
    # triangles, grey paper curves thicker with k, the axes' units and the criterion.
    solid_lines = [ln for ln in ax.lines if ln.get_marker() == "o"]
    assert [ln.get_label() for ln in solid_lines] == ["pulse 20 ms", "pulse 50 ms"]
    (triangle,) = [ln for ln in ax.lines if ln.get_marker() == "^"]
    assert triangle.get_color() == solid_lines[0].get_color() != solid_lines[1].get_color()
    assert triangle.get_markerfacecolor() == "none"
    assert triangle.get_label() == "pulse 20 ms: upright up to (no threshold found)"
    grey = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    assert all(ln.get_color() == "0.4" for ln in grey)
    assert grey[0].get_linewidth() < grey[1].get_linewidth()
    assert [ln.get_label() for ln in grey] == [
        f"paper: virtual force for a 1 deg tilt, k = {k}/s" for k in ("1", "20")
    ]
    assert "(rad/s)" in ax.get_xlabel() and "(N)" in ax.get_ylabel()
    assert ax.get_title().endswith("(tilt > 30 deg within 2 s)")


def _figure_axes(monkeypatch, tmp_path, table, **kw):
    """The axes `threshold_figure` draws for `table`, captured instead of saved."""
    import matplotlib

    matplotlib.use("Agg")
    from cobra_drake.run import figures
    from cobra_drake.studies.topple import threshold_figure

    figs = []
    monkeypatch.setattr(figures, "save_figure", lambda fig, path: figs.append(fig) or path)
    threshold_figure(table, tmp_path / "t.png", **kw)
    return figs[0].axes[0]


def test_threshold_figure_splits_by_swept_fields_and_follows_the_model(tmp_path, monkeypatch):
    """A swept field other than the spin gives its own curves (NaN a value of its own,
    sorted by pulse), the paper curve reaches the largest |spin| and follows the model
    (twice the masses: twice the force), two horizons leave the criterion out of the
    title; a table without status columns is drawn whole, with no bounds."""
    import numpy as np
    import pandas as pd

    from cobra_drake.studies.topple import paper_virtual_force

    table = pd.DataFrame(
        {
            "status": ["ok"] * 4,
            "search_status": ["ok"] * 4,
            "pulse_duration": [0.05, 0.02, 0.02, 0.02],
            "terrain": ["b", "a", np.nan, "a"],
            "spin": [1.0, 2.0, 3.0, 4.0],  # the sweep's own spin: not a curve of its own
            "spin_at_kick": [3.0, -14.0, 2.0, 5.0],
            "threshold_force": [40.0, 30.0, 20.0, 10.0],
            "horizon": [1.0, 2.0, 2.0, 2.0],
            "topple_tilt_deg": [30.0] * 4,
            "friction": [0.6] * 4,  # the same in every case: not swept
            "seed": [7.0, np.nan, np.nan, np.nan],  # one value, NaN elsewhere: not swept
        }
    )
    heavy = twice_as_heavy()
    ax = _figure_axes(monkeypatch, tmp_path, table, growth_rates=(5.0,), model=heavy)
    solid = [ln for ln in ax.lines if ln.get_marker() == "o"]
    assert [ln.get_label() for ln in solid] == [
        "pulse 20 ms, terrain=a",
        "pulse 20 ms, terrain=nan",
        "pulse 50 ms, terrain=b",
    ]
    assert [list(ln.get_xdata()) for ln in solid] == [[-14.0, 5.0], [2.0], [3.0]]
    (paper,) = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    x = np.asarray(paper.get_xdata())
    np.testing.assert_allclose(x, np.linspace(0.25, 14.0, 16))
    np.testing.assert_allclose(paper.get_ydata(), 2 * paper_virtual_force(x, 5.0), rtol=1e-9)
    assert "within" not in ax.get_title()

    bare = table[["pulse_duration", "spin_at_kick", "threshold_force"]].assign(
        force_below=1.0, status="error"
    )
    ax = _figure_axes(monkeypatch, tmp_path, bare.drop(columns="status"), growth_rates=(5.0,))
    assert [len(ln.get_xdata()) for ln in ax.lines if ln.get_marker() == "o"] == [3, 1]
    assert not [ln for ln in ax.lines if ln.get_marker() == "^"]
    ax = _figure_axes(monkeypatch, tmp_path, bare, growth_rates=(5.0,))  # every case failed
    assert not [ln for ln in ax.lines if ln.get_marker() == "o"]
    (paper,) = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    np.testing.assert_allclose(paper.get_xdata(), np.linspace(0.25, 10.0, 16))


def test_a_scan_finds_the_smallest_toppling_force_where_a_bisection_finds_another_flip():
    """Topples in [12, 13) and from 30 N: from 10 N by 1 N the scan probes 10, 11, 12 N, in
    that order, and reports 12 N with 11 N below it; the bisection from 20 N finds the
    flip near 30 N, not the smaller one."""
    topples = lambda f: 12.0 <= f < 13.0 or f >= 30.0  # noqa: E731
    topple = ToppleConfig(initial_force=10.0, search="scan", scan_step=1.0)
    probe = Outcome(topples)
    lower, upper, status, _ = scan_search(probe, topple)
    assert status == "ok" and probe.calls == [10.0, 11.0, 12.0]
    assert (lower.magnitude, upper.magnitude) == (11.0, 12.0)
    _, bisected, _, _ = bracket_and_bisect(Outcome(topples), ToppleConfig(initial_force=20.0))
    assert bisected.magnitude >= 30.0
    # a seed does not move the scan: it starts from below
    again = Outcome(topples)
    assert scan_search(again, topple, seed=29.0)[1].magnitude == 12.0 and again.calls[0] == 10.0


def test_a_scan_that_topples_at_its_start_tries_the_zero_kick():
    topple = ToppleConfig(initial_force=20.0, search="scan", scan_step=5.0)
    probe = Outcome(lambda f: f >= 1.0)
    lower, upper, status, _ = scan_search(probe, topple)
    assert status == "ok" and probe.calls == [20.0, 0.0]
    assert (lower.magnitude, upper.magnitude) == (0.0, 20.0)
    probe = Outcome(lambda f: True)
    lower, upper, status, note = scan_search(probe, topple)
    assert status == "topples_without_kick" and lower is None and upper.magnitude == 0.0 and note


def test_a_scan_ends_at_max_force_or_a_divergence():
    """No topple: every grid point up to max_force probed, max_force itself when on the
    grid, none above it; a divergence ends the scan with the last upright one below."""
    topple = ToppleConfig(initial_force=20.0, max_force=50.0, search="scan", scan_step=10.0)
    probe = Outcome(lambda f: False)
    lower, upper, status, note = scan_search(probe, topple)
    assert status == "no_topple_up_to_max_force" and upper is None and "50" in note
    assert probe.calls == [20.0, 30.0, 40.0, 50.0] and lower.magnitude == 50.0
    off_grid = dataclasses.replace(topple, max_force=55.0)
    probe = Outcome(lambda f: False)
    scan_search(probe, off_grid)
    assert max(probe.calls) == 50.0
    probe = Outcome(lambda f: f >= 45.0, diverges_above=35.0)
    lower, upper, status, note = scan_search(probe, topple)
    assert status == "diverged_above" and upper is None and lower.magnitude == 30.0
    assert "diverged" in note


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["topple.search=scan", "topple.scan_step=0"], r"topple\.scan_step: must be > 0 N"),
        (
            ["topple.search=scan", "topple.seed_from_neighbours=true"],
            r"topple\.seed_from_neighbours: a scan starts from initial_force",
        ),
    ],
)
def test_the_scan_settings_are_checked(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_topple(SCENARIOS / "topple_paper.yaml", overrides)
