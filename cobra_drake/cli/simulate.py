"""`cobra-drake simulate`: run a scenario headless and write its outputs."""

import sys

from cobra_drake.cli.common import add_scenario_arguments
from cobra_drake.errors import SimulationDiverged


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="run a tumbling scenario headless and write its outputs",
        description="Simulates a scenario and writes timeseries.csv, summary.json, "
        "scenario.yaml (the resolved config), figures/ and recording.html.",
    )
    add_scenario_arguments(p)
    p.add_argument("--no-recording", action="store_true", help="skip recording.html")
    p.set_defaults(run=run_simulate)


def run_simulate(args) -> int:
    from cobra_drake.config import load_scenario
    from cobra_drake.run.outputs import write_run
    from cobra_drake.run.runner import run_scenario

    config = load_scenario(args.scenario, args.overrides)
    if args.no_recording:
        config.output.recording = False
    print(
        f"simulating '{config.name}' for {config.duration} s "
        f"({config.contact.model} contact, {config.integrator.scheme})...",
        flush=True,
    )
    result = run_scenario(config)
    paths = write_run(result, args.out)
    s = result.summary
    print(
        f"  {s['simulated_time']:.2f} s simulated in {s['wall_time']:.1f} s "
        f"({s['realtime_factor']:.1f}x realtime); rolled {s['downhill_distance']:.2f} m "
        f"downhill at {s['mean_spin_rate']:.2f} rad/s; max tilt {s['max_tilt_deg']:.1f} deg"
        f"{' (toppled)' if s['toppled'] else ''}; latch error {s['max_latch_error']:.1e} m"
    )
    print(f"  outputs in {args.out}/: " + ", ".join(p.name for p in paths.values()))
    if s.get("interrupted"):
        print(
            f"cobra-drake: {result.error}; timeseries.csv kept up to t = "
            f"{s['simulated_time']:.4f} s",
            file=sys.stderr,
        )
        return 130
    if result.error:
        raise SimulationDiverged(
            f"simulation diverged: {result.error}; timeseries.csv "
            f"kept up to t = {s['simulated_time']:.4f} s",
            s["simulated_time"],
        )
    return 0
