"""The kick analysis (issue 3): the moment and force for 5 growth rates, cold (plant,
posture, symbolic expressions and code generation included) and warm; the
inverse-dynamics and simulation checks. Target: the analysis for 5 k under 1 s."""

from __future__ import annotations

import time


def run(quick: bool = False) -> dict:
    from cobra_drake.analysis import kick, kick_checks

    settings = kick.KickSettings()  # spin 10 rad/s, 1 deg, k = 1, 2, 5, 10, 20
    kick._cached.cache_clear()
    start = time.perf_counter()
    result = kick.kick_analysis(settings)
    cold = time.perf_counter() - start
    repeats = 2 if quick else 10
    warm = []
    for _ in range(repeats):
        start = time.perf_counter()
        kick.kick_analysis(settings)
        warm.append(time.perf_counter() - start)
    start = time.perf_counter()
    ids = [
        kick_checks.inverse_dynamics_check(result, k, samples=20 if quick else 200)
        for k in settings.k
    ]
    id_s = time.perf_counter() - start
    sims = {}
    for k in [20.0] if quick else settings.k:
        start = time.perf_counter()
        sim = kick_checks.simulate_kick(result, k)
        sims[f"k={k:g}"] = {
            "wall_s": time.perf_counter() - start,
            "simulated_s": sim["t_end"] - sim["t_start"],
            "tilt_change_deg": sim["measured_tilt_change_deg"],
            "tracking_error_fraction": sim["max_tracking_error_fraction_of_tilt"],
            "passed": sim["passed"],
        }
    out = {
        "settings": {
            "spin_rad_s": settings.spin,
            "tilt_deg": settings.tilt_deg,
            "k": settings.k,
            "samples_per_k": len(result.table) // len(settings.k),
            "lever": settings.lever,
        },
        "analysis_5k_cold_s": cold,
        "analysis_5k_warm_s": min(warm),
        "target_s": 1.0,
        "peak_force_N": {f"k={r['k']:g}": r["peak_force"] for r in result.summary["per_k"]},
        "peak_moment_Nm": {f"k={r['k']:g}": r["peak_moment"] for r in result.summary["per_k"]},
        "lever_arm_m": result.summary["lever_arm"]["length_m"],
        "inverse_dynamics": {
            "time_s": id_s,
            "worst_error_rel_peak": max(c["max_error_rel_peak"] for c in ids),
        },
        "simulation": sims,
    }
    check(out)
    return out


def check(out: dict) -> None:
    """Physics the benchmark must reproduce in any mode (README, the kick): Drake's
    inverse dynamics needs the same moment (to 1e-9 of the peak), and the welded loop
    given the moment tilts by the prescribed amount (the simulation check passes)."""
    assert out["inverse_dynamics"]["worst_error_rel_peak"] < 1e-9, out["inverse_dynamics"]
    assert all(s["passed"] for s in out["simulation"].values()), out["simulation"]


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
