"""`cobra-drake energy`: symbolic energy and momentum expressions, and their checks."""

from pathlib import Path

from cobra_drake.cli.common import add_model_arguments


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "energy",
        help="symbolic K, CoM, Upsilon and sigma_cm, checked against the plant",
        description="Writes the fixed-posture expressions (expressions.txt, expressions.tex), "
        "the generated full-chain functions (chain_energy_momentum.py, "
        "chain_drake.py, chain_com.py) and checks.json: every identity of the "
        "paper's energy/momentum section and "
        "each cross-check with the numeric plant, its worst relative error and "
        "pass/fail (tolerance 1e-9).",
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--samples", type=int, default=100, help="random states per family (default 100)"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    add_model_arguments(p)
    p.set_defaults(run=run_energy)


def run_energy(args) -> int:
    from cobra_drake.analysis.energy_report import write_energy
    from cobra_drake.config import load_scenario

    config = load_scenario(args.scenario, args.overrides)
    report = write_energy(args.out, config.model, samples=args.samples, seed=args.seed)
    t = report["timings"]
    failed = [ch["name"] for ch in report["checks"] if not ch["passed"]]
    worst = max(ch["worst_error"] for ch in report["checks"])
    print(
        f"full chain generated in {t['full_chain_generation_s']:.2f} s, one call "
        f"{1e3 * t['full_chain_call_s']['energy_momentum']:.2f} ms; "
        f"{len(report['checks'])} checks, "
        f"worst relative error {worst:.1e}"
        f"{'; FAILED: ' + ', '.join(failed) if failed else ', all passed'}"
    )
    print(f"  outputs in {args.out}/: expressions.txt, expressions.tex, chain_*.py, checks.json")
    return 0 if not failed else 1
