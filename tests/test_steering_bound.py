"""The steering ORACLE (studies/steering_bound.py, docs/steering-bound.md): its rollouts
are the plant's own continuation, its scores are the lean the run's table reports, it
commits the argmin, and a bad setting is one line."""

import math

import numpy as np
import pytest

from cobra_drake.config import load_scenario
from cobra_drake.errors import ConfigError
from cobra_drake.run.runner import Run
from cobra_drake.studies.steering_bound import (
    BendOracle,
    OracleSettings,
    check_settings,
    run_oracle,
)

BALANCE = "scenarios/balance_tumble.yaml"
OPEN_LOOP = [
    "output.recording=false",
    "output.figures=false",
    "kicks=[]",
    "steering.mode=open_loop",
]


def config(duration, *extra):
    return load_scenario(BALANCE, [f"duration={duration}", *OPEN_LOOP, *extra])


def plant_state(run):
    plant = run.station.plant
    return plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(run.root))


def open_loop_run(bend_deg, duration):
    """The plain open-loop run of the scenario with a fixed bend (the runner's path,
    no oracle): its table and final state."""
    run = Run(config(duration, f"steering.bend_deg={bend_deg}"), record=False)
    run.advance(duration)
    return run.collect().timeseries, plant_state(run)


def column_at(df, times, column="lean_deg"):
    """`column` of the table's rows at `times` (s), each a logged sample."""
    t = df["t"].to_numpy()
    rows = [int(np.argmin(np.abs(t - s))) for s in times]
    assert np.allclose(t[rows], times, atol=1e-9)
    return df[column].to_numpy()[rows]


def test_a_rollout_from_a_cloned_context_is_the_run_continued_exactly():
    """At 0.3 s (after a bend switch) the oracle's one candidate, rolled out on a fork for
    0.4 s, and the run itself continued with the same bend give the same true lean at
    every sample, bit for bit, and the commit reaches the rollout's state exactly."""
    settings = OracleSettings(bends_deg=(-20.0,), horizon=0.4, decision_period=0.1)
    run = Run(config(1.0, "steering.bend_deg=15"), record=False)
    run.advance(0.3)
    oracle = BendOracle(run, settings)
    decision = oracle.decide()
    rollout = decision.candidates[0]
    assert run.time == pytest.approx(0.3, abs=1e-12)  # deciding does not move the run
    oracle.commit(decision)
    assert decision.replayed is True
    oracle.set_bend(run, math.radians(-20.0))
    leans = [oracle.lean_and_heading(run)[0]]
    for k in range(3, 9):
        run.advance(round(0.3 + 0.05 * k, 9))
        leans.append(oracle.lean_and_heading(run)[0])
    assert rollout.lean_deg[1:] == leans
    assert abs(rollout.lean_deg[-1] - rollout.lean_deg[0]) > 0.1  # the lean moved


def test_with_one_candidate_the_oracle_is_the_open_loop_run():
    """The oracle with the single candidate +10 deg reproduces the runner's open-loop run
    with steering.bend_deg 10 (the scenario's own bend_deg left at 0): the commanded
    parameter is what the controller uses."""
    T = 0.6
    oracle = run_oracle(
        config(T), OracleSettings(bends_deg=(10.0,), horizon=0.3, decision_period=0.15)
    )
    df, x = open_loop_run(10.0, T)
    assert all(d.replayed for d in oracle.decisions)
    assert np.array_equal(plant_state_of(oracle), x)
    assert np.array_equal(oracle.result.timeseries["lean_deg"], df["lean_deg"])
    assert oracle.result.timeseries["bend_deg"].iloc[-1] == pytest.approx(10.0, abs=1e-9)


def plant_state_of(oracle):
    return oracle.result.states[-1]


def test_scores_are_the_tables_lean_and_the_best_is_their_argmin():
    """From the start, each candidate's score is the integral of lean^2 (plus the effort
    term) recomputed from the plain open-loop run of that bend (the time series' lean);
    the decision's best is the smallest of those."""
    settings = OracleSettings(bends_deg=(-30.0, 30.0), horizon=0.5, decision_period=0.1)
    run = Run(config(1.0), record=False)
    decision = BendOracle(run, settings).decide()
    dt = settings.sample_period
    times = dt * np.arange(1, 11)
    expected = []
    for bend in settings.bends_deg:
        df, _ = open_loop_run(bend, settings.horizon)
        lean = column_at(df, times)
        expected.append(dt * float((lean**2).sum() + 10 * settings.effort_weight * bend**2))
    scores = [c.score for c in decision.candidates]
    assert scores == pytest.approx(expected, rel=1e-9)
    assert abs(expected[0] - expected[1]) > 1.0  # the two bends do differ
    assert decision.best == int(np.argmin(expected))


