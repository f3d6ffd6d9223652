"""How strong a kick topples the tumbling loop: topple thresholds by full contact
simulation.

A kick is a force pulse (`topple.duration` s, `topple.shape`) on one module
(`topple.module`, by default the module at the top of the loop when the kick starts),
along `topple.direction` (by default the loop normal then: sideways; `topple.side` -1
pushes the other way). The loop counts
as toppled when the tilt of its plane from upright (the `tilt_deg` of the time series:
the angle between the loop plane and the ground normal) exceeds `topple.tilt_deg` within
`topple.horizon` s of the kick's start.

`find_threshold(config, topple)` simulates the scenario once up to the kick, keeps that
state, and from it re-simulates only the kick and the horizon for every magnitude it
tries: the magnitude is bracketed (growing or shrinking by `topple.bracket_factor`)
and then bisected until the smallest toppling magnitude is known to `topple.rel_tol`.
Every probe therefore starts from the same pre-kick state, so the threshold is exact
with respect to that state (a discrete plant is deterministic; `recheck()` re-runs the
whole scenario with `run_scenario` to confirm it).

The search reads its settings from the scenario's `topple:` group (`ToppleConfig`, in
the schema; a plain `simulate` of the same file ignores it).

Units: SI (N, s, rad/s); angles in degrees where a name ends in `_deg`.
"""

import copy
import dataclasses as dc
import math
import time
import typing
from pathlib import Path

import numpy as np
from pydrake.systems.framework import EventStatus

from cobra_drake.config import KickConfig, ScenarioConfig, ToppleConfig, read_tree
from cobra_drake.config.loading import config_from_tree, with_overrides
from cobra_drake.errors import SimulationDiverged
from cobra_drake.kinematics import loop_tilt, rolling_axis, tilt_and_spin
from cobra_drake.run.runner import TERMINATED, Run, run_scenario
from cobra_drake.station.addon import AddOn
from cobra_drake.station.kicks import kick_source
from cobra_drake.systems.kick import impulse


@dc.dataclass
class Probe:
    """One simulated kick: its peak magnitude (N), whether it toppled, the largest
    |tilt| (deg) reached in the horizon and when it passed tilt_deg (s after the
    kick's start, NaN if it did not), and the impulse actually applied (N s)."""

    magnitude: float
    toppled: bool
    max_tilt_deg: float
    topple_time: float
    applied_impulse: float
    # 1/s: d ln|tilt| / dt over the last check before the tilt passed tilt_deg (NaN if
    # it did not): how fast a toppled probe was falling, for the interpolating search.
    tilt_rate: float = math.nan


@dc.dataclass
class ThresholdResult:
    """A threshold search. `threshold` (N, peak) is the smallest magnitude found to
    topple (NaN if none up to `max_force`, 0 if the loop topples without a kick) and
    `below` the largest found not to; `threshold - below <= rel_tol * threshold`. The
    threshold counts the pre-kick run as a simulation, and every probe."""

    threshold: float
    below: float
    threshold_impulse: float  # N s, of the threshold kick
    tilt_below_deg: float  # largest |tilt| in the horizon after the `below` kick
    spin_at_kick: float  # rad/s about the loop normal, measured at the kick's start
    mean_spin_before_kick: float  # rad/s, over the 0.5 s before it (impacts make it vary)
    speed_at_kick: float  # m/s, CoM speed
    tilt_at_kick_deg: float
    n_simulations: int  # the pre-kick run plus every probe
    # "ok", "topples_without_kick", "no_topple_up_to_max_force" or "diverged_above"
    status: str
    note: str  # why there is no threshold, when there is none
    probes: list[Probe]
    wall_time: float  # s
    # Where the time went: {"setup": the build and the run up to the kick, "probes": one
    # dict per probe (magnitude, toppled, simulated_s, wall_s, cpu_s)}.
    costs: dict = dc.field(default_factory=dict)


# ---------------------------------------------------------------- config


def load_topple(
    path: str | Path | None = None,
    overrides: typing.Sequence[str] = (),
    data: str | None = None,
    tree: dict | None = None,
) -> tuple[ScenarioConfig, ToppleConfig]:
    """Loads a scenario with a `topple:` group from a YAML file, a YAML string `data`
    or a plain dict `tree`, applies `--set` overrides (`topple.horizon=2` reaches the
    group), and returns (scenario, topple), both checked."""
    tree = read_tree(path, overrides, data) if tree is None else with_overrides(tree, overrides)
    config = config_from_tree(tree)
    return config, config.topple


