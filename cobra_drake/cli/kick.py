"""`cobra-drake kick`: the moment and force that tilt the spinning loop (the paper's
figure "force")."""

from pathlib import Path

from cobra_drake import constants as C
from cobra_drake.cli.common import add_model_arguments


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "kick",
        help="the kick force needed to tilt the spinning loop's axis",
        description="The loop, rigid in its tumbling posture, spins at --spin rad/s about "
        "its normal; its axis tilts by --tilt-deg along the sigmoid "
        "tilt / (1 + exp(-k (t - t0))). Writes kick.csv (t, k, theta_deg, "
        "moment components and magnitude in N m, force in N), summary.json "
        "(per k: peak moment, peak force, time of the peak; inertia, lever "
        "arm; inverse-dynamics and simulation checks) and "
        "figures/kick_force.png.",
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--spin",
        type=float,
        default=C.PAPER_SPIN_RATE,
        help=f"spin rate about the loop normal, rad/s (default {C.PAPER_SPIN_RATE:g})",
    )
    p.add_argument(
        "--tilt-deg",
        type=float,
        default=C.PAPER_TILT_DEG,
        help=f"total tilt of the axis, deg, in (0, 90) (default {C.PAPER_TILT_DEG:g})",
    )
    p.add_argument(
        "--k",
        default=",".join(f"{k:g}" for k in C.KICK_GROWTH_RATES),
        help="comma-separated sigmoid growth rates, 1/s (default "
        f"{','.join(f'{k:g}' for k in C.KICK_GROWTH_RATES)})",
    )
    p.add_argument(
        "--t0",
        type=float,
        default=C.PAPER_SIGMOID_T0,
        help=f"inflection time of the sigmoid, s (default {C.PAPER_SIGMOID_T0:g})",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=2 * C.PAPER_SIGMOID_T0,
        help="analysis window [0, duration], s (default 2 t0)",
    )
    p.add_argument("--dt", type=float, default=5e-4, help="time step of kick.csv, s")
    p.add_argument(
        "--lever",
        choices=["com", "contact"],
        default="com",
        help="lever arm of a force at the top of the loop: about the CoM (free "
        "loop) or about the ground contact (rolling loop); default com",
    )
    p.add_argument(
        "--tilt-about",
        choices=["travel", "vertical"],
        default="travel",
        help="tilt axis: the rolling direction (the loop leans; default) or the "
        "vertical (the loop steers)",
    )
    p.add_argument(
        "--resting-side",
        type=int,
        default=3,
        help="hexagon side (1..6) on the ground, defines up and top (default 3)",
    )
    p.add_argument(
        "--no-simulation",
        action="store_true",
        help="skip the forward-simulation check (the inverse-dynamics one stays)",
    )
    add_model_arguments(p)
    p.set_defaults(run=run_kick)


def run_kick(args) -> int:
    from cobra_drake.analysis.kick import KickSettings, parse_rates, validate
    from cobra_drake.analysis.kick_report import write_kick
    from cobra_drake.config import load_scenario

    settings = KickSettings(
        spin=args.spin,
        tilt_deg=args.tilt_deg,
        k=parse_rates(args.k),
        t0=args.t0,
        duration=args.duration,
        dt=args.dt,
        tilt_about=args.tilt_about,
        lever=args.lever,
        resting_side=args.resting_side,
    )
    validate(settings)  # before the (slower) model set-up
    config = load_scenario(args.scenario, args.overrides)
    result = write_kick(args.out, settings, config.model, simulate=not args.no_simulation)
    s = result.summary
    arm = s["lever_arm"]
    print(
        f"loop spinning at {settings.spin:g} rad/s, I about the spin axis "
        f"{s['inertia']['about_spin_axis_kg_m2']:.4f} kg m^2; tilt {settings.tilt_deg:g} deg "
        f"about the {settings.tilt_about} axis; lever {arm['length_m']:.3f} m ({arm['about']})"
    )
    for row in s["per_k"]:
        print(
            f"  k = {row['k']:6g} 1/s: peak moment {row['peak_moment']:.4g} N m, "
            f"peak force {row['peak_force']:.4g} N at t = {row['t_peak']:.3f} s"
        )
    checks = s["checks"]
    worst_id = max(c["max_error_rel_peak"] for c in checks["inverse_dynamics"])
    line = f"  inverse dynamics agrees to {worst_id:.1e} of the peak"
    failed = []
    if "simulation" in checks:
        failed = [c["k"] for c in checks["simulation"] if not c["passed"]]
        worst = max(c["max_tracking_error_fraction_of_tilt"] for c in checks["simulation"])
        changes = ", ".join(f"{c['measured_tilt_change_deg']:.4f}" for c in checks["simulation"])
        line += (
            f"\n  simulated with the kick applied (t0 +- 6/k), the axis tilts by "
            f"{changes} deg "
            f"(prescribed {checks['simulation'][0]['prescribed_tilt_change_deg']:.4f}); "
            f"tracking error <= {worst:.1e} of the tilt"
            f"{' (FAILED for k = ' + str(failed) + ')' if failed else ''}"
        )
    print(line)
    print(f"  outputs in {args.out}/: kick.csv, summary.json, figures/kick_force.png")
    return 1 if failed else 0
