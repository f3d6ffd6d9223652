"""Arguments shared by the subcommands that run scenarios."""

import argparse
from pathlib import Path


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """--scenario and --set, for commands that use only a scenario's `model:` group."""
    parser.add_argument("--scenario", type=Path, help="take the model group from this scenario")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a field, e.g. --set model.body_mass=0.6",
    )


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments every scenario-running subcommand takes."""
    parser.add_argument("scenario", type=Path, help="scenario YAML file (see scenarios/)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a scenario field, e.g. --set environment.slope_deg=15 "
        "or --set environment.gravity=moon (repeatable)",
    )
