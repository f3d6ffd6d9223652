"""Parameter sweeps over any grid of scenario fields, on this machine or on a Dask
cluster, that lose nothing.

A sweep is a base scenario (a plain dict, as read from YAML) and a grid of field values
("spin=0,5,10;duration=0.02,0.05"): every combination is a *case*. A case is a plain
dict (kind, base scenario, parameters, id), so the process that runs it builds its own
Drake diagram from the config: nothing Drake is pickled.

Each finished case is appended to a JSON-lines results file at once (flush + fsync), so
a sweep killed at any moment keeps every case it finished; started again with the same
arguments it skips them (ids are hashes of kind, base scenario and parameters) and runs
the rest. A case that raises is recorded with its error and the sweep goes on. A worker
process that dies has its case run again by another (up to `max_attempts` times).

Runners: `run_local` (concurrent.futures, one spawned process per core by default;
Drake is not fork-safe once it has threads) and `run_dask` (an existing
dask.distributed scheduler, "tcp://host:port"). Both return the records in case order.
"""

import concurrent.futures as cf
import copy
import dataclasses as dc
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import socket
import sys
import time
import traceback
import typing
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import yaml

from cobra_drake.config import ScenarioConfig
from cobra_drake.config.loading import config_from_tree, field_type, set_field, with_overrides
from cobra_drake.errors import CobraDrakeError, ConfigError, first_line
from cobra_drake.run.runner import run_scenario
from cobra_drake.studies.topple import find_threshold, threshold_row

KINDS = ("simulate", "topple")

# Short names for the grid, as in `--grid spin=0,5,10`. In a topple sweep "duration"
# is the pulse's; a simulate sweep's "duration" is the scenario's simulated time.
ALIASES = {
    "spin": "initial.spin_rate",
    "slope": "environment.slope_deg",
    "gravity": "environment.gravity",
    "lean": "initial.lateral_tilt_deg",
    "seed": "environment.terrain.seed",
}
TOPPLE_ALIASES = {
    "duration": "topple.duration",
    "horizon": "topple.horizon",
    "kick_time": "topple.kick_time",
    "shape": "topple.shape",
    "module": "topple.module",
    "side": "topple.side",
}


# ---------------------------------------------------------------- grids and cases


def parse_grid(items: str | typing.Sequence[str]) -> dict[str, list]:
    """Parses "a=1,2;b=x,y" (or several such strings) into {"a": [1, 2], "b": ["x",
    "y"]}, each value read as a YAML scalar. Raises ConfigError on a malformed item."""
    if isinstance(items, str):
        items = [items]
    grid: dict[str, list] = {}
    for item in items:
        for part in filter(None, (p.strip() for p in item.split(";"))):
            if "=" not in part:
                raise ConfigError(f"--grid: expected field=v1,v2,..., got '{part}'")
            name, values = (s.strip() for s in part.split("=", 1))
            if not name:
                raise ConfigError(f"--grid: missing the field name in '{part}'")
            if name in grid:
                raise ConfigError(f"--grid: field '{name}' given twice")
            texts = [v.strip() for v in values.split(",")]
            if not values.strip() or any(not v for v in texts):
                raise ConfigError(f"--grid {name}: expected comma-separated values, got '{values}'")
            grid[name] = [_scalar(v) for v in texts]
    return grid


def _scalar(text: str):
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def field_path(name: str, kind: str) -> str:
    """The dotted scenario field a grid name stands for."""
    if kind == "topple" and name in TOPPLE_ALIASES:
        return TOPPLE_ALIASES[name]
    return ALIASES.get(name, name)


def check_grid_names(grid: dict, kind: str) -> None:
    """Raises ConfigError for a grid name that is no scenario field (or a group); the
    values are checked per case, so one bad value fails only its cases."""
    for name in grid:
        path = field_path(name, kind)
        if path.startswith("topple.") and kind != "topple":
            raise ConfigError(f"--grid {name}: the topple group is used only by --kind topple")
        try:
            hint = field_type(ScenarioConfig, path)
        except ConfigError:
            aliases = ", ".join(sorted({**ALIASES, **(TOPPLE_ALIASES if kind == "topple" else {})}))
            raise ConfigError(
                f"--grid: unknown field '{name}' (give a scenario field such "
                f"as environment.slope_deg, or one of: {aliases})"
            ) from None
        if dc.is_dataclass(hint):
            raise ConfigError(f"--grid {name}: '{path}' is a group of fields, not a field")


