"""`cobra-drake compare-contact`: one scenario under each ground contact model."""

from cobra_drake.cli.common import add_scenario_arguments
from cobra_drake.errors import SimulationDiverged


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "compare-contact",
        help="run a scenario under Drake point, Drake hydroelastic and "
        "the paper's ground law, and compare",
        description="Runs the scenario once per contact model and writes comparison.csv "
        "and comparison.md (downhill distance, mean speed and spin, peak and "
        "mean normal force on L10, contact durations, maximum penetration, "
        "wall time), contact_durations.csv, figures/compare_J10_L10.png "
        "(J10 torque and L10 forces overlaid) and each run's own outputs in "
        "<model>/. The paper's law always runs on CENIC with the scenario's "
        "integrator.accuracy and max_step.",
    )
    add_scenario_arguments(p)
    p.add_argument(
        "--models",
        default="point,hydroelastic,paper",
        help="comma-separated contact models (default: all three)",
    )
    p.add_argument(
        "--integrator",
        choices=("scenario", "cenic"),
        default="scenario",
        help="scenario: Drake's models use the scenario's integrator; cenic: "
        "every model runs on CENIC (default: scenario)",
    )
    p.add_argument("--no-recording", action="store_true", help="skip each run's recording.html")
    p.add_argument(
        "--no-runs", action="store_true", help="write only the comparison, not each run's outputs"
    )
    p.set_defaults(run=run_compare)


def run_compare(args) -> int:
    from cobra_drake.config import load_scenario
    from cobra_drake.run.outputs import check_out_dir
    from cobra_drake.studies.contact_comparison import LABELS, compare, write_comparison

    config = load_scenario(args.scenario, args.overrides)
    check_out_dir(args.out, overwrite=args.overwrite)  # before anything is computed
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    record = config.output.recording and not args.no_recording

    def progress(model, c):
        print(
            f"simulating '{config.name}' for {c.duration} s with {LABELS.get(model, model)} "
            f"contact ({c.integrator.scheme})...",
            flush=True,
        )

    comparison = compare(config, models, args.integrator, record=record, progress=progress)
    paths = write_comparison(comparison, args.out, runs=not args.no_runs)
    for _, row in comparison.table.iterrows():
        print(
            f"  {row['model']:>12}: {row['downhill_distance']:.3f} m downhill, "
            f"{row['mean_spin_rate']:.2f} rad/s, peak normal on L10 {row['peak_fn_L10']:.1f} N, "
            f"max penetration {row['max_penetration'] * 1e3:.2f} mm, wall {row['wall_time']:.1f} s"
            f"{' (DIVERGED: ' + str(row['error']) + ')' if row['diverged'] else ''}"
        )
    print(f"  downhill spread (max - min) / mean: {comparison.downhill_spread():.1%}")
    print(f"  outputs in {args.out}/: " + ", ".join(p.name for p in paths.values()))
    diverged = comparison.table[comparison.table["diverged"]]
    if len(diverged):
        raise SimulationDiverged(
            f"{', '.join(diverged['model'])} diverged; the comparison keeps their logs up to then",
            float("nan"),
        )
    return 0
