"""An ORACLE bound on steering and balancing the tumble by posture (issue 14;
docs/steering-bound.md).

This is not a controller the robot could run. At every decision time it clones the
running simulation's whole Context (the TRUE state), simulates every candidate bend
sequence of the scenario's family on the TRUE plant, scores each rollout from the true
lean (and heading), commits the best candidate's first `decision_period` s and repeats
(receding horizon, shooting). The candidates go through the same path as any commanded
bend: the tumbling controller in open-loop mode (its rate limit and torque budget), the
set-point table of closed postures, the posture PID, the gearmotor and the effort
limit; the effort limit and the latch therefore hold by construction (the run's table
checks them anyway). What the oracle reaches bounds what a posture controller of that
family, deciding as often, with those candidates, can reach from the same start; a
controller fed by sensors can only do worse than the true state and the true model.

The scenario must enable `steering:` in open-loop mode (`steering.mode: open_loop`,
`start: 0`, no phase pattern, no excitation): the oracle commands the open-loop bend,
a parameter of the controller's Context (`TumbleController.set_open_loop_bend`).

Units: s, deg in the settings and the scores (lean^2 and heading error^2 in deg^2 s).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from cobra_drake.config import ScenarioConfig
from cobra_drake.errors import ConfigError
from cobra_drake.kinematics import loop_normal, tilt_deg
from cobra_drake.run.runner import DIVERGED, INTERRUPTED, TERMINATED, Run, RunResult
from cobra_drake.station.predictive import FALLEN_LEAN_DEG, rollout_cost, turn_lean
from cobra_drake.studies.topple import LoopGauge
from cobra_drake.systems.tumble_estimator import heading_of, wrap_angle

_EPS = 1e-9


@dataclass(frozen=True)
class OracleSettings:
    """The oracle's search. Candidates: `amplitudes` bends (deg) evenly over
    [-u_max, u_max] of the scenario's family, or the explicit `bends_deg`; each held for
    the horizon (`segments` 1), or the horizon split into `segments` equal parts with any
    bend in each (amplitudes^segments sequences; a shared first part is simulated once).
    `horizon` s; every `decision_period` s (a multiple of the controller's period and of
    `sample_period`, at most one segment) the best is committed. Score, from samples every
    `sample_period` s: integral of lean^2 + `heading_weight` x heading error^2 (against
    `steering.heading_steps`) + `effort_weight` x bend^2 (deg^2 s). A rollout whose
    |lean| (from the slope's normal) passes `fallen_deg` counts FALLEN_LEAN_DEG from then on.

    Heading by a lean reference, as the predictive bend's cost (station/predictive.py,
    `turn_lean`): the score's lean is measured from the slope's normal or, `lean_from`
    "vertical", from the vertical; with `turn_gain` (1/s) > 0, from the lean that turns
    the loop to its command at turn_gain x the heading error by turn rate =
    `turn_per_lean` (deg/s per deg) x lean, within +-`turn_lean_max_deg`, at every sample
    (its own error). The heading error is against the command at each sample's time
    (`preview_command`: the oracle sees a step coming) or, False, against the command
    at the decision's time, as the predictive bend has it."""

    amplitudes: int = 9
    bends_deg: tuple[float, ...] = ()
    segments: int = 1
    horizon: float = 0.6
    decision_period: float = 0.15
    sample_period: float = 0.05
    effort_weight: float = 0.001
    heading_weight: float = 0.0
    fallen_deg: float = 60.0
    lean_from: str = "slope"
    turn_gain: float = 0.0
    turn_per_lean: float = -6.0
    turn_lean_max_deg: float = 2.0
    preview_command: bool = True


@dataclass
class Candidate:
    """One scored rollout: its bends (rad, one per segment), score (deg^2 s), true lean
    samples (deg), and the state at `decision_period` (the plant's [q; v] and the
    controller's command state) for the check that the commit replays it."""

    bends: tuple[float, ...]
    score: float
    lean_deg: list[float] = field(default_factory=list)
    state_at_commit: np.ndarray | None = None


@dataclass
class Decision:
    """One decision: time (s), the candidates scored, the index of the best."""

    t: float
    candidates: list[Candidate]
    best: int
    replayed: bool | None = None  # the commit reached the best rollout's state exactly


@dataclass
class OracleResult:
    """The committed run (`result`: its table, summary) and every decision; cpu_s the
    process CPU time, rollout_sim_s the simulated seconds of all rollouts."""

    result: RunResult
    decisions: list[Decision]
    settings: OracleSettings
    cpu_s: float
    rollout_sim_s: float


def bend_grid(settings: OracleSettings, config: ScenarioConfig) -> np.ndarray:
    """The candidate bends of one segment (rad)."""
    u_max = config.steering.u_max_deg
    deg = settings.bends_deg or np.linspace(-u_max, u_max, settings.amplitudes)
    return np.radians(np.asarray(deg, dtype=float))


def _multiple(a: float, b: float) -> bool:
    return b > 0 and abs(a / b - round(a / b)) < 1e-6


