"""The `cobra-drake` command line. Each subcommand lives in its own module under
`cobra_drake.commands` with a `register(subparsers)`; errors a user can fix print as one
line (exit 2), a diverged simulation keeps its outputs and exits 3."""

from __future__ import annotations

import argparse
import importlib
import sys

from cobra_drake.errors import CobraDrakeError, SimulationDiverged

# The modules of the subcommands, in --help order; each has `register(subparsers)`.
SUBCOMMANDS = [
    "cobra_drake.cli.model",
    "cobra_drake.cli.simulate",
    "cobra_drake.cli.compare_contact",
    "cobra_drake.cli.energy",
    "cobra_drake.cli.kick",
    "cobra_drake.cli.topple",
    "cobra_drake.cli.sweep",
    "cobra_drake.cli.observe",
    "cobra_drake.cli.stability",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cobra-drake",
        description="COBRA tumbling workbench on Drake: models, headless simulations, "
        "analyses. Run `cobra-drake COMMAND --help` for each command.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in SUBCOMMANDS:
        importlib.import_module(module).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except SimulationDiverged as e:
        print(f"cobra-drake: {e}", file=sys.stderr)
        return 3
    except CobraDrakeError as e:
        print(f"cobra-drake: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cobra-drake: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
