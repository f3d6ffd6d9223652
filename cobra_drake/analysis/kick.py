"""The paper's kick: the moment and force that tilt the spinning loop's axis.

The loop, rigid in its tumbling posture, spins at `spin` rad/s about its normal n. Its
axis tilts by theta(t) = tilt / (1 + exp(-k (t - t0))) about a fixed axis e (perpendicular
to n) while the CoM stays put. Along this prescribed motion

    R_WH(t) = R_e(theta) R_n0(spin t) R_WH(0),   w(t) = theta' e + spin R_e(theta) n0,

the angular momentum about the CoM is sigma(t) = R_WH sigma_cm_H(R_WH^T w) with
sigma_cm_H the fixed-posture momentum expression of `energy.py`, and the required moment
is M = d sigma / dt, differentiated symbolically in t (forward mode on a tape) and
generated as vectorized numpy code. The kick force is F = |M| / lever arm.

World frame of the kick: the loop stands upright on `resting_side` (default 3, modules
L6-L7, as in the scenarios): z up (from that side's centre to the CoM), y along the loop
normal n0, x = y x z the direction it rolls. `tilt_about="travel"` tilts the axis about x
(the loop leans sideways: the topple direction); "vertical" turns it about z (steering).

Lever arm. The kick is applied at the top of the loop (the highest point of the module
shells): `lever="com"` uses the top's height above the CoM (a free loop); `"contact"`
its height above the ground contact (a loop rolling on the ground, pivoting on the
contact). Either way F is the force that, perpendicular to the lever arm, gives a
moment of magnitude |M|. The dominant (gyroscopic) part of M is spin I_n theta' along
e x n, not along e: to lean a spinning loop one must push it as if to steer it.

Units: s, rad (tilt in degrees where named _deg), N, N m, kg m^2.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np
from pydrake.symbolic import Expression, Variable, cos, sin, tanh

from cobra_drake import constants as C
from cobra_drake.analysis.symbolic import (
    Tape,
    axis_rotation,
    compile_source,
    python_source,
    quiet,
)
from cobra_drake.config import ModelConfig
from cobra_drake.config.loading import config_from_key, config_key
from cobra_drake.errors import ConfigError

TILT_AXES = ("travel", "vertical")
LEVERS = ("com", "contact")
# The tilt axes in the kick's world frame, and the loop normal at t = 0.
TILT_VECTORS = {"travel": np.array([1.0, 0.0, 0.0]), "vertical": np.array([0.0, 0.0, 1.0])}
LOOP_NORMAL_0 = np.array([0.0, 1.0, 0.0])


@dataclass
class KickSettings:
    """The prescribed tilt and how the force is reported."""

    spin: float = C.PAPER_SPIN_RATE  # rad/s about the loop normal (sign: direction)
    tilt_deg: float = C.PAPER_TILT_DEG  # deg, total tilt Delta, in (0, 90)
    k: list[float] = field(default_factory=lambda: list(C.KICK_GROWTH_RATES))  # 1/s
    t0: float = C.PAPER_SIGMOID_T0  # s, inflection of the sigmoid
    duration: float = 2.0 * C.PAPER_SIGMOID_T0  # s, the analysis window [0, duration]
    dt: float = 5e-4  # s, time grid of kick.csv
    tilt_about: str = "travel"  # "travel" (lean) or "vertical" (steer)
    lever: str = "com"  # "com" or "contact"
    resting_side: int = 3  # 1..6, the side on the ground (defines "top" and "up")


def validate(s: KickSettings) -> None:
    """Raises ConfigError naming the argument (CLI flag) that is impossible."""

    def require(ok, message):
        if not ok:
            raise ConfigError(message)

    numbers = {
        "spin (--spin)": s.spin,
        "tilt_deg (--tilt-deg)": s.tilt_deg,
        "t0 (--t0)": s.t0,
        "duration (--duration)": s.duration,
        "dt (--dt)": s.dt,
    }
    for name, value in numbers.items():
        require(
            isinstance(value, (int, float)) and math.isfinite(value),
            f"{name}: must be a finite number, got {value!r}",
        )
    require(
        s.spin != 0,
        "spin (--spin): the spin rate must be nonzero (rad/s; the sign "
        "gives the direction), got 0; without spin there is no kick to "
        "compute from the angular momentum",
    )
    require(0 < s.tilt_deg < 90, f"tilt_deg (--tilt-deg): must be in (0, 90) deg, got {s.tilt_deg}")
    require(len(s.k) > 0, "k (--k): give at least one growth rate (1/s)")
    for value in s.k:
        require(
            isinstance(value, (int, float)) and math.isfinite(value) and value > 0,
            f"k (--k): growth rates must be finite and > 0 (1/s), got {value!r}",
        )
    require(s.t0 >= 0, f"t0 (--t0): must be >= 0 s, got {s.t0}")
    require(s.duration > 0, f"duration (--duration): must be > 0 s, got {s.duration}")
    require(0 < s.dt <= s.duration / 10, f"dt (--dt): must be in (0, duration/10] s, got {s.dt}")
    require(
        s.tilt_about in TILT_AXES,
        f"tilt_about (--tilt-about): unknown '{s.tilt_about}' (choose from {', '.join(TILT_AXES)})",
    )
    require(
        s.lever in LEVERS, f"lever (--lever): unknown '{s.lever}' (choose from {', '.join(LEVERS)})"
    )
    require(
        isinstance(s.resting_side, int) and 1 <= s.resting_side <= 6,
        f"resting_side (--resting-side): must be 1..6, got {s.resting_side}",
    )


def parse_rates(text: str) -> list[float]:
    """'1,2,5' -> [1.0, 2.0, 5.0]; ConfigError naming --k otherwise."""
    try:
        rates = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(
            f"k (--k): expected comma-separated numbers (1/s), got '{text}'"
        ) from None
    return rates


# ------------------------------------------------------------------ the loop


@dataclass
class Loop:
    """The rigid loop in its posture, in the kick's world frame at t = 0."""

    R_WH0: np.ndarray  # head orientation at t = 0
    com_H: np.ndarray  # CoM in the head frame, m
    inertia_H: np.ndarray  # locked inertia about the CoM, H components, kg m^2
    normal_H: np.ndarray  # loop normal n in H (loop_normal's orientation)
    top: float  # m, height of the top of the shells above the CoM
    bottom: float  # m, depth of the lowest shell point below the CoM (> 0)
    mass: float  # kg
    sigma_H: list  # fixed-posture sigma_cm_H expressions (in w, qd)
    w_vars: list  # their angular-velocity variables
    qd_vars: list

    @property
    def inertia_W0(self) -> np.ndarray:
        return self.R_WH0 @ self.inertia_H @ self.R_WH0.T


