"""`cobra-drake stability`: lean growth against spin over slopes and gravities, beside the
rolling-body law Omega_c (cobra_drake/studies/stability.py)."""

import sys

from cobra_drake.cli.common import EXIT_CASES_FAILED
from cobra_drake.cli.sweeping import add_sweep_arguments


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "stability",
        help="lateral stability: lean growth rate against spin, with Omega_c",
        description="Runs the scenario leaning (--lean-deg) on every slope and gravity of "
        "--grid (default " + "'slope=4,8,10,12,14,16,20,24;gravity=earth,moon'), measures "
        "the lean's growth rate and the spin, and writes stability.csv, stability.json "
        "(Omega_c and the measured boundary per gravity) and figures/lean_growth.png.",
    )
    add_sweep_arguments(p, grid_required=False)
    p.add_argument("--lean-deg", type=float, default=2.0, help="initial lean, deg (2)")
    p.add_argument("--duration", type=float, default=8.0, help="s per case (8)")
    p.set_defaults(run=run_stability_command)


def run_stability_command(args) -> int:
    from cobra_drake.analysis.stability import critical_spin, rolling_body
    from cobra_drake.config import load_scenario, read_tree
    from cobra_drake.errors import ConfigError
    from cobra_drake.run.outputs import check_out_dir, write_json
    from cobra_drake.studies import sweeps
    from cobra_drake.studies.stability import DEFAULT_GRID, run_stability

    if args.lean_deg == 0 or args.duration <= 1.0:
        raise ConfigError(
            "--lean-deg: must not be 0; --duration: must exceed 1 s (the "
            "lean is measured from 1 s on)"
        )
    base = read_tree(args.scenario)
    config = load_scenario(args.scenario, args.overrides)  # checks the base first
    grid = sweeps.parse_grid(args.grid or [DEFAULT_GRID])
    body = rolling_body(config.model)
    print(
        f"Omega_c on the flat: {critical_spin(body, 9.81):.2f} rad/s (Earth), "
        f"{critical_spin(body, 1.62):.2f} rad/s (Moon); A = {body.transverse:.3f}, "
        f"C = {body.axial:.3f} kg m^2, m = {body.mass:.2f} kg, a = "
        f"{body.rolling_radius:.3f} m",
        flush=True,
    )
    check_out_dir(args.out, resume=True)
    table, found, failed = run_stability(
        base,
        grid,
        args.out,
        args.overrides,
        args.lean_deg,
        args.duration,
        args.workers,
        args.scheduler,
        args.retry_failed,
    )
    cols = [
        "slope_deg",
        "gravity_m_s2",
        "spin_in_lean_window",
        "lean_growth_rate",
        "toppled",
        "omega_c",
    ]
    if len(table):
        print(table[[c for c in cols if c in table]].to_string(index=False, float_format="%.3g"))
    for b in found:
        print(
            f"  g = {b['gravity']:.2f}: boundary at {b['boundary_spin']:.2f} rad/s, "
            f"Omega_c {b['omega_c_flat']:.2f} rad/s, ratio {b['ratio']:.2f}"
        )
    write_json(
        args.out / "stability.json",
        {
            "body": {
                "mass": body.mass,
                "transverse": body.transverse,
                "axial": body.axial,
                "rolling_radius": body.rolling_radius,
            },
            "lean_deg": args.lean_deg,
            "duration": args.duration,
            "boundaries": found,
        },
    )
    print(
        f"  wrote {args.out / 'stability.csv'}, {args.out / 'stability.json'}, "
        f"{args.out / 'figures' / 'lean_growth.png'}"
    )
    if failed:
        print(
            f"cobra-drake: {failed} case(s) failed; their errors are in "
            f"{args.out / 'results.jsonl'}",
            file=sys.stderr,
        )
    return EXIT_CASES_FAILED if failed else 0
