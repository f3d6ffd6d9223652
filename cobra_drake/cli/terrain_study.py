"""`cobra-drake terrain-study`: how far and how reliably the loop tumbles over many
terrains per grid point, locally or on Dask, resumable
(cobra_drake/studies/terrain_study.py)."""

from cobra_drake.cli.sweeping import add_sweep_arguments, cases_exit_code, sweep


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "terrain-study",
        help="topple fraction and distance over many seeded terrains per grid point",
        description="Runs every combination of --grid values for --seeds terrain seeds "
        "(environment.terrain.seed = 0..N-1), each run stopping if the loop topples. "
        "Writes results.jsonl (resumed if present), study.csv (one row per case), "
        "summary.csv (one row per grid point: topple fraction with its Wilson "
        "interval, distance quartiles and the median's interval), "
        "figures/topple_fraction.png and figures/distance.png.",
    )
    add_sweep_arguments(p, grid_required=True)
    p.add_argument(
        "--seeds", type=int, default=10, help="terrain seeds per grid point (default 10)"
    )
    p.set_defaults(run=run_terrain_study)


def run_terrain_study(args) -> int:
    from cobra_drake.studies import sweeps
    from cobra_drake.studies.terrain_study import (
        aggregate,
        case_table,
        run_terrain_case,
        study_cases,
        study_figures,
    )

    grid_names = list(sweeps.parse_grid(args.grid))
    records, _ = sweep(
        args,
        "simulate",
        make_cases=lambda base, grid, overrides: study_cases(base, grid, args.seeds, overrides),
        fn=run_terrain_case,
    )
    table = case_table(records)
    table.to_csv(args.out / "study.csv", index=False, float_format="%.6g")
    summary = aggregate(table, grid_names)
    summary.to_csv(args.out / "summary.csv", index=False, float_format="%.6g")
    cols = [
        *grid_names,
        "ran",
        "topple_fraction",
        "topple_fraction_low",
        "topple_fraction_high",
        "distance_median",
        "mean_spin",
    ]
    print(summary[cols].to_string(index=False, float_format="%.3g"))
    paths = study_figures(summary, table, grid_names, args.out) if len(summary) else {}
    written = [args.out / "study.csv", args.out / "summary.csv", *paths.values()]
    print("  wrote " + ", ".join(str(p) for p in written))
    return cases_exit_code(records, args.out)
