"""The topple study's simulated probes (`KickProbe`, `ToppleWatch`, `LoopGauge`,
`kick_scenario`, `find_threshold`, `recheck`) on short runs, a few seconds a test, so that
mutation testing can run them per mutant. Each against an independent basis: the momentum
Drake's plant reports after a kick of the loop floating free (no gravity, at rest: no
contact, so the kick is the only external force), a rigid tilt and spin set on the plant
by hand, the free loop's rotation from Drake's own inertia (the rigid-body theory of the
threshold), and a whole run from t = 0 through `run_scenario` and its time series."""

import copy
import dataclasses
import math

import numpy as np
import pytest
from conftest import SCENARIOS
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity

from cobra_drake.errors import SimulationDiverged
from cobra_drake.run.runner import TERMINATED, Run, run_scenario
from cobra_drake.studies.topple import (
    KickProbe,
    ToppleWatch,
    find_threshold,
    kick_scenario,
    load_topple,
    recheck,
    threshold_row,
)

# The loop at rest with no gravity: a kick is the only force on it (a sideways push lifts
# every module clear of the ground: the bottom one moves on a sphere about the CoM). A
# 10 deg criterion keeps the free rotation in its small-angle regime.
FREE = [
    "environment.gravity=0",
    "initial.spin_rate=0",
    "topple.kick_time=0.2",
    "topple.horizon=0.3",
    "topple.tilt_deg=10",
]
# The paper's tumble, short: 0.75 s of rolling from 4 rad/s and a 3 deg lean, then 0.4 s
# (a check falls exactly 0.5 s before the kick, as with the default kick_time, 1 s).
ROLLING = ["topple.kick_time=0.75", "topple.horizon=0.4", "initial.lateral_tilt_deg=3"]


def _load(overrides):
    return load_topple(SCENARIOS / "topple_paper.yaml", overrides)


def _plant_context(probe: KickProbe):
    return probe.station.plant.GetMyMutableContextFromRoot(probe.run.root)


def _momentum(probe: KickProbe):
    """Drake's linear and angular momentum (about the world origin) of the whole plant."""
    h = probe.station.plant.CalcSpatialMomentumInWorldAboutPoint(_plant_context(probe), np.zeros(3))
    return h.translational().copy(), h.rotational().copy()


def _centres(probe: KickProbe) -> np.ndarray:
    """The module centres (12, 3), m, from the plant's body poses."""
    plant, context = probe.station.plant, _plant_context(probe)
    return np.array(
        [plant.EvalBodyPoseInWorld(context, b).translation() for b in probe.station.bodies]
    )


def _normal(p: np.ndarray) -> np.ndarray:
    """The unit normal of the points' best-fit plane (SVD), sign arbitrary."""
    return np.linalg.svd(p - p.mean(axis=0))[2][2]


def _impulse(force: float, topple) -> float:
    """N s of a pulse of peak `force` N: F T 2 / pi for a half sine, F T constant."""
    return force * topple.duration * (2.0 / math.pi if topple.shape == "half_sine" else 1.0)


def _tilt_rate_per_newton(probe: KickProbe) -> float:
    """Rigid-body theory, Drake's quantities: the rate (rad/s) at which a sideways kick of
    1 N peak at the top module tilts the free loop at rest, w = I^-1 (r x J) about the
    downhill axis, I the loop's inertia about its CoM, r the top module from the CoM."""
    plant, context = probe.station.plant, _plant_context(probe)
    com = plant.CalcCenterOfMassPositionInWorld(context)
    inertia = plant.CalcSpatialInertia(
        context, plant.world_frame(), [b.index() for b in probe.station.bodies]
    )
    I = inertia.Shift(com).CalcRotationalInertia().CopyToFullMatrix3()
    R_WG = probe.station.X_WG.rotation()
    centres = _centres(probe)
    r = centres[int(np.argmax(centres @ R_WG.col(2)))] - com
    J = _impulse(1.0, probe.topple) * _normal(centres)
    return abs(np.linalg.solve(I, np.cross(r, J)) @ R_WG.col(0))


