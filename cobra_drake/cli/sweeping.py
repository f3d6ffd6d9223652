"""What the sweep-running subcommands (`sweep`, `topple`) share: their arguments, the
sweep itself and the thresholds' outputs (cobra_drake/studies/sweeps.py)."""

import argparse
import json
import sys
from pathlib import Path

from cobra_drake.cli.common import add_overrides
from cobra_drake.errors import ConfigError


def add_sweep_arguments(p: argparse.ArgumentParser, grid_required: bool) -> None:
    """The arguments of every sweep-running subcommand."""
    p.add_argument("scenario", type=Path, help="scenario YAML file (see scenarios/)")
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        help="output folder; results.jsonl there is resumed if it exists",
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        required=grid_required,
        metavar="FIELD=V1,V2[;FIELD=...]",
        help="values of scenario fields to combine, e.g. "
        "'spin=0,5,10;slope=5,10' or repeated --grid; short names: spin "
        "(initial.spin_rate), slope (environment.slope_deg), gravity, lean "
        "(initial.lateral_tilt_deg), seed (environment.terrain.seed); for topple also "
        "duration (the pulse's), horizon, kick_time, shape, module; or any dotted field",
    )
    add_overrides(p, "environment.slope_deg=15")
    p.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: one per core)"
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="run on this existing dask.distributed scheduler instead",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="on resume, run again the cases recorded as failed",
    )


def sweep(args, kind: str, make_cases=None, fn=None):
    """Runs the sweep the arguments describe; returns (records, table). `make_cases(base,
    grid, overrides)` makes the cases (default: the grid's, `sweeps.make_cases`) and
    `fn` runs each (default `sweeps.run_case`)."""
    from cobra_drake.config import read_tree
    from cobra_drake.run.outputs import check_out_dir
    from cobra_drake.studies import sweeps

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {args.workers}")
    check_out_dir(args.out, resume=True)  # a file, or not writable: before any case
    base = read_tree(args.scenario)
    grid = sweeps.parse_grid(args.grid)
    if make_cases is None:
        cases = sweeps.make_cases(base, grid, kind, args.overrides)
    else:
        cases = make_cases(base, grid, args.overrides)
    # Check the base scenario once here: a typo in it would fail every case.
    _check_base(cases[0])
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sweep.json").write_text(
        json.dumps(
            {
                "kind": kind,
                "scenario": str(args.scenario),
                "overrides": args.overrides,
                "grid": grid,
                "cases": [{"id": c["id"], "params": c["params"]} for c in cases],
            },
            indent=2,
            default=str,
        )
        + "\n"
    )
    where = args.scheduler or f"{args.workers or 'one per core'} local worker(s)"
    print(
        f"{kind} sweep of {len(cases)} case(s) on {where}; results in {args.out / 'results.jsonl'}",
        flush=True,
    )
    records = sweeps.run_sweep(
        cases,
        args.out / "results.jsonl",
        scheduler=args.scheduler,
        workers=args.workers,
        retry_failed=args.retry_failed,
        **({"fn": fn} if fn is not None else {}),
    )
    table = sweeps.records_table(records)
    failed = sum(r.get("status") == "failed" for r in records)
    print(f"  {len(records) - failed} ok, {failed} failed of {len(cases)}", flush=True)
    return records, table


def cases_exit_code(records: list[dict], out: Path) -> int:
    """0, or EXIT_CASES_FAILED (4) with a line saying how many failed and where their
    errors are, when some cases of a sweep failed."""
    from cobra_drake.cli.common import EXIT_CASES_FAILED

    failed = sum(r.get("status") == "failed" for r in records)
    if not failed:
        return 0
    print(
        f"cobra-drake: {failed} of {len(records)} case(s) failed; their errors are in "
        f'{out / "results.jsonl"} ("status": "failed")',
        file=sys.stderr,
    )
    return EXIT_CASES_FAILED


def _check_base(case: dict) -> None:
    from cobra_drake.config import config_from_tree
    from cobra_drake.studies.sweeps import case_tree

    try:
        config_from_tree(case_tree(dict(case, params={})))
    except ConfigError as e:
        raise ConfigError(f"base scenario: {e}") from None


def write_thresholds(table, out) -> dict:
    """thresholds.csv and the threshold figure from a sweep's table."""
    from cobra_drake.studies.topple import threshold_figure

    paths = {"thresholds": out / "thresholds.csv"}
    table.to_csv(paths["thresholds"], index=False, float_format="%.6g")
    if "spin_at_kick" in table and table["spin_at_kick"].notna().any():
        paths["figure"] = threshold_figure(table, out / "figures" / "threshold_vs_spin.png")
    print("  wrote " + ", ".join(str(p) for p in paths.values()))
    return paths