def case_id(kind: str, scenario: dict, params: dict) -> str:
    """A stable id (12 hex digits) of a case: the hash of its kind, base scenario and
    parameters, so that the same sweep started again finds its finished cases."""
    text = json.dumps(
        {"kind": kind, "scenario": scenario, "params": params}, sort_keys=True, default=str
    )
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def make_cases(
    scenario: dict,
    grid: dict[str, list],
    kind: str = "simulate",
    overrides: typing.Sequence[str] = (),
    check_names: bool = True,
) -> list[dict]:
    """Every combination of the grid (in the order given, the last name varying
    fastest) as a case dict: {"id", "kind", "params", "scenario"}. `overrides` are
    `--set` items applied to the base scenario first. `check_names=False` allows grid
    names that are no scenario field (for a case function of one's own)."""
    if kind not in KINDS:
        raise ConfigError(f"--kind: unknown '{kind}' (choose from {', '.join(KINDS)})")
    base = with_overrides(scenario or {}, overrides)
    if check_names:
        check_grid_names(grid, kind)
    names = list(grid)
    cases, seen = [], set()
    for values in itertools.product(*(grid[n] for n in names)) if names else [()]:
        params = dict(zip(names, values))
        cid = case_id(kind, base, params)
        if cid in seen:  # a value repeated in the grid
            continue
        seen.add(cid)
        cases.append({"id": cid, "kind": kind, "params": params, "scenario": base})
    return cases


def case_tree(case: dict) -> dict:
    """The case's full scenario as a plain dict: the base with its parameters set."""
    tree = copy.deepcopy(case["scenario"])
    for name, value in case["params"].items():
        set_field(tree, field_path(name, case["kind"]), value, what=f"--grid {name}")
    return tree


# ---------------------------------------------------------------- running one case


def run_case(case: dict, fn: typing.Callable[[dict], dict] | None = None) -> dict:
    """Runs one case in this process and returns its record: {"id", "params",
    "status": "ok" | "failed", "result" (a flat dict) or "error" (one line), "wall_time"
    and "cpu_time" (s), "host", "pid"}. Never raises for a failure of the case itself.
    `fn(case) -> dict` computes the result (default: the case's kind, a simulation's
    summary or a threshold search's row)."""
    start, cpu = time.perf_counter(), time.process_time()
    record = {"id": case["id"], "kind": case["kind"], "params": case["params"]}
    try:
        record["result"] = (fn or _run)(case)
        record["status"] = "ok"
    except (CobraDrakeError, ValueError, RuntimeError, ArithmeticError) as e:
        record["status"] = "failed"
        record["error"] = f"{type(e).__name__}: {first_line(e)}"
    except Exception as e:  # noqa: BLE001 - a sweep records every failure
        record["status"] = "failed"
        record["error"] = f"{type(e).__name__}: {first_line(e)}"
        record["traceback"] = traceback.format_exc(limit=6)
    # CPU time beside wall time: on a shared machine the two part ways.
    record.update(
        wall_time=time.perf_counter() - start,
        cpu_time=time.process_time() - cpu,
        host=socket.gethostname(),
        pid=os.getpid(),
    )
    return record


def _run(case: dict) -> dict:
    tree = case_tree(case)
    config = config_from_tree(tree)
    if case["kind"] == "topple":
        seed = case.get("seed_force") if config.topple.seed_from_neighbours else None
        result = find_threshold(config, config.topple, progress=_probe_printer(case), seed=seed)
        row = threshold_row(result, config.topple, {})
        row["seed_force"] = math.nan if seed is None else seed
        return jsonable(row)
    config.output.recording = False
    config.output.figures = False
    result = run_scenario(config)
    summary = dict(result.summary)
    if result.error:
        # A diverged run is a result (its summary says so), not a failure of the sweep.
        summary["error"] = result.error
    return jsonable(summary)


