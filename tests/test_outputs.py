"""Never lose a run: output folders checked first, atomic files, signals, exit codes."""

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
from conftest import SCENARIOS

from cobra_drake.cli.common import ProgressReport
from cobra_drake.run import outputs

CLI = [sys.executable, "-m", "cobra_drake.cli.main"]
PAPER = str(SCENARIOS / "paper_tumble.yaml")
SHORT = ["--no-recording", "--set", "duration=0.05", "--set", "output.figures=false"]


def _cli(*args, **kwargs):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300, **kwargs)


@pytest.mark.parametrize(
    "where, message",
    [
        ("file", "is a file, not a folder"),
        ("under_file", "is a file, not a folder"),
        ("proc", "is not writable"),
    ],
)
def test_unusable_out_is_one_line_before_anything_runs(tmp_path, where, message):
    (tmp_path / "f").write_text("x")
    out = {
        "file": tmp_path / "f",
        "under_file": tmp_path / "f" / "run",
        "proc": "/proc/cobra-drake-run",
    }[where]
    start = time.perf_counter()
    r = _cli("simulate", PAPER, "--out", str(out), "--set", "duration=30")
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr and "simulating" not in r.stdout
    assert time.perf_counter() - start < 20  # refused at once, not after a 30 s run
    r = _cli("sweep", PAPER, "--grid", "slope=5", "--out", str(out))
    assert r.returncode == 2 and message in r.stderr, r.stderr


def test_an_earlier_run_is_replaced_only_with_overwrite(tmp_path):
    assert _cli("simulate", PAPER, "--out", str(tmp_path), *SHORT).returncode == 0
    (tmp_path / "stale.png").write_text("from another run")
    r = _cli("simulate", PAPER, "--out", str(tmp_path), *SHORT)
    assert r.returncode == 2 and "--overwrite" in r.stderr
    assert (tmp_path / "stale.png").exists()  # nothing touched
    assert _cli("simulate", PAPER, "--out", str(tmp_path), *SHORT, "--overwrite").returncode == 0
    assert not (tmp_path / "stale.png").exists()  # never a mix of two runs
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] is True
    assert set(summary["files"]) == {"scenario.yaml", "timeseries.csv"}


def test_a_folder_that_holds_no_run_is_never_emptied(tmp_path):
    (tmp_path / "thesis.tex").write_text("precious")
    r = _cli("simulate", PAPER, "--out", str(tmp_path), *SHORT, "--overwrite")
    assert r.returncode == 2 and "holds no earlier run" in r.stderr
    assert (tmp_path / "thesis.tex").read_text() == "precious"


