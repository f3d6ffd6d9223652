"""The command line end to end, on short runs."""

import json
import subprocess
import sys

import pandas as pd
import pytest
from conftest import SCENARIOS

from cobra_drake.config import load_scenario
from cobra_drake.robot.model import JOINT_NAMES, MODULE_NAMES, generate_sdf

CLI = [sys.executable, "-m", "cobra_drake.cli.main"]


def cli(*args, check=True):
    result = subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=600)
    if check:
        assert result.returncode == 0, result.stderr
    return result


def test_help_explains_each_subcommand():
    out = cli("--help").stdout
    for command in ("model", "simulate"):
        assert command in out
        assert "usage" in cli(command, "--help").stdout


def test_model_writes_the_default_sdf(tmp_path):
    out = tmp_path / "cobra.sdf"
    cli("model", "--out", out)
    assert out.read_text() == generate_sdf()


def test_simulate_writes_every_output(tmp_path):
    out = tmp_path / "run"
    cli("simulate", SCENARIOS / "paper_tumble.yaml", "--out", out, "--set", "duration=0.4")
    df = pd.read_csv(out / "timeseries.csv")
    expected = (
        ["t"]
        + [f"q_{j}" for j in JOINT_NAMES]
        + [f"tau_{j}" for j in JOINT_NAMES]
        + [f"fn_{m}" for m in MODULE_NAMES]
        + [f"ft_{m}" for m in MODULE_NAMES]
        + ["com_x", "sigma_x", "tilt_deg", "spin", "downhill", "latch_error"]
    )
    assert set(expected) <= set(df.columns)
    assert df["t"].iloc[-1] == pytest.approx(0.4)
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "simulated_time",
        "wall_time",
        "realtime_factor",
        "downhill_distance",
        "mean_speed",
        "mean_spin_rate",
        "max_tilt_deg",
        "toppled",
        "max_latch_error",
        "contact_model",
        "integrator",
    ):
        assert key in summary
    assert summary["downhill_distance"] == pytest.approx(df["downhill"].iloc[-1])
    html = (out / "recording.html").read_text()
    assert "<html" in html.lower() and len(html) > 100_000
    assert "http://" not in html.split("<script", 1)[0]  # no external page loads
    assert (out / "figures" / "torque_and_ground_force_J10_L10.png").stat().st_size > 10_000
    # The resolved config repeats the run exactly.
    again = load_scenario(out / "scenario.yaml")
    assert again == load_scenario(SCENARIOS / "paper_tumble.yaml", ["duration=0.4"])


@pytest.mark.parametrize(
    "args, message",
    [
        (["--set", "contact.mu_dynamc=0.5"], "unknown field 'contact.mu_dynamc'"),
        (["--set", "model.body_mass=-1"], "model.body_mass: must be > 0"),
        (["--set", "environment.slope_deg=95"], "environment.slope_deg"),
        (["--set", "contact.model=jelly"], "contact.model: unknown 'jelly'"),
        (["--set", "initial.spin_rate=nan"], "initial.spin_rate: must be a finite number"),
    ],
)
def test_bad_input_is_one_line_without_traceback(tmp_path, args, message):
    result = cli("simulate", SCENARIOS / "paper_tumble.yaml", "--out", tmp_path, *args, check=False)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_diverged_run_keeps_its_logs(tmp_path):
    result = cli(
        "simulate",
        SCENARIOS / "paper_tumble.yaml",
        "--out",
        tmp_path,
        "--set",
        "duration=2",
        "--set",
        "contact.point_stiffness=5",
        "--no-recording",
        check=False,
    )
    assert result.returncode == 3
    assert "diverged" in result.stderr and "penetration" in result.stderr
    assert "Traceback" not in result.stderr
    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert 0 < df["t"].iloc[-1] < 2.0
    assert json.loads((tmp_path / "summary.json").read_text())["diverged"] is True


def test_interrupted_run_keeps_its_logs(tmp_path):
    import signal
    import time

    proc = subprocess.Popen(
        [
            *CLI,
            "simulate",
            str(SCENARIOS / "paper_tumble.yaml"),
            "--out",
            str(tmp_path),
            "--no-recording",
            "--set",
            "duration=60",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # Ctrl-C as in a terminal: a suite started in the background (`make test &`)
        # passes SIGINT ignored to its children, and Python then keeps it ignored.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert "simulating" in proc.stdout.readline()
    time.sleep(4.0)  # well into the simulation
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert 0 < df["t"].iloc[-1] < 60
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["diverged"] is False
