"""Lateral stability study (README, "Lateral stability"): the paper's tumble leaning 2 deg
on every slope of the default grid, on Earth and on the Moon, 8 s from the scenario's
4 rad/s start (gearmotor, point contact, SAP 1 ms): per case the mean spin and the
lean's growth rate, and per gravity the measured boundary against the rolling-body law's
Omega_c. The sweep runs on local worker processes (one per core)."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO = REPO_ROOT / "scenarios" / "paper_tumble.yaml"

FULL = {"grid": "slope=4,8,10,12,14,16,20,24;gravity=earth,moon", "duration": 8.0}
QUICK = {"grid": "slope=12,16;gravity=earth", "duration": 2.0}
LEAN_DEG = 2.0
BOUNDARY_BAND = (1.0, 1.6)  # Earth's boundary / Omega_c (the README's and the test's band)


def run(quick: bool = False) -> dict:
    from cobra_drake.config import read_tree
    from cobra_drake.studies import sweeps
    from cobra_drake.studies.stability import run_stability

    plan = QUICK if quick else FULL
    base = read_tree(SCENARIO)
    with tempfile.TemporaryDirectory() as tmp:
        table, found, failed = run_stability(
            base,
            sweeps.parse_grid([plan["grid"]]),
            Path(tmp),
            lean_deg=LEAN_DEG,
            duration=plan["duration"],
            workers=1 if quick else None,
        )
    cases = [
        {
            "slope_deg": float(r["slope_deg"]),
            "gravity_m_s2": float(r["gravity_m_s2"]),
            "spin_in_lean_window_rad_s": _finite(r["spin_in_lean_window"]),
            "lean_growth_rate_1_s": _finite(r["lean_growth_rate"]),
            "toppled": bool(r["toppled"]),
            "omega_c_rad_s": float(r["omega_c"]),
        }
        for _, r in table.sort_values(["gravity_m_s2", "slope_deg"]).iterrows()
    ]
    out = {
        "settings": {
            "scenario": "paper_tumble.yaml",
            "grid": plan["grid"],
            "lean_deg": LEAN_DEG,
            "duration_s": plan["duration"],
        },
        "failed_cases": int(failed),
        "cases": cases,
        "boundaries": [{k: _finite(v) for k, v in b.items()} for b in found],
    }
    if not quick:
        check(out)
    return out


def _finite(value):
    value = float(value)
    return value if math.isfinite(value) else None


def check(out: dict) -> None:
    """The study's conclusions (README, Lateral stability), asserted in full mode: every
    case ran; on Earth the lean grows on 10 deg and decays on 24 deg, and the boundary
    lies within 1.0 to 1.6 Omega_c."""
    assert out["failed_cases"] == 0, out["failed_cases"]
    earth = {c["slope_deg"]: c for c in out["cases"] if abs(c["gravity_m_s2"] - 9.81) < 1e-9}
    assert earth[10.0]["lean_growth_rate_1_s"] > 0, earth[10.0]
    assert earth[24.0]["lean_growth_rate_1_s"] < 0, earth[24.0]
    (boundary,) = [b for b in out["boundaries"] if abs(b["gravity"] - 9.81) < 1e-9]
    assert boundary["ratio"] is not None, boundary
    assert BOUNDARY_BAND[0] < boundary["ratio"] < BOUNDARY_BAND[1], boundary
