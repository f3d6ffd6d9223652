"""The kick threshold with the ORACLE of steering_bound.py balancing the loop (issue 14's
kick target, at least 3x passive; docs/steering-bound.md, "The kick").

The topple study's question (a scenario's `topple:` group: the kick's time, pulse, side,
horizon, the topple angle and the search's settings) asked of the BendOracle: every
decision period it forks the TRUE run, rolls out each candidate bend on the TRUE plant
and commits the best. Two oracles differ in what their rollouts know of the kick:

- blind (`foresee` False): no rollout carries the kick (the KickSource's magnitude, a
  parameter of its Context, is 0 on every fork), as no controller can know it is
  coming; the committed run is kicked, and the decisions after it start from the state
  the kick left. Before the kick the committed run does not depend on the magnitude, so
  it is simulated once and forked for every probe.
- clairvoyant (`foresee` True): the rollouts carry the kick too, so the bends before it
  may prepare for it: what foreknowledge is worth to this search, which no controller
  has. The search is a receding-horizon heuristic, not an optimum: with a horizon that
  sees the kick but not the recovery it may do worse than the blind one. Every probe
  runs from t = 0.

With the single candidate 0 (`bends_deg=(0,)`) either oracle holds the posture: the
passive loop. A probe topples as the topple study's (KickProbe) does: when the
committed run's true lean passes `topple.tilt_deg` at one of its ToppleWatch's checks
(every `topple.check_period` s, 2 ms by default) within `topple.horizon` s of the
kick's start. (The rollouts judge their own falls at their samples, every
`sample_period` s, as the predictive bend's do; a committed run judged only there
counted loops that passed 60 deg for up to 75 ms between samples as upright.) The
threshold is bracketed and bisected as the topple study's (`bracket_and_bisect`, to
`topple.rel_tol`).

Units: N, s; angles in degrees.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np

from cobra_drake.config import ScenarioConfig, ToppleConfig
from cobra_drake.errors import ConfigError, SimulationDiverged
from cobra_drake.run.runner import Run
from cobra_drake.station.kicks import kick_source
from cobra_drake.studies.steering_bound import BendOracle, OracleSettings
from cobra_drake.studies.topple import (
    LoopGauge,
    Probe,
    ToppleWatch,
    bracket_and_bisect,
    kick_scenario,
)
from cobra_drake.systems.kick import impulse

_EPS = 1e-9


class KickOracle(BendOracle):
    """The BendOracle on a run with one kick; with `foresee` False its rollouts carry
    no kick (the magnitude is set to 0 on every fork, and a fork of a fork keeps it)."""

    def __init__(self, run: Run, settings: OracleSettings, foresee: bool):
        super().__init__(run, settings)
        self.foresee = foresee
        self.kicks = kick_source(self.station)

    def set_magnitude(self, run: Run, magnitude: float) -> None:
        """Sets the kick's peak magnitude (N) in `run`'s Context."""
        self.kicks.set_magnitudes(self.kicks.GetMyMutableContextFromRoot(run.root), [magnitude])

    def fork(self, run: Run) -> Run:
        other = run.fork()
        if not self.foresee:
            self.set_magnitude(other, 0.0)
        return other


@dc.dataclass
class OracleProbe:
    """One kick under the oracle: the topple study's Probe (its applied impulse from
    the run's logged kick force), what the committed run did (the bend in deg from each
    decision time in s, the true lean in deg at each sample from the kick on) and the
    probe's CPU time (s)."""

    probe: Probe
    decision_times: list[float]
    bends_deg: list[float]
    lean_after_kick_deg: list[float]
    cpu_s: float
    # every commit reached its best rollout's state bit for bit (blind: those whose
    # period does not overlap the pulse, KickOracleSearch.checks_replay)
    replayed: bool


@dc.dataclass
class OracleThreshold:
    """The oracle's kick threshold (N, peak; NaN if none up to topple.max_force),
    the largest magnitude that did not topple (`below`), the search's status and note,
    every probe, the loop's tilt (deg) and spin (rad/s) at the kick with magnitude 0,
    and the CPU time (s) of the whole search."""

    threshold: float
    below: float
    status: str
    note: str
    probes: list[OracleProbe]
    tilt_at_kick_deg: float
    spin_at_kick: float
    foresee: bool
    settings: OracleSettings
    cpu_s: float
    replayed: bool  # every checked commit, before the kick and in every probe


