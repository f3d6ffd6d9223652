"""Writing a run to disk: timeseries.csv, summary.json, scenario.yaml, figures/,
recording.html."""

from __future__ import annotations

import json
import math
from pathlib import Path

from cobra_drake.config import dump_scenario
from cobra_drake.run import figures
from cobra_drake.run.runner import RunResult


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
    """Writes `data` as indented JSON (NaN as null)."""
    path.write_text(json.dumps(_clean(data), indent=2) + "\n")
    return path


def write_run(result: RunResult, out_dir: str | Path) -> dict[str, Path]:
    """Writes everything a run produced into `out_dir` and returns the paths. The
    config and the time series go first, so a run that diverged keeps its logs."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "scenario": out / "scenario.yaml",
        "timeseries": out / "timeseries.csv",
        "summary": out / "summary.json",
    }
    paths["scenario"].write_text(dump_scenario(result.config))
    result.timeseries.to_csv(paths["timeseries"], index=False, float_format="%.9g")
    write_json(paths["summary"], result.summary)
    if result.recording_html is not None:
        paths["recording"] = out / "recording.html"
        paths["recording"].write_text(result.recording_html)
    if result.config.output.figures and len(result.timeseries) > 1:
        paths["figure_torque_force"] = figures.torque_and_ground_force(
            result.timeseries, out / "figures" / "torque_and_ground_force_J10_L10.png"
        )
        paths["figure_rolling"] = figures.rolling(
            result.timeseries, out / "figures" / "rolling.png"
        )
    return paths
