"""A bend's direct turn at zero lean (kappa_u), measured with the lean held by an
oracle servo (station/lean_servo.py; docs/steering.md, "The bend's direct turn").

Each case rolls the hexagon down 10 deg from upright at 3.2 rad/s; the servo holds the
lean at `lean_deg` from the start; after 1 s the tumbling controller, open loop,
ramps one family's bend in at 30 deg/s and holds it (the steer map's protocol). Over
a window from `settle` s after the bend is in, `span` s long (0.5, 1.5 s: a servo-held
loop's turn grows without bound later, docs/steering.md):

- turn_rate_deg_s, speed (m/s), the turn per metre and per degree of bend
  (kappa_raw_deg_per_m_per_deg): the heading's change at the held lean;
- the servo's mean torque (N m, along the travel direction d; + raises the lean) and
  the heading rate that torque alone would give a free gyroscope, -tau / (H . n)
  (gyro_rate_deg_s, H the angular momentum about the CoM from Drake); the turn less
  it (kappa_corrected_deg_per_m_per_deg);
- the roll balance about the CoM along d, tau + M_contact . d + (H . n) r, which Euler's
  law makes ~0 in a steady turn (roll_balance_Nm, against the terms' size);
- kappa_moment_deg_per_m_per_deg: the bend's roll moment, -tau, as the curvature whose
  centrifugal moment m v^2 kappa h it equals (the curvature law's unit), per degree.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from cobra_drake.config.loading import config_from_tree
from cobra_drake.run.runner import Run
from cobra_drake.station.lean_servo import LeanHold, LeanServoConfig
from cobra_drake.studies import sweeps

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "balance_tumble.yaml"
START, RAMP = 1.0, 30.0  # s, deg/s: the bend from 1 s, ramped at 30 deg/s
# The steer map's open-loop protocol (studies/steer_map.py), from upright, no kicks.
OPEN_LOOP = [
    "kicks=[]",
    "steering.mode=open_loop",
    f"steering.start={START}",
    f"steering.u_rate_max_deg={RAMP}",
    "steering.u_max_deg=45.0",
    "steering.curvature_per_deg=0",
    "output.log_period=0.01",
]


def direct_turn_cases(rows, stiffness=(300.0,), settle: float = 0.5, span: float = 1.5):
    """Sweep cases, one per (family, bend_deg, lean_deg, initial tilt deg) in `rows` and
    servo stiffness kp (N m/rad; ki = 5 kp 1/s, kd = kp / 10 s) in `stiffness`; each
    runs until `settle` + `span` s after its bend is in (bend / 30 deg/s after the
    start)."""
    base = yaml.safe_load(SCENARIO.read_text())
    cases = []
    for family, bend, lean, tilt in rows:
        end = START + abs(bend) / RAMP + settle + span
        grid = {
            "steering.family": [family],
            "steering.bend_deg": [bend],
            "initial.lateral_tilt_deg": [tilt],
            "lean_hold_deg": [lean],
            "servo_kp": list(stiffness),
            "window": [[settle, span]],
        }
        overrides = [f"duration={end:.6g}", *OPEN_LOOP]
        cases += sweeps.make_cases(base, grid, "simulate", overrides, check_names=False)
    return cases


def run_direct_turn_case(case: dict) -> dict:
    """Runs one case (a sweeps case dict) and returns its record with the measured
    numbers (module docstring) as its result."""
    return sweeps.run_case(case, fn=_direct_turn_result)


def servo_config(kp: float, lean_deg: float) -> LeanServoConfig:
    """The servo at stiffness `kp` (N m/rad): ki = 5 kp (1/s), kd = kp / 10 (s)."""
    return LeanServoConfig(kp=kp, ki=5.0 * kp, kd=0.1 * kp, lean_deg=lean_deg)


def _direct_turn_result(case: dict) -> dict:
    params = dict(case["params"])
    lean, kp = params.pop("lean_hold_deg"), params.pop("servo_kp")
    settle, span = params.pop("window")
    config = config_from_tree(sweeps.case_tree({**case, "params": params}))
    config.output.recording = False
    config.output.figures = False
    run = Run(config, extra=[LeanHold(servo_config(kp, lean))], record=False)
    run.advance(config.duration)
    result = run.collect()
    plant = run.station.plant
    mass = plant.CalcTotalMass(plant.GetMyContextFromRoot(run.root), [run.station.instance])
    bend = config.steering.bend_deg
    t_in = config.steering.start + abs(bend) / RAMP
    out = direct_turn_numbers(result.timeseries, t_in + settle, t_in + settle + span, mass)
    for key in ("raw", "corrected", "moment"):
        per_m = out[f"{key}_deg_per_m"]
        out[f"kappa_{key}_deg_per_m_per_deg"] = per_m / bend if bend else math.nan
    # The heading's rate per metre over successive half seconds from the start: a
    # servo-held loop's turn grows (docs/steering.md).
    out["turn_per_m_by_half_second"] = turn_per_metre_by_interval(result.timeseries, 0.5)
    if result.error:
        out["error"] = result.error
    return sweeps.jsonable(out)


def turn_per_metre_by_interval(df, interval: float) -> list[float]:
    """The heading's change over the distance rolled (deg/m) in successive intervals
    of `interval` s."""
    t = df["t"].to_numpy()
    heading = df["heading_deg"].to_numpy()
    path = df[["path_x", "path_y"]].to_numpy()
    out = []
    for a in np.arange(0.0, t[-1] - interval + 1e-9, interval):
        k = np.flatnonzero((t >= a - 1e-9) & (t <= a + interval + 1e-9))
        distance = float(np.linalg.norm(np.diff(path[k], axis=0), axis=1).sum())
        out.append(float(heading[k[-1]] - heading[k[0]]) / distance if distance > 0 else 0.0)
    return out


def direct_turn_numbers(df, start: float, end: float, mass: float) -> dict:
    """The module docstring's numbers from a servo run's time series `df` (the steering
    and lean-servo columns), over `start` to `end` s; `mass` (kg) the loop's."""
    t = df["t"].to_numpy()
    rows = np.flatnonzero((t >= start - 1e-9) & (t <= end + 1e-9))
    a, b = rows[0], rows[-1]
    window = slice(a, b + 1)
    heading = np.radians(df["heading_deg"].to_numpy())
    path = df[["path_x", "path_y"]].to_numpy()
    distance = float(np.linalg.norm(np.diff(path[window], axis=0), axis=1).sum())
    duration = float(t[b] - t[a])
    r = (heading[b] - heading[a]) / duration  # rad/s
    v = distance / duration
    tau = float(df["servo_torque"].to_numpy()[window].mean())
    H = float(df["spin_momentum"].to_numpy()[window].mean())
    contact = float(df["contact_roll_moment"].to_numpy()[window].mean())
    height = float(df["com_height"].to_numpy()[window].mean())
    gyro = -tau / H  # rad/s
    return {
        "turn_rate_deg_s": math.degrees(r),
        "speed": v,
        "lean_mean_deg": float(df["lean_deg"].to_numpy()[window].mean()),
        "lean_rms_deg": float(np.sqrt(np.mean(df["lean_deg"].to_numpy()[window] ** 2))),
        "servo_torque_Nm": tau,
        "spin_momentum_Nms": H,
        "spin_inertia_kgm2": float(df["spin_inertia"].to_numpy()[window].mean()),
        "spin": float(df["spin"].to_numpy()[window].mean()),
        "gyro_rate_deg_s": math.degrees(gyro),
        "corrected_rate_deg_s": math.degrees(r - gyro),
        "raw_deg_per_m": math.degrees(r / v),
        "corrected_deg_per_m": math.degrees((r - gyro) / v),
        "moment_deg_per_m": math.degrees(-tau / (mass * v * v * height)),
        "contact_roll_moment_Nm": contact,
        "roll_balance_Nm": tau + contact + H * r,
        "roll_terms_Nm": max(abs(tau), abs(contact), abs(H * r)),
        "com_height_m": height,
    }