def test_two_segment_tree_shares_its_first_part():
    """With two segments, the sequence (a, a) is the one-segment candidate a held over
    the same horizon: the same lean, to the bit (the first part is simulated once and
    forked for each second part)."""
    bends = (-25.0, 25.0)
    one = BendOracle(Run(config(1.0), record=False), OracleSettings(bends_deg=bends, horizon=0.4))
    two = BendOracle(
        Run(config(1.0), record=False),
        OracleSettings(bends_deg=bends, horizon=0.4, segments=2, decision_period=0.1),
    )
    held, tree = one.decide().candidates, two.decide().candidates
    assert [c.bends for c in tree] == [(a, b) for a in np.radians(bends) for b in np.radians(bends)]
    assert tree[0].lean_deg == held[0].lean_deg and tree[3].lean_deg == held[1].lean_deg
    # the same samples, summed in two parts: equal to the last bits
    assert [tree[0].score, tree[3].score] == pytest.approx([c.score for c in held], rel=1e-12)
    assert tree[1].score != tree[0].score  # the second part does matter


@pytest.mark.parametrize(
    "overrides, settings, message",
    [
        ([], {}, None),
        (["steering.mode=closed_loop"], {}, "steering.mode: open_loop"),
        (["steering.start=0.5"], {}, "steering.start: 0"),
        ([], {"bends_deg": (50.0,)}, "within +-steering.u_max_deg"),
        ([], {"decision_period": 0.4, "horizon": 0.6, "segments": 2}, "at most one segment"),
        ([], {"decision_period": 0.125}, "multiple of steering.period"),
        ([], {"horizon": 0.63}, "multiple of sample_period"),
        ([], {"amplitudes": 0}, "amplitudes must be >= 1"),
        ([], {"lean_from": "up"}, "lean_from must be slope or vertical"),
        ([], {"turn_gain": -1.0}, "turn_gain must be >= 0"),
        ([], {"turn_per_lean": 0.0}, "turn_per_lean nonzero"),
        ([], {"turn_lean_max_deg": 0.0}, "turn_lean_max_deg in (0, fallen_deg)"),
    ],
)
def test_a_bad_setting_is_a_one_line_error(overrides, settings, message):
    c = load_scenario(BALANCE, [*OPEN_LOOP, *overrides])
    if message is None:
        check_settings(OracleSettings(**settings), c)
        return
    with pytest.raises(ConfigError) as e:
        check_settings(OracleSettings(**settings), c)
    assert message in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("preview", [True, False])
def test_a_lean_reference_score_is_the_vertical_lean_off_the_turn_lean(preview):
    """Heading by a lean reference: each candidate's score, recomputed from the plain
    open-loop run's table, is dt x sum of (lean from the vertical - the turn's lean)^2 +
    heading_weight x error^2 + the effort term. The lean from the vertical comes from the
    slope geometry alone: a loop at lean phi (from the slope's normal) and heading h on a
    slope of theta has its normal's vertical component cos(phi) sin(theta) sin(h) +
    sin(phi) cos(theta). The turn's lean is -gain x error / turn_per_lean within +-max;
    the error is against the command at each sample (preview) or at the decision."""
    step = "steering.heading_steps=[{at: 0, heading_deg: 0}, {at: 0.25, heading_deg: 5}]"
    settings = OracleSettings(
        bends_deg=(-30.0, 30.0),
        horizon=0.5,
        decision_period=0.1,
        heading_weight=0.01,
        lean_from="vertical",
        turn_gain=1.5,
        turn_lean_max_deg=1.0,
        preview_command=preview,
    )
    run = Run(config(1.0, step), record=False)
    decision = BendOracle(run, settings).decide()
    dt, theta = settings.sample_period, math.radians(10.0)
    times = dt * np.arange(1, 11)
    command = np.where(times >= 0.25, 5.0, 0.0) if preview else np.zeros_like(times)
    expected, clipped = [], 0
    for bend in settings.bends_deg:
        df, _ = open_loop_run(bend, settings.horizon)
        phi = np.radians(column_at(df, times))
        h = np.radians(column_at(df, times, "heading_deg"))
        vertical = np.degrees(
            np.arcsin(np.cos(phi) * np.sin(theta) * np.sin(h) + np.sin(phi) * np.cos(theta))
        )
        error = np.degrees(h) - command
        want = -settings.turn_gain * error / settings.turn_per_lean
        ref = np.clip(want, -1.0, 1.0)
        clipped += int(np.sum(np.abs(want) > 1.0))
        expected.append(
            dt
            * float(
                ((vertical - ref) ** 2).sum()
                + settings.heading_weight * (error**2).sum()
                + 10 * settings.effort_weight * bend**2
            )
        )
    assert [c.score for c in decision.candidates] == pytest.approx(expected, rel=1e-9)
    if preview:
        assert clipped > 0  # the limit does bind after the step
    assert decision.best == int(np.argmin(expected))