# Function-scoped: mutmut runs for a function's mutants only the tests that called it, and
# a shared fixture's setup would be credited to the first test alone.
@pytest.fixture
def free():
    config, topple = _load(FREE)
    return config, topple, KickProbe(config, topple)


@pytest.fixture
def rolling():
    config, topple = _load(ROLLING)
    return config, topple, KickProbe(config, topple)


# ---------------------------------------------------------------- the free loop


@pytest.mark.parametrize(
    ("shape", "module", "direction"),
    [("half_sine", "top", []), ("constant", "L04", []), ("half_sine", "L09", [0, -2, 0])],
)
def test_a_kick_gives_the_free_loop_its_impulse_as_momentum(shape, module, direction):
    """The plant's momentum after a 5 N probe is the kick's impulse (to the time step's
    quadrature of the half sine, 3e-4), along the loop normal at the kick (or the
    configured direction, normalized), applied at the module's centre (the highest one
    for "top"): the angular momentum about the origin gains r x J. The watch's integral
    of the applied force is the same impulse."""
    config, topple = _load(FREE)
    topple = dataclasses.replace(topple, shape=shape, module=module, direction=direction)
    probe = KickProbe(config, topple)
    p0, L0 = _momentum(probe)
    centres = _centres(probe)
    result = probe.probe(5.0)
    p1, L1 = _momentum(probe)
    J = p1 - p0
    assert np.linalg.norm(J) == pytest.approx(_impulse(5.0, topple), rel=1e-3)
    assert result.applied_impulse == pytest.approx(np.linalg.norm(J), rel=1e-4)
    along = np.array(direction, float) / 2.0 if direction else _normal(centres)
    assert abs(J @ along) == pytest.approx(np.linalg.norm(J), rel=1e-6)
    assert J @ along > 0 or not direction
    n_G = probe.station.X_WG.rotation().col(2)
    k = int(np.argmax(centres @ n_G)) if module == "top" else int(module[1:]) - 1
    lever = np.linalg.norm(centres[k] - centres.mean(axis=0))  # 0.35 m or so
    assert np.linalg.norm(L1 - L0 - np.cross(centres[k], J)) < 1e-3 * lever * np.linalg.norm(J)
    assert not result.toppled and result.max_tilt_deg < topple.tilt_deg


def test_a_kick_from_the_other_side_is_the_same_kick_reversed():
    """`topple.side=-1` from the same state: the free loop's momentum gains minus the
    impulse of side +1, and the loop tilts the other way. Along the loop normal (the one
    the tilt is signed by) a push at the top module tilts it negative: its angular
    impulse r x J, r up from the CoM, turns the normal n about up x n, so n moves
    toward -up (rigid-body theory, whichever way n is oriented)."""
    config, topple = _load(FREE)
    impulses, tilts = {}, {}
    for side in (1, -1):
        probe = KickProbe(config, dataclasses.replace(topple, side=side))
        p0, _ = _momentum(probe)
        result = probe.probe(5.0)
        impulses[side] = _momentum(probe)[0] - p0
        tilts[side] = probe.watch.samples[-1][1]
        assert not result.toppled and result.max_tilt_deg > 0.1
    J = np.linalg.norm(impulses[1])
    assert J == pytest.approx(_impulse(5.0, topple), rel=1e-3)
    # the same size, opposite (to the few 1e-5 N s the resting contact adds to both)
    assert np.linalg.norm(impulses[-1]) == pytest.approx(J, rel=1e-6)
    assert impulses[-1] @ impulses[1] / J**2 == pytest.approx(-1.0, abs=1e-6)
    assert tilts[1] < -0.1 and tilts[-1] > 0.1


