"""The steering studies' measuring tools (docs/steering.md, "Held-out seeds", "The
observers' contact phase in closed loop", "The bend's direct turn"): the module
agreement and its lag, the summary across seeds, the columns of the estimator's and the
observers' contact, and the oracle lean servo against statics."""

import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from cobra_drake.analysis.steering_metrics import (
    heading_step_metrics,
    module_agreement,
    turn_fit,
    turn_limit_metrics,
)
from cobra_drake.config import load_scenario
from cobra_drake.robot.state_kinematics import state_kinematics
from cobra_drake.run.runner import Run
from cobra_drake.station.lean_servo import LeanHold, LeanServoConfig
from cobra_drake.studies import steering_runs as SR
from cobra_drake.studies.direct_turn import direct_turn_numbers
from cobra_drake.systems import contact_forces as CF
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


def test_the_turn_limit_counts_the_decisions_that_asked_for_the_whole_lean():
    """Of 10 samples the first is before any decision (plan_cost 0); of the 9 after, 4
    are at +-2 deg (2 - 1e-12, a hair inside, is at it; 1.99 is not), the last of them
    after the loop fell (tilt past 45 deg), which does not count: 3 of the 8 decided
    while up."""
    df = pd.DataFrame(
        {
            "t": np.arange(10) * 0.15,
            "plan_cost": [0.0] + [1.0] * 9,
            "plan_turn_lean": [2.0, 2.0, -2.0, 1.99, 2.0 - 1e-12, 0.3, -1.0, 0.0, 1.5, 2.0],
            "tilt_deg": [0.0] * 9 + [80.0],
        }
    )
    assert turn_limit_metrics(df, 2.0)["turn_lean_at_limit"] == pytest.approx(3 / 8)
    assert turn_limit_metrics(df, 3.0)["turn_lean_at_limit"] == 0.0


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
    s = SR.seed_summary(records + [{"status": "failed", "error": "x"}])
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
    tagged = [
        {**r, "params": {"task": task, "steering.imu.seed": k}}
        for k, (r, task) in enumerate(zip(records, ("a", "b", "a")))
    ]
    by_task = SR.task_summaries(tagged, ("a", "b"))
    assert by_task["a"]["across_seeds"]["seeds"] == 2 and by_task["b"]["across_seeds"]["seeds"] == 1
    assert by_task["a"]["per_seed"] == {"seed_0": results[0], "seed_2": results[2]}


def test_the_predictive_waypoint_task_runs_the_waypoint_scenarios_course():
    course = load_scenario("scenarios/waypoints.yaml").steering
    config = SR.case_config(SR.task_cases(["predictive_waypoints"], (1,))[0])
    assert config.steering.mode == "predictive"
    assert config.steering.waypoints == course.waypoints
    assert config.steering.waypoint_radius == course.waypoint_radius


@pytest.mark.parametrize(
    "scenario, task",
    [
        ("steer_predictive", "predictive_heading_step"),
        ("waypoints_predictive", "predictive_waypoints_spline_rate"),
    ],
)
def test_the_predictive_scenario_files_are_the_benchmarked_controllers(scenario, task):
    """The scenario files a user runs (steer_predictive, waypoints_predictive) are the
    benchmarks' tasks, field for field (the run's name and output switches aside: a
    sweep's case writes no figures), so the README's numbers are of the file's run."""
    benched = SR.case_config(SR.task_cases([task], (1,))[0])
    config = load_scenario(f"scenarios/{scenario}.yaml")
    assert config.name == scenario
    assert replace(config, name=benched.name, output=benched.output) == benched
    assert config.steering.mode == "predictive"
    # The comparison sees every field: one changed field in the file is caught.
    changed = load_scenario(f"scenarios/{scenario}.yaml", ["steering.predictive.turn_gain=0.9"])
    assert replace(changed, name=benched.name, output=benched.output) != benched