def seed_case(case: dict, finished: dict[str, dict]) -> dict:
    """`case` with a "seed_force" (N) for its threshold search: the threshold of the finished
    neighbour, the case whose parameters differ from this one's in exactly one numeric
    field, nearest in it relative to the larger of the two values, and less than that
    value apart (so not from 0, nor across a change of sign: a standing loop says
    nothing of a spinning one) (`finished`: records by id). Other cases are returned as they
    are. The seed is not part of the case's id: it changes where the search starts,
    not the question."""
    if case["kind"] != "topple" or "seed_force" in case:
        return case
    best = None
    for record in finished.values():
        result = record.get("result") or {}
        force = result.get("threshold_force")
        if record.get("status") != "ok" or result.get("status") != "ok" or not force:
            continue
        distance = _one_field_apart(case["params"], record["params"])
        if distance is not None and (best is None or distance < best[0]):
            best = (distance, float(force))
    return case if best is None else dict(case, seed_force=best[1])


def _one_field_apart(a: dict, b: dict) -> float | None:
    """|a[k] - b[k]| / max(|a[k]|, |b[k]|) if the two parameter sets differ only in
    one numeric field k."""
    if a.keys() != b.keys():
        return None
    apart = [k for k in a if a[k] != b[k]]
    if len(apart) != 1:
        return None
    x, y = a[apart[0]], b[apart[0]]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (x, y))
    if not numeric:
        return None
    distance = abs(float(x) - float(y)) / max(abs(float(x)), abs(float(y)))
    return distance if distance < 1.0 else None


def _probe_printer(case: dict):
    """Prints each probe of a threshold search to stderr, as it ends."""
    params = ", ".join(f"{k}={v}" for k, v in case["params"].items()) or "base scenario"

    def show(probe):
        outcome = (
            f"toppled after {probe.topple_time:.2f} s"
            if probe.toppled
            else f"upright (max tilt {probe.max_tilt_deg:.1f} deg)"
        )
        print(
            f"[topple {case['id']} {params}] {probe.magnitude:.4g} N: {outcome}",
            file=sys.stderr,
            flush=True,
        )

    return show


def failed_record(case: dict, error: BaseException) -> dict:
    """The record of a case whose run raised outside `run_case` (a worker that died)."""
    return {
        "id": case["id"],
        "kind": case["kind"],
        "params": case["params"],
        "status": "failed",
        "error": f"{type(error).__name__}: {first_line(error)}",
        "wall_time": None,
    }


def jsonable(d: dict) -> dict:
    """A flat dict with numpy scalars as Python numbers and NaN or infinities as None
    (JSON has no NaN)."""
    out = {}
    for k, v in d.items():
        if hasattr(v, "item"):  # numpy scalars
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            v = None  # JSON has no NaN
        out[k] = v
    return out


# ---------------------------------------------------------------- results file


class ResultsFile:
    """A JSON-lines file of case records, one line per finished case, written with
    flush and fsync so a killed sweep keeps every line it wrote."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._repair()

    def _repair(self):
        """Drops a last line cut off by a kill in mid-write (it has no newline)."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            keep = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as f:
                f.truncate(keep)

    def records(self) -> list[dict]:
        """Every record in the file, in order (a later record of an id wins in `latest`)."""
        if not self.path.exists():
            return []
        out = []
        for line in self.path.read_text().splitlines():
            if line.strip():
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError:
                    continue  # a damaged line: that case runs again
        return out

    def latest(self) -> dict[str, dict]:
        """The last record of each case id."""
        return {r["id"]: r for r in self.records() if "id" in r}

    def append(self, record: dict) -> None:
        line = json.dumps(record, default=str)  # key order kept: it is the CSV's
        with open(self.path, "a") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())


# ---------------------------------------------------------------- progress


