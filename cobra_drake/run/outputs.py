"""Writing a run to disk, so that nothing computed is lost and no folder mixes two runs.

`check_out_dir` is called before any simulation: a file where the folder should be, a
parent that is a file, a folder that is not writable, or an earlier run (refused without
`overwrite`; with it the earlier run's folder is emptied) is a one-line OutputError.

`write_run` writes scenario.yaml, the table (timeseries.csv, or timeseries.parquet for a
long run), figures/, recording.html and, last, summary.json with `complete: true` and
the list of files: a folder whose summary says `complete: false` (or has none) is
incomplete. Every file is written under a temporary name and renamed, so a file either
is complete or is not there. A Ctrl-C or SIGTERM while writing finishes the file being
written (it says which), skips the rest but the summary, and the command then exits
130 or 143.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import sys
import tempfile
from pathlib import Path

from cobra_drake.config import dump_scenario
from cobra_drake.errors import OutputError
from cobra_drake.run import figures
from cobra_drake.run.files import atomic_path, commit, write_text
from cobra_drake.run.runner import RunResult

# What marks a folder as one of our runs (a run's summary, a comparison's table), so
# --overwrite may empty it.
RUN_MARKER = "summary.json"
RUN_MARKERS = (RUN_MARKER, "comparison.csv")
# Above this many rows the table is written as Parquet (a 1000 s run at 1 kHz: 1e6 rows,
# 1.9 GB of CSV written in minutes; Parquet takes seconds and a tenth of the space).
PARQUET_ROWS = 200_000


def _clean(value):
    """JSON has no NaN: write null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


def write_json(path: Path, data: dict) -> Path:
    """Writes `data` as indented JSON (NaN as null), atomically."""
    return write_text(Path(path), json.dumps(_clean(data), indent=2) + "\n")


def check_out_dir(path: str | Path, overwrite: bool = False, resume: bool = False) -> Path:
    """Checks an output folder before anything is computed (OutputError, one line):
    it must not be a file, nor lie under one, and must be writable. An existing folder
    with an earlier run (a summary.json) is refused unless `overwrite`, which empties it;
    with `resume` (sweeps: results.jsonl is resumed) an existing folder is fine."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out}: is a file, not a folder")
    ancestor = out
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"--out {out}: {ancestor} is a file, not a folder")
    try:  # a real probe: permissions alone do not tell (root, read-only mounts)
        fd, probe = tempfile.mkstemp(prefix=".cobra-drake-probe.", dir=ancestor)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise OutputError(f"--out {out}: {ancestor} is not writable ({e.strerror})") from None
    if out.is_dir() and not resume and any(out.iterdir()):
        if not any((out / marker).exists() for marker in RUN_MARKERS):
            raise OutputError(
                f"--out {out}: the folder is not empty and holds no earlier "
                "run (no summary.json); choose an empty or new folder"
            )
        if not overwrite:
            raise OutputError(
                f"--out {out}: holds an earlier run; pass --overwrite to "
                "replace it, or choose another folder"
            )
        for child in out.iterdir():
            if child.is_dir() and not child.is_symlink():
                shutil.rmtree(child)
            else:
                child.unlink()
    return out


class _DeferSignals:
    """While writing: SIGINT and SIGTERM finish the file being written instead of
    breaking it; the rest is skipped. `stop` says whether one came (and which)."""

    def __init__(self):
        self.stop: int | None = None
        self.current = ""

    def _handler(self, signum, frame):
        self.stop = self.stop or signum
        print(
            f"cobra-drake: still writing {self.current}; it is finished, the rest is skipped",
            file=sys.stderr,
            flush=True,
        )

    def __enter__(self):
        self._old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            for s in self._old:
                signal.signal(s, self._handler)
        except ValueError:  # not the main thread: nothing to defer
            self._old = {}
        return self

    def __exit__(self, *exc):
        for s, handler in self._old.items():
            signal.signal(s, handler)
        return False


def write_table(df, out: Path, table_format: str = "auto") -> Path:
    """The time series as timeseries.csv, or timeseries.parquet when `table_format` is
    "parquet" or ("auto") the table has more than PARQUET_ROWS rows."""
    parquet = table_format == "parquet" or (table_format == "auto" and len(df) > PARQUET_ROWS)
    path = out / ("timeseries.parquet" if parquet else "timeseries.csv")
    tmp = atomic_path(path)
    try:
        if parquet:
            df.to_parquet(tmp, index=False)
        else:
            df.to_csv(tmp, index=False, float_format="%.9g")
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return commit(tmp, path)


def write_run(result: RunResult, out_dir: str | Path, extra: dict | None = None) -> dict:
    """Writes everything a run produced into `out_dir` (checked already, see
    `check_out_dir`) and returns the paths; `extra` maps file names to dicts written as
    JSON beside them. Order: config, table, extras, figures, recording, summary last.
    The returned dict's "interrupted_by" is the signal that arrived while writing."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config = result.config
    steps = [
        ("scenario", lambda: write_text(out / "scenario.yaml", dump_scenario(config))),
        ("timeseries", lambda: write_table(result.timeseries, out, config.output.table_format)),
    ]
    for name, data in (extra or {}).items():
        steps.append((name, lambda n=name, d=data: write_json(out / n, d)))
    if config.output.figures and len(result.timeseries) > 1:
        steps.append(
            (
                "figure_torque_force",
                lambda: figures.torque_and_ground_force(
                    result.timeseries, out / "figures" / "torque_and_ground_force_J10_L10.png"
                ),
            )
        )
        steps.append(
            (
                "figure_rolling",
                lambda: figures.rolling(result.timeseries, out / "figures" / "rolling.png"),
            )
        )
    if config.output.figures and len(result.timeseries) > 1 and result.station is not None:
        for addon in result.station.addons:  # each add-on's own figures
            for name, draw in addon.figures(config, result.timeseries):
                steps.append(
                    (
                        f"figure_{Path(name).stem}",
                        lambda n=name, d=draw: figures.save_figure(d(), out / "figures" / n),
                    )
                )
    if result.recording_html is not None:
        steps.append(
            ("recording", lambda: write_text(out / "recording.html", result.recording_html))
        )
    paths: dict = {}
    skipped = []
    with _DeferSignals() as guard:
        for name, step in steps:
            if guard.stop:
                skipped.append(name)
                continue
            guard.current = name
            paths[name] = step()
        guard.current = "summary.json"
        summary = dict(
            result.summary,
            complete=not skipped,
            skipped_outputs=skipped,
            files=sorted(str(p.relative_to(out)) for p in paths.values()),
        )
        paths["summary"] = write_json(out / RUN_MARKER, summary)
    paths["interrupted_by"] = guard.stop
    return paths