def test_path_metrics_split_a_miss_into_the_guidance_and_the_dead_reckoning():
    """A path along x at 1 m/s, 0.5 m left of a waypoint at (10, 0); the estimate runs
    0.3 m behind and 0.5 m right of it, so it passes through the waypoint: the controller
    saw no miss (0), the CoM missed by 0.5 m at 10 s, the reckoning off by hypot(0.3,
    0.5) there."""
    from cobra_drake.analysis.steering_metrics import path_metrics

    t = np.linspace(0.0, 20.0, 2001)
    df = pd.DataFrame({"t": t, "path_x": t, "path_y": 0.5, "est_x": t - 0.3, "est_y": 0.0})
    df = df.assign(commanded_torque=1.0, predicted_torque=1.0, latch_error=0.0, tilt_deg=0.0)
    out = path_metrics(df, [[10.0, 0.0]], 1.0)
    assert out["waypoint_miss_m"] == [pytest.approx(0.5)]
    assert out["waypoint_miss_time_s"] == [pytest.approx(10.0)]
    assert out["reckoning_error_at_miss_m"] == [pytest.approx(math.hypot(0.3, 0.5))]
    assert out["estimated_miss_m"] == [pytest.approx(0.0, abs=1e-12)]
    assert out["target_met"] and not out["toppled"]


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


def test_the_lean_servo_holds_a_standing_loop_against_gravity():
    """Statics: the hexagon standing on a side on level ground, no spin, held at 4 deg of
    lean by the servo: its torque balances gravity's moment about the contact, m g times
    the CoM's offset from the contact across the loop (Drake's mass and CoM, the ground
    force's point), within 0.5 % (the integral has 3 s to settle: the lean is then the
    set-point within 0.02 deg)."""
    config = load_scenario(
        BALANCE,
        [
            "duration=3.0",
            *QUIET,
            "environment.slope_deg=0",
            "initial.spin_rate=0",
            "initial.lateral_tilt_deg=4",
            "steering.enabled=false",
        ],
    )
    run = Run(config, extra=[LeanHold(LeanServoConfig(lean_deg=4.0))])
    run.advance(config.duration)
    df = run.collect().timeseries
    last = df.iloc[-1]
    assert last.servo_lean_deg == pytest.approx(4.0, abs=0.02)
    station = run.station
    plant = station.plant
    context = plant.GetMyContextFromRoot(run.root)
    mass = plant.CalcTotalMass(context, [station.instance])
    com = plant.CalcCenterOfMassPositionInWorld(context, [station.instance])
    contact = station.diagram.GetSubsystemByName("contact_log").FindLog(run.root).data()[:, -1]
    servo = station.diagram.GetSubsystemByName("lean_servo")
    d = servo.GetOutputPort("servo").Eval(servo.GetMyContextFromRoot(run.root))[4:7]
    z = station.X_WG.rotation().col(2)
    across = np.cross(z, d)  # horizontal, across the travel direction
    # Gravity's moment about the contact along d: (com - p) x (-m g z) . d.
    gravity = np.cross(com - contact[CF.COP], -mass * 9.81 * z) @ d
    assert abs(gravity) > 0.1 and abs((com - contact[CF.COP]) @ across) > 0.005
    assert last.servo_torque == pytest.approx(-gravity, rel=0.005)


def test_direct_turn_numbers_from_a_steady_turn():
    """A synthetic steady turn (10 deg/s at 2 m/s, the servo at -1 N m, H . n 2 N m s,
    the CoM 0.4 m above the contact): the turn per metre is 5 deg/m, the gyroscopic
    rate -tau / H 0.5 rad/s, the corrected turn 10 deg/s less that, the moment's
    curvature 1 / (6 kg 4 m^2/s^2 0.4 m) rad/m; Euler's roll balance tau + M + H r."""
    t = np.arange(0.0, 4.0, 0.01)
    r = math.radians(10.0)
    heading = r * t
    step = 2.0 * 0.01
    path = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * step, axis=0)
    df = pd.DataFrame(
        {
            "t": t,
            "heading_deg": np.degrees(heading),
            "path_x": path[:, 0],
            "path_y": path[:, 1],
            "lean_deg": 0.0,
            "servo_torque": -1.0,
            "spin_momentum": 2.0,
            "spin_inertia": 0.7,
            "spin": 3.0,
            "contact_roll_moment": 0.3,
            "com_height": 0.4,
        }
    )
    out = direct_turn_numbers(df, 1.0, 3.0, 6.0)
    assert out["speed"] == pytest.approx(2.0, rel=1e-3)
    assert out["raw_deg_per_m"] == pytest.approx(5.0, rel=1e-3)
    assert out["gyro_rate_deg_s"] == pytest.approx(math.degrees(0.5))
    assert out["corrected_rate_deg_s"] == pytest.approx(10.0 - math.degrees(0.5), rel=1e-6)
    assert out["moment_deg_per_m"] == pytest.approx(math.degrees(1 / (6 * 4 * 0.4)), rel=2e-3)
    assert out["roll_balance_Nm"] == pytest.approx(-1.0 + 0.3 + 2.0 * r, rel=1e-6)


