"""The symbolic energy/momentum layer: generation time of the compact full-chain form,
time per call, accuracy against the plant; the fixed-posture and ToSymbolic routes; and
the naive ToSymbolic full-chain K for comparison. Targets (issue 3): generation < 60 s,
one call < 1 ms."""

from __future__ import annotations

import time

import numpy as np


def run(quick: bool = False) -> dict:
    import pydrake.symbolic as sym

    from cobra_drake.analysis import energy, energy_checks, energy_report

    start = time.perf_counter()
    c = energy.cobra()
    setup = time.perf_counter() - start
    repeats = 1 if quick else 5
    gens = []
    for _ in range(repeats):
        g = energy.generate_chain(c)
        gens.append(g.generation_time)
    rng = np.random.default_rng(0)
    context = energy_checks.random_state(c, rng)
    q, v = c.plant.GetPositions(context), c.plant.GetVelocities(context)
    calls = 20 if quick else 500
    per_call = {
        name: energy_report.time_per_call(
            g.functions[name], q, v, calls=calls, repeats=3 if quick else 7
        )
        for name in ("energy_momentum", "drake", "com")
    }
    x = c.plant.GetPositionsAndVelocities(context)

    def plant_call_fn():  # setting the state invalidates Drake's cache, as a new state would
        c.plant.SetPositionsAndVelocities(context, x)
        p = c.plant.CalcCenterOfMassPositionInWorld(context)
        return (
            c.plant.CalcKineticEnergy(context),
            c.plant.CalcSpatialMomentumInWorldAboutPoint(context, p),
        )

    plant_call = energy_report.time_per_call(plant_call_fn, calls=calls)
    start = time.perf_counter()
    report = energy_checks.energy_checks(c, g, samples=3 if quick else 100, seed=1)
    checks_s = time.perf_counter() - start
    # Invariant (quick and full): the generated chain agrees with Drake's plant.
    assert report["all_passed"], [ch["name"] for ch in report["checks"] if not ch["passed"]]
    start = time.perf_counter()
    fixed = energy.fixed_posture_expressions(c.data, c.posture)
    fixed_s = time.perf_counter() - start
    K_ts, _, _, ts = energy.tosymbolic_energy(c)
    results = {
        "setup_plant_and_posture_s": setup,
        "full_chain": {
            "generation_s_median": float(np.median(gens)),
            "generation_target_s": 60.0,
            "assignments": g.assignments,
            "source_chars": {k: len(s) for k, s in g.sources.items()},
            "call_ms": {k: 1e3 * t for k, t in per_call.items()},
            "call_target_ms": 1.0,
            "numeric_plant_K_com_sigma_call_ms": 1e3 * plant_call,
        },
        "checks": {
            "count": len(report["checks"]),
            "all_passed": report["all_passed"],
            "worst_relative_error": max(ch["worst_error"] for ch in report["checks"]),
            "samples_per_family": 3 if quick else 100,
            "time_s": checks_s,
        },
        "fixed_posture": {
            "build_s": fixed_s,
            "K_chars_tidy": len(str(energy.tidy(fixed.K))),
            "K_rigid_chars_tidy": len(str(energy.tidy(fixed.K_rigid))),
        },
        "tosymbolic_fixed_posture": {
            "K_build_s": ts["build_s"],
            "hessian_s": ts["hessian_s"],
            "K_chars": ts["K_string_chars"],
            "K_chars_tidy": len(str(energy.tidy(K_ts))),
        },
    }
    if not quick:
        # The naive route: Drake's symbolic plant with every q and v symbolic.
        plant = c.plant.ToSymbolic()
        ctx = plant.CreateDefaultContext()
        qs = sym.MakeVectorVariable(c.plant.num_positions(), "q")
        vs = sym.MakeVectorVariable(c.plant.num_velocities(), "v")
        plant.SetPositions(ctx, qs)
        plant.SetVelocities(ctx, vs)
        start = time.perf_counter()
        K = plant.CalcKineticEnergy(ctx)
        build = time.perf_counter() - start
        start = time.perf_counter()
        chars = len(str(K))
        to_str = time.perf_counter() - start
        env = dict(zip(qs, q))
        env.update(zip(vs, v))
        start = time.perf_counter()
        value = K.Evaluate(env)
        evaluate = time.perf_counter() - start
        results["naive_tosymbolic_full_chain_K"] = {
            "build_s": build,
            "string_chars": chars,
            "to_string_s": to_str,
            "one_evaluate_s": evaluate,
            "agrees_with_plant": bool(
                abs(value - c.plant.CalcKineticEnergy(context)) < 1e-9 * value
            ),
        }
    return results


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