def _side_modules(side: int) -> tuple[int, int]:
    """0-based module indices of hexagon side 1..6: (L2,L3), ..., (L10,L11), (L12,L1)."""
    return (2 * side - 1, 2 * side) if side < 6 else (11, 0)


def make_loop(model: ModelConfig | None = None, resting_side: int = 3) -> Loop:
    """The loop from the fixed-posture symbolic expressions (inertia, CoM) and the
    plant's module poses (shell extents for the lever arm)."""
    from cobra_drake.analysis.energy import cobra, fixed_posture_expressions
    from cobra_drake.kinematics import loop_normal
    from cobra_drake.robot.model import modules

    c = cobra(model)
    fixed = fixed_posture_expressions(c.data, c.posture)
    ups = fixed.upsilon_H
    n = loop_normal(ups)
    a, b = _side_modules(resting_side)
    up = -(ups[a] + ups[b]) / 2
    up -= (up @ n) * n
    up /= np.linalg.norm(up)
    forward = np.cross(n, up)
    R_WH0 = np.vstack([forward, n, up])  # rows: H components of world x, y, z
    context = c.context_at()
    heights_top, heights_bottom = [], []
    for body, mod, ell in zip(c.bodies, modules(c.model), ups):
        axis = c.plant.EvalBodyPoseInWorld(context, body).rotation().matrix()[:, 2]
        along = abs(axis @ up)
        reach = mod.length / 2 * along + mod.diameter / 2 * math.sqrt(max(0.0, 1 - along**2))
        heights_top.append(ell @ up + reach)
        heights_bottom.append(-(ell @ up) + reach)
    return Loop(
        R_WH0,
        fixed.com_H,
        fixed.locked_inertia_H,
        n,
        float(max(heights_top)),
        float(max(heights_bottom)),
        fixed.mass,
        list(fixed.sigma_cm_H),
        fixed.w,
        fixed.qd,
    )


