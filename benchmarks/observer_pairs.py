"""What the observers add, as paired differences of CPU time (this process) between
runs without observers and with them (after the run, and as systems), in rounds that
alternate, against the bare plant: for docs/performance.md on a loaded machine.

    python benchmarks/observer_pairs.py [SECONDS] [ROUNDS]
"""

import os
import statistics
import sys
import time

from bench_speed import bare_plant_wall_time
from convergence import paper_config

from cobra_drake.run.runner import Run


def simulate(duration, overrides):
    run = Run(paper_config(duration, overrides), record=False)
    start = time.process_time()
    run.advance(duration)
    return time.process_time() - start, run


def pairs(duration: float = 1.5, rounds: int = 8) -> dict:
    loggers, online, bare, estimates = [], [], [], []
    for _ in range(rounds):
        off, _ = simulate(duration, ["observer.enabled=false"])
        after, run = simulate(duration, [])
        systems, _ = simulate(duration, ["observer.after_run=false"])
        observers = run.station.addon("observers")
        times = run.station.log("state_log", run.root).sample_times()
        start = time.process_time()
        observers.estimates(run.station, run.root, times)
        estimates.append(time.process_time() - start)
        bare.append(bare_plant_wall_time(paper_config(duration), clock=time.process_time))
        loggers.append(after - off)
        online.append(systems - off)
    b = statistics.median(bare)
    return {
        "bare_plant_cpu_s": b,
        "step_loggers_over_bare": statistics.median(loggers) / b,
        "estimates_over_bare": statistics.median(estimates) / b,
        "as_systems_over_bare": statistics.median(online) / b,
        "loggers_pairs_over_bare": [x / b for x in loggers],
        "as_systems_pairs_over_bare": [x / b for x in online],
        "load_average": os.getloadavg(),
    }


if __name__ == "__main__":
    args = [float(a) for a in sys.argv[1:]]
    print(pairs(*([args[0]] if args else []), *([int(args[1])] if len(args) > 1 else [])))
