"""`cobra-drake steer-map`: what each posture family does to the rolling loop, open loop
(cobra_drake/studies/steer_map.py)."""

from cobra_drake.cli.sweeping import add_sweep_arguments, cases_exit_code, sweep


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "steer-map",
        help="open-loop turn rate, lean, speed and torque of each posture family",
        description="For each posture family (steering.family), bend amplitude "
        "(steering.bend_deg) and slope, rolls the loop for 1 s, ramps the closed bend "
        "in and holds it open loop. Default grid: "
        "'steering.family=lateral_shift,closed_bend,fold;"
        "steering.bend_deg=-30,-15,-5,5,15,30;slope=10,20'. Writes steer_map.csv, "
        "figures/steer_map.png and results.jsonl (resumed if present).",
    )
    add_sweep_arguments(p, grid_required=False)
    p.add_argument(
        "--phased",
        action="store_true",
        help="the phase-scheduled grid instead: each family's bend timed by the contacting "
        "module (steering.phase_pattern), +-10 deg on 10 deg",
    )
    p.set_defaults(run=run_steer_map)


def run_steer_map(args) -> int:
    from cobra_drake.studies.steer_map import (
        DEFAULT_GRID,
        OPEN_LOOP,
        PHASED_GRID,
        steer_map_figure,
        steer_map_table,
    )

    args.grid = args.grid or [PHASED_GRID if args.phased else DEFAULT_GRID]
    args.overrides = OPEN_LOOP + list(args.overrides)
    records, table = sweep(args, "simulate")
    steer = steer_map_table(table)
    path = args.out / "steer_map.csv"
    steer.to_csv(path, index=False, float_format="%.6g")
    print(steer.to_string(index=False, float_format="%.3g"))
    print(f"  wrote {path}")
    if steer.turn_deg_per_m.notna().any():
        print(f"  wrote {steer_map_figure(steer, args.out / 'figures' / 'steer_map.png')}")
    return cases_exit_code(records, args.out)