@pytest.mark.parametrize(("tilt", "spin"), [(0.0, 3.0), (25.0, -1.5), (-70.0, 8.0)])
def test_the_gauge_reads_a_rigid_tilt_and_spin_set_on_the_plant(free, tilt, spin):
    """The upright loop turned rigidly by `tilt` deg about the downhill axis through its
    centre and spun rigidly at `spin` rad/s about its turned normal, set on the plant by
    hand: the gauge reads that tilt (its sign is the normal's side) and that spin,
    positive about the ground's y axis (rolling downhill), from the module centres the
    plant's body poses give."""
    _, _, probe = free
    station, plant = probe.station, probe.station.plant
    probe.run.restore(probe.saved)
    context = _plant_context(probe)
    R_WG = station.X_WG.rotation()
    c = _centres(probe).mean(axis=0)
    R = RotationMatrix(AngleAxis(math.radians(tilt), R_WG.col(0)))
    base = station.bodies[0]
    X = plant.GetFreeBodyPose(context, base)
    plant.SetFreeBodyPose(
        context, base, RigidTransform(R @ X.rotation(), c + R @ (X.translation() - c))
    )
    w = spin * (R @ R_WG.col(1))  # the ground's y axis, turned with the loop
    plant.SetVelocities(context, station.instance, np.zeros(plant.num_velocities(station.instance)))
    p_B = plant.GetFreeBodyPose(context, base).translation()
    plant.SetFreeBodySpatialVelocity(context, base, SpatialVelocity(w, np.cross(w, p_B - c)))
    gauge = probe.watch.gauge
    centres = _centres(probe)
    assert np.array_equal(gauge.positions(context), centres)
    assert abs(_normal(centres) @ (R @ R_WG.col(1))) == pytest.approx(1.0, abs=1e-12)
    measured_tilt, measured_spin = gauge.tilt_and_spin(context)
    assert abs(measured_tilt) == pytest.approx(abs(tilt), abs=1e-9)
    assert gauge.tilt(context) == measured_tilt
    assert measured_spin == pytest.approx(spin, rel=1e-9)


def test_the_free_loop_tilts_as_a_rigid_body_and_topples_when_the_theory_says(free):
    """A kick of twice the theory's threshold: after the pulse the tilt the watch samples
    grows as w (t - T / 2), w from Drake's inertia (the impulse's centre at T / 2); it
    passes 10 deg at the first check after (10 deg) / w + T / 2, and the fall rate it
    reports is d ln tilt / dt = 1 / (t - T / 2) there. No spin is sampled in a probe."""
    _, topple, probe = free
    w = _tilt_rate_per_newton(probe)
    force = 2.0 * math.radians(topple.tilt_deg) / (w * (topple.horizon - topple.duration / 2))
    result = probe.probe(force)
    T, t0 = topple.duration, topple.kick_time
    crossing = math.radians(topple.tilt_deg) / (w * force) + T / 2
    assert result.toppled
    assert crossing <= result.topple_time <= crossing + topple.check_period + 1e-3
    after = [(t - t0, a) for t, a, _ in probe.watch.samples if t - t0 > T]
    assert len(after) > 20
    for t, tilt in after:
        assert abs(tilt) == pytest.approx(math.degrees(w * force * (t - T / 2)), rel=0.01)
    (ta, _), (tb, _) = after[-2:]
    assert result.tilt_rate == pytest.approx(1.0 / (0.5 * (ta + tb) - T / 2), rel=0.01)
    assert all(math.isnan(s) for _, _, s in probe.watch.samples)
    # a kick of a fortieth of that: upright, its largest tilt (0.25 deg) at the last check
    small = probe.probe(force / 40.0)
    t_last = probe.watch.samples[-1][0] - t0
    assert not small.toppled and t_last > topple.horizon - topple.check_period - 1e-3
    assert small.max_tilt_deg == pytest.approx(
        math.degrees(w * force / 40.0 * (t_last - T / 2)), rel=0.01
    )


