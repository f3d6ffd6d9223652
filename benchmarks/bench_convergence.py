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
        default = next((r for r in rows if (r["scheme"], r["setting"]) == ("discrete", 1e-3)), None)
        results["models"][model] = {
            "reference": {"scheme": ref_scheme, "setting": ref_value, **reference},
            "settings": rows,
            "default_within_tolerance": (
                None
                if default is None or default["relative_error"] is None
                else max(default["relative_error"].values()) <= results["tolerance"]
            ),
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
    """What the docs conclude (Benchmarks, Convergence), in full mode: some point-contact
    setting has every output within 2 % of the 0.1 ms reference, and it is a SAP step;
    SAP converges: from 5 ms to 0.5 ms every halving (or more) of the step lowers the
    error of every output. Whether the default step (SAP 1 ms) is within 2 % is recorded
    (`default_within_tolerance`), not asserted: with the gearmotor it is not (the 5 ms
    impact is 2.3 % off; it was within 2 % under the bare clamp)."""
    point = results["models"]["point"]
    best = point["fastest_within_tolerance"]
    assert best is not None, "no point-contact setting within 2 %"
    assert best["scheme"] == "discrete", best
    sap = sorted(
        (r for r in point["settings"] if r["scheme"] == "discrete" and r["setting"] <= 5e-3),
        key=lambda r: -r["setting"],
    )
    assert all(r["error"] is None for r in sap), sap
    for coarse, fine in zip(sap, sap[1:]):
        for output, error in fine["relative_error"].items():
            assert error < coarse["relative_error"][output], (output, coarse, fine)