def check_settings(settings: OracleSettings, config: ScenarioConfig) -> None:
    """Raises ConfigError (one line) unless the settings and the scenario fit the oracle."""
    s = config.steering
    o = settings
    if not s.enabled or s.mode != "open_loop" or s.start > _EPS:
        raise ConfigError(
            "the steering oracle needs steering.enabled: true, steering.mode: open_loop, "
            "steering.start: 0"
        )
    if s.phase_pattern != "none" or s.excitation_deg > 0:
        raise ConfigError("the steering oracle needs steering.phase_pattern none, no excitation")
    if not o.bends_deg and o.amplitudes < 1:
        raise ConfigError(f"oracle amplitudes must be >= 1 (got {o.amplitudes})")
    if any(abs(b) > s.u_max_deg + _EPS for b in o.bends_deg):
        raise ConfigError(f"oracle bends_deg must lie within +-steering.u_max_deg ({s.u_max_deg})")
    if o.segments < 1:
        raise ConfigError(f"oracle segments must be >= 1 (got {o.segments})")
    if o.lean_from not in ("slope", "vertical"):
        raise ConfigError(f"oracle lean_from must be slope or vertical (got {o.lean_from!r})")
    if o.turn_gain < 0 or o.turn_per_lean == 0 or not 0 < o.turn_lean_max_deg < o.fallen_deg:
        raise ConfigError(
            "oracle turn_gain must be >= 0 1/s, turn_per_lean nonzero, turn_lean_max_deg "
            f"in (0, fallen_deg) (got {o.turn_gain}, {o.turn_per_lean}, {o.turn_lean_max_deg})"
        )
    segment = o.horizon / o.segments
    if o.sample_period <= 0 or not _multiple(segment, o.sample_period):
        raise ConfigError(
            f"oracle horizon / segments ({segment:g} s) must be a multiple of sample_period "
            f"({o.sample_period:g} s)"
        )
    if not (
        _multiple(o.decision_period, s.period) and _multiple(o.decision_period, o.sample_period)
    ):
        raise ConfigError(
            f"oracle decision_period ({o.decision_period:g} s) must be a multiple of "
            f"steering.period ({s.period:g} s) and sample_period ({o.sample_period:g} s)"
        )
    if o.decision_period > segment + _EPS:
        raise ConfigError(
            f"oracle decision_period ({o.decision_period:g} s) must be at most one segment "
            f"of the horizon ({segment:g} s)"
        )