def test_the_threshold_of_the_free_loop_is_the_rigid_body_theory_s(free):
    """The smallest kick that tilts the free loop past 10 deg within the 0.3 s horizon:
    (10 deg) / (w (horizon - T / 2)) by rigid-body theory, Drake's inertia (22 N); found
    to rel_tol 0.01, within 2 % (the last check falls up to 2 ms before the horizon's
    end). The result row carries the bracket found and the kick's theory."""
    config, topple, probe = free
    topple = dataclasses.replace(topple, rel_tol=0.01)
    theory = math.radians(topple.tilt_deg) / (
        _tilt_rate_per_newton(probe) * (topple.horizon - topple.duration / 2)
    )
    seen = []
    result = find_threshold(config, topple, progress=seen.append)
    assert result.status == "ok" and result.threshold == pytest.approx(theory, rel=0.02)
    assert seen == result.probes
    upper = [p for p in result.probes if p.magnitude == result.threshold]
    lower = [p for p in result.probes if p.magnitude == result.below]
    assert upper[0].toppled and not lower[0].toppled
    assert result.threshold - result.below <= topple.rel_tol * result.threshold
    assert all(p.toppled == (p.magnitude >= result.threshold) for p in result.probes)
    assert result.n_simulations == len(result.probes) + 1
    assert result.threshold_impulse == pytest.approx(_impulse(result.threshold, topple))
    assert result.tilt_below_deg == lower[0].max_tilt_deg < topple.tilt_deg
    assert abs(result.spin_at_kick) < 1e-9 and result.speed_at_kick < 1e-9
    assert abs(result.tilt_at_kick_deg) < 1e-9 and abs(result.mean_spin_before_kick) < 1e-9
    costs = result.costs["probes"]
    assert [c["magnitude"] for c in costs] == [p.magnitude for p in result.probes]
    dt = config.integrator.time_step
    for c, p in zip(costs, result.probes):
        assert c["toppled"] == p.toppled
        simulated = p.topple_time + dt / 2 if p.toppled else topple.horizon + dt / 2
        assert c["simulated_s"] == pytest.approx(simulated, abs=1e-9)
    # the costs are durations (a single-threaded step: CPU time at most the wall time)
    spent = [result.costs["setup"]] + costs
    assert all(0 < c["cpu_s"] <= 1.5 * c["wall_s"] + 0.05 for c in spent)
    assert sum(c["wall_s"] for c in spent) <= result.wall_time < 120.0
    row = threshold_row(result, topple, {"case": "free"})
    assert row["case"] == "free" and row["status"] == "ok" and row["probes_monotonic"]
    assert (row["threshold_force"], row["force_below"]) == (result.threshold, result.below)
    assert row["rel_gap"] <= topple.rel_tol and row["topple_tilt_deg"] == 10.0


def test_an_absurd_kick_topples_the_loop_inside_its_pulse(free):
    """10 kN tilts the free loop past 10 deg within the 50 ms pulse: toppled, falling,
    and its applied impulse unknown (the run stopped before all of it was applied)."""
    _, topple, probe = free
    hard = probe.probe(1e4)
    assert hard.toppled and hard.topple_time < topple.duration
    assert math.isnan(hard.applied_impulse) and hard.tilt_rate > 0


def test_a_topple_at_the_pulse_s_last_step_has_all_its_impulse(free):
    """A kick whose topple is detected at the check at the pulse's end (found by bisection
    on the force, 260 N or so): the pulse has been applied whole, so its impulse is
    reported (F T 2 / pi), not NaN as for a topple inside the pulse."""
    _, topple, probe = free
    lo, hi = 50.0, 1e4  # topples after the pulse, inside it
    for _ in range(30):
        result = probe.probe(math.sqrt(lo * hi))
        if abs(result.topple_time - topple.duration) < 1e-9:
            break
        lo, hi = (
            (result.magnitude, hi)
            if result.topple_time > topple.duration
            else (lo, result.magnitude)
        )
    assert result.toppled and result.topple_time == pytest.approx(topple.duration, abs=1e-9)
    assert result.applied_impulse == pytest.approx(_impulse(result.magnitude, topple), rel=1e-3)