def lever_arm(loop: Loop, lever: str) -> float:
    """m: from the CoM ("com") or the ground contact ("contact") to the top."""
    return float(loop.top if lever == "com" else loop.top + loop.bottom)


# ------------------------------------------------------------------ the moment

_OUTPUTS = ("theta", "theta_dot", "theta_ddot", "w", "w_dot", "sigma", "moment", "R")


@dataclass
class KickFunction:
    """The generated M(t): `__call__(t, k, spin, tilt_rad, t0)` returns a dict of
    arrays over t: theta, theta_dot, theta_ddot (rad, /s, /s^2), w and w_dot (3, world),
    sigma (3, N m s), moment (3, N m), R (3x3, R_WH)."""

    source: str
    function: object
    layout: dict
    tilt_about: str
    scalar: object = None  # the same compiled with math: fast for one t at a time

    def moment_at(self, t: float, k, spin, tilt, t0) -> np.ndarray:
        """M(t) (3, N m) for one time, without numpy overhead (for simulations)."""
        start = self.layout["moment"][0]
        return np.array(self.scalar((t, k, spin, tilt, t0))[start : start + 3], dtype=float)

    def __call__(self, t, k, spin, tilt, t0) -> dict:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        flat = [
            np.broadcast_to(np.asarray(x, float), t.shape)
            for x in self.function((t, k, spin, tilt, t0))
        ]
        out = {}
        for key, (start, shape) in self.layout.items():
            size = int(np.prod(shape)) if shape else 1
            block = np.array(flat[start : start + size])
            out[key] = block.reshape(shape + t.shape) if shape else block[0]
        return out


@quiet
def kick_function(loop: Loop, tilt_about: str) -> KickFunction:
    """Builds sigma(t) along the prescribed motion from the fixed-posture momentum
    expressions, differentiates it in t through the tape, and compiles it (numpy)."""
    t, k, spin, tilt, t0 = (Variable(n) for n in ("t", "k", "spin", "tilt", "t0"))
    e = TILT_VECTORS[tilt_about]
    tape = Tape()
    # s = 1 / (1 + exp(-k (t - t0))) written with tanh, and its derivative in s itself:
    # bounded for any k and t (differentiating exp overflows for k (t0 - t) > ~170).
    sig = tape.let_with_partials(
        "s", 0.5 + 0.5 * tanh(0.5 * k * (t - t0)), lambda s_: {t: k * s_ * (1 - s_)}
    )
    theta = tape.let("th", tilt * sig)
    theta_dot = tape.derivatives([theta], [t], name="thd")[0, 0]
    Re = tape.vec("Re", axis_rotation(e, tape.let("ct", cos(theta)), tape.let("st", sin(theta))))
    phi = spin * t
    Rn = axis_rotation(LOOP_NORMAL_0, tape.let("cp", cos(phi)), tape.let("sp", sin(phi)))
    R = tape.vec("R", Re @ Rn @ loop.R_WH0)
    n_W = Re @ LOOP_NORMAL_0
    w = tape.vec("w", [theta_dot * e[i] + spin * n_W[i] for i in range(3)])
    w_H = tape.vec("wH", R.T @ w)
    subs = {x: wh for x, wh in zip(loop.w_vars, w_H)}
    subs.update({x: Expression(0.0) for x in loop.qd_vars})  # rigid loop: joints still
    sigma_H = tape.vec("sH", [s.Substitute(subs) for s in loop.sigma_H])
    sigma = tape.vec("sig", R @ sigma_H)
    # One forward-mode pass in t for everything still needed.
    d = tape.derivatives([theta_dot, *sigma, *w], [t], name="dt")[:, 0]
    theta_ddot, moment, w_dot = d[0], d[1:4], d[4:7]
    outputs = {
        "theta": theta,
        "theta_dot": theta_dot,
        "theta_ddot": theta_ddot,
        "w": w,
        "w_dot": w_dot,
        "sigma": sigma,
        "moment": moment,
        "R": R,
    }
    flat, layout = [], {}
    for key in _OUTPUTS:
        arr = np.asarray(outputs[key], dtype=object)
        layout[key] = (len(flat), arr.shape)
        flat.extend(np.ravel(arr))
    source = python_source(
        tape,
        "kick",
        {"args": [t, k, spin, tilt, t0]},
        flat,
        "The kick's prescribed motion, momentum and moment.",
    )
    return KickFunction(
        source,
        compile_source(source, "kick", vectorized=True),
        layout,
        tilt_about,
        compile_source(source, "kick"),
    )


