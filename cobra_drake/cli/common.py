"""What the subcommands share: their arguments, exit codes, progress and outputs."""

import argparse
import signal
import sys
import time
from pathlib import Path

# Exit codes (docs/commands.md).
EXIT_USAGE, EXIT_DIVERGED, EXIT_CASES_FAILED = 2, 3, 4
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143


def stopped_code(summary_or_signal) -> int:
    """130 or 143 for a run stopped by Ctrl-C or SIGTERM (its summary, or the signal
    number that arrived while its outputs were written)."""
    if isinstance(summary_or_signal, dict):
        return EXIT_TERMINATED if summary_or_signal.get("terminated") else EXIT_INTERRUPTED
    return EXIT_TERMINATED if summary_or_signal == signal.SIGTERM else EXIT_INTERRUPTED


def add_overrides(parser: argparse.ArgumentParser, example: str) -> None:
    """--set FIELD=VALUE (repeatable) into `args.overrides`."""
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help=f"override a scenario field, e.g. --set {example} (repeatable)",
    )


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """--scenario and --set, for commands that use only a scenario's `model:` group."""
    parser.add_argument("--scenario", type=Path, help="take the model group from this scenario")
    add_overrides(parser, "model.body_mass=0.6")


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments every scenario-running subcommand takes."""
    parser.add_argument("scenario", type=Path, help="scenario YAML file (see scenarios/)")
    parser.add_argument(
        "--out", type=Path, required=True, help="output folder (new or empty; see --overwrite)"
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an earlier run in --out (the folder is emptied first)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.add_argument(
        "--meshcat",
        action="store_true",
        help="also serve a live Meshcat viewer (its URL is printed) and "
        "wait for Ctrl-C after the run",
    )
    add_overrides(parser, "environment.slope_deg=15 or --set environment.gravity=moon")


class ProgressReport:
    """Shows a run's progress on stderr: a tqdm bar (simulated time, realtime factor,
    time left) when stderr is a terminal, else a plain line every `every` s of wall
    time; nothing with `quiet`. Called with the simulated time (the Progress add-on)."""

    def __init__(self, duration: float, label: str, quiet: bool = False, every: float = 10.0):
        self.duration, self.label, self.quiet, self.every = duration, label, quiet, every
        self._clock = time.perf_counter
        self._start = self._last = self._clock()
        self._bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(
                total=duration,
                desc=label,
                unit="sim s",
                file=sys.stderr,
                bar_format="{desc}: {n:.2f}/{total:.2f} s simulated "
                "|{bar}| {rate_fmt} (realtime factor), {remaining} left",
            )

    def __call__(self, t: float) -> None:
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(max(0.0, t - self._bar.n))
            return
        now = self._clock()
        if now - self._last >= self.every:
            self._last = now
            wall = now - self._start
            rate = t / wall if wall > 0 else float("nan")
            left = (self.duration - t) / rate if rate > 0 else float("nan")
            done = 100 * t / self.duration
            print(
                f"[{self.label}] t = {t:.2f} / {self.duration:g} s ({done:.0f} %), "
                f"{rate:.2f}x realtime, about {left:.0f} s left",
                file=sys.stderr,
                flush=True,
            )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