def test_a_topple_at_the_second_check_has_a_fall_rate():
    """The fall rate is d ln tilt / dt between the last two checks: for a kick (200 kN)
    that passes a 0.5 deg criterion at the probe's second check (the first is the saved
    state, half a step before the kick) it is the rate between those two."""
    config, topple = _load(FREE[:-1] + ["topple.tilt_deg=0.5"])
    probe = KickProbe(config, topple)
    result = probe.probe(2e5)
    (t0, a, _), (t1, b, _) = probe.watch.samples
    assert result.toppled and abs(a) < 1e-9 < topple.tilt_deg < abs(b)
    assert result.tilt_rate == pytest.approx(math.log(abs(b) / abs(a)) / (t1 - t0), rel=1e-12)


def test_a_search_that_diverges_while_growing_reports_no_threshold_below_it():
    """A speed limit of 1 m/s (or rad/s): 20 N keeps the free loop below it (its
    threshold is 22 N; about 0.6 rad/s), 40 N does not: the probe raises
    SimulationDiverged naming its force, the search (20 N, then doubling) ends
    "diverged_above" with 20 N as its lower end, and the whole run diverges too."""
    config, topple = _load(FREE + ["limits.max_speed=1"])
    result = find_threshold(config, topple)
    assert result.status == "diverged_above" and math.isnan(result.threshold)
    assert result.below == 20.0 and "the probe at 40 N diverged" in result.note
    assert [p.magnitude for p in result.probes] == [20.0]
    assert not result.probes[0].toppled
    with pytest.raises(SimulationDiverged, match="the probe at 40 N diverged") as probed:
        KickProbe(config, topple).probe(40.0)
    with pytest.raises(SimulationDiverged, match="max_speed") as whole:
        recheck(config, topple, 40.0)
    assert whole.value.time == pytest.approx(probed.value.time, abs=1e-9)
    assert topple.kick_time < probed.value.time < topple.kick_time + topple.duration
    # the rolling loop (4 rad/s) is past that limit from the start: before the kick
    rolling, topple = _load(ROLLING + ["limits.max_speed=1"])
    with pytest.raises(SimulationDiverged, match="the run up to the kick diverged"):
        KickProbe(rolling, topple)


# ---------------------------------------------------------------- the rolling loop


def test_a_kick_scenario_is_the_topple_settings_one_kick():
    """The scenario of a probe: the original with only the configured kick (when, how
    long, how hard, its shape, direction and module), run to the horizon's end, quiet;
    the original untouched."""
    loud = ["output.recording=true", "output.figures=true", "observer.enabled=true"]
    config, topple = _load(
        ROLLING
        + loud
        + [
            "topple.shape=constant",
            "topple.module=L07",
            "topple.tilt_deg=45",
            "topple.duration=0.2",
        ]
    )
    topple.direction = [0.0, 1.0, 0.0]
    topple.side = -1
    before = copy.deepcopy(config)
    c = kick_scenario(config, topple, 42)
    (kick,) = c.kicks
    assert (kick.start, kick.duration, kick.shape, kick.module) == (0.75, 0.2, "constant", "L07")
    assert kick.side == -1
    assert kick.magnitude == 42.0 and isinstance(kick.magnitude, float)
    assert kick.direction == [0.0, 1.0, 0.0] and kick.direction is not topple.direction
    assert c.duration == pytest.approx(0.75 + 0.4)
    assert c.output.recording is c.output.figures is c.observer.enabled is False
    assert c.output.topple_tilt_deg == 45.0
    assert config == before and config.kicks == before.kicks


