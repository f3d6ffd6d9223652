"""Convergence of the paper scenario under each contact model and integrator setting
against a fine reference; names the fastest setting within 2 % on every output."""

from __future__ import annotations

from convergence import drake_outputs, fastest_within, paper_config, relative_errors

FULL = {
    "duration": 10.0,
    "point": {
        "discrete": [1e-2, 5e-3, 2e-3, 1e-3, 5e-4],
        "cenic": [1e-1, 1e-2, 1e-3],
        "reference": ("discrete", 1e-4),
    },
    "hydroelastic": {
        "discrete": [5e-3, 2e-3, 1e-3, 5e-4],
        "cenic": [],
        "reference": ("discrete", 2e-4),
    },
}
QUICK = {
    "duration": 0.4,
    "point": {"discrete": [2e-3], "cenic": [1e-2], "reference": ("discrete", 1e-3)},
    "hydroelastic": {"discrete": [2e-3], "cenic": [], "reference": ("discrete", 1e-3)},
}


def _config(duration, model, scheme, value):
    setting = (
        f"integrator.time_step={value}" if scheme == "discrete" else f"integrator.accuracy={value}"
    )
    return paper_config(
        duration, [f"contact.model={model}", f"integrator.scheme={scheme}", setting]
    )


def run(quick: bool = False) -> dict:
    plan = QUICK if quick else FULL
    results = {"duration_s": plan["duration"], "tolerance": 0.02, "models": {}}
    for model in ("point", "hydroelastic"):
        spec = plan[model]
        ref_scheme, ref_value = spec["reference"]
        reference = drake_outputs(_config(plan["duration"], model, ref_scheme, ref_value))
        rows = []
        for scheme in ("discrete", "cenic"):
            for value in spec[scheme]:
                out = drake_outputs(_config(plan["duration"], model, scheme, value))
                out.update(
                    scheme=scheme,
                    setting=value,
                    relative_error=(
                        relative_errors(out, reference) if out["error"] is None else None
                    ),
                )
                rows.append(out)
                print(f"  {model} {scheme} {value}: {out}", flush=True)
        best = fastest_within(rows)
        results["models"][model] = {
            "reference": {"scheme": ref_scheme, "setting": ref_value, **reference},
            "settings": rows,
            "fastest_within_tolerance": (
                None
                if best is None
                else {
                    "scheme": best["scheme"],
                    "setting": best["setting"],
                    "wall_time": best["wall_time"],
                }
            ),
        }
    if not quick:
        check(results)
    return results


def check(results: dict) -> None:
    """The benchmark's target (README, Benchmarks): SAP at 1 ms, the default, is the
    fastest point-contact setting with every output within 2 % of the 0.1 ms reference."""
    point = results["models"]["point"]
    best = point["fastest_within_tolerance"]
    assert best is not None, "no point-contact setting within 2 %"
    assert (best["scheme"], best["setting"]) == ("discrete", 1e-3), best
    default = next(
        r for r in point["settings"] if (r["scheme"], r["setting"]) == ("discrete", 1e-3)
    )
    assert max(default["relative_error"].values()) <= results["tolerance"], default
