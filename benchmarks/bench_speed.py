"""Speed of the paper scenario (10 s) with the full workbench diagram at the default
integrator setting, and the overhead of the workbench's own systems: the full
diagram's wall time over that of the bare plant with the same posture controller at the
same setting, and where the rest goes.
Medians over repeated runs; Drake runs single-threaded, i.e. on one core."""

from __future__ import annotations

import statistics
import time

import numpy as np
from convergence import paper_config
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Saturation

from cobra_drake.config.drake import plant_config
from cobra_drake.robot.plant import add_ground_collision, make_plant
from cobra_drake.run.runner import Run, make_simulator, run_scenario
from cobra_drake.station.observers import Observers
from cobra_drake.station.station import posture_controller


def bare_plant_wall_time(
    config, latch: bool = True, ground: bool = True, clock=time.perf_counter
) -> float:
    """Plant + SceneGraph + the workbench's posture controller and Saturation: the minimal closed
    loop, with the workbench's initial state; no loggers, monitor, kicks or observers.
    `latch=False` leaves out the weld, `ground=False` the ground and gravity (the loop
    then spins in free space holding its posture): what the plant's parts cost."""
    builder = DiagramBuilder()
    add_geometry = []
    if ground and config.contact.model != "paper":  # the paper's law has no collision geometry
        add_geometry.append(lambda r: add_ground_collision(r.plant, r.X_WG, config.contact))
    robot = make_plant(
        config.model,
        builder=builder,
        config=plant_config(config),
        environment=config.environment if ground else None,
        contact=config.contact,
        latched=latch,
        add_geometry=add_geometry,
    )
    plant = robot.plant
    _, joints = robot.parts()
    ref = Run(config, record=False)  # for the posture and the initial state
    x0 = ref.station.plant.GetPositionsAndVelocities(
        ref.station.plant.GetMyContextFromRoot(ref.root)
    )
    q_posture = ref.station.posture.q
    n = len(joints)
    idx = [j.index() for j in joints]
    source = builder.AddSystem(ConstantVectorSource(np.concatenate([q_posture, np.zeros(n)])))
    pid = builder.AddSystem(
        posture_controller(
            plant.MakeStateSelectorMatrix(idx),
            plant.MakeActuatorSelectorMatrix(idx),
            config.controller,
            n,
        )
    )
    limit = config.model.effort_limit
    sat = builder.AddSystem(Saturation(np.full(n, -limit), np.full(n, limit)))
    builder.Connect(plant.get_state_output_port(), pid.GetInputPort("estimated_state"))
    builder.Connect(source.get_output_port(), pid.GetInputPort("desired_state"))
    builder.Connect(pid.GetOutputPort("control"), sat.get_input_port())
    builder.Connect(sat.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = make_simulator(config, diagram)
    plant.SetPositionsAndVelocities(
        plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), x0
    )
    simulator.Initialize()
    start = clock()
    simulator.AdvanceTo(config.duration)
    return clock() - start


def observer_cost(duration: float, repeats: int) -> dict:
    """What the two observers add to a run of the paper scenario (simulation and the
    time series, everything `run_scenario` does), computed after the run (the default)
    and as systems in the diagram, against the bare plant: medians of `repeats` rounds,
    each round running every variant once, so all see the same load. Wall and CPU time
    (of this process: on a machine shared with other work the CPU time is the steadier
    measure) of the whole run, the simulation's wall time, and (after the run) the wall
    time spent computing the estimates from the logs."""
    config = paper_config(duration)
    variants = {
        "off": ["observer.enabled=false"],
        "after_run": [],
        "online": ["observer.after_run=false"],
    }
    spent = []  # s in Observers.estimates, per call
    estimates = Observers.estimates

    def timed_estimates(self, *args):
        start = time.perf_counter()
        out = estimates(self, *args)
        spent.append(time.perf_counter() - start)
        return out

    rows = {name: {"wall": [], "cpu": [], "simulation": []} for name in variants}
    bare, bare_cpu = [], []
    Observers.estimates = timed_estimates
    try:
        for _ in range(repeats):
            for name, overrides in variants.items():
                c = paper_config(duration, overrides)
                start, cpu = time.perf_counter(), time.process_time()
                result = run_scenario(c, record=False)
                rows[name]["wall"].append(time.perf_counter() - start)
                rows[name]["cpu"].append(time.process_time() - cpu)
                rows[name]["simulation"].append(result.summary["wall_time"])
                assert result.error is None, result.error
            bare.append(bare_plant_wall_time(config))
            bare_cpu.append(bare_plant_wall_time(config, clock=time.process_time))
    finally:
        Observers.estimates = estimates
    m = {n: {k: statistics.median(v) for k, v in r.items()} for n, r in rows.items()}
    b, b_cpu = statistics.median(bare), statistics.median(bare_cpu)
    after_sim = m["after_run"]["simulation"] - m["off"]["simulation"]
    computing = statistics.median(spent) if spent else 0.0
    return {
        "duration_s": duration,
        "repeats": repeats,
        "log_period_s": config.output.log_period,
        "runs": rows,
        "bare_plant_wall_s": bare,
        "bare_plant_cpu_s": bare_cpu,
        "bare_plant_s": b,
        "after_run": {
            "loggers_in_simulation_s": after_sim,
            "estimates_from_logs_s": computing,
            "added_over_bare_wall": (after_sim + computing) / b,
            "whole_run_added_over_bare_wall": (m["after_run"]["wall"] - m["off"]["wall"]) / b,
            "whole_run_added_over_bare_cpu": (m["after_run"]["cpu"] - m["off"]["cpu"]) / b_cpu,
        },
        "online": {
            "in_simulation_s": m["online"]["simulation"] - m["off"]["simulation"],
            "added_over_bare_wall": (m["online"]["simulation"] - m["off"]["simulation"]) / b,
            "whole_run_added_over_bare_wall": (m["online"]["wall"] - m["off"]["wall"]) / b,
            "whole_run_added_over_bare_cpu": (m["online"]["cpu"] - m["off"]["cpu"]) / b_cpu,
        },
        "target_added_over_bare_max": 0.3,
    }


