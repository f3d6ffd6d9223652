"""Sweeps that lose nothing: local processes and a real Dask LocalCluster (loopback only),
kill and resume, failures recorded, dead workers' cases rerun."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import SCENARIOS

from cobra_drake.errors import ConfigError
from cobra_drake.studies import sweeps

REPO_ROOT = Path(__file__).resolve().parents[1]

# Short plain simulations: 0.3 s each, coarse logs, no observers.
SHORT = [
    "duration=0.3",
    "output.log_period=0.01",
    "output.recording=false",
    "output.figures=false",
    "observer.enabled=false",
]
VOLATILE = {"wall_time", "realtime_factor"}  # differ run to run; the physics must not


def _base():
    return yaml.safe_load((SCENARIOS / "paper_tumble.yaml").read_text())


def _physics(record):
    return {k: v for k, v in (record.get("result") or {}).items() if k not in VOLATILE}


# ---------------------------------------------------------------- grids and ids


def test_grid_parsing_and_stable_case_ids():
    grid = sweeps.parse_grid(["spin=0,5,10;duration=0.02,0.05", "slope=10"])
    assert grid == {"spin": [0, 5, 10], "duration": [0.02, 0.05], "slope": [10]}
    cases = sweeps.make_cases(_base(), grid, "topple")
    assert len(cases) == 6 and len({c["id"] for c in cases}) == 6
    again = sweeps.make_cases(
        _base(), sweeps.parse_grid("spin=0,5,10;duration=0.02,0.05;slope=10"), "topple"
    )
    assert [c["id"] for c in again] == [c["id"] for c in cases]
    # The id depends on the base scenario and the kind, not just the parameters.
    other = sweeps.make_cases(_base(), grid, "topple", ["environment.gravity=moon"])
    assert not {c["id"] for c in other} & {c["id"] for c in cases}
    tree = sweeps.case_tree(cases[-1])
    assert tree["initial"]["spin_rate"] == 10 and tree["topple"]["duration"] == 0.05
    assert tree["environment"]["slope_deg"] == 10
    # In a simulate sweep "duration" is the scenario's simulated time.
    plain = sweeps.make_cases(_base(), {"duration": [2.0]}, "simulate")
    assert sweeps.case_tree(plain[0])["duration"] == 2.0


@pytest.mark.parametrize(
    "text, message",
    [
        ("spin", "expected field=v1,v2"),
        ("spin=", "comma-separated"),
        ("spin=1,,2", "comma-separated"),
        ("spin=1;spin=2", "given twice"),
        ("spn=1,2", "unknown field 'spn'"),
        ("initial=1", "a group of fields"),
        ("topple.horizon=1", "only by --kind topple"),
    ],
)
def test_bad_grids_are_one_line_errors(text, message):
    with pytest.raises(ConfigError, match=message):
        sweeps.make_cases(_base(), sweeps.parse_grid(text), "simulate")


# ---------------------------------------------------------------- local and Dask


@pytest.fixture(scope="module")
def cases():
    """Two slopes and one impossible one (recorded as failed, not raised)."""
    return sweeps.make_cases(_base(), sweeps.parse_grid("slope=5,12,95"), "simulate", SHORT)


@pytest.fixture(scope="module")
def local_records(cases, tmp_path_factory):
    path = tmp_path_factory.mktemp("local") / "results.jsonl"
    return sweeps.run_sweep(cases, path, workers=2), path


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        # Loopback only: the scheduler, its HTTP (health) server and every worker.
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert cluster.scheduler.http_server.address == "127.0.0.1"
        assert all(w.startswith("tcp://127.0.0.1:") for w in cluster.scheduler_info["workers"])
        with distributed.Client(cluster) as client:
            yield client


def test_local_sweep_records_results_and_a_bad_case_with_its_message(cases, local_records):
    records, path = local_records
    assert [r["id"] for r in records] == [c["id"] for c in cases]
    ok = [r for r in records if r["status"] == "ok"]
    assert [r["params"]["slope"] for r in ok] == [5, 12]
    # Physics, not shapes: steeper slope, farther downhill in the same 0.3 s.
    assert 0 < ok[0]["result"]["downhill_distance"] < ok[1]["result"]["downhill_distance"]
    bad = records[2]
    assert bad["status"] == "failed"
    assert "environment.slope_deg: must be in [0, 90)" in bad["error"]
    assert len(path.read_text().splitlines()) == 3
    # Run again: nothing to do, nothing appended.
    assert sweeps.run_sweep(cases, path, workers=2) == records
    assert len(path.read_text().splitlines()) == 3


def test_dask_local_cluster_gives_the_same_rows_as_the_local_runner(
    cases, local_records, dask_client, tmp_path
):
    records, _ = local_records
    # By address, as `--scheduler tcp://127.0.0.1:PORT` does.
    address = dask_client.scheduler.address
    on_dask = sweeps.run_sweep(cases, tmp_path / "results.jsonl", scheduler=address)
    assert [r["id"] for r in on_dask] == [r["id"] for r in records]
    assert [r["status"] for r in on_dask] == [r["status"] for r in records]
    assert [_physics(r) for r in on_dask] == [_physics(r) for r in records]
    assert on_dask[2]["error"] == records[2]["error"]
    # They ran in the cluster's worker processes, not here.
    assert {r["pid"] for r in on_dask} - {os.getpid()} == {r["pid"] for r in on_dask}


# ---------------------------------------------------------------- dying workers


def flaky(case):
    """A cheap case function whose process dies the first time it runs case x = 2."""
    marker = Path(case["scenario"]["marker_dir"]) / f"died-{case['id']}"
    x = case["params"]["x"]
    if x == 2 and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(1)
    time.sleep(0.2)
    return {
        "id": case["id"],
        "kind": case["kind"],
        "params": case["params"],
        "status": "ok",
        "result": {"x_squared": x * x},
        "pid": os.getpid(),
    }


def _flaky_cases(tmp_path):
    return sweeps.make_cases(
        {"marker_dir": str(tmp_path)}, {"x": [1, 2, 3, 4]}, "simulate", check_names=False
    )


def _check_rerun(records, tmp_path):
    assert [r["status"] for r in records] == ["ok"] * 4
    assert [r["result"]["x_squared"] for r in records] == [1, 4, 9, 16]
    died = int(next(tmp_path.glob("died-*")).read_text())
    assert records[1]["pid"] != died  # it ran again, in another process


def test_local_runner_reruns_the_case_of_a_worker_that_died(tmp_path):
    cases = _flaky_cases(tmp_path)
    path = tmp_path / "results.jsonl"
    records = sweeps.run_sweep(cases, path, workers=2, fn=flaky)
    _check_rerun(records, tmp_path)
    ids = [json.loads(line)["id"] for line in path.read_text().splitlines()]
    assert sorted(ids) == sorted(c["id"] for c in cases)  # each exactly once


def always_dies(case):
    """A case function whose process always dies on x = 2 and raises on x = 3."""
    if case["params"]["x"] == 2:
        os._exit(1)
    if case["params"]["x"] == 3:
        raise ValueError("x = 3 is not allowed")
    return flaky(case)


def test_local_runner_gives_up_on_a_case_that_always_kills_its_worker(tmp_path):
    records = sweeps.run_sweep(
        _flaky_cases(tmp_path), tmp_path / "results.jsonl", workers=1, fn=always_dies
    )
    assert [r["status"] for r in records] == ["ok", "failed", "failed", "ok"]
    assert "worker died 3 time(s)" in records[1]["error"]
    assert records[2]["error"] == "ValueError: x = 3 is not allowed"
    assert records[3]["result"]["x_squared"] == 16


def test_dask_reruns_the_case_of_a_worker_that_died(tmp_path, dask_client):
    records = sweeps.run_sweep(
        _flaky_cases(tmp_path), tmp_path / "results.jsonl", scheduler=dask_client, fn=flaky
    )
    _check_rerun(records, tmp_path)


# ---------------------------------------------------------------- kill and resume


def test_killed_sweep_resumes_with_every_case_exactly_once(tmp_path):
    out = tmp_path / "sweep"
    command = [
        sys.executable,
        "-m",
        "cobra_drake.cli.main",
        "sweep",
        str(SCENARIOS / "paper_tumble.yaml"),
        "--out",
        str(out),
        "--grid",
        "slope=4,6,8,10,12",
        "--workers",
        "1",
    ]
    for item in SHORT:
        command += ["--set", item]
    results = out / "results.jsonl"
    # Its own session, so the kill takes the worker process with it.
    first = subprocess.Popen(
        command,
        cwd=REPO_ROOT,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and first.poll() is None:
        if results.exists() and results.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    assert first.poll() is None, first.stderr.read().decode()
    os.killpg(first.pid, signal.SIGKILL)
    first.wait()
    before = results.read_text().splitlines()
    assert 1 <= len(before) < 5

    second = subprocess.run(command, cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert f"{len(before)} case(s) already in the results file: skipped" in second.stderr
    assert "done, 0 failed" in second.stderr  # the progress line
    ids = [json.loads(line)["id"] for line in results.read_text().splitlines()]
    planned = [c["id"] for c in json.loads((out / "sweep.json").read_text())["cases"]]
    assert sorted(ids) == sorted(planned) and len(ids) == 5
    import pandas as pd

    table = pd.read_csv(out / "summaries.csv")
    assert sorted(table["slope"]) == [4, 6, 8, 10, 12]
    assert (table["status"] == "ok").all()


def test_a_cluster_started_by_dask_commands_runs_a_sweep(tmp_path):
    """A scheduler and two single-threaded workers started as separate processes by the
    `dask scheduler` / `dask worker` commands, on loopback (as on several hosts, each
    host running its workers): `cobra-drake sweep --scheduler` runs the cases on both."""
    bin_dir = Path(sys.executable).parent
    address_file = tmp_path / "scheduler.json"
    common = {
        "stdout": subprocess.DEVNULL,
        "stderr": subprocess.DEVNULL,
        "start_new_session": True,
        "cwd": tmp_path,
    }
    procs = [
        subprocess.Popen(
            [
                str(bin_dir / "dask"),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(address_file),
            ],
            **common,
        )
    ]
    try:
        deadline = time.time() + 60
        while not address_file.exists() and time.time() < deadline:
            time.sleep(0.2)
        address = json.loads(address_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        str(bin_dir / "dask"),
                        "worker",
                        address,
                        "--host",
                        "127.0.0.1",
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                    ],
                    **common,
                )
            )
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        out = tmp_path / "sweep"
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "cobra_drake.cli.main",
                "sweep",
                str(REPO_ROOT / "scenarios" / "paper_tumble.yaml"),
                "--grid",
                "slope=6,8,10,12,14,16",
                "--set",
                "duration=0.3",
                "--scheduler",
                address,
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert r.returncode == 0, r.stderr
        records = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
        assert len(records) == 6 and all(rec["status"] == "ok" for rec in records)
        assert len({rec["pid"] for rec in records}) == 2  # both worker processes ran cases
    finally:
        for proc in reversed(procs):
            os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs:
            proc.wait(timeout=30)


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text() if (task / "children").exists() else ""
        found += [int(p) for p in text.split()]
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_sigterm_stops_a_local_sweep_and_its_workers_at_once(tmp_path):
    """SIGTERM to the command (not to its process group): it exits 143 within seconds,
    and its worker processes, busy with 30 s cases, are gone too."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cobra_drake.cli.main",
            "sweep",
            str(SCENARIOS / "paper_tumble.yaml"),
            "--grid",
            "slope=6,8",
            "--set",
            "duration=30",
            "--workers",
            "2",
            "--out",
            str(tmp_path / "sweep"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    workers = []
    while time.monotonic() < deadline and len(workers) < 2:
        time.sleep(1.0)
        # the spawned workers (the resource tracker is a child too)
        workers = [p for p in _children(proc.pid) if "spawn_main" in _cmdline(p)]
    assert len(workers) == 2, "the sweep's workers did not start"
    time.sleep(3.0)  # into their cases
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 143, stderr
    time.sleep(1.0)
    assert not [p for p in workers if _alive(p)], "worker processes outlived the sweep"


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")
    except OSError:
        return ""