def check_kick_oracle(topple: ToppleConfig) -> None:
    """Raises ConfigError (one line) unless the topple question fits the oracle."""
    if topple.kick_time <= 0:
        raise ConfigError(f"the kick oracle needs topple.kick_time > 0 (got {topple.kick_time})")
    if topple.search != "bisect":
        raise ConfigError(
            f"the kick oracle searches by bisection: topple.search must be bisect, "
            f"got {topple.search}"
        )


class KickOracleSearch:
    """Probes of one kick under the oracle (`probe(magnitude)`), every one from the same
    start: the run at the last decision a period or more before the kick (blind) or at
    t = 0 (clairvoyant). `config` is an open-loop steering scenario (the oracle's
    check_settings) with a `topple:` group (`topple`)."""

    def __init__(
        self,
        config: ScenarioConfig,
        topple: ToppleConfig,
        settings: OracleSettings,
        foresee: bool,
    ):
        check_kick_oracle(topple)
        self.topple, self.foresee = topple, foresee
        # The oracle's "fallen" is the topple angle: a rollout past it is lost.
        self.settings = dc.replace(settings, fallen_deg=topple.tilt_deg)
        self.config = kick_scenario(config, topple, magnitude=0.0)
        self.kick = self.config.kicks[0]
        self.start = Run(self.config, record=False)
        oracle = KickOracle(self.start, self.settings, foresee)
        self.gauge = LoopGauge(self.start.station)
        self.replayed_before = True
        period = self.settings.decision_period
        if not foresee:
            # Up to the last decision before the kick's start (one period before it at
            # least, so that the state at the kick is ahead): the same for every
            # magnitude, since no rollout carries the kick.
            while self.start.time + period < topple.kick_time - _EPS:
                decision = oracle.decide()
                oracle.commit(decision)
                self.replayed_before = self.replayed_before and decision.replayed is not False
                self._raise_if_diverged(self.start, "the run up to the kick")
        self.tilt_at_kick_deg, self.spin_at_kick = self._state_at_kick()

    def _state_at_kick(self) -> tuple[float, float]:
        """The tilt (deg) and spin (rad/s) half a plant step before the kick, the kick
        at 0 (on a fork: blind, the committed run's own; clairvoyant, the bends before the
        kick depend on it, so this is the loop that foresees no kick)."""
        run = self.start.fork()
        oracle = KickOracle(run, self.settings, foresee=False)
        t_save = self.topple.kick_time - 0.5 * self.config.integrator.time_step
        while run.time + self.settings.decision_period <= t_save + _EPS:
            oracle.commit(oracle.decide())
        run.advance_or_raise(t_save, "the run up to the kick")
        return self.gauge.tilt_and_spin(run.station.plant.GetMyContextFromRoot(run.root))

    def checks_replay(self, t: float) -> bool:
        """Whether the commit of a decision at `t` (s) must replay its best rollout bit for
        bit: always when the rollouts foresee the kick; blind, unless the commit's period
        overlaps the pulse (the run is kicked there, its rollouts are not)."""
        start = self.topple.kick_time
        end = start + self.topple.duration
        period = self.settings.decision_period
        return self.foresee or t >= end - _EPS or t + period <= start + _EPS

    @staticmethod
    def _raise_if_diverged(run: Run, what: str) -> None:
        if run.error:
            raise SimulationDiverged(f"{what} diverged: {run.error}", run.time)

    def probe(self, magnitude: float) -> OracleProbe:
        """The committed run kicked with peak `magnitude` (N) from the search's start,
        watched by a ToppleWatch of the topple question (the topple study's criterion);
        its forks, the rollouts, are not."""
        cpu = time.process_time()
        t_kick, t_end = self.topple.kick_time, self.topple.kick_time + self.topple.horizon
        o = self.settings
        run = self.start.fork()
        watch = ToppleWatch(self.topple)
        watch.bind(run.station)
        # checked from the kick's start on, at KickProbe's times (its run stops half a
        # plant step before the kick, so its first check is the step at the kick)
        pulse_end = t_kick + self.topple.duration
        watch.reset(watch_from=t_kick, spin=False, pulse_end=pulse_end, first_check=t_kick)
        run.watch(watch)
        oracle = KickOracle(run, o, self.foresee)
        oracle.set_magnitude(run, magnitude)
        times, bends, leans, replayed = [], [], [], True
        while run.time < t_end - _EPS and math.isnan(watch.topple_time):
            decision = oracle.decide()
            times.append(decision.t)
            bends.append(math.degrees(decision.candidates[decision.best].bends[0]))
            samples = oracle.commit_samples(decision)
            if self.checks_replay(decision.t):
                replayed = replayed and decision.replayed is not False
            self._raise_if_diverged(run, f"the oracle's run kicked at {magnitude:.4g} N")
            for k, lean in enumerate(samples, start=1):
                t = round(decision.t + k * o.sample_period, 9)
                if t > t_end + _EPS or (t > run.time + _EPS):  # past the end, or the stop
                    break
                if t >= t_kick - _EPS:
                    leans.append(lean)
        # The watch's checks within the window are the criterion (the last commit may
        # run past t_end by less than a decision period; what it shows there is not
        # counted, as KickProbe stops at t_end).
        window = [abs(tilt) for t, tilt, _ in watch.samples if t_kick - _EPS <= t <= t_end + _EPS]
        max_tilt = max(window, default=0.0)
        toppled = max_tilt > self.topple.tilt_deg
        topple_time = watch.topple_time if toppled else math.nan
        applied = self._applied_impulse(run)
        expected = impulse(self.kick, magnitude)
        # The logged force, trapezoids at the log period: within 2 % of a half sine
        # sampled 10 times; a toppled run may stop inside the pulse.
        if not toppled and abs(applied - expected) > 0.02 * expected + 1e-3:
            raise RuntimeError(
                f"the oracle's run was kicked with {applied:.4g} N s, not the configured "
                f"{expected:.4g} N s"
            )
        probe = Probe(float(magnitude), toppled, max_tilt, topple_time, applied)
        return OracleProbe(probe, times, bends, leans, time.process_time() - cpu, replayed)

    def _applied_impulse(self, run: Run) -> float:
        """The impulse (N s) of the run's logged kick force (trapezoids)."""
        log = run.station.log("kick_log", run.root)
        force = np.linalg.norm(log.data()[:3], axis=0)
        return float(np.sum(0.5 * (force[1:] + force[:-1]) * np.diff(log.sample_times())))