class BendOracle:
    """The receding-horizon search on a prepared `run` (runner.Run) of an open-loop
    steering scenario. `decide()` scores every candidate from the run's current state
    (on forks: the run itself is untouched); `commit(decision)` sets the best bend and
    advances the run by one decision period."""

    def __init__(self, run: Run, settings: OracleSettings):
        check_settings(settings, run.config)
        self.run, self.settings = run, settings
        self.station = run.station
        self.controller = self.station.diagram.GetSubsystemByName("tumble_controller")
        self.bends = bend_grid(settings, run.config)
        self.gauge = LoopGauge(self.station)
        self.n_ground = self.gauge.n_G
        self.R_WG = self.station.X_WG.rotation().matrix()
        g = self.station.plant.gravity_field().gravity_vector()
        # the direction the score's lean is measured from (settings.lean_from)
        self.n_lean = self.n_ground if settings.lean_from == "slope" else -g / np.linalg.norm(g)
        self.rollout_sim_s = 0.0

    def fork(self, run: Run) -> Run:
        """A rollout's run: a fork of `run` (a subclass may change what the rollouts
        know, e.g. studies/kick_bound.py's blind oracle takes the kick out of them)."""
        return run.fork()

    def set_bend(self, run: Run, bend: float) -> None:
        """Commands the open-loop bend (rad) in `run`'s Context."""
        context = self.controller.GetMyMutableContextFromRoot(run.root)
        self.controller.set_open_loop_bend(context, bend)

    def lean_and_heading(self, run: Run) -> tuple[float, float]:
        """The true lean (deg, the time series' tilt_deg) and heading (rad) of `run`."""
        return self.leans_and_heading(run)[::2]

    def leans_and_heading(self, run: Run) -> tuple[float, float, float]:
        """The true lean (deg, from the slope's normal), the score's lean (deg, from
        `lean_from`) and the heading (rad) of `run`."""
        n = loop_normal(self.gauge.positions(self.station.plant.GetMyContextFromRoot(run.root)))
        return (
            float(tilt_deg(n, self.n_ground)),
            float(tilt_deg(n, self.n_lean)),
            heading_of(n, self.R_WG)[0],
        )

    def lean_ref(self, heading_error_deg: float) -> float:
        """The lean the score asks for (deg) at a heading error (deg): upright with
        turn_gain 0, else `turn_lean`'s."""
        o = self.settings
        if o.turn_gain == 0:
            return 0.0
        return float(
            turn_lean(heading_error_deg, o.turn_gain, o.turn_per_lean, o.turn_lean_max_deg)
        )

    def state(self, run: Run) -> np.ndarray:
        """The plant's [q; v] and the controller's command state, concatenated."""
        plant = self.station.plant
        x = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(run.root))
        command = self.controller.GetMyContextFromRoot(run.root).get_discrete_state_vector()
        return np.concatenate([x, command.value()])

    def heading_command(self, t: float) -> float:
        """The commanded heading (rad) at t: steering.heading_steps (or heading_deg)."""
        return self.controller.heading_command(t, 0.0, 0.0, 0)[0]

    def _segment(
        self,
        run: Run,
        bend: float,
        length: float,
        commit_at: float | None,
        decided_at: float | None = None,
    ):
        """Advances `run` (already commanded `bend`) by `length` s in sample steps; returns
        (score, lean samples, state at `commit_at` s or None). The heading error is
        against the command at each sample's time, or at `decided_at` s without
        `preview_command`."""
        o = self.settings
        t0, steps = run.time, int(round(length / o.sample_period))
        leans, scored, refs, errors, state, fallen = [], [], [], [], None, False
        for k in range(1, steps + 1):
            # On the 1 ns grid: 0.05 * 3 would land just past the events at 0.15 s and
            # read the state after their update (the logger's sample is before it).
            t = round(t0 + k * o.sample_period, 9)
            if not fallen:
                status = run.advance(t)
                if status == INTERRUPTED:
                    raise KeyboardInterrupt
                lean, lean_scored, heading = self.leans_and_heading(run)
                # TERMINATED: a watch of the run (Run.watch) saw it fall between samples
                fallen = status in (DIVERGED, TERMINATED) or abs(lean) > o.fallen_deg
            if fallen:
                lean = lean_scored = FALLEN_LEAN_DEG
                error = 180.0
            else:
                command_t = t if o.preview_command or decided_at is None else decided_at
                error = math.degrees(wrap_angle(heading - self.heading_command(command_t)))
            leans.append(lean)
            scored.append(lean_scored)
            refs.append(self.lean_ref(error))
            errors.append(error)
            if commit_at is not None and abs(t - t0 - commit_at) < 1e-7:
                state = None if fallen else self.state(run)
        score = rollout_cost(
            scored,
            errors,
            math.degrees(bend),
            o.sample_period,
            o.heading_weight,
            o.effort_weight,
            lean_ref_deg=refs,
        )
        return score, leans, state

    def _expand(
        self,
        run: Run,
        prefix: tuple,
        score: float,
        leans: list,
        state,
        out: list,
        decided_at: float,
    ):
        """Appends to `out` every candidate sequence after `prefix` from `run`, decided at
        `decided_at` s (the first segment's commit state kept)."""
        o = self.settings
        segment = o.horizon / o.segments
        for bend in self.bends:
            fork = self.fork(run)
            self.set_bend(fork, bend)
            first = not prefix
            at = o.decision_period if first else None
            s, lean, st = self._segment(fork, bend, segment, at, decided_at)
            self.rollout_sim_s += segment
            bends = (*prefix, bend)
            if len(bends) < o.segments:
                self._expand(
                    fork, bends, score + s, leans + lean, st if first else state, out, decided_at
                )
            else:
                out.append(Candidate(bends, score + s, leans + lean, st if first else state))

    def decide(self) -> Decision:
        """Scores every candidate from the run's current state; the best is the argmin."""
        candidates: list[Candidate] = []
        self._expand(self.run, (), 0.0, [], None, candidates, self.run.time)
        scores = [c.score for c in candidates]
        return Decision(self.run.time, candidates, int(np.argmin(scores)))

    def commit(self, decision: Decision) -> float:
        """Sets the best candidate's first bend on the run, advances it by one decision
        period (in the rollouts' sample steps) and records whether it reached the best
        rollout's state bit for bit. Returns the true lean (deg) then."""
        return self.commit_samples(decision)[-1]

    def commit_samples(self, decision: Decision) -> list[float]:
        """`commit`, returning the true lean (deg) at every sample of the period
        (decision.t + k x sample_period, k = 1, 2, ...; FALLEN_LEAN_DEG once fallen)."""
        best = decision.candidates[decision.best]
        self.set_bend(self.run, best.bends[0])
        period = self.settings.decision_period
        _, leans, state = self._segment(self.run, best.bends[0], period, period)
        if best.state_at_commit is not None and state is not None:
            decision.replayed = bool(np.array_equal(state, best.state_at_commit))
        return leans


def run_oracle(
    config: ScenarioConfig,
    settings: OracleSettings,
    duration: float | None = None,
    stop_deg: float = 60.0,
    progress=None,
) -> OracleResult:
    """Runs the ORACLE on `config` (an open-loop steering scenario) for `duration` s
    (default `config.duration`), stopping once the committed run's |lean| passes
    `stop_deg` (deg). `progress(decision, lean_deg)` is called after each commit."""
    cpu = time.process_time()
    duration = config.duration if duration is None else duration
    run = Run(config, record=False)
    oracle = BendOracle(run, settings)
    decisions = []
    while run.time < duration - _EPS:
        decision = oracle.decide()
        lean = oracle.commit(decision)
        decisions.append(decision)
        if progress is not None:
            progress(decision, lean)
        if abs(lean) > stop_deg or run.error:
            break
    return OracleResult(
        run.collect(), decisions, settings, time.process_time() - cpu, oracle.rollout_sim_s
    )