def kick_scenario(config: ScenarioConfig, topple: ToppleConfig, magnitude: float) -> ScenarioConfig:
    """The scenario of one kick: `config` with only this kick, run to the end of the
    horizon, quiet (no recording, figures, observers), topple angle as `topple`'s."""
    c = copy.deepcopy(config)
    c.kicks = [
        KickConfig(
            start=topple.kick_time,
            duration=topple.duration,
            magnitude=float(magnitude),
            shape=topple.shape,
            direction=list(topple.direction),
            side=topple.side,
            module=topple.module,
        )
    ]
    c.duration = topple.kick_time + topple.horizon
    c.output.recording = False
    c.output.figures = False
    c.output.topple_tilt_deg = topple.tilt_deg
    c.observer.enabled = False  # the observers cost time and change no physics
    return c


# ---------------------------------------------------------------- measuring


class LoopGauge:
    """Tilt (deg) and spin (rad/s) of the loop from a plant context, as the time series
    computes them (cobra_drake/kinematics.py)."""

    def __init__(self, station):
        self.plant = station.plant
        self.bodies = station.bodies
        self.n_G = station.X_WG.rotation().col(2)
        self.axis = rolling_axis(station.X_WG.rotation())  # positive spin rolls downhill

    def positions(self, plant_context) -> np.ndarray:
        """The modules' centres (12, 3), m, world."""
        return np.array(
            [self.plant.EvalBodyPoseInWorld(plant_context, b).translation() for b in self.bodies]
        )

    def tilt(self, plant_context) -> float:
        """The tilt alone (deg), the same number as `tilt_and_spin`'s, at half its cost."""
        return loop_tilt(self.positions(plant_context), self.n_G)

    def tilt_and_spin(self, plant_context) -> tuple[float, float]:
        p = self.positions(plant_context)
        w = np.array(
            [
                self.plant.EvalBodySpatialVelocityInWorld(plant_context, b).rotational()
                for b in self.bodies
            ]
        )
        return tilt_and_spin(p, w, self.n_G, self.axis)


class ToppleWatch(AddOn):
    """The topple criterion as an add-on, checked after every step: every
    `check_period` s the tilt (ending the run once it passes `tilt_deg` after
    `watch_from`) and the spin, and every step the applied kick force (to integrate its
    impulse). The station's divergence monitor stops a run that diverges."""

    name = "topple_watch"

    def __init__(self, topple: ToppleConfig):
        self.topple = topple
        self.gauge = None
        self.reset(-math.inf)

    def reset(
        self,
        watch_from: float,
        spin: bool = True,
        pulse_end: float = math.inf,
        first_check: float = -math.inf,
    ):
        """Starts watching anew: the tilt counts from `watch_from` (s); `spin=False`
        samples the tilt alone (spin NaN: a probe needs no spin); the kick force is
        integrated until it has been zero after `pulse_end` (s), when the kick is over.
        The checks start at the first step at or after `first_check` (s; default the
        next step), then every check_period."""
        self.watch_from = watch_from
        self.spin = spin
        self.pulse_end = pulse_end
        self.next_check = first_check
        self.max_tilt = 0.0
        self.topple_time = math.nan
        self.samples: list[tuple[float, float, float]] = []  # (t, tilt, spin)
        self.last_t, self.impulse = None, 0.0
        self.last_force = 0.0

    def add_to(self, builder, station) -> None:
        self.bind(station)

    def bind(self, station) -> None:
        """Reads `station`'s kick force and loop: as an add-on of it, or to watch one run
        of it (`Run.watch`)."""
        self.kick_port = station.ports["kick_force"]
        self.gauge = LoopGauge(station)

    def monitor(self, station, root):
        t = root.get_time()
        # The kick force is piecewise smooth: integrate it every step (trapezoid), until
        # it is over (a zero force after the pulse adds nothing more).
        if t <= self.pulse_end or self.last_force != 0.0:
            force = float(
                np.linalg.norm(
                    self.kick_port.Eval(self.kick_port.get_system().GetMyContextFromRoot(root))[:3]
                )
            )
            if self.last_t is not None:
                self.impulse += 0.5 * (force + self.last_force) * (t - self.last_t)
            self.last_t, self.last_force = t, force
        if t < self.next_check:
            return None
        self.next_check = t + self.topple.check_period
        plant_context = station.plant.GetMyContextFromRoot(root)
        if self.spin:
            tilt, spin = self.gauge.tilt_and_spin(plant_context)
        else:
            tilt, spin = self.gauge.tilt(plant_context), math.nan
        self.samples.append((t, tilt, spin))
        if t >= self.watch_from:
            self.max_tilt = max(self.max_tilt, abs(tilt))
            if abs(tilt) > self.topple.tilt_deg:
                self.topple_time = t - self.watch_from
                return EventStatus.ReachedTermination(station.plant, "toppled")
        return None

    def tilt_rate(self) -> float:
        """d ln|tilt| / dt (1/s) between the last two tilt samples (NaN without two)."""
        if len(self.samples) < 2:
            return math.nan
        (t0, a, _), (t1, b, _) = self.samples[-2:]
        if t1 <= t0 or a == 0.0 or b == 0.0:
            return math.nan
        return math.log(abs(b) / abs(a)) / (t1 - t0)