def find_oracle_threshold(
    config: ScenarioConfig,
    topple: ToppleConfig,
    settings: OracleSettings,
    foresee: bool = False,
    seed: float | None = None,
    progress=None,
) -> OracleThreshold:
    """The smallest peak kick (N) that topples the loop with the oracle balancing it
    (`foresee`: clairvoyant, else blind), bracketed from `seed` N (else
    `topple.initial_force`) and bisected to `topple.rel_tol`. `progress(OracleProbe)`
    is called after every probe."""
    cpu = time.process_time()
    search = KickOracleSearch(config, topple, settings, foresee)
    probes: list[OracleProbe] = []

    def probe(magnitude: float) -> Probe:
        p = search.probe(magnitude)
        probes.append(p)
        if progress is not None:
            progress(p)
        return p.probe

    lower, upper, status, note = bracket_and_bisect(probe, topple, seed)
    threshold = (
        0.0
        if status == "topples_without_kick"
        else (upper.magnitude if upper is not None else math.nan)
    )
    return OracleThreshold(
        threshold=threshold,
        below=lower.magnitude if lower is not None else math.nan,
        status=status,
        note=note,
        probes=probes,
        tilt_at_kick_deg=float(search.tilt_at_kick_deg),
        spin_at_kick=float(search.spin_at_kick),
        foresee=foresee,
        settings=search.settings,
        cpu_s=time.process_time() - cpu,
        replayed=search.replayed_before and all(p.replayed for p in probes),
    )