def test_the_probes_start_from_the_state_the_whole_run_reaches(rolling):
    """The pre-kick run's numbers are those of a whole run's time series (run_scenario,
    sampled at the check period) at the kick: tilt, spin, CoM speed; every tilt and spin
    the watch sampled before the kick is the time series' at that time, and the mean
    spin is over the samples of the 0.5 s before the kick."""
    config, topple, probe = rolling
    c = kick_scenario(config, topple, 0.0)
    c.output.log_period = topple.check_period
    ts = run_scenario(c).timeseries.set_index("t")
    at = ts.iloc[int(np.argmin(np.abs(ts.index - topple.kick_time)))]
    assert probe.tilt_at_kick == pytest.approx(at["tilt_deg"], rel=1e-9)
    assert abs(probe.tilt_at_kick) > 3.0  # the lean has grown: a kick-free test would see it
    assert probe.spin_at_kick == pytest.approx(at["spin"], rel=1e-9)
    speed = math.hypot(at["vcom_x"], at["vcom_y"], at["vcom_z"])
    assert probe.speed_at_kick == pytest.approx(speed, rel=1e-9)
    fresh = KickProbe(config, topple)  # its samples: the pre-kick run's, before any probe
    window, same = [], 0
    for t, tilt, spin in fresh.watch.samples:
        row = ts.iloc[int(np.argmin(np.abs(ts.index - t)))]
        if abs(row.name - t) < 1e-9:
            assert (tilt, spin) == pytest.approx((row["tilt_deg"], row["spin"]), rel=1e-9)
            same += 1
        if t >= topple.kick_time - 0.5:
            window.append((t, spin))
    assert same > 100  # of the 0.6 s run's samples, every 2 or 3 ms: those on the log's grid
    start = topple.kick_time - 0.5
    assert start <= window[0][0] < start + topple.check_period + 1e-3
    assert window[0][0] == start  # that check is in the window: "the 0.5 s before the kick"
    spins = [s for _, s in window]
    assert fresh.mean_spin_before_kick == pytest.approx(np.mean(spins), rel=1e-12)


def test_the_upright_loop_rolling_down_the_fall_line_tilts_alike_from_either_side():
    """Mirror symmetry: the upright loop rolling down the fall line is its own mirror
    image in its plane (the slope, gravity, the modules, their joints and the spin, an
    axial vector normal to the mirror, are unchanged by it), and the mirror turns a kick
    along the loop normal into the same kick against it. So the tilt after the kick from
    side -1 is minus that from side +1 at every check, to round-off (7e-13 deg seen);
    and the kick tilts it (27.6 deg within 0.6 s of a 100 N kick)."""
    config, topple = _load(["initial.spin_rate=3.2", "topple.kick_time=0.5", "topple.horizon=0.6"])
    traces = {}
    for side in (1, -1):
        probe = KickProbe(config, dataclasses.replace(topple, side=side))
        assert not probe.probe(100.0).toppled
        traces[side] = np.array([(t, tilt) for t, tilt, _ in probe.watch.samples])
    plus, minus = traces[1], traces[-1]
    assert len(plus) > 250 and np.array_equal(plus[:, 0], minus[:, 0])
    assert np.abs(plus[:, 1] + minus[:, 1]).max() < 1e-6
    assert plus[:, 1].min() < -20.0


@pytest.mark.parametrize("force", [0.0, 150.0, 800.0])
def test_a_probe_is_the_whole_run_with_that_kick(rolling, force):
    """A probe from the saved state and a whole run from t = 0 with the same kick
    (`recheck`, judged from its time series): the same outcome; upright, the same largest
    tilt in the horizon (0.05 deg: sampled at other instants) and never past the
    criterion, with no kick the lean alone (15 deg); toppled, the same time (one check
    period); the applied impulse F T 2 / pi (1e-3; the whole run's, integrated from its
    2 ms log, 2e-3)."""
    config, topple, probe = rolling
    result = probe.probe(force)
    whole = recheck(config, topple, force)
    assert result.magnitude == whole.magnitude == force
    assert result.toppled == whole.toppled == (force == 800.0)
    if result.toppled:
        assert result.topple_time == pytest.approx(whole.topple_time, abs=topple.check_period)
        assert result.max_tilt_deg > topple.tilt_deg
    else:
        assert result.max_tilt_deg == pytest.approx(whole.max_tilt_deg, abs=0.05)
        assert 5.0 < result.max_tilt_deg < topple.tilt_deg
        assert math.isnan(result.topple_time) and math.isnan(result.tilt_rate)
    expected = _impulse(force, topple)
    assert result.applied_impulse == pytest.approx(expected, rel=1e-3, abs=1e-12)
    assert whole.applied_impulse == pytest.approx(expected, rel=2e-3, abs=1e-12)


