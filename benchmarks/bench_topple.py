"""Wall time of one topple threshold (cobra_drake.studies.topple.find_threshold): the
paper's tumble on 10 deg from a 4 rad/s start, a 50 ms half-sine sideways kick at the
top module after 1 s, toppled = 60 deg within 1.5 s, 2 % tolerance; and how many
simulations it took. One process (Drake is single-threaded)."""

from __future__ import annotations

from pathlib import Path

from cobra_drake.studies.topple import find_threshold, load_topple

REPO_ROOT = Path(__file__).resolve().parents[1]


def run(quick: bool = False) -> dict:
    overrides = ["initial.spin_rate=4.0"]
    if quick:
        overrides += ["topple.kick_time=0.2", "topple.horizon=0.3", "topple.rel_tol=0.3"]
    config, topple = load_topple(REPO_ROOT / "scenarios" / "topple_paper.yaml", overrides)
    r = find_threshold(config, topple)
    sims = r.n_simulations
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
        "n_simulations": sims,
        "simulated_s_total": simulated,
        "wall_s": r.wall_time,
        "wall_per_simulated_s": r.wall_time / simulated,
    }
