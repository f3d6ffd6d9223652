"""Wall time of one topple threshold (cobra_drake.studies.topple.find_threshold): the
paper's tumble on 10 deg from a 4 rad/s start, a 50 ms half-sine sideways kick at the
top module after 1 s, toppled = 60 deg within 1.5 s, 2 % tolerance; and how many
simulations it took. One process (Drake is single-threaded).

In full mode also the README's threshold table (How strong a kick topples it): the grid
spin = 0, 2, 4, 6, 8, 10 rad/s x pulse 50, 200 ms, for the gearmotor (the default) and
the bare clamp (the table's model), on local worker processes, with the table's
conclusions asserted (`check`)."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from cobra_drake.studies.topple import find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO = REPO_ROOT / "scenarios" / "topple_paper.yaml"
GRID = {"full": "spin=0,2,4,6,8,10;duration=0.05,0.2", "quick": "spin=0;duration=0.05"}
QUICK_TOPPLE = ["topple.kick_time=0.2", "topple.horizon=0.3", "topple.rel_tol=0.3"]
MODELS = {"gearmotor": [], "clamp": ["model.actuator.preset=clamp"]}


def threshold_record(r, topple) -> dict:
    """One search's threshold, its cost in simulations and seconds, and its settings."""
    simulated = topple.kick_time + sum(
        (p.topple_time if p.toppled and p.topple_time == p.topple_time else topple.horizon)
        for p in r.probes
    )
    return {
        "settings": {
            "kick_time_s": topple.kick_time,
            "pulse_s": topple.duration,
            "horizon_s": topple.horizon,
            "rel_tol": topple.rel_tol,
        },
        "spin_at_kick_rad_s": r.spin_at_kick,
        "threshold_N": r.threshold,
        "threshold_impulse_Ns": r.threshold_impulse,
        "status": r.status,
        "n_simulations": r.n_simulations,
        "simulated_s_total": simulated,
        "wall_s": r.wall_time,
        "wall_per_simulated_s": r.wall_time / simulated,
    }


def run(quick: bool = False) -> dict:
    overrides = ["initial.spin_rate=4.0"]
    if quick:
        overrides += ["topple.kick_time=0.2", "topple.horizon=0.3", "topple.rel_tol=0.3"]
    config, topple = load_topple(REPO_ROOT / "scenarios" / "topple_paper.yaml", overrides)
    r = find_threshold(config, topple)
    out = threshold_record(r, topple)
    out["grid"] = {
        name: grid_table(extra + (QUICK_TOPPLE if quick else []), quick)
        for name, extra in (MODELS.items() if not quick else [("gearmotor", [])])
    }
    if not quick:
        # A threshold found within the search's 2 % (README, How strong a kick topples it).
        assert r.status == "ok", r.status
        assert r.threshold - r.below <= topple.rel_tol * r.threshold
        check(out["grid"])
    return out


def grid_table(overrides: list[str], quick: bool) -> list[dict]:
    """The threshold of every case of the grid (as `cobra-drake topple --grid`)."""
    from cobra_drake.config import read_tree
    from cobra_drake.studies import sweeps

    cases = sweeps.make_cases(
        read_tree(SCENARIO),
        sweeps.parse_grid([GRID["quick" if quick else "full"]]),
        "topple",
        overrides,
    )
    with tempfile.TemporaryDirectory() as tmp:
        records = sweeps.run_sweep(cases, Path(tmp) / "results.jsonl", workers=1 if quick else None)
    rows = []
    for r in records:
        res = r.get("result") or {}
        rows.append(
            {
                "spin_rad_s": float(r["params"]["spin"]),
                "pulse_s": float(r["params"]["duration"]),
                "case_status": r["status"],
                "error": r.get("error"),
                "spin_at_kick_rad_s": _num(res.get("spin_at_kick")),
                "threshold_N": _num(res.get("threshold_force")),
                "threshold_impulse_Ns": _num(res.get("threshold_impulse")),
                "force_below_N": _num(res.get("force_below")),
                "tilt_below_deg": _num(res.get("tilt_below_deg")),
                "n_simulations": res.get("n_simulations"),
                "search_status": res.get("status"),
            }
        )
    return rows


def _num(value):
    return float(value) if value is not None and math.isfinite(float(value)) else None


def check(grid: dict) -> None:
    """The table's conclusions (docs/topple.md), in full mode, for the gearmotor (the
    default) and the bare clamp alike: every case ran; standing still, a kick of under
    20 N topples the loop (about a newton); spinning, every threshold (or, where none
    was found, the largest upright force) is 30 to 1000 times the standing one of the
    same pulse; a 200 ms pulse needs at least 3x less peak force than a 50 ms one at the
    same spin; and just below some threshold the loop's tilt stays far below the 60 deg
    (under 50 deg): near the threshold it recovers or falls."""
    for name, rows in grid.items():
        assert all(r["case_status"] == "ok" for r in rows), (name, rows)
        by = {(r["spin_rad_s"], r["pulse_s"]): r for r in rows}
        for pulse in (0.05, 0.2):
            still = by[(0.0, pulse)]["threshold_N"]
            assert still is not None and still < 20.0, (name, by[(0.0, pulse)])
            for spin in (2.0, 4.0, 6.0, 8.0, 10.0):
                r = by[(spin, pulse)]
                force = r["threshold_N"] if r["threshold_N"] is not None else r["force_below_N"]
                assert force is not None and 30.0 * still <= force, (name, r, still)
                if r["threshold_N"] is not None:
                    assert force <= 1000.0 * still, (name, r, still)
        for spin in (2.0, 4.0, 6.0, 8.0, 10.0):
            short, long_ = by[(spin, 0.05)]["threshold_N"], by[(spin, 0.2)]["threshold_N"]
            if short is not None and long_ is not None:
                assert short >= 3.0 * long_, (name, spin, short, long_)
        tilts = [r["tilt_below_deg"] for r in rows if r["tilt_below_deg"] is not None]
        assert min(tilts) < 50.0, (name, tilts)
