"""Where Drake and the MuJoCo peer part ways with the gearmotor (docs/performance.md,
"The MuJoCo peer with the gearmotor"): the paper scenario for 10 s in both,

- one gearmotor part at a time, 1 ms in both;
- the full gearmotor in Drake under its three contact formulations (SAP, the default;
  "similar"; the continuous CENIC), each near convergence;
- MuJoCo's contact time constant from 2 to 20 ms.

    python benchmarks/mujoco_parts.py [OUT.json]   (default results/mujoco_parts.json)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from convergence import drake_outputs, paper_config  # noqa: E402
from mujoco_peer import simulate_mujoco  # noqa: E402

import cobra_drake.robot.model_mjcf as mjcf  # noqa: E402

KEYS = ("downhill_distance", "mean_spin_rate", "peak_normal_L10_5ms", "wall_time")
PARTS = {
    "bare clamp": ["model.actuator.preset=clamp"],
    "back EMF and friction, no rotor": ["model.actuator.rotor_inertia=0"],
    "full gearmotor": [],
    "full gearmotor, no friction": ["model.actuator.coulomb_friction=0"],
}
DRAKE_SOLVERS = {
    "SAP 0.2 ms": ["integrator.time_step=0.0002"],
    "similar 0.2 ms": [
        "integrator.time_step=0.0002",
        "integrator.discrete_contact_approximation=similar",
    ],
    "CENIC accuracy 1e-4": ["integrator.scheme=cenic", "integrator.accuracy=1e-4"],
    "CENIC accuracy 1e-5": ["integrator.scheme=cenic", "integrator.accuracy=1e-5"],
}


def _pick(out: dict) -> dict:
    return {k: out[k] for k in KEYS if k in out}


def run(duration: float = 10.0) -> dict:
    parts = {}
    for name, overrides in PARTS.items():
        drake = drake_outputs(paper_config(duration, overrides + ["integrator.time_step=0.001"]))
        peer = simulate_mujoco(paper_config(duration, overrides), 1e-3)
        parts[name] = {"drake_1ms": _pick(drake), "mujoco_1ms": _pick(peer)}
        print(name, parts[name], flush=True)
    solvers = {}
    for name, overrides in DRAKE_SOLVERS.items():
        solvers[name] = _pick(drake_outputs(paper_config(duration, overrides)))
        print(name, solvers[name], flush=True)
    timeconst = {}
    original = mjcf.generate_mjcf
    import mujoco_peer

    try:
        for tc in (0.002, 0.005, 0.01, 0.02):
            mujoco_peer.generate_mjcf = lambda c, timestep, tc=tc: original(
                c, timestep=timestep, contact_timeconst=tc
            )
            timeconst[f"{tc * 1e3:g} ms"] = _pick(simulate_mujoco(paper_config(duration), 1e-3))
    finally:
        mujoco_peer.generate_mjcf = original
    return {
        "duration_s": duration,
        "parts": parts,
        "drake_solvers": solvers,
        "mujoco_contact_timeconst": timeconst,
    }


if __name__ == "__main__":
    from run_all import timed_record

    out = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "results" / "mujoco_parts.json"
    record = timed_record("mujoco_parts", run, script="benchmarks/mujoco_parts.py")
    out.write_text(json.dumps(record, indent=2) + "\n")
