"""Drake workbench vs MuJoCo on the same COBRA scenario, in one run: each simulator's
wall time to reach its own converged outputs within 2 %, the ratio, and how far the two
converged answers differ."""

from __future__ import annotations

from convergence import OUTPUTS, drake_outputs, fastest_within, paper_config, relative_errors

FULL = {
    "duration": 10.0,
    "drake": [5e-3, 2e-3, 1e-3, 5e-4],
    "drake_ref": 1e-4,
    "mujoco": [4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4],
    "mujoco_ref": 5e-5,
}
QUICK = {"duration": 0.3, "drake": [2e-3], "drake_ref": 1e-3, "mujoco": [2e-3], "mujoco_ref": 1e-3}


def _sweep(settings, reference, simulate):
    ref = simulate(reference)
    rows = []
    for value in settings:
        out = simulate(value)
        out["setting"] = value
        out["relative_error"] = relative_errors(out, ref) if out.get("error") is None else None
        rows.append(out)
        print(f"  {value}: {out}", flush=True)
    return ref, rows


def run(quick: bool = False) -> dict:
    # MuJoCo is a declared dependency (the bench and test extras): missing, this fails.
    import mujoco
    from mujoco_peer import simulate_mujoco

    plan = QUICK if quick else FULL
    duration = plan["duration"]

    def drake(dt):
        return drake_outputs(paper_config(duration, [f"integrator.time_step={dt}"]))

    def peer(dt):
        out = simulate_mujoco(paper_config(duration), dt)
        out["error"] = None
        return out

    drake_ref, drake_rows = _sweep(plan["drake"], plan["drake_ref"], drake)
    mj_ref, mj_rows = _sweep(plan["mujoco"], plan["mujoco_ref"], peer)
    d_best, m_best = fastest_within(drake_rows), fastest_within(mj_rows)
    result = {
        "duration_s": duration,
        "mujoco_version": mujoco.__version__,
        "drake": {"reference": drake_ref, "settings": drake_rows},
        "mujoco": {"reference": mj_ref, "settings": mj_rows},
        "drake_fastest_within_2pct": d_best
        and {"time_step": d_best["setting"], "wall_time": d_best["wall_time"]},
        "mujoco_fastest_within_2pct": m_best
        and {"timestep": m_best["setting"], "wall_time": m_best["wall_time"]},
        "converged_outputs_difference": {
            k: (drake_ref[k] - mj_ref[k]) / mj_ref[k] if mj_ref[k] else None for k in OUTPUTS
        },
    }
    if d_best and m_best:
        result["drake_over_mujoco_wall_time"] = d_best["wall_time"] / m_best["wall_time"]
    if not quick:
        result["targets"] = check(result)
    return result


PEER_AGREEMENT = 0.05  # relative: the two converged answers (README: 3.2, 3.3, 4.4 %)


def check(result: dict) -> dict:
    """Targets in full mode, recorded met or unmet (the run's numbers are kept either
    way): each simulator has a step within 2 % of its own finest (the criterion of the
    comparison), and the two converged answers, a second computation of the same model
    (both with the gearmotor since the peer has it: docs/performance.md), agree within
    5 % on every output. (The speed target, "at least as fast as MuJoCo", is a software
    timing and is reported, not asserted.)"""
    diff = result["converged_outputs_difference"]
    return {
        "drake_step_within_2pct": bool(result["drake_fastest_within_2pct"]),
        "mujoco_step_within_2pct": bool(result["mujoco_fastest_within_2pct"]),
        "peer_agreement_max": PEER_AGREEMENT,
        "peers_agree": all(v is not None and abs(v) < PEER_AGREEMENT for v in diff.values()),
    }