def test_a_killed_writer_leaves_no_half_file(tmp_path):
    """SIGKILL while the table is written: no timeseries.csv at all (only the
    temporary file), never a truncated one that looks complete."""
    code = (
        "import numpy as np, pandas as pd, sys; from pathlib import Path; "
        "from cobra_drake.run.outputs import write_table; "
        "df = pd.DataFrame(np.random.default_rng(0).random((3_000_000, 8))); "
        "print('writing', flush=True); write_table(df, Path(sys.argv[1]), 'csv')"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "writing"
    deadline = time.time() + 60
    while not list(tmp_path.glob(".timeseries.csv.*.tmp")) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # in the middle of it (a 3e6-row CSV takes several seconds)
    proc.kill()
    proc.wait()
    assert not (tmp_path / "timeseries.csv").exists()
    assert list(tmp_path.glob(".timeseries.csv.*.tmp"))


def test_a_signal_while_writing_keeps_the_table_and_says_the_run_is_incomplete(
    tmp_path, paper_config, monkeypatch, capsys
):
    from cobra_drake.run.runner import run_scenario

    paper_config.duration = 0.1
    paper_config.output.figures = True
    result = run_scenario(paper_config)

    def interrupted_figure(df, path):  # Ctrl-C arrives while the first figure is drawn
        os.kill(os.getpid(), signal.SIGINT)
        return outputs.write_text(path, "figure")

    monkeypatch.setattr(outputs.figures, "torque_and_ground_force", interrupted_figure)
    paths = outputs.write_run(result, tmp_path)
    assert paths["interrupted_by"] == signal.SIGINT
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] is False and summary["skipped_outputs"] == ["figure_rolling"]
    assert len(pd.read_csv(tmp_path / "timeseries.csv")) == len(result.timeseries)
    assert "still writing figure_torque_force" in capsys.readouterr().err


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_sigterm_and_ctrl_c_keep_the_logs(tmp_path, sig, code):
    proc = subprocess.Popen(
        [*CLI, "simulate", PAPER, "--out", str(tmp_path), "--no-recording", "--set", "duration=60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert "simulating" in proc.stdout.readline()
    time.sleep(4.0)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["terminated"] is (code == 143)
    assert 0 < pd.read_csv(tmp_path / "timeseries.csv")["t"].iloc[-1] < 60


def test_a_sweep_with_failed_cases_exits_4_and_says_where(tmp_path):
    r = _cli(
        "sweep",
        PAPER,
        "--grid",
        "slope=5,95",
        "--set",
        "duration=0.05",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
    )
    assert r.returncode == 4, r.stderr
    assert "1 of 2 case(s) failed" in r.stderr and "results.jsonl" in r.stderr


def test_version_and_a_quiet_headless_meshcat(tmp_path):
    r = _cli("--version")
    assert r.returncode == 0 and r.stdout.startswith("cobra-drake ")
    r = _cli(
        "simulate",
        PAPER,
        "--out",
        str(tmp_path),
        "--set",
        "duration=0.05",
        "--set",
        "output.figures=false",
    )  # with the recording: a Meshcat server
    assert r.returncode == 0, r.stderr
    assert "Meshcat listening" not in r.stderr + r.stdout
    assert (tmp_path / "recording.html").exists()


def test_progress_is_a_plain_line_when_not_a_terminal(capsys):
    report = ProgressReport(10.0, "simulate", every=0.0)
    report(2.5)
    report.close()
    err = capsys.readouterr().err
    assert "[simulate] t = 2.50 / 10 s (25 %)" in err and "x realtime" in err
    quiet = ProgressReport(10.0, "simulate", quiet=True, every=0.0)
    quiet(2.5)
    assert capsys.readouterr().err == ""


def test_long_tables_are_written_as_parquet(tmp_path):
    import numpy as np

    small = pd.DataFrame({"t": np.arange(10) * 1e-3, "x": np.linspace(0, 1, 10)})
    assert outputs.write_table(small, tmp_path).name == "timeseries.csv"
    big = pd.DataFrame({"t": np.arange(outputs.PARQUET_ROWS + 1) * 1e-3})
    path = outputs.write_table(big, tmp_path)
    assert path.name == "timeseries.parquet"
    pd.testing.assert_frame_equal(pd.read_parquet(path), big)


def test_topple_shows_each_probe(tmp_path):
    r = _cli(
        "topple",
        str(SCENARIOS / "topple_paper.yaml"),
        "--out",
        str(tmp_path),
        "--workers",
        "1",
        "--set",
        "topple.kick_time=0.2",
        "--set",
        "topple.horizon=0.3",
        "--set",
        "topple.rel_tol=0.3",
    )
    assert r.returncode == 0, r.stderr
    probes = [line for line in r.stderr.splitlines() if line.startswith("[topple ")]
    table = pd.read_csv(tmp_path / "thresholds.csv")
    assert len(probes) == int(table["n_simulations"].iloc[0]) - 1  # the run-up is no probe
    assert all(" N: " in line for line in probes)


def test_meshcat_flag_serves_a_live_viewer_until_ctrl_c(tmp_path):
    proc = subprocess.Popen(
        [
            *CLI,
            "simulate",
            PAPER,
            "--out",
            str(tmp_path),
            "--meshcat",
            "--set",
            "duration=0.05",
            "--set",
            "output.figures=false",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if "live viewer at" in line:
            break
    assert "http://localhost:" in lines[-1], lines
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "Meshcat listening" in err  # asked for: announced
    assert json.loads((tmp_path / "summary.json").read_text())["complete"] is True