@pytest.mark.parametrize("seed", [None, 1.0])
def test_a_loop_leaning_past_the_criterion_topples_without_a_kick(seed):
    """The free loop set 12 deg from upright, past the 10 deg criterion, stays so: every
    probe topples, down to the zero kick below min_force, and the search says so: a
    threshold of 0 N (impulse 0), nothing upright. From a seed the first probe is the
    seed's and the next a seed_factor below it; every probe is reported as it is made."""
    config, topple = _load(FREE + ["initial.lateral_tilt_deg=12"])
    seen = []
    result = find_threshold(config, topple, progress=seen.append, seed=seed)
    assert result.status == "topples_without_kick" and result.note
    assert result.threshold == 0.0 and result.threshold_impulse == 0.0
    assert math.isnan(result.below) and math.isnan(result.tilt_below_deg)
    forces = [p.magnitude for p in result.probes]
    assert forces[0] == (topple.initial_force if seed is None else seed) and forces[-1] == 0.0
    if seed is not None:
        assert forces[1] == pytest.approx(seed / topple.seed_factor)
    assert all(p.toppled for p in result.probes) and seen == result.probes
    assert result.tilt_at_kick_deg == pytest.approx(12.0, abs=1e-6)
    # the whole run judges it the same way: past the criterion at the kick's start, not
    # 0.2 s before it (the run's start), nor at the first sample after the kick
    whole = recheck(config, topple, 0.0)
    assert whole.toppled and whole.magnitude == 0.0 and whole.topple_time == 0.0
    assert whole.max_tilt_deg == pytest.approx(12.0, abs=1e-6)


def test_a_loop_that_topples_before_its_kick_is_saved_at_the_kick():
    """The free loop 12 deg from upright is past the criterion from t = 0; the run up to
    the kick still runs to the kick (half a step before it), so the at-kick numbers are
    the kick's, and the zero kick's probe topples at its first check."""
    config, topple = _load(FREE + ["initial.lateral_tilt_deg=12"])
    probe = KickProbe(config, topple)
    assert probe.saved.get_time() == pytest.approx(probe.t_save, abs=1e-12)
    assert probe.t_save > 0.1
    assert probe.tilt_at_kick == pytest.approx(12.0, abs=1e-6)
    zero = probe.probe(0.0)
    assert zero.toppled and zero.topple_time <= topple.check_period + 1e-9


def test_a_fresh_watch_ends_a_run_once_the_loop_is_past_the_criterion():
    """Unreset, the watch judges from t = 0 (the terrain study's runs rely on it): the
    free loop 12 deg from upright, past the 10 deg criterion, ends the run at its first
    check."""
    config, topple = _load(FREE + ["initial.lateral_tilt_deg=12"])
    watch = ToppleWatch(topple)
    run = Run(config, extra=[watch], record=False)
    assert run.advance(0.1) == TERMINATED
    assert run.time < 2 * topple.check_period
    assert watch.max_tilt == pytest.approx(12.0, abs=1e-6)


def test_a_watch_of_one_run_ends_it_and_not_its_forks():
    """`Run.watch`: the same loop past the criterion, watched by a run and not built
    in: that run ends at its first check, a fork of it runs on (the oracle's rollouts
    are forks of its watched run)."""
    config, topple = _load(FREE + ["initial.lateral_tilt_deg=12"])
    run = Run(config, record=False)
    watch = ToppleWatch(topple)
    watch.bind(run.station)
    run.watch(watch)
    fork = run.fork()
    assert fork.advance(0.05) != TERMINATED and fork.time == pytest.approx(0.05)
    assert watch.samples == []
    assert run.advance(0.1) == TERMINATED
    assert run.time < 2 * topple.check_period


def test_a_kick_source_that_ignores_its_magnitude_is_caught(free):
    """The probe checks the impulse it measured against the configured one: a KickSource
    that keeps its config's magnitude (0 N) instead of the probe's 10 N (0.32 N s) is
    reported, not taken for an upright loop."""
    _, _, probe = free
    probe.kicks.set_magnitudes = lambda context, magnitudes: None
    with pytest.raises(RuntimeError, match="does not read the magnitude from its context"):
        probe.probe(10.0)
