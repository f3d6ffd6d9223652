"""`cobra-drake sweep`: run a grid of scenario fields, locally or on a Dask cluster,
without losing results (see cobra_drake/studies/sweeps.py)."""

from cobra_drake.cli.sweeping import (
    add_sweep_arguments,
    cases_exit_code,
    sweep,
    write_thresholds,
)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a grid of scenarios (simulate or topple) locally or on Dask",
        description="Runs every combination of --grid values: plain simulations "
        "(summaries.csv) or topple-threshold searches (thresholds.csv). Each "
        "finished case is appended to results.jsonl at once; run the same "
        "command again to resume a killed sweep. Progress goes to stderr.",
    )
    add_sweep_arguments(p, grid_required=True)
    p.add_argument(
        "--kind",
        choices=["simulate", "topple"],
        default="simulate",
        help="what each case computes (default simulate)",
    )
    p.set_defaults(run=run_sweep_command)


def run_sweep_command(args) -> int:
    if args.kind == "topple":
        records, table = sweep(args, "topple")
        write_thresholds(table, args.out)
        return cases_exit_code(records, args.out)
    records, table = sweep(args, "simulate")
    path = args.out / "summaries.csv"
    table.to_csv(path, index=False, float_format="%.9g")
    print(f"  wrote {path}")
    return cases_exit_code(records, args.out)