class KickProbe:
    """Simulates `config` up to the kick once, then any number of kicks from that
    state: `probe(magnitude)` restores the saved Context, sets the kick's magnitude (a
    parameter of the KickSource's context) and re-simulates the kick and the horizon.
    The applied impulse is measured every probe, against the magnitude asked for."""

    def __init__(self, config: ScenarioConfig, topple: ToppleConfig, spin_in_probes: bool = False):
        wall, cpu = time.perf_counter(), time.process_time()
        self.topple = topple
        self.spin_in_probes = spin_in_probes  # True: sample the spin too (as before: slower)
        self.config = kick_scenario(config, topple, magnitude=0.0)
        # A coarse log: the probes read the state through the watch, not the loggers.
        self.config.output.log_period = max(self.config.output.log_period, 0.05)
        self.kick = self.config.kicks[0]
        self.watch = ToppleWatch(topple)
        self.run = Run(self.config, extra=[self.watch], record=False)
        self.station = self.run.station
        self.kicks = kick_source(self.station)
        # Stop half a plant step before the kick: its start is then the next sample
        # time for the probes and for a run from t = 0 alike.
        dt = self.config.integrator.time_step
        self.t_save = topple.kick_time - 0.5 * dt
        self.n_simulations = 1
        # The run up to the kick judges nothing: a loop that topples before its kick is
        # saved at the kick like any other (its probes then topple at once), so the
        # at-kick tilt, spin and speed are the kick's, not the topple's.
        self.watch.reset(watch_from=math.inf)
        self.run.advance_or_raise(self.t_save, "the run up to the kick")
        self.saved = self.run.snapshot()
        plant_context = self.station.plant.GetMyContextFromRoot(self.run.root)
        self.tilt_at_kick, self.spin_at_kick = self.watch.gauge.tilt_and_spin(plant_context)
        self.speed_at_kick = float(
            np.linalg.norm(
                self.station.plant.CalcCenterOfMassTranslationalVelocityInWorld(plant_context)
            )
        )
        recent = [s for t, _, s in self.watch.samples if t >= topple.kick_time - 0.5]
        self.mean_spin_before_kick = float(np.mean(recent)) if recent else self.spin_at_kick
        self.probes: list[Probe] = []
        # What the time went on: building and the run up to the kick, then each probe.
        self.setup_cost = {"wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu}
        self.probe_costs: list[dict] = []

    def probe(self, magnitude: float) -> Probe:
        """Kicks with peak `magnitude` (N) from the saved state; the result is also
        appended to `probes` (and its wall and CPU time to `probe_costs`)."""
        wall, cpu = time.perf_counter(), time.process_time()
        self.run.restore(self.saved)
        self.kicks.set_magnitudes(
            self.kicks.GetMyMutableContextFromRoot(self.run.root), [magnitude]
        )
        self.watch.reset(
            watch_from=self.topple.kick_time,
            spin=self.spin_in_probes,
            pulse_end=math.inf
            if self.spin_in_probes
            else self.topple.kick_time + self.topple.duration,
        )
        self.n_simulations += 1
        status = self.run.advance_or_raise(
            self.topple.kick_time + self.topple.horizon, f"the probe at {magnitude:.4g} N"
        )
        toppled = status == TERMINATED
        applied = self.watch.impulse
        if toppled and self.run.time < self.topple.kick_time + self.topple.duration:
            applied = math.nan  # stopped inside the pulse: the impulse is not all applied
        expected = impulse(self.kick, magnitude)
        if math.isfinite(applied) and abs(applied - expected) > 0.02 * expected + 1e-3:
            raise RuntimeError(
                f"the kick applied {applied:.4g} N s, not the configured "
                f"{expected:.4g} N s: the KickSource does not read the "
                "magnitude from its context"
            )
        result = Probe(
            float(magnitude),
            bool(toppled),
            self.watch.max_tilt,
            self.watch.topple_time,
            applied,
            self.watch.tilt_rate() if toppled else math.nan,
        )
        self.probes.append(result)
        self.probe_costs.append(
            {
                "magnitude": result.magnitude,
                "toppled": result.toppled,
                "simulated_s": self.run.time - self.t_save,
                "wall_s": time.perf_counter() - wall,
                "cpu_s": time.process_time() - cpu,
            }
        )
        return result


def bracket_and_bisect(
    probe: typing.Callable[[float], Probe], topple: ToppleConfig, seed: float | None = None
) -> tuple[Probe | None, Probe | None, str, str]:
    """The search itself, on any `probe(magnitude) -> Probe`: returns (lower, upper,
    status, note). `upper` is the smallest magnitude seen to topple and `lower` the
    largest seen not to, with `upper - lower <= rel_tol * upper` when status is "ok".

    From `initial_force` the bracket grows (or shrinks) by `bracket_factor` until the
    outcome flips; below `min_force` a zero kick is tried, and `max_force` ends the
    growth. Then bisection at the midpoint. A probe that diverges while growing ends the
    search ("diverged_above": no threshold below the magnitude that diverged).

    With a `seed` (N: a neighbouring case's threshold, say) the first probe is at the
    seed and the first step is by `seed_factor` (then by `bracket_factor` as before):
    a seed near the threshold brackets it in two probes, narrowly, so that the
    bisection is short too; a seed far off costs about one probe more than no seed."""
    start = (
        topple.initial_force if seed is None else min(max(seed, topple.min_force), topple.max_force)
    )
    steps = _steps(topple, seed is not None)
    lower, upper, status, note = _bracket(
        probe, topple, probe(start), lambda _: next(steps), lambda _: next(steps)
    )
    if status != "ok":
        return lower, upper, status, note
    while upper.magnitude - lower.magnitude > topple.rel_tol * upper.magnitude:
        p = probe(0.5 * (lower.magnitude + upper.magnitude))
        if p.toppled:
            upper = p
        else:
            lower = p
    return lower, upper, "ok", note


def _bracket(
    probe: typing.Callable[[float], Probe],
    topple: ToppleConfig,
    first: Probe,
    shrink: typing.Callable[[Probe], float],
    grow: typing.Callable[[Probe], float],
) -> tuple[Probe | None, Probe | None, str, str]:
    """The bracket of the outcome's flip, from the `first` probe: while the probes topple
    the next force is the smallest toppling one over `shrink(upper)`, while they stay
    upright the largest upright one times `grow(lower)` (at most `max_force`). Below
    `min_force` a zero kick is tried, `max_force` ends the growth, and a probe that
    diverges while growing ends the search ("diverged_above"). Returns (lower, upper,
    status, note), status "ok" once one probe toppled and one did not."""
    if first.toppled:
        lower, upper = None, first
        while lower is None:
            f = upper.magnitude / shrink(upper)
            if f < topple.min_force:
                zero = probe(0.0)
                if zero.toppled:
                    return None, zero, "topples_without_kick", "toppled with no kick"
                return zero, upper, "ok", ""
            p = probe(f)
            lower, upper = (lower, p) if p.toppled else (p, upper)
        return lower, upper, "ok", ""
    lower, upper = first, None
    while upper is None:
        if lower.magnitude >= topple.max_force:
            return lower, None, "no_topple_up_to_max_force", f"upright after {topple.max_force:g} N"
        f = min(lower.magnitude * grow(lower), topple.max_force)
        try:
            p = probe(f)
        except SimulationDiverged as e:
            return lower, None, "diverged_above", str(e)
        lower, upper = (lower, p) if p.toppled else (p, upper)
    return lower, upper, "ok", ""


# A violent fall (1000 1/s with the horizon to go) would score e^1500: past what a float
# holds (e^709.8). The search cuts by at most bracket_factor^3 a probe anyway.
SCORE_CAP = 700.0


def tilt_score(p: Probe, topple: ToppleConfig) -> float:
    """How far a probe was from the topple criterion, a number that passes through 0 at
    the threshold where the outcome is decided by the horizon's end (where it is not, it
    jumps there): for an upright probe ln(max tilt / tilt_deg) <= 0; for a toppled one
    the log-growth its tilt still had left, tilt_rate x (horizon - topple_time) >= 0 (an
    exponentially growing lean kicked e^-score times as hard would pass tilt_deg at the
    horizon's end), at most SCORE_CAP. Used only to choose where to probe, never to judge
    a probe."""
    if not p.toppled:
        return math.log(max(p.max_tilt_deg, 1e-9) / topple.tilt_deg)
    left = max(topple.horizon - p.topple_time, 0.0) if math.isfinite(p.topple_time) else 0.0
    rate = p.tilt_rate if math.isfinite(p.tilt_rate) and p.tilt_rate > 0 else 0.0
    over = math.log(max(p.max_tilt_deg, topple.tilt_deg) / topple.tilt_deg)
    return min(max(rate * left, over, 1e-9), SCORE_CAP)


# The interpolating search's bracket: grow by at least GROW_MIN, at most
# bracket_factor**3 a probe, by the measured tilt's linear prediction times GROW_MARGIN.
GROW_MIN, GROW_MARGIN = 1.1, 1.05
SCORE_FLOOR = -8.0  # ln(tilt / tilt_deg) below this (a tilt of e^-8 of it) counts as this


def interpolate_search(
    probe: typing.Callable[[float], Probe], topple: ToppleConfig, seed: float | None = None
) -> tuple[Probe | None, Probe | None, str, str]:
    """The search of `topple.search: interpolate`, on any `probe(magnitude) -> Probe`:
    returns what `bracket_and_bisect` returns, with the same guarantee (status "ok":
    `upper` toppled, `lower` did not, `upper - lower <= rel_tol * upper`) in fewer probes.

    - Bracket: from `initial_force` (or `seed`), while every probe stayed upright the
      next is the linear prediction from the largest tilt reached (a small kick's lean
      is proportional to its force: F * tilt_deg / max_tilt, times GROW_MARGIN, so that
      a superlinear response lands above), with the growth factor kept in [GROW_MIN,
      bracket_factor**3] (in [bracket_factor, bracket_factor**3] once a prediction
      has failed, so the bracket grows at least as fast as the bisection's); while every
      probe toppled, the force is cut by e^score (the lean's growth left at the
      horizon), kept in the same ranges (by bracket_factor where no fall rate was
      measured). Below
      `min_force` a zero kick is tried, `max_force` ends the growth, a divergence ends
      the search, as in the bisection.
    - Refine: Illinois regula falsi on `tilt_score` against ln F between the bracket's
      ends. A step that would land within the tolerance of an end goes to the point that
      would finish the search if the outcome flips there (L / (1 - rel_tol) or U (1 -
      rel_tol)); when the last step has not halved the bracket, the next is the
      bisection's midpoint, so the bracket halves at least every second probe."""
    tol = topple.rel_tol
    big = topple.bracket_factor**3
    start = (
        topple.initial_force if seed is None else min(max(seed, topple.min_force), topple.max_force)
    )
    least = GROW_MIN  # the smallest step: bracket_factor once a prediction has failed

    def shrink(upper: Probe) -> float:
        nonlocal least
        if math.isfinite(upper.tilt_rate) and math.isfinite(upper.topple_time):
            cut = min(max(math.exp(tilt_score(upper, topple)) * GROW_MARGIN, least), big)
        else:  # no fall rate measured: nothing to predict from
            cut = max(topple.bracket_factor, least)
        least = topple.bracket_factor
        return cut

    def grow(lower: Probe) -> float:
        nonlocal least
        tilt = max(lower.max_tilt_deg, 1e-9)
        factor = min(max(topple.tilt_deg / tilt * GROW_MARGIN, least), big)
        least = topple.bracket_factor
        return factor

    lower, upper, status, note = _bracket(probe, topple, probe(start), shrink, grow)
    if status != "ok":
        return lower, upper, status, note
    widths = [math.inf, math.inf]  # the bracket's width (N) before the last two steps
    stale = 0  # +1: the lower end kept its place that many steps in a row; -1: the upper
    s_lo, s_hi = max(tilt_score(lower, topple), SCORE_FLOOR), tilt_score(upper, topple)
    while upper.magnitude - lower.magnitude > tol * upper.magnitude:
        lo, hi = lower.magnitude, upper.magnitude
        width = hi - lo
        if width > 0.5 * widths[1] or lo <= 0.0:
            f = 0.5 * (lo + hi)  # slow, or nothing to take a logarithm of: bisect
        else:
            a, b = math.log(lo), math.log(hi)
            f = math.exp(b - s_hi * (b - a) / (s_hi - s_lo))
            hop = 0.999 * tol  # just inside the tolerance, clear of round-off
            f = min(max(f, lo / (1.0 - hop)), hi * (1.0 - hop))
            if f <= lo or f >= hi:  # the tolerance hops crossed: the bracket is narrow
                f = 0.5 * (lo + hi)
        widths = [widths[1], width]
        p = probe(f)
        if p.toppled:
            upper, s_hi = p, tilt_score(p, topple)
            stale = stale + 1 if stale > 0 else 1
            if stale > 1:  # Illinois: the end that stays pulls half as hard
                s_lo *= 0.5
        else:
            lower, s_lo = p, max(tilt_score(p, topple), SCORE_FLOOR)
            stale = stale - 1 if stale < 0 else -1
            if stale < -1:
                s_hi *= 0.5
    return lower, upper, "ok", ""


def scan_search(
    probe: typing.Callable[[float], Probe], topple: ToppleConfig, seed: float | None = None
) -> tuple[Probe | None, Probe | None, str, str]:
    """The search of `topple.search: scan`, on any `probe(magnitude) -> Probe`: the
    magnitudes initial_force, initial_force + scan_step, ... <= max_force (N), in that
    order, until the first that topples. Returns what `bracket_and_bisect` returns, read
    on that grid: status "ok", `upper` the smallest toppling magnitude on it, every
    smaller one upright, `lower` the one a step below (the zero kick when initial_force
    itself topples, as in the bisection; "topples_without_kick" if that topples too).
    Where the outcome flips more than once in the force, this is the smallest toppling
    force to within a step, and a bisection's threshold, one flip, may lie above it.
    `seed` is ignored: a scan starts from below. No topple up to max_force and a probe
    that diverges end it as in the bisection."""
    lower = None
    steps = math.floor((topple.max_force - topple.initial_force) / topple.scan_step + 1e-9)
    for k in range(steps + 1):
        f = topple.initial_force + k * topple.scan_step
        try:
            p = probe(f)
        except SimulationDiverged as e:
            return lower, None, "diverged_above", str(e)
        if p.toppled:
            if lower is None:
                zero = probe(0.0)
                if zero.toppled:
                    return None, zero, "topples_without_kick", "toppled with no kick"
                lower = zero
            return lower, p, "ok", ""
        lower = p
    return lower, None, "no_topple_up_to_max_force", f"upright after {lower.magnitude:g} N"


SEARCHES = {"bisect": bracket_and_bisect, "interpolate": interpolate_search, "scan": scan_search}


def _steps(topple: ToppleConfig, seeded: bool) -> typing.Iterator[float]:
    """The bracket's factors, step by step: `seed_factor` first when seeded."""
    if seeded:
        yield topple.seed_factor
    while True:
        yield topple.bracket_factor


def find_threshold(
    config: ScenarioConfig,
    topple: ToppleConfig,
    progress: typing.Callable[[Probe], None] | None = None,
    seed: float | None = None,
    spin_in_probes: bool = False,
) -> ThresholdResult:
    """The smallest peak kick magnitude (N) that topples the loop within the horizon,
    by bracketing and bisection (`bracket_and_bisect`, from `seed` N if given, else
    from `topple.initial_force`) from the state reached at `topple.kick_time`, every
    probe a full contact simulation of the kick. `spin_in_probes` makes the probes
    sample the spin and integrate the kick force to the end, as they did before: the
    same results, slower (for the benchmark)."""
    wall = time.perf_counter()
    runner = KickProbe(config, topple, spin_in_probes)

    def probe(f):
        p = runner.probe(f)
        if progress:
            progress(p)
        return p

    lower, upper, status, note = SEARCHES[topple.search](probe, topple, seed)
    threshold = (
        0.0
        if status == "topples_without_kick"
        else (upper.magnitude if upper is not None else math.nan)
    )
    nan = math.nan
    return ThresholdResult(
        threshold=threshold,
        below=lower.magnitude if lower is not None else nan,
        threshold_impulse=(impulse(runner.kick, threshold) if math.isfinite(threshold) else nan),
        tilt_below_deg=lower.max_tilt_deg if lower is not None else nan,
        spin_at_kick=runner.spin_at_kick,
        mean_spin_before_kick=runner.mean_spin_before_kick,
        speed_at_kick=runner.speed_at_kick,
        tilt_at_kick_deg=runner.tilt_at_kick,
        n_simulations=runner.n_simulations,
        status=status,
        note=note,
        probes=list(runner.probes),
        wall_time=time.perf_counter() - wall,
        costs={"setup": runner.setup_cost, "probes": list(runner.probe_costs)},
    )


def monotonic_probes(probes: typing.Sequence[Probe]) -> bool:
    """True if no probe toppled at a smaller magnitude than one that stayed upright:
    the probes are consistent with a single threshold. False means the outcome flips
    more than once in the force, and a search from elsewhere can find another flip."""
    toppled = [p.magnitude for p in probes if p.toppled]
    upright = [p.magnitude for p in probes if not p.toppled]
    return not (toppled and upright and min(toppled) < max(upright))


def recheck(config: ScenarioConfig, topple: ToppleConfig, magnitude: float) -> Probe:
    """Re-simulates the whole scenario from t = 0 with one kick of `magnitude` (N) with
    `run_scenario`, independently of the saved state, and judges it the same way."""
    c = kick_scenario(config, topple, magnitude)
    c.output.log_period = topple.check_period  # the probes' sampling of the tilt
    result = run_scenario(c)
    if result.error:
        raise SimulationDiverged(result.error, float(result.timeseries["t"].iloc[-1]))
    df = result.timeseries
    after = df[df.t >= topple.kick_time - 1e-9]
    tilt = np.abs(after["tilt_deg"].to_numpy())
    over = np.flatnonzero(tilt > topple.tilt_deg)
    t_over = float(after["t"].iloc[over[0]] - topple.kick_time) if over.size else math.nan
    applied = float(
        np.trapezoid(np.linalg.norm(df[["kick_x", "kick_y", "kick_z"]].to_numpy(), axis=1), df["t"])
    )
    return Probe(float(magnitude), bool(over.size), float(tilt.max()), t_over, applied)


# ---------------------------------------------------------------- tables


def threshold_row(result: ThresholdResult, topple: ToppleConfig, params: dict) -> dict:
    """One row of thresholds.csv: the case's parameters, then the measured numbers."""
    row = dict(params)
    row.update(
        {
            "kick_time": topple.kick_time,
            "pulse_duration": topple.duration,
            "shape": topple.shape,
            "kick_side": topple.side,
            "horizon": topple.horizon,
            "topple_tilt_deg": topple.tilt_deg,
            "spin_at_kick": result.spin_at_kick,
            "mean_spin_before_kick": result.mean_spin_before_kick,
            "speed_at_kick": result.speed_at_kick,
            "tilt_at_kick_deg": result.tilt_at_kick_deg,
            "threshold_force": result.threshold,
            "threshold_impulse": result.threshold_impulse,
            "force_below": result.below,
            "tilt_below_deg": result.tilt_below_deg,
            "rel_gap": (
                (result.threshold - result.below) / result.threshold
                if result.threshold and math.isfinite(result.threshold)
                else math.nan
            ),
            "n_simulations": result.n_simulations,
            # False: a probe toppled below one that stayed upright (monotonic_probes)
            "probes_monotonic": monotonic_probes(result.probes),
            "status": result.status,
            "note": result.note,
            "wall_time": result.wall_time,
        }
    )
    return row


# ---------------------------------------------------------------- figure

PAPER_GROWTH_RATES = (1.0, 5.0, 20.0)  # 1/s, of the paper's sigmoid tilt


def paper_virtual_force(spins, k: float, model=None) -> np.ndarray:
    """The paper's "virtual force" (N) for a 1 degree sideways tilt of the rigid loop
    spinning at each of `spins` (rad/s), the tilt following a sigmoid of growth rate k
    (1/s): the peak force of `cobra_drake.analysis.kick.kick_analysis` (moment about
    the CoM over the lever arm from the CoM to the top of the loop)."""
    from cobra_drake.analysis.kick import KickSettings, kick_analysis

    out = []
    for spin in spins:
        result = kick_analysis(
            KickSettings(spin=float(spin), tilt_deg=1.0, k=[float(k)]), model=model
        )
        out.append(float(result.summary["per_k"][0]["peak_force"]))
    return np.array(out)


def threshold_figure(table, path, growth_rates=PAPER_GROWTH_RATES, model=None) -> Path:
    """Threshold (peak force, N, log scale) against the spin rate measured at the kick,
    one curve per pulse duration (and per value of any other swept field), with the
    paper's virtual force for a 1 degree tilt on the same axes. Cases with no threshold
    up to their largest probe are drawn as open triangles at that lower bound."""
    import matplotlib.pyplot as plt

    from cobra_drake.run.figures import save_figure

    fig, ax = plt.subplots(figsize=(8, 5.5))
    ok = table[table["status"] == "ok"] if "status" in table else table
    fixed = {"case_id", "status", "error", "search_status"} | set(
        [
            "kick_time",
            "pulse_duration",
            "shape",
            "kick_side",
            "horizon",
            "topple_tilt_deg",
            "spin_at_kick",
            "mean_spin_before_kick",
            "speed_at_kick",
            "tilt_at_kick_deg",
            "threshold_force",
            "threshold_impulse",
            "force_below",
            "tilt_below_deg",
            "rel_gap",
            "n_simulations",
            "probes_monotonic",
            "note",
            "wall_time",
        ]
    )
    spin_names = {"spin", "initial.spin_rate", "duration", "topple.duration"}
    others = [
        c
        for c in ok.columns
        if c not in fixed and c not in spin_names and ok[c].nunique(dropna=True) > 1
    ]
    keys = ["pulse_duration"] + others
    for i, (values, group) in enumerate(ok.groupby(keys, sort=True, dropna=False)):
        values = values if isinstance(values, tuple) else (values,)
        label = f"pulse {values[0] * 1e3:.0f} ms" + "".join(
            f", {k}={v}" for k, v in zip(others, values[1:])
        )
        group = group.sort_values("spin_at_kick")
        found = group[group["search_status"] == "ok"] if "search_status" in group else group
        color = f"C{i % 10}"
        ax.plot(found["spin_at_kick"], found["threshold_force"], "o-", color=color, label=label)
        bound = (
            group[group["search_status"].isin(["no_topple_up_to_max_force", "diverged_above"])]
            if "search_status" in group
            else group.iloc[:0]
        )
        if len(bound):
            ax.plot(
                bound["spin_at_kick"],
                bound["force_below"],
                "^",
                mfc="none",
                color=color,
                ms=9,
                label=f"{label}: upright up to (no threshold found)",
            )
    spins = ok["spin_at_kick"].abs() if len(ok) else []
    top = max(float(np.max(spins)) if len(spins) else 0.0, 1.0)
    s = np.linspace(0.25, max(top, 10.0), 16)
    try:
        for j, k in enumerate(growth_rates):
            ax.plot(
                s,
                paper_virtual_force(s, k, model),
                "--",
                color="0.4",
                lw=1.0 + 0.5 * j,
                label=f"paper: virtual force for a 1 deg tilt, k = {k:g}/s",
            )
    except ImportError:  # the kick analysis is not installed: no comparison curve
        pass
    ax.set_yscale("log")
    ax.set_xlabel("spin rate at the kick (rad/s)")
    ax.set_ylabel("peak kick force (N)")
    horizon = table["horizon"].dropna().unique() if "horizon" in table else []
    angle = table["topple_tilt_deg"].dropna().unique() if "topple_tilt_deg" in table else []
    ax.set_title(
        "Smallest sideways kick at the top module that topples the loop"
        + (
            f"\n(tilt > {angle[0]:g} deg within {horizon[0]:g} s)"
            if len(horizon) == 1 and len(angle) == 1
            else ""
        )
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return save_figure(fig, path)
