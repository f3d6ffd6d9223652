"""The `cobra-drake` command line. Each subcommand lives in its own module under
`cobra_drake.cli` with a `register(subparsers)`. Exit codes: 0 done; 2 an error a user
can fix (one line, nothing computed: bad field, unusable --out); 3 a simulation diverged
(its outputs kept); 4 some cases of a sweep failed (the others kept; errors in
results.jsonl); 130 Ctrl-C and 143 SIGTERM (what was computed kept)."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from cobra_drake import __version__
from cobra_drake.cli.common import (
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    EXIT_USAGE,
)
from cobra_drake.errors import CobraDrakeError, SimulationDiverged, Terminated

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
    "cobra_drake.cli.steer_map",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cobra-drake",
        description="COBRA tumbling workbench on Drake: models, headless simulations, "
        "analyses. Run `cobra-drake COMMAND --help` for each command.",
    )
    parser.add_argument("--version", action="version", version=f"cobra-drake {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in SUBCOMMANDS:
        importlib.import_module(module).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    previous = _terminate_as_interrupt()
    try:
        return args.run(args)
    except SimulationDiverged as e:
        print(f"cobra-drake: {e}", file=sys.stderr)
        return EXIT_DIVERGED
    except CobraDrakeError as e:
        print(f"cobra-drake: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except Terminated:
        print("cobra-drake: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("cobra-drake: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _raise_terminated(signum, frame):
    raise Terminated


def _terminate_as_interrupt():
    """SIGTERM stops a run as Ctrl-C does (errors.Terminated); returns the old handler
    (None when not on the main thread, where handlers cannot be set)."""
    try:
        return signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:
        return None


if __name__ == "__main__":
    sys.exit(main())