@lru_cache(maxsize=8)
def _cached(model_key, resting_side: int, tilt_about: str):
    model = None if model_key is None else config_from_key(model_key, ModelConfig)
    loop = make_loop(model, resting_side)
    return loop, kick_function(loop, tilt_about)


def _model_key(model):
    if model is None or model == ModelConfig():
        return None
    return config_key(model)


def loop_and_function(model: ModelConfig | None, settings: KickSettings):
    """The (cached) loop and generated kick function for a model and settings."""
    loop, fn = _cached(_model_key(model), settings.resting_side, settings.tilt_about)
    return loop, fn


def _peak(fn, k, settings, t_grid, magnitude):
    """Time (s) and value (N m) of the largest |M| on the grid, refined by two rounds of
    dense sampling around the best point (about 1e-8 s)."""
    args = (k, settings.spin, math.radians(settings.tilt_deg), settings.t0)
    i = int(np.argmax(magnitude))
    t_best, m_best = float(t_grid[i]), float(magnitude[i])
    half = settings.dt
    for _ in range(2):
        t = np.clip(np.linspace(t_best - half, t_best + half, 201), 0.0, settings.duration)
        m = np.linalg.norm(fn(t, *args)["moment"], axis=0)
        j = int(np.argmax(m))
        if m[j] >= m_best:
            t_best, m_best = float(t[j]), float(m[j])
        half /= 100.0
    return t_best, m_best


@dataclass
class KickResult:
    """What `kick_analysis` computed. `table` has the columns of kick.csv."""

    settings: KickSettings
    table: object  # pandas DataFrame
    summary: dict
    loop: Loop = field(repr=False)
    function: KickFunction = field(repr=False)