def test_turn_fit_recovers_a_loop_that_turns_by_its_lean_from_the_vertical():
    """A heading integrated (RK4, 1 ms) from r = a (lean + 10 sin heading) + b lean rate,
    a = -5 1/s, b = -0.5, with a made-up lean: the fit finds a, b, and c / a = the
    10 deg slope; with the sin term left out of the generator, c / a is about 0."""

    def lean(t):
        return 3 * np.sin(2.5 * t) + 1.5 * np.sin(0.7 * t + 1.0) + 0.5

    def lean_rate(t):
        return 7.5 * np.cos(2.5 * t) + 1.05 * np.cos(0.7 * t + 1.0)

    for shift in (10.0, 0.0):
        dt, h, rows = 0.001, 20.0, []

        def r(t, h, shift=shift):
            return -5.0 * (lean(t) + shift * np.sin(np.radians(h))) - 0.5 * lean_rate(t)

        for k in range(12000):
            t = k * dt
            if k % 10 == 0:
                rows.append((t, lean(t), h))
            k1 = r(t, h)
            k2 = r(t + dt / 2, h + dt / 2 * k1)
            k3 = r(t + dt / 2, h + dt / 2 * k2)
            k4 = r(t + dt, h + dt * k3)
            h += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        df = pd.DataFrame(rows, columns=["t", "lean_deg", "heading_deg"])
        df["heading_deg"] = (df.heading_deg + 180) % 360 - 180  # wrapped, as logged
        df["tilt_deg"] = df.lean_deg
        fit = turn_fit(df, 10.0)
        # the 0.31 s smoothing window flattens the 2.5 rad/s lean's derivatives by ~1 %
        assert fit["fit_turn_per_lean"] == pytest.approx(-5.0, rel=0.02)
        assert fit["fit_turn_per_lean_rate"] == pytest.approx(-0.5, abs=0.02)
        assert fit["fit_lean_shift_deg"] == pytest.approx(shift, abs=0.1)
        assert fit["fit_r2"] > 0.999


def _step_response(heading, tilt=None):
    t = np.round(np.arange(0, 1201) * 0.01, 10)
    return pd.DataFrame(
        {
            "t": t,
            "heading_deg": heading(t),
            "heading_command_deg": np.where(t >= 2.0, 30.0, 0.0),
            "tilt_deg": np.zeros_like(t) if tilt is None else tilt(t),
            "commanded_torque": np.full_like(t, 5.0),
            "predicted_torque": np.full_like(t, 4.0),
            "latch_error": np.full_like(t, 1e-6),
        }
    )


def test_heading_step_metrics_of_a_response_built_by_hand():
    """The 30 deg step at 2 s answered by a ramp to 34 deg at 6 s (27 deg, the band's edge,
    at 2 + 4 x 27/34 s), held at 34 to 8 s, then 31: first within 3 deg 3.18 s after the
    step, within it to stay from 8 s (6 s after), overshoot 4 deg, 1 deg off at the end:
    the target met. The same past 45 deg of tilt at 10 s, or never back in the band (34
    to the end), is not met."""

    def heading(t):
        ramp = np.clip((t - 2.0) / 4.0, 0.0, 1.0) * 34.0
        return np.where(t >= 8.0, 31.0, ramp)

    m = heading_step_metrics(_step_response(heading))
    assert m["first_within_3deg_s"] == pytest.approx(4 * 27 / 34, abs=0.01)
    assert m["reach_within_3deg_s"] == pytest.approx(6.0, abs=1e-9)
    assert m["overshoot_deg"] == pytest.approx(4.0)
    assert m["steady_error_deg"] == pytest.approx(1.0)
    assert m["target_met"] and not m["toppled"]
    fell = heading_step_metrics(_step_response(heading, lambda t: np.where(t > 10, 50.0, 0.0)))
    assert fell["toppled"] and fell["topple_time_s"] == pytest.approx(10.01)
    assert not fell["target_met"]
    off = heading_step_metrics(_step_response(lambda t: np.clip((t - 2) / 4, 0, 1) * 34.0))
    assert math.isnan(off["reach_within_3deg_s"]) and not off["target_met"]
    assert off["first_within_3deg_s"] == pytest.approx(4 * 27 / 34, abs=0.01)
