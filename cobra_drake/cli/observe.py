"""`cobra-drake observe`: run a scenario with the contact observers and score them."""

import sys

from cobra_drake.cli.common import ProgressReport, add_scenario_arguments, stopped_code
from cobra_drake.errors import SimulationDiverged


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "observe",
        help="run a scenario and measure how well the momentum observers estimate the contact",
        description="Simulates a scenario with the momentum observers on (see "
        "docs/contact-estimation.md) and writes observer_metrics.json (force and "
        "moment errors, centre-of-pressure errors, contacting-module rate, "
        "kicks; joint-space observer), timeseries.csv, summary.json and "
        "scenario.yaml. Set observer fields with --set, e.g. "
        "--set observer.gain=500 --set observer.noise_velocity=1e-3.",
    )
    add_scenario_arguments(p)
    p.add_argument(
        "--unlatched",
        action="store_true",
        help="open the head-tail latch at t = 0 (the open chain the joint-space "
        "observer is meant for)",
    )
    p.add_argument(
        "--skip",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="leave the first SECONDS out of the metrics",
    )
    p.set_defaults(run=run_observe)


def run_observe(args) -> int:
    from cobra_drake.config import load_scenario
    from cobra_drake.run.outputs import check_out_dir, write_run
    from cobra_drake.station.progress import Progress
    from cobra_drake.studies.observation import observe

    config = load_scenario(args.scenario, args.overrides)
    check_out_dir(args.out, overwrite=args.overwrite)  # before anything is computed
    config.output.recording = False
    config.observer.enabled = True
    o = config.observer
    print(
        f"observing '{config.name}' for {config.duration} s (gain {o.gain:g} 1/s, "
        f"rate {o.update_rate(config.integrator):g} Hz, "
        f"noise {o.noise_position:g} / {o.noise_velocity:g}, "
        f"kicks {'told' if o.told_kicks else 'not told'}"
        f"{', unlatched' if args.unlatched else ''})...",
        flush=True,
    )
    report = ProgressReport(config.duration, "observe", args.quiet)
    try:
        result, metrics = observe(
            config, latched=not args.unlatched, skip=args.skip, extra=[Progress(report)]
        )
    finally:
        report.close()
    paths = write_run(result, args.out, extra={"observer_metrics.json": metrics})
    stopped_while_writing = paths.pop("interrupted_by")
    c = metrics["contact"]
    print(
        f"  contact force rel. RMS error {100 * c['force_rel_rms']:.1f} %; centre of "
        f"pressure error median {100 * c['cop_error_median']:.2f} cm, 95th percentile "
        f"{100 * c['cop_error_p95']:.2f} cm; contacting module right in "
        f"{100 * c['module_correct']:.1f} % of contact samples"
    )
    for k in metrics["kicks"]:
        print(
            f"  kick at {k['start']} s: applied impulse {k['applied_impulse']:.3f} N s, "
            f"observer's excess over the ground force {k['estimated_impulse']:.3f} N s"
        )
    print(f"  outputs in {args.out}/: " + ", ".join(p.name for p in paths.values()))
    if result.summary.get("interrupted"):
        print(f"cobra-drake: {result.error}; the table is kept", file=sys.stderr)
        return stopped_code(result.summary)
    if stopped_while_writing:
        return stopped_code(stopped_while_writing)
    if result.error:
        raise SimulationDiverged(
            f"simulation diverged: {result.error}", result.summary["simulated_time"]
        )
    return 0
