"""The one-run-path refactor changed no number: every run path gives what main gave
before it (tests/data/main_baseline.json, recorded from commit f9ff194 with the old
code). A regression guard for the refactor, not a physics check: the physics checks are
in the other test files.

The one change is explained: the manoeuvre's supervisor now keeps its mode as abstract
state, which Drake updates in an unrestricted update; those see the state at their own
instant (as the observers do), where the old discrete update saw the state after the
plant's step at that instant, one plant step ahead of its clock. A decision can then
fall one supervisor period (10 ms) later, and the manoeuvre's trajectory differs from
there on."""

import json
import math
from pathlib import Path

import pytest
from conftest import SCENARIOS

from cobra_drake.config import load_scenario
from cobra_drake.run.runner import run_scenario
from cobra_drake.studies.observation import observe
from cobra_drake.studies.topple import find_threshold, load_topple

BASE = json.loads((Path(__file__).parent / "data" / "main_baseline.json").read_text())
# main's joints were bare torque sources clamped at the effort limit: the "clamp" preset
# of model.actuator since issue 13 (the default is now the gearmotor).
CLAMP = ["model.actuator.preset=clamp"]
REL = 1e-9  # the same arithmetic in the same order: equal to round-off


def _close(got: dict, expected: dict):
    for key, value in expected.items():
        assert got[key] == pytest.approx(value, rel=REL, abs=1e-300), key


@pytest.mark.parametrize("case", ["paper_3s", "lean_2s"])
def test_paper_scenario_summary_is_mains(case):
    b = BASE[case]
    result = run_scenario(load_scenario(SCENARIOS / "paper_tumble.yaml", b["overrides"] + CLAMP))
    _close(result.summary, b["summary"])
    if "final_state_sum" in b:
        assert abs(result.states[-1]).sum() == pytest.approx(b["final_state_sum"], rel=REL)


def test_observer_metrics_are_mains():
    b = BASE["observer_1s"]
    _, metrics = observe(load_scenario(SCENARIOS / "paper_tumble.yaml", b["overrides"] + CLAMP))
    _close(metrics["contact"], b["contact"])
    _close(metrics["generalized"], b["generalized"])


def test_topple_threshold_and_every_probe_are_mains():
    b = BASE["topple_10"]
    config, topple = load_topple(SCENARIOS / "topple_paper.yaml", b["overrides"] + CLAMP)
    result = find_threshold(config, topple)
    assert (result.threshold, result.below, result.n_simulations) == (
        b["threshold"],
        b["below"],
        b["n_simulations"],
    )
    assert result.spin_at_kick == pytest.approx(b["spin_at_kick"], rel=REL)
    assert [[p.magnitude, p.toppled] for p in result.probes] == [p[:2] for p in b["probes"]]
    for probe, (_, _, tilt) in zip(result.probes, b["probes"]):
        assert probe.max_tilt_deg == pytest.approx(tilt, rel=REL)


def test_maneuver_timeline_is_mains_within_one_supervisor_period():
    b = BASE["maneuver_8_5s"]
    # main's latch_and_tumble.yaml had integral action (ki = 60), needed by the clamp.
    config = load_scenario(
        SCENARIOS / "latch_and_tumble.yaml", b["overrides"] + CLAMP + ["controller.ki=60"]
    )
    result = run_scenario(config)
    timeline = result.summary["mode_timeline"]
    assert [m["mode"] for m in timeline] == [m["mode"] for m in b["mode_timeline"]]
    period = config.maneuver.period
    for got, expected in zip(timeline, b["mode_timeline"]):
        # Each transition at most one decision later than main's (module docstring),
        # two once two decisions add up.
        assert 0 <= got["t_start"] - expected["t_start"] <= 2 * period + 1e-9, got["mode"]
    # Before the first decision that differs, the runs are the same.
    assert result.summary["max_abs_torque"] == b["summary"]["max_abs_torque"]
    assert math.isclose(result.summary["simulated_time"], b["summary"]["simulated_time"])
