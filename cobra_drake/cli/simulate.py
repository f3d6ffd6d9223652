"""`cobra-drake simulate`: run a scenario headless and write its outputs."""

import sys

from cobra_drake.cli.common import ProgressReport, add_scenario_arguments, stopped_code
from cobra_drake.errors import SimulationDiverged


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="run a tumbling scenario headless and write its outputs",
        description="Simulates a scenario and writes timeseries.csv (Parquet for long "
        "runs), summary.json (last, with complete: true), scenario.yaml (the resolved "
        "config), figures/ and recording.html.",
    )
    add_scenario_arguments(p)
    p.add_argument("--no-recording", action="store_true", help="skip recording.html")
    p.set_defaults(run=run_simulate)


def run_simulate(args) -> int:
    from cobra_drake.config import load_scenario
    from cobra_drake.run.outputs import check_out_dir, write_run
    from cobra_drake.run.runner import run_scenario
    from cobra_drake.station import make_meshcat
    from cobra_drake.station.progress import Progress

    config = load_scenario(args.scenario, args.overrides)
    check_out_dir(args.out, overwrite=args.overwrite)  # before anything is computed
    if args.no_recording:
        config.output.recording = False
    meshcat = make_meshcat(announce=True) if args.meshcat else None
    print(
        f"simulating '{config.name}' for {config.duration} s "
        f"({config.contact.model} contact, {config.integrator.scheme})...",
        flush=True,
    )
    report = ProgressReport(config.duration, "simulate", args.quiet)
    try:
        result = run_scenario(
            config,
            meshcat=meshcat,
            extra=[Progress(report)],
            record=config.output.recording or args.meshcat,
        )
    finally:
        report.close()
    print(f"  writing the outputs to {args.out}/ ...", flush=True)
    paths = write_run(result, args.out)
    stopped_while_writing = paths.pop("interrupted_by")
    s = result.summary
    print(
        f"  {s['simulated_time']:.2f} s simulated in {s['wall_time']:.1f} s "
        f"({s['realtime_factor']:.1f}x realtime); rolled {s['downhill_distance']:.2f} m "
        f"downhill at {s['mean_spin_rate']:.2f} rad/s; max tilt {s['max_tilt_deg']:.1f} deg"
        f"{' (toppled)' if s['toppled'] else ''}; latch error {s['max_latch_error']:.1e} m"
    )
    print(f"  outputs in {args.out}/: " + ", ".join(p.name for p in paths.values()))
    table = paths["timeseries"].name if "timeseries" in paths else "the table"
    if s.get("interrupted"):
        print(
            f"cobra-drake: {result.error}; {table} kept up to t = {s['simulated_time']:.4f} s",
            file=sys.stderr,
        )
        return stopped_code(s)
    if stopped_while_writing:
        return stopped_code(stopped_while_writing)
    if result.error:
        raise SimulationDiverged(
            f"simulation diverged: {result.error}; {table} kept up to t = "
            f"{s['simulated_time']:.4f} s",
            s["simulated_time"],
        )
    if args.meshcat:
        _serve(meshcat)
    return 0


def _serve(meshcat) -> None:
    """Keeps the live viewer up until Ctrl-C (the recording is published to it)."""
    import time

    try:  # Ctrl-C is how one quits the viewer: not an interruption
        print(
            f"  live viewer at {meshcat.web_url()} (the recording plays there); Ctrl-C to quit",
            flush=True,
        )
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
