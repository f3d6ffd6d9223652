"""`cobra-drake topple`: the smallest kick that topples the tumbling loop, by full
contact simulation, for one case or a grid (cobra_drake/studies/topple.py)."""

from cobra_drake.cli.sweeping import (
    add_sweep_arguments,
    cases_exit_code,
    sweep,
    write_thresholds,
)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "topple",
        help="topple thresholds: the smallest kick that topples the loop",
        description="For each case (the base scenario, or every combination of --grid "
        "values) simulates up to topple.kick_time, then bisects the peak force "
        "of the kick (topple: group of the scenario) to topple.rel_tol. "
        "Writes thresholds.csv, figures/threshold_vs_spin.png and "
        "results.jsonl (resumed if present).",
    )
    add_sweep_arguments(p, grid_required=False)
    p.set_defaults(run=run_topple)


def run_topple(args) -> int:
    records, table = sweep(args, "topple")
    cols = [
        c
        for c in (
            "spin_at_kick",
            "pulse_duration",
            "threshold_force",
            "threshold_impulse",
            "tilt_below_deg",
            "n_simulations",
            "search_status",
        )
        if c in table
    ]
    if cols:
        print(table[["case_id"] + cols].to_string(index=False, float_format="%.4g"))
    write_thresholds(table, args.out)
    return cases_exit_code(records, args.out)
