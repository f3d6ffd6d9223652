"""Contact estimation by the momentum observers on the paper's tumble (10 deg, 4 rad/s
start, 1 ms SAP): the issue's targets (force relative RMS error < 10 %, median centre-of-
pressure error < 2 cm, contacting module right in >= 90 % of single-side contact
samples), how they vary with the observer gain, its rate and sensor noise, the
joint-space observer on the open chain, a kick the observer is not told about, and what
the observers cost per simulated second. The first 0.05 s (the landing) are skipped."""

from __future__ import annotations

import time
from pathlib import Path

from cobra_drake.config import load_scenario
from cobra_drake.run.runner import run_scenario
from cobra_drake.studies.observation import observe

REPO_ROOT = Path(__file__).resolve().parents[1]

SCENARIO = REPO_ROOT / "scenarios" / "paper_tumble.yaml"
KEYS = (
    "force_rel_rms",
    "moment_rel_rms",
    "force_rel_rms_10ms",
    "cop_error_median",
    "cop_error_p95",
    "module_correct",
    "module_correct_single_side",
)


def _config(duration, overrides=()):
    config = load_scenario(SCENARIO, [f"duration={duration}", *overrides])
    config.output.recording = False
    config.output.figures = False
    return config


def _score(duration, overrides=(), latched=True):
    result, m = observe(_config(duration, overrides), latched=latched, skip=0.05)
    assert result.error is None, result.error
    return {k: m["contact"][k] for k in KEYS}, m


def run(quick: bool = False) -> dict:
    main_t = 0.4 if quick else 6.0
    sweep_t = 0.3 if quick else 3.0
    gains = [300.0, 3000.0] if quick else [100.0, 300.0, 1000.0, 3000.0, 10000.0]
    velocity_noise = [1e-3] if quick else [1e-4, 1e-3, 1e-2]
    out = {
        "settings": {
            "scenario": "paper_tumble",
            "duration_s": main_t,
            "sweep_duration_s": sweep_t,
            "skip_s": 0.05,
        }
    }

    contact, m = _score(main_t)
    out["default"] = {
        "gain_1_s": m["settings"]["gain"],
        "rate_hz": m["settings"]["rate"],
        **contact,
        "contact_samples": m["contact"]["contact_samples"],
        "single_side_samples": m["contact"]["single_side_samples"],
    }
    out["targets_met"] = bool(
        contact["force_rel_rms"] < 0.10
        and contact["cop_error_median"] < 0.02
        and contact["module_correct_single_side"] >= 0.90
    )

    out["vs_gain"] = {}
    for noise in (0.0, 1e-3):
        for gain in gains:
            c, _ = _score(
                sweep_t,
                [
                    f"observer.gain={gain}",
                    f"observer.noise_velocity={noise}",
                    "observer.generalized=false",
                ],
            )
            out["vs_gain"][f"gain_{gain:g}_noise_v_{noise:g}"] = c
    out["vs_noise"] = {}
    for noise in velocity_noise:
        for gain in (3000.0,) if quick else (300.0, 3000.0):
            c, _ = _score(
                sweep_t,
                [
                    f"observer.noise_velocity={noise}",
                    f"observer.gain={gain}",
                    "observer.generalized=false",
                ],
            )
            out["vs_noise"][f"noise_v_{noise:g}_gain_{gain:g}"] = c
    c, _ = _score(sweep_t, ["observer.noise_position=1e-3", "observer.generalized=false"])
    out["vs_noise"]["noise_q_0.001_gain_3000"] = c
    out["vs_rate"] = {}
    for rate in [500.0] if quick else [500.0, 250.0]:
        c, _ = _score(
            sweep_t,
            [
                f"observer.rate={rate}",
                "observer.match_plant_step=false",
                "observer.generalized=false",
            ],
        )
        out["vs_rate"][f"rate_{rate:g}"] = c  # the continuous form (period > step)

    # The open chain: the latch opened at t = 0, the joint-space observer's own case.
    c, m = _score(min(sweep_t, 2.0), latched=False)
    out["open_chain"] = {**c, **{f"generalized_{k}": v for k, v in m["generalized"].items()}}
    # Latched, the joint-space estimate also carries the weld's constraint forces.
    _, m = _score(min(sweep_t, 1.0))
    out["latched_generalized"] = m["generalized"]

    # A sideways kick the observer is not told about (and, for comparison, told).
    start = 0.2 if quick else 1.0
    kick = (
        f"kicks=[{{start: {start}, duration: 0.05, magnitude: 30.0, "
        f"shape: half_sine, module: top}}]"
    )
    out["kick"] = {}
    for told in (False, True):
        _, m = _score(
            start + 0.2,
            [kick, f"observer.told_kicks={str(told).lower()}", "observer.generalized=false"],
        )
        out["kick"]["told" if told else "untold"] = m["kicks"][0] if m["kicks"] else {}

    # Cost: CPU seconds per simulated second with and without the observers.
    cost = {}
    for name, sets in (
        ("off", ["observer.enabled=false"]),
        ("centroidal", ["observer.generalized=false"]),
        ("both", []),
    ):
        config = _config(sweep_t, sets)
        t = time.process_time()
        run_scenario(config, record=False)
        cost[f"cpu_s_per_sim_s_{name}"] = (time.process_time() - t) / sweep_t
    out["cost"] = cost
    if not quick:
        check(out)
    return out


def check(out: dict) -> None:
    """The benchmark's targets (README, Contact estimation): at the default gain, force
    relative RMS error < 10 %, median centre-of-pressure error < 2 cm, module right in
    >= 90 % of single-side contact samples; the untold kick recovered (impulse and peak
    within 1 %), the told one left out (< 1 % of its impulse)."""
    d = out["default"]
    assert d["force_rel_rms"] < 0.10, d
    assert d["cop_error_median"] < 0.02, d
    assert d["module_correct_single_side"] >= 0.90, d
    assert out["targets_met"]
    untold, told = out["kick"]["untold"], out["kick"]["told"]
    assert untold["impulse_rel_error"] < 0.01 and untold["peak_rel_error"] < 0.01, untold
    assert abs(told["estimated_impulse"]) < 0.01 * told["applied_impulse"], told
