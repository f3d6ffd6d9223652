"""The steering studies' measuring tools (docs/steering.md, "Held-out seeds", "The
observers' contact phase in closed loop"): the module agreement and its lag, the summary
across seeds, the columns of the estimator's and the observers' contact."""

import numpy as np
import pytest

from cobra_drake.analysis.steering_metrics import module_agreement
from cobra_drake.config import load_scenario
from cobra_drake.robot.state_kinematics import state_kinematics
from cobra_drake.run.runner import Run
from cobra_drake.studies.steering_runs import seed_summary
from cobra_drake.systems import tumble_estimator as TE

BALANCE = "scenarios/balance_tumble.yaml"
QUIET = ["output.recording=false", "output.figures=false", "kicks=[]"]


def test_module_agreement_finds_a_known_lag():
    """A truth switching module every 37 samples of 2 ms and an estimate that is the same
    sequence 5 samples (10 ms) late: wrong for 5 samples after each switch at no lag,
    exactly right at 10 ms;
    an estimate that is 0 (no contact) a quarter of the time agrees at most 3/4."""
    t = np.arange(2000) * 0.002
    truth = (np.arange(2000) // 37) % 12 + 1
    late = np.concatenate([np.full(5, truth[0]), truth[:-5]])
    a = module_agreement(t, late, truth, max_lag=0.05)
    assert a["lag_s"] == pytest.approx(0.010)
    assert a["agreement_at_lag"] == pytest.approx(1.0)
    # Each switch at sample i leaves the estimate wrong for min(5, 2000 - i) samples.
    switches = np.flatnonzero(np.diff(truth)) + 1
    wrong = np.minimum(5, 2000 - switches).sum()
    assert a["agreement"] == pytest.approx(1 - wrong / 2000, abs=1e-12)
    gappy = np.where(np.arange(2000) % 4 == 0, 0, truth)
    b = module_agreement(t, gappy, truth)
    assert b["none"] == pytest.approx(0.25) and b["agreement"] == pytest.approx(0.75)


def test_seed_summary_counts_and_spreads():
    """Three seeds, one toppled: the count, the Wilson 95 % interval of 1/3 (Newcombe
    1998: 0.0615-0.7923), the median and range of a number (NaN skipped) and of each
    waypoint's miss."""
    results = [
        {"toppled": False, "time": 1.0, "miss": [0.5, 2.0]},
        {"toppled": True, "time": None, "miss": [0.2, 4.0]},
        {"toppled": False, "time": 3.0, "miss": [0.9]},
    ]
    records = [{"status": "ok", "result": r} for r in results]
    s = seed_summary(records + [{"status": "failed", "error": "x"}])
    assert s["seeds"] == 3 and s["failed"] == 1
    assert s["toppled"]["count"] == 1 and s["toppled"]["of"] == 3
    assert s["toppled"]["wilson_95"] == pytest.approx([0.0615, 0.7923], abs=1e-4)
    assert s["time"] == {"median": 2.0, "min": 1.0, "max": 3.0, "n": 2}
    assert s["miss"][0]["median"] == 0.5 and s["miss"][1] == {
        "median": 3.0,
        "min": 2.0,
        "max": 4.0,
        "n": 2,
    }


def test_the_estimators_and_the_observers_contact_columns_do_not_collide():
    """With the steering and the online observers in one run, the observers'
    est_contact_module is theirs (the estimator's lowest module is est_lowest_module),
    and the truth column lowest_module is the module lowest along the slope normal in
    the plant's own poses."""
    config = load_scenario(
        BALANCE,
        [
            "duration=0.3",
            *QUIET,
            "observer.enabled=true",
            "observer.after_run=false",
            "observer.generalized=false",
        ],
    )
    run = Run(config)
    run.advance(config.duration)
    result = run.collect()
    df, station = result.timeseries, run.station
    n = len(df)
    kin = state_kinematics(station.plant, station.instance, result.states.T)
    columns = {c: df[c].to_numpy() for c in df}
    observers = station.addon("observers").columns(station, run.root, n, columns, kin)
    steering = station.addon("steering").columns(station, run.root, n, columns, kin)
    assert not set(observers) & set(steering)
    np.testing.assert_array_equal(df.est_contact_module, observers["est_contact_module"])
    estimate = station.log_data("steering_estimate_log", run.root, n)[TE.CONTACT_MODULE]
    np.testing.assert_array_equal(df.est_lowest_module, np.rint(estimate))
    z = station.X_WG.rotation().col(2)
    plant, context = station.plant, station.plant.CreateDefaultContext()
    for k in (0, n // 2, n - 1):
        plant.SetPositionsAndVelocities(context, result.states[k])
        heights = [plant.EvalBodyPoseInWorld(context, b).translation() @ z for b in station.bodies]
        assert df.lowest_module.iloc[k] == int(np.argmin(heights)) + 1