def run(quick: bool = False) -> dict:
    duration, repeats = (0.3, 1) if quick else (10.0, 3)
    config = paper_config(duration)
    steps = duration / config.integrator.time_step

    def full_wall(overrides=()):
        c = paper_config(duration, overrides)
        return statistics.median(run_scenario(c).summary["wall_time"] for _ in range(repeats))

    full_t = full_wall()
    bare_t = statistics.median(bare_plant_wall_time(config) for _ in range(repeats))
    # Where the workbench's time goes, as microseconds per plant step.
    no_observers = full_wall(["observer.enabled=false"])
    no_logs = full_wall(["observer.enabled=false", f"output.log_period={duration}"])
    # The observers as systems in the diagram (observer.after_run=false), to see what
    # each costs per step; by default they are computed after the run ("observers").
    online = full_wall(["observer.after_run=false"])
    no_gm = full_wall(["observer.generalized=false", "observer.after_run=false"])
    tree = statistics.median(
        bare_plant_wall_time(config, latch=False, ground=False) for _ in range(repeats)
    )
    tree_weld = statistics.median(
        bare_plant_wall_time(config, latch=True, ground=False) for _ in range(repeats)
    )
    per_step = {
        "plant_tree_alone_no_weld_no_contact": tree / steps * 1e6,
        "plant_weld_latch": (tree_weld - tree) / steps * 1e6,
        "plant_ground_contact_and_gravity": (bare_t - tree_weld) / steps * 1e6,
        "bare_plant": bare_t / steps * 1e6,
        "full_diagram": full_t / steps * 1e6,
        "centroidal_observer_online": (no_gm - no_observers) / steps * 1e6,
        "generalized_observer_online": (online - no_gm) / steps * 1e6,
        "observers_after_run_loggers": (full_t - no_observers) / steps * 1e6,
        "loggers_and_contact_summary_at_log_period": (no_observers - no_logs) / steps * 1e6,
        "kick_monitor_and_rest": (no_logs - bare_t) / steps * 1e6,
    }
    return {
        "setting": {
            "scheme": config.integrator.scheme,
            "time_step": config.integrator.time_step,
            "accuracy": config.integrator.accuracy,
            "contact": config.contact.model,
            "log_period": config.output.log_period,
            "duration_s": duration,
            "repeats": repeats,
        },
        "full_diagram_wall_s": full_t,
        "full_diagram_realtime_factor": duration / full_t,
        "bare_plant_wall_s": bare_t,
        "bare_plant_realtime_factor": duration / bare_t,
        "overhead_ratio": full_t / bare_t,
        "without_observers": {
            "wall_s": no_observers,
            "realtime_factor": duration / no_observers,
            "overhead_ratio": no_observers / bare_t,
        },
        "us_per_step": per_step,
        "observers": observer_cost(duration, repeats),
        "targets": {
            "realtime_factor_min": 30.0,
            "overhead_ratio_max": 1.3,
            "us_per_step_for_30x": config.integrator.time_step / 30.0 * 1e6,
        },
    }