class Progress:
    """A progress line on stderr: cases done (of all), failed, rate, time left."""

    def __init__(self, total: int, skipped: int, stream=None, label: str = "sweep"):
        self.total, self.skipped = total, skipped
        self.done = skipped
        self.failed = 0
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.start = time.perf_counter()
        if skipped:
            self._print(f"{skipped} case(s) already in the results file: skipped")

    def _print(self, text):
        print(f"[{self.label}] {text}", file=self.stream, flush=True)

    def update(self, record: dict, note: str = "") -> None:
        self.done += 1
        self.failed += record.get("status") == "failed"
        ran = self.done - self.skipped
        elapsed = time.perf_counter() - self.start
        rate = ran / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        what = (
            "failed: " + record.get("error", "")[:120] if record.get("status") == "failed" else "ok"
        )
        self._print(
            f"{self.done}/{self.total} done, {self.failed} failed, "
            f"{rate * 60:.2f} cases/min, {_fmt_time(left)} left "
            f"(case {record['id']} {_fmt_params(record['params'])}: {what}){note}"
        )

    def message(self, text: str) -> None:
        self._print(text)


def _fmt_time(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


def _fmt_params(params: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items()) or "base scenario"


# ---------------------------------------------------------------- runners


def pending_cases(
    cases: list[dict], results: ResultsFile, retry_failed: bool = False
) -> list[dict]:
    """The cases the results file does not have yet (nor, unless `retry_failed`, has as
    failed)."""
    latest = results.latest()
    return [
        c
        for c in cases
        if c["id"] not in latest or (retry_failed and latest[c["id"]].get("status") == "failed")
    ]


def _died_record(case: dict, attempts: int, why: str) -> dict:
    return {
        "id": case["id"],
        "kind": case["kind"],
        "params": case["params"],
        "status": "failed",
        "error": f"worker died {attempts} time(s) running this case ({why})",
        "wall_time": None,
    }


def run_local(
    cases: list[dict],
    results: ResultsFile,
    workers: int | None = None,
    fn: typing.Callable[[dict], dict] = run_case,
    retry_failed: bool = False,
    max_attempts: int = 3,
    progress: Progress | None = None,
) -> list[dict]:
    """Runs the unfinished `cases` in `workers` spawned processes (default: one per
    core), appending each record to `results` as it arrives. A case whose process dies
    is run again in a new pool, up to `max_attempts` times (only as many cases as
    workers are in flight, so a death puts only the cases then running under
    suspicion). Returns the latest record of every case, in case order."""
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {workers}")
    todo = pending_cases(cases, results, retry_failed)
    progress = progress or Progress(len(cases), len(cases) - len(todo))
    attempts = {c["id"]: 0 for c in todo}
    queue = list(todo)
    context = multiprocessing.get_context("spawn")
    while queue:
        pool = cf.ProcessPoolExecutor(max_workers=min(workers, len(queue)), mp_context=context)
        running: dict[cf.Future, dict] = {}
        broken = interrupted = False
        try:
            while (queue or running) and not broken:
                while queue and len(running) < workers:
                    # A topple case starts from a finished neighbour's threshold.
                    case = seed_case(queue[0], results.latest())
                    try:
                        future = pool.submit(fn, case)
                    except BrokenProcessPool:  # a worker died since the last wait
                        broken = True
                        break
                    queue.pop(0)
                    attempts[case["id"]] += 1
                    running[future] = case
                if broken:
                    break
                done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for future in done:
                    case = running.pop(future)
                    try:
                        record = future.result()
                    except BrokenProcessPool:
                        broken = True
                        running[future] = case  # handled with the others below
                        continue
                    except Exception as e:  # noqa: BLE001 - a case function of one's own
                        record = failed_record(case, e)
                    results.append(record)
                    progress.update(record)
            if broken:
                # Every case in flight lost its process: rerun each (it may have been
                # the other one's process that died) unless it has used up its attempts.
                for future, case in list(running.items()):
                    if future.done() and not future.cancelled() and future.exception() is None:
                        record = future.result()  # it finished before the pool broke
                        results.append(record)
                        progress.update(record)
                        continue
                    if attempts[case["id"]] >= max_attempts:
                        record = _died_record(case, attempts[case["id"]], "process pool broke")
                        results.append(record)
                        progress.update(record)
                    else:
                        progress.message(
                            f"a worker process died: case {case['id']} "
                            f"will run again (attempt {attempts[case['id']] + 1})"
                        )
                        queue.insert(0, case)
        except BaseException:  # Ctrl-C or SIGTERM: the finished cases are on disk already
            interrupted = True
            raise
        finally:
            if interrupted:
                stop_workers(pool)
            pool.shutdown(wait=not (broken or interrupted), cancel_futures=True)
    latest = results.latest()
    return [latest[c["id"]] for c in cases if c["id"] in latest]


def stop_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Terminates the pool's worker processes, so an interrupted sweep stops now rather
    than after its cases in flight (ProcessPoolExecutor has no public way before Python
    3.14's terminate_workers)."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()


def run_dask(
    cases: list[dict],
    results: ResultsFile,
    scheduler,
    fn: typing.Callable[[dict], dict] = run_case,
    retry_failed: bool = False,
    progress: Progress | None = None,
) -> list[dict]:
    """Runs the unfinished `cases` on a dask.distributed cluster: `scheduler` is its
    address ("tcp://host:port") or a `distributed.Client`. Records are appended to
    `results` as they complete, here in the client process. When a worker dies the
    scheduler reruns its task on another worker (up to the cluster's
    `distributed.scheduler.allowed-failures`, 3 by default; then the case is recorded
    as failed)."""
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - the dask extra is not installed
        raise ConfigError(
            "--scheduler needs dask.distributed: pip install 'cobra_drake[dask]'"
        ) from None
    todo = pending_cases(cases, results, retry_failed)
    progress = progress or Progress(len(cases), len(cases) - len(todo))
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout="20s") if own else scheduler
    except (OSError, TimeoutError) as e:
        raise ConfigError(f"--scheduler {scheduler}: cannot connect ({first_line(e)})") from None
    try:
        futures = {}
        for case in todo:
            # pure=False: a case is run even if an identical one ran before; the key
            # names it in the dashboard.
            future = client.submit(
                fn, case, pure=False, key=f"cobra-{case['kind']}-{case['id']}-{os.urandom(3).hex()}"
            )
            futures[future] = case
        for future in as_completed(list(futures)):
            case = futures[future]
            try:
                record = future.result()
            except Exception as e:  # noqa: BLE001 - KilledWorker and the like
                record = failed_record(case, e)
            results.append(record)
            progress.update(record)
    finally:
        if own:
            client.close()
    latest = results.latest()
    return [latest[c["id"]] for c in cases if c["id"] in latest]


def run_sweep(
    cases: list[dict],
    results_path: str | Path,
    scheduler=None,
    workers: int | None = None,
    retry_failed: bool = False,
    fn: typing.Callable[[dict], dict] = run_case,
) -> list[dict]:
    """Runs `cases` locally (`scheduler` None) or on a Dask cluster, into the JSON-lines
    file `results_path`; returns the latest record of every case, in case order."""
    results = ResultsFile(results_path)
    if scheduler:
        return run_dask(cases, results, scheduler, fn=fn, retry_failed=retry_failed)
    return run_local(cases, results, workers=workers, fn=fn, retry_failed=retry_failed)


# ---------------------------------------------------------------- tables


def records_table(records: list[dict]):
    """A pandas table, one row per record: the parameters, status, error, and the
    result's fields."""
    import pandas as pd

    rows = []
    for r in records:
        row = {
            "case_id": r["id"],
            **r["params"],
            "status": r.get("status"),
            "error": r.get("error"),
        }
        for k, v in (r.get("result") or {}).items():
            row.setdefault(k, v)
            if k == "status":  # the threshold search's own status
                row["search_status"] = v
        rows.append(row)
    return pd.DataFrame(rows)