def kick_analysis(
    settings: KickSettings | None = None, model: ModelConfig | None = None
) -> KickResult:
    """The moment and kick force over time for each growth rate k."""
    import pandas as pd

    settings = settings or KickSettings()
    validate(settings)
    loop, fn = loop_and_function(model, settings)
    arm = lever_arm(loop, settings.lever)
    t = np.arange(0.0, settings.duration + 0.5 * settings.dt, settings.dt)
    tilt = math.radians(settings.tilt_deg)
    rows, per_k = [], []
    for k in settings.k:
        out = fn(t, k, settings.spin, tilt, settings.t0)
        M = out["moment"]
        magnitude = np.linalg.norm(M, axis=0)
        t_peak, M_peak = _peak(fn, k, settings, t, magnitude)
        rows.append(
            pd.DataFrame(
                {
                    "t": t,
                    "k": k,
                    "theta_deg": np.degrees(out["theta"]),
                    "moment_x": M[0],
                    "moment_y": M[1],
                    "moment_z": M[2],
                    "moment": magnitude,
                    "force": magnitude / arm,
                }
            )
        )
        per_k.append(
            {
                "k": k,
                "peak_moment": M_peak,
                "peak_force": M_peak / arm,
                "t_peak": t_peak,
                "gyroscopic_estimate_force": gyroscopic_peak(loop, settings, k) / arm,
            }
        )
    I_n = float(loop.normal_H @ loop.inertia_H @ loop.normal_H)
    e_H = loop.R_WH0.T @ TILT_VECTORS[settings.tilt_about]
    summary = {
        "settings": asdict(settings),
        "lever_arm": {
            "choice": settings.lever,
            "length_m": arm,
            "application_point": "top of the loop (highest point of the module "
            "shells, loop standing on side "
            f"{settings.resting_side})",
            "about": "the CoM"
            if settings.lever == "com"
            else "the ground contact point (lowest shell point)",
            "top_above_com_m": loop.top,
            "contact_below_com_m": loop.bottom,
        },
        "tilt_axis": {
            "choice": settings.tilt_about,
            "world": TILT_VECTORS[settings.tilt_about].tolist(),
            "meaning": "x: rolling direction (the loop leans)"
            if settings.tilt_about == "travel"
            else "z: vertical (the loop steers)",
        },
        "inertia": {
            "locked_inertia_about_com_H_kg_m2": loop.inertia_H.tolist(),
            "principal_moments_kg_m2": np.linalg.eigvalsh(loop.inertia_H).tolist(),
            "about_spin_axis_kg_m2": I_n,
            "about_tilt_axis_at_t0_kg_m2": float(e_H @ loop.inertia_H @ e_H),
            "mass_kg": loop.mass,
        },
        "per_k": per_k,
        "units": {
            "t": "s",
            "k": "1/s",
            "theta_deg": "deg",
            "moment_*": "N m (about the CoM, world frame of the kick)",
            "moment": "N m",
            "force": "N",
        },
    }
    return KickResult(settings, pd.concat(rows, ignore_index=True), summary, loop, fn)


def sigmoid_derivative_peaks(k: float, tilt: float) -> tuple[float, float]:
    """(max theta', max |theta''|) of theta = tilt / (1 + exp(-k (t - t0)))."""
    return tilt * k / 4.0, tilt * k * k / (6.0 * math.sqrt(3.0))


def gyroscopic_peak(loop: Loop, settings: KickSettings, k: float) -> float:
    """|spin| I_n max(theta') (N m): the gyroscopic moment at the inflection, where
    theta'' = 0. Exact there to first order in the tilt for a loop with isotropic
    in-plane inertia."""
    I_n = float(loop.normal_H @ loop.inertia_H @ loop.normal_H)
    max_rate = sigmoid_derivative_peaks(k, math.radians(settings.tilt_deg))[0]
    return abs(settings.spin) * I_n * max_rate


def first_order_peak(loop: Loop, settings: KickSettings, k: float, samples: int = 20001) -> float:
    """max_t |tilt (spin I_n s'(t) u + I_e s''(t) e)|, u = e x n (N m): the moment to
    first order in the tilt, for isotropic in-plane inertia I_e (the mean of the two
    in-plane moments). A closed-form theory independent of the symbolic layer."""
    n = loop.normal_H
    I = loop.inertia_H
    I_n = float(n @ I @ n)
    I_e = (np.trace(I) - I_n) / 2.0
    tilt = math.radians(settings.tilt_deg)
    x = np.linspace(-12, 12, samples)  # k (t - t0)
    s = 1 / (1 + np.exp(-x))
    ds, dds = k * s * (1 - s), k * k * s * (1 - s) * (1 - 2 * s)
    return float(np.max(tilt * np.hypot(abs(settings.spin) * I_n * ds, I_e * dds)))
