"""The scenario schema: typed dataclasses, one per group of fields, each with its own
`validate(prefix)` that raises ConfigError naming the first impossible field.

Units are SI (m, kg, s, N, rad) unless a field name ends in `_deg`. Loading from YAML
and `--set` overrides are in `cobra_drake.config.loading`; the mapping onto Drake's own
config structs is `cobra_drake.config.drake`.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the real type hints.
import dataclasses as dc
import math

from cobra_drake import constants as C
from cobra_drake.errors import ConfigError

CONTACT_MODELS = ("point", "hydroelastic", "paper")
SCHEMES = ("discrete", "cenic")
PULSE_SHAPES = ("half_sine", "constant")
MODULES = tuple(f"L{j:02d}" for j in range(1, C.N_MODULES + 1))


def require(condition: bool, message: str) -> None:
    """Raises ConfigError(message) unless `condition`."""
    if not condition:
        raise ConfigError(message)


def finite_fields(obj, prefix: str = "") -> None:
    """Raises ConfigError for the first NaN or infinite float in a config (recursively)."""
    for f in dc.fields(obj):
        value = getattr(obj, f.name)
        name = f"{prefix}{f.name}"
        if dc.is_dataclass(value):
            finite_fields(value, f"{name}.")
        elif isinstance(value, list):
            for i, v in enumerate(value):
                if dc.is_dataclass(v):
                    finite_fields(v, f"{name}[{i}].")
                elif isinstance(v, float):
                    require(math.isfinite(v), f"{name}[{i}]: must be finite, got {v}")
        elif isinstance(value, float):
            require(math.isfinite(value), f"{name}: must be finite, got {value}")


def check_gain_rate(gain: float, rate: float, prefix: str = "observer.") -> None:
    """Raises ConfigError unless an observer's gain (1/s) and rate (Hz) are finite and
    > 0 (the observers' configs and the observer systems themselves)."""
    for name, value, unit in (("gain", gain, "1/s"), ("rate", rate, "Hz")):
        require(
            isinstance(value, (int, float)) and math.isfinite(value) and value > 0,
            f"{prefix}{name}: must be > 0 {unit} and finite, got {value!r}",
        )


def check_pulse(shape: str, direction: list[float], module: str, prefix: str, side: int) -> None:
    """The checks a kick and the topple search's kick share: shape, direction, side,
    module."""
    require(
        shape in PULSE_SHAPES,
        f"{prefix}shape: unknown '{shape}' (choose from {', '.join(PULSE_SHAPES)})",
    )
    require(
        len(direction) in (0, 3),
        f"{prefix}direction: expected [] (the loop normal) or 3 world components, got {direction}",
    )
    if direction:
        require(any(v != 0 for v in direction), f"{prefix}direction: must not be zero")
    require(
        side in (1, -1),
        f"{prefix}side: must be 1 (along the direction) or -1 (against it), got {side!r}",
    )
    require(
        module == "top" or module in MODULES,
        f"{prefix}module: unknown '{module}' (choose top or L01..L12)",
    )


ACTUATOR_DRIVES = ("voltage", "current")


@dc.dataclass
class ActuatorConfig:
    """The joints' gearmotors (docs/actuators.md). The stall torque is
    `model.effort_limit`. `preset` fills every field not given: "xh540" (these defaults:
    the Dynamixel XH540-W270 at 12 V, published numbers and documented estimates) or
    "clamp" (a bare torque source clamped at the effort limit, nothing behind it: the
    model before issue 13)."""

    preset: str = "xh540"  # fills every field not given: "xh540" or "clamp"
    gear_ratio: float = C.ACTUATOR_GEAR_RATIO  # motor turns per joint turn (published)
    rotor_inertia: float = C.ACTUATOR_ROTOR_INERTIA  # kg m^2 (estimate); 0: none
    no_load_speed: float = C.ACTUATOR_VELOCITY_LIMIT  # rad/s at the output (published)
    # "voltage": Position Control Mode, the PID sets the motor's voltage (clamped at the
    # stall torque's), the back EMF damps the joint: the torque-speed line
    # tau = tau_stall V / V_max - (tau_stall / no_load_speed) w. "current": current-based
    # position control, the back EMF compensated within the voltage limit: the torque
    # stays in the band the line allows at the joint's speed. "none": the bare clamp.
    drive: str = "voltage"
    coulomb_friction: float = C.ACTUATOR_COULOMB_FRICTION  # N m at the output (estimate)
    friction_velocity: float = 0.05  # rad/s, the friction's sign is tanh(w / this)

    def emf_damping(self, stall_torque: float) -> float:
        """N m s/rad at the joint: the slope of the torque-speed line (voltage drive)."""
        return stall_torque / self.no_load_speed if self.drive == "voltage" else 0.0

    def validate(self, prefix: str = "model.actuator.") -> None:
        finite_fields(self, prefix)
        require(
            self.preset in ACTUATOR_PRESETS,
            f"{prefix}preset: unknown '{self.preset}' (presets: {', '.join(ACTUATOR_PRESETS)})",
        )
        require(
            self.drive in ACTUATOR_DRIVES + ("none",),
            f"{prefix}drive: unknown "
            f"'{self.drive}' (choose from {', '.join(ACTUATOR_DRIVES + ('none',))})",
        )
        require(self.gear_ratio > 0, f"{prefix}gear_ratio: must be > 0, got {self.gear_ratio}")
        for name in ("rotor_inertia", "coulomb_friction"):
            require(
                getattr(self, name) >= 0, f"{prefix}{name}: must be >= 0, got {getattr(self, name)}"
            )
        for name in ("no_load_speed", "friction_velocity"):
            require(
                getattr(self, name) > 0,
                f"{prefix}{name}: must be > 0 rad/s, got {getattr(self, name)}",
            )


ACTUATOR_PRESETS = {
    "xh540": {},  # the dataclass defaults
    "clamp": {"rotor_inertia": 0.0, "drive": "none", "coulomb_friction": 0.0},
}


@dc.dataclass
class ModelConfig:
    """Geometry, mass and actuation of the 12-module robot (defaults: the paper's)."""

    head_length: float = C.HEAD_LENGTH  # m, the head module's length (L01)
    body_length: float = C.BODY_LENGTH  # m, each body module's length (L02..L11)
    tail_length: float = C.TAIL_LENGTH  # m, the tail (payload) module's length (L12)
    head_diameter: float = C.HEAD_DIAMETER  # m, of the head's cylinder (fits in the tail)
    body_diameter: float = C.BODY_DIAMETER  # m, of each body module's cylinder
    tail_diameter: float = C.TAIL_DIAMETER  # m, of the tail's cylinder
    head_mass: float = C.MODULE_MASS  # kg, of the head module
    body_mass: float = C.MODULE_MASS  # kg, of each body module
    tail_mass: float = C.MODULE_MASS  # kg, of the tail module
    # (Ixx, Iyy, Izz) about the module CoM, kg m^2; z is the module's long axis.
    head_inertia: list[float] = dc.field(default_factory=lambda: list(C.HEAD_INERTIA))
    # (Ixx, Iyy, Izz) of each body module, kg m^2, same frame as the head's.
    body_inertia: list[float] = dc.field(default_factory=lambda: list(C.BODY_INERTIA))
    # (Ixx, Iyy, Izz) of the tail module, kg m^2, same frame as the head's.
    tail_inertia: list[float] = dc.field(default_factory=lambda: list(C.TAIL_INERTIA))
    latch_insertion: float = C.LATCH_INSERTION  # m the head sits inside the tail
    joint_limit_deg: float = math.degrees(C.JOINT_LIMIT)  # symmetric, deg
    effort_limit: float = C.ACTUATOR_EFFORT_LIMIT  # N m, the actuators' stall torque
    velocity_limit: float = C.ACTUATOR_VELOCITY_LIMIT  # rad/s (not enforced in simulation)
    joint_damping: float = 0.0  # N m s/rad, viscous friction in each joint
    actuator: ActuatorConfig = dc.field(default_factory=ActuatorConfig)

    def damping(self) -> float:
        """N m s/rad of each joint in the plant: its viscous friction plus, under a
        voltage drive, the motor's back EMF (Drake treats joint damping implicitly)."""
        return self.joint_damping + self.actuator.emf_damping(self.effort_limit)

    def validate(self, prefix: str = "model.") -> None:
        """Raises ConfigError for impossible geometry or mass."""
        finite_fields(self, prefix)
        for part in ("head", "body", "tail"):
            for quantity in ("length", "diameter", "mass"):
                value = getattr(self, f"{part}_{quantity}")
                require(value > 0, f"{prefix}{part}_{quantity}: must be > 0, got {value}")
            inertia = getattr(self, f"{part}_inertia")
            name = f"{prefix}{part}_inertia"
            require(
                len(inertia) == 3, f"{name}: expected 3 values (Ixx, Iyy, Izz), got {len(inertia)}"
            )
            require(all(v > 0 for v in inertia), f"{name}: moments must be > 0, got {inertia}")
            a, b, c = inertia
            require(
                a + b >= c and b + c >= a and a + c >= b,
                f"{name}: violates the triangle inequality, no rigid body has {inertia}",
            )
        shortest = min(self.head_length, self.tail_length)
        require(
            0 < self.latch_insertion < shortest,
            f"{prefix}latch_insertion: must be in (0, {shortest}) m, got {self.latch_insertion}",
        )
        require(
            self.head_diameter < self.tail_diameter,
            f"{prefix}head_diameter: the head ({self.head_diameter} m) must fit inside "
            f"the tail ({self.tail_diameter} m)",
        )
        require(
            0 < self.joint_limit_deg <= 180,
            f"{prefix}joint_limit_deg: must be in (0, 180], got {self.joint_limit_deg}",
        )
        for name in ("effort_limit", "velocity_limit"):
            require(
                getattr(self, name) > 0, f"{prefix}{name}: must be > 0, got {getattr(self, name)}"
            )
        require(
            self.joint_damping >= 0,
            f"{prefix}joint_damping: must be >= 0, got {self.joint_damping}",
        )
        self.actuator.validate(f"{prefix}actuator.")


SPREAD_LAWS = ("fixed", "uniform", "lognormal", "exponential")


@dc.dataclass
class Spread:
    """A positive random quantity, one draw per terrain feature. `law`: "fixed" (always
    `mean`), "uniform" (in mean +- spread), "lognormal" (mean `mean`, coefficient of
    variation `spread`), "exponential" (mean `mean`; `spread` unused)."""

    mean: float = 1.0  # the quantity's mean, in its own unit (m for lengths)
    spread: float = 0.0  # half-width (uniform) or coefficient of variation (lognormal)
    law: str = "fixed"  # "fixed", "uniform", "lognormal" or "exponential"

    def validate(self, prefix: str, unit: str = "m") -> None:
        require(
            self.law in SPREAD_LAWS,
            f"{prefix}law: unknown '{self.law}' (choose from {', '.join(SPREAD_LAWS)})",
        )
        require(self.mean > 0, f"{prefix}mean: must be > 0 {unit}, got {self.mean}")
        require(self.spread >= 0, f"{prefix}spread: must be >= 0, got {self.spread}")
        if self.law == "uniform":
            require(
                self.spread < self.mean,
                f"{prefix}spread: a uniform spread must be < mean ({self.mean} {unit}) so "
                f"that every draw is > 0, got {self.spread}",
            )


@dc.dataclass
class CrackConfig:
    """Grooves straight across the slope (along the ground's y), each `width` m along
    the fall line and `depth` m deep, the first `first` m downhill of the start and the
    next ones `spacing` m (edge to edge) apart; none when `spacing.mean` is 0."""

    enabled: bool = False  # cracks on the lane
    first: float = 2.0  # m downhill of the start (the loop's contact side at x = 0)
    width: Spread = dc.field(default_factory=lambda: Spread(0.15, 0.3, "lognormal"))
    depth: Spread = dc.field(default_factory=lambda: Spread(0.05, 0.3, "lognormal"))
    spacing: Spread = dc.field(default_factory=lambda: Spread(5.0, 0.0, "exponential"))

    def validate(self, prefix: str = "environment.terrain.cracks.") -> None:
        for name in ("width", "depth", "spacing"):
            getattr(self, name).validate(f"{prefix}{name}.")
        require(self.first >= 0, f"{prefix}first: must be >= 0 m, got {self.first}")


ROCK_SHAPES = ("ellipsoid", "box")


@dc.dataclass
class RockConfig:
    """Half-buried rigid rocks scattered over the lane as a Poisson process of
    `density` rocks per m^2 (none when 0): each `size` m across (its largest
    horizontal extent), `height_ratio` x size tall if it were whole, a fraction
    `buried` of that height below the ground, turned at random about the normal."""

    density: float = 0.0  # rocks per m^2 of lane
    shape: str = "ellipsoid"  # "ellipsoid" or "box"
    size: Spread = dc.field(default_factory=lambda: Spread(0.12, 0.4, "lognormal"))
    height_ratio: float = 0.6  # whole height / size
    buried: float = 0.5  # fraction of the height below the ground, in [0, 1)
    clear_start: float = 1.0  # m around the start kept free of rocks (the loop stands there)

    def validate(self, prefix: str = "environment.terrain.rocks.") -> None:
        require(self.density >= 0, f"{prefix}density: must be >= 0 per m^2, got {self.density}")
        require(
            self.shape in ROCK_SHAPES,
            f"{prefix}shape: unknown '{self.shape}' (choose from {', '.join(ROCK_SHAPES)})",
        )
        self.size.validate(f"{prefix}size.")
        require(
            self.height_ratio > 0, f"{prefix}height_ratio: must be > 0, got {self.height_ratio}"
        )
        require(0 <= self.buried < 1, f"{prefix}buried: must be in [0, 1), got {self.buried}")
        require(
            self.clear_start >= 0, f"{prefix}clear_start: must be >= 0 m, got {self.clear_start}"
        )


@dc.dataclass
class BumpConfig:
    """An undulating surface of low mounds: flattened ellipsoids buried but for a cap,
    one per cell of a jittered grid of `correlation_length` m (the cap's footprint
    diameter), cap heights half-normal with root mean square `height_rms` m (none when
    0)."""

    height_rms: float = 0.0  # m, root mean square of the caps' heights (0: no bumps)
    correlation_length: float = 0.5  # m, the grid cell and the cap's footprint diameter

    def validate(self, prefix: str = "environment.terrain.bumps.") -> None:
        require(self.height_rms >= 0, f"{prefix}height_rms: must be >= 0 m, got {self.height_rms}")
        require(
            self.correlation_length > 0,
            f"{prefix}correlation_length: must be > 0 m, got {self.correlation_length}",
        )
        require(
            self.height_rms < 0.25 * self.correlation_length,
            f"{prefix}height_rms: must be < correlation_length / 4 "
            f"({0.25 * self.correlation_length:g} m) for mounds, not spikes, got "
            f"{self.height_rms}",
        )


@dc.dataclass
class TerrainConfig:
    """Rough ground on the incline (docs/terrain.md): cracks, rocks, bumps, drawn from
    `seed` over a lane `length` m long downhill from `start` and `width` m across,
    centred on the fall line through the start. No feature on (the default): the smooth
    plane."""

    seed: int = 0  # of the terrain's draws (same seed, same ground)
    start: float = -1.0  # m along the fall line
    length: float = 100.0  # m of lane downhill of `start`
    width: float = 3.0  # m across the slope
    cracks: CrackConfig = dc.field(default_factory=CrackConfig)
    rocks: RockConfig = dc.field(default_factory=RockConfig)
    bumps: BumpConfig = dc.field(default_factory=BumpConfig)

    def is_flat(self) -> bool:
        """True when no feature is on: the smooth plane."""
        return not self.cracks.enabled and self.rocks.density == 0 and self.bumps.height_rms == 0

    def validate(self, prefix: str = "environment.terrain.") -> None:
        finite_fields(self, prefix)
        require(self.seed >= 0, f"{prefix}seed: must be >= 0, got {self.seed}")
        require(
            self.start <= -0.5,
            f"{prefix}start: the lane must hold the loop's start (x = 0): start <= -0.5 m, "
            f"got {self.start}",
        )
        require(self.length > 0, f"{prefix}length: must be > 0 m, got {self.length}")
        require(self.width > 0, f"{prefix}width: must be > 0 m, got {self.width}")
        self.cracks.validate(f"{prefix}cracks.")
        self.rocks.validate(f"{prefix}rocks.")
        self.bumps.validate(f"{prefix}bumps.")
        features = (self.rocks.density * self.length * self.width) + (
            self.length * self.width / self.bumps.correlation_length**2
            if self.bumps.height_rms > 0
            else 0.0
        )
        require(
            features <= MAX_TERRAIN_FEATURES,
            f"{prefix}: about {features:.0f} rocks and bumps expected, more than "
            f"{MAX_TERRAIN_FEATURES} (shorten or narrow the lane, or lower the density)",
        )


MAX_TERRAIN_FEATURES = 20000


@dc.dataclass
class EnvironmentConfig:
    """The inclined ground, its terrain and gravity."""

    slope_deg: float = C.PAPER_SLOPE_DEG  # downhill is +x of the world
    # m/s^2; YAML and --set also accept the presets "earth" and "moon".
    gravity: float = C.EARTH_GRAVITY
    terrain: TerrainConfig = dc.field(default_factory=TerrainConfig)

    def validate(self, prefix: str = "environment.") -> None:
        finite_fields(self, prefix)
        require(
            0 <= self.slope_deg < 90,
            f"{prefix}slope_deg: must be in [0, 90) deg (downhill is +x), got {self.slope_deg}",
        )
        require(self.gravity >= 0, f"{prefix}gravity: must be >= 0 m/s^2, got {self.gravity}")
        self.terrain.validate(f"{prefix}terrain.")


GRAVITY_PRESETS = {"earth": C.EARTH_GRAVITY, "moon": C.MOON_GRAVITY}


@dc.dataclass
class PaperGroundConfig:
    """The paper's ground law (`contact.model: paper`, see systems/paper_ground.py):
    normal force k1 (depth) - k2 (rate of height), friction with Stribeck factor
    mu_c - (mu_c - mu_s) exp(-|v|^2 / v_s^2) plus viscous mu_v v, one point per module.

    `preset` fills every field not given: "measured" (these defaults: Drake point
    contact's stiffness and SAP damping, so the models compare like for like; isotropic
    friction) or "paper" (the paper's k1 = 100 N/m, k2 = 1e-3 N s/m, transition width
    1e-4 m and per-axis friction, which let the robot sink tens of centimetres; see
    docs/ground-models.md). The paper gives no friction values or Stribeck
    velocity: both presets use ours.
    """

    preset: str = "measured"  # fills every field not given: "measured" or "paper"
    k1: float = 2.0e5  # N/m, ground stiffness
    k2: float = 400.0  # N s/m, ground damping (= k1 x SAP's 2 ms relaxation time)
    mu_s: float = 0.8  # static friction coefficient (the Stribeck curve at rest)
    mu_c: float = 0.6  # Coulomb (dynamic) friction coefficient
    mu_v: float = 0.0  # N s/m, viscous friction
    v_s: float = 0.01  # m/s, Stribeck velocity
    # m/s, sgn(v) is taken as tanh(v / sign_velocity). 1e-3 lets a module creep sideways
    # enough that the rolling loop capsizes within 5 s; 1e-4 does not (docs/ground-models.md).
    sign_velocity: float = 1.0e-4
    transition_width: float = 0.0  # m, normal force ramps in over this depth (0: bare law)
    # "isotropic" (the law on the tangential velocity vector) or "per_axis" (the paper's
    # equation as printed: separately along ground x and y; a square friction cone).
    friction_axes: str = "isotropic"

    def validate(self, prefix: str = "contact.paper.") -> None:
        """Raises ConfigError for impossible parameters of the paper's ground law."""
        finite_fields(self, prefix)
        require(
            self.preset in PAPER_GROUND_PRESETS,
            f"{prefix}preset: unknown '{self.preset}' (presets: {', '.join(PAPER_GROUND_PRESETS)})",
        )
        require(self.k1 > 0, f"{prefix}k1: must be > 0 N/m, got {self.k1}")
        for name in ("k2", "mu_v", "transition_width", "mu_c", "mu_s"):
            require(
                getattr(self, name) >= 0, f"{prefix}{name}: must be >= 0, got {getattr(self, name)}"
            )
        require(
            self.v_s > 0, f"{prefix}v_s: must be > 0 m/s (the Stribeck velocity), got {self.v_s}"
        )
        require(
            self.sign_velocity > 0,
            f"{prefix}sign_velocity: must be > 0 m/s (an exact "
            f"sgn has no continuous-time solution at rest), got {self.sign_velocity}",
        )
        require(
            self.friction_axes in ("per_axis", "isotropic"),
            f"{prefix}friction_axes: "
            f"unknown '{self.friction_axes}' (choose from per_axis, isotropic)",
        )


PAPER_GROUND_PRESETS = {
    "measured": {},  # the dataclass defaults
    "paper": {
        "k1": C.PAPER_GROUND_STIFFNESS,
        "k2": C.PAPER_GROUND_DAMPING,
        "transition_width": C.PAPER_TRANSITION_WIDTH,
        "friction_axes": "per_axis",
    },
}


@dc.dataclass
class ContactConfig:
    """Ground contact: which model, and the materials of robot and ground.

    The paper gives no friction coefficients; 0.8/0.6 is our choice (rubbery shell on
    packed soil). Drake's discrete solvers use only `mu_dynamic`. `model: paper` is the
    paper's own law (group `paper`), on a continuous plant (`integrator.scheme: cenic`).
    """

    model: str = "point"  # "point", "hydroelastic" or "paper"
    mu_static: float = 0.8  # static friction coefficient, robot on ground
    mu_dynamic: float = 0.6  # dynamic friction coefficient (the discrete solvers' only one)
    point_stiffness: float = 2.0e5  # N/m, per contact point
    hunt_crossley_dissipation: float = 5.0  # s/m (TAMSI, CENIC)
    relaxation_time: float = 2.0e-3  # s, SAP's contact dissipation time scale
    hydroelastic_modulus: float = 5.0e6  # Pa, of the compliant ground
    ground_slab_thickness: float = 0.5  # m, depth of the compliant ground layer
    mesh_resolution_hint: float = 0.02  # m, tessellation of the rigid robot cylinders
    paper: PaperGroundConfig = dc.field(default_factory=PaperGroundConfig)

    def validate(self, prefix: str = "contact.") -> None:
        finite_fields(self, prefix)
        require(
            self.model in CONTACT_MODELS,
            f"{prefix}model: unknown '{self.model}' (choose from {', '.join(CONTACT_MODELS)})",
        )
        require(self.mu_dynamic >= 0, f"{prefix}mu_dynamic: must be >= 0, got {self.mu_dynamic}")
        require(
            self.mu_static >= self.mu_dynamic,
            f"{prefix}mu_static: must be >= mu_dynamic ({self.mu_dynamic}), got {self.mu_static}",
        )
        for name in (
            "point_stiffness",
            "hydroelastic_modulus",
            "ground_slab_thickness",
            "mesh_resolution_hint",
        ):
            require(
                getattr(self, name) > 0, f"{prefix}{name}: must be > 0, got {getattr(self, name)}"
            )
        for name in ("hunt_crossley_dissipation", "relaxation_time"):
            require(
                getattr(self, name) >= 0, f"{prefix}{name}: must be >= 0, got {getattr(self, name)}"
            )
        self.paper.validate(f"{prefix}paper.")


@dc.dataclass
class IntegratorConfig:
    """How time advances: a discrete plant (SAP) or a continuous one (CENIC)."""

    scheme: str = "discrete"  # "discrete" or "cenic"
    time_step: float = 1.0e-3  # s, discrete plant update period
    discrete_contact_approximation: str = "sap"  # "sap", "similar" or "lagged"
    accuracy: float = 1.0e-3  # CENIC error-control accuracy
    max_step: float = 0.01  # s, CENIC's largest step

    def validate(self, prefix: str = "integrator.") -> None:
        finite_fields(self, prefix)
        require(
            self.scheme in SCHEMES,
            f"{prefix}scheme: unknown '{self.scheme}' (choose from {', '.join(SCHEMES)})",
        )
        require(self.time_step > 0, f"{prefix}time_step: must be > 0 s, got {self.time_step}")
        require(
            self.discrete_contact_approximation in ("sap", "similar", "lagged"),
            f"{prefix}discrete_contact_approximation: unknown "
            f"'{self.discrete_contact_approximation}' (choose from sap, similar, lagged)",
        )
        require(0 < self.accuracy < 1, f"{prefix}accuracy: must be in (0, 1), got {self.accuracy}")
        require(self.max_step > 0, f"{prefix}max_step: must be > 0 s, got {self.max_step}")


@dc.dataclass
class PostureConfig:
    """The posture the controller holds: the solved closed hexagon, or given angles."""

    shape: str = "hexagon"  # "hexagon" (solved for closure) or "explicit"
    yaw_deg: float = math.degrees(C.HEXAGON_YAW_ANGLE)  # target bend of the 6 yaw joints
    joint_positions_deg: list[float] = dc.field(default_factory=list)  # 11 values, "explicit"

    def validate(self, joint_limit_deg: float, prefix: str = "posture.") -> None:
        finite_fields(self, prefix)
        require(
            self.shape in ("hexagon", "explicit"),
            f"{prefix}shape: unknown '{self.shape}' (choose from hexagon, explicit)",
        )
        if self.shape == "explicit":
            require(
                len(self.joint_positions_deg) == C.N_JOINTS,
                f"{prefix}joint_positions_deg: expected {C.N_JOINTS} values, "
                f"got {len(self.joint_positions_deg)}",
            )
        for k, q in enumerate(self.joint_positions_deg):
            require(
                abs(q) <= joint_limit_deg,
                f"{prefix}joint_positions_deg[{k}]: {q} deg "
                f"is outside the joint limit +-{joint_limit_deg} deg",
            )
        require(
            0 < self.yaw_deg <= joint_limit_deg,
            f"{prefix}yaw_deg: must be in (0, {joint_limit_deg}] deg, got {self.yaw_deg}",
        )


@dc.dataclass
class ControllerConfig:
    """PID posture controller on all 11 joints (Drake's PidController)."""

    kp: float = 60.0  # N m/rad, proportional gain
    ki: float = 0.0  # N m/(rad s), integral gain (0: no integrator state)
    kd: float = 1.5  # N m s/rad, derivative gain

    def validate(self, prefix: str = "controller.") -> None:
        finite_fields(self, prefix)
        for name in ("kp", "ki", "kd"):
            require(
                getattr(self, name) >= 0, f"{prefix}{name}: must be >= 0, got {getattr(self, name)}"
            )


@dc.dataclass
class InitialConfig:
    """Initial pose and motion of the latched loop, standing upright on the slope."""

    resting_side: int = 3  # which hexagon side (1..6) lies on the ground; 3 is (L6, L7)
    spin_rate: float = 4.0  # rad/s about the loop normal, positive rolls downhill
    rolling: bool = True  # CoM velocity of rolling without slip about the contact side
    heading_deg: float = 0.0  # loop plane's angle from the downhill direction
    lateral_tilt_deg: float = 0.0  # initial lean of the loop plane from upright
    gap: float = 1.0e-4  # m between the lowest point and the ground at t = 0
    # The head-tail latch at t = 0; false opens it (the open chain the joint-space
    # observer is meant for, the posture controller still holding the hexagon's angles).
    latched: bool = True

    def validate(self, prefix: str = "initial.") -> None:
        finite_fields(self, prefix)
        require(
            1 <= self.resting_side <= 6,
            f"{prefix}resting_side: must be 1..6, got {self.resting_side}",
        )
        require(
            abs(self.lateral_tilt_deg) < 90,
            f"{prefix}lateral_tilt_deg: must be in (-90, 90) deg, got {self.lateral_tilt_deg}",
        )
        require(self.gap >= 0, f"{prefix}gap: must be >= 0 m, got {self.gap}")


@dc.dataclass
class KickConfig:
    """A force pulse on one module. Direction "lateral" is the loop normal at the
    moment of the kick; otherwise three world components."""

    start: float = 1.0  # s, time the pulse starts
    duration: float = 0.05  # s, length of the pulse
    magnitude: float = 0.0  # N, the pulse's peak force
    shape: str = "half_sine"  # "half_sine" or "constant"
    direction: list[float] = dc.field(default_factory=list)  # [] means lateral
    # +1: along `direction` (or the loop normal at the kick, oriented by the modules'
    # order L01..L12); -1: against it, the same kick from the other side.
    side: int = 1
    module: str = "top"  # "top" (highest module at the kick's start) or "L01".."L12"

    def validate(self, prefix: str = "kicks[0].") -> None:
        finite_fields(self, prefix)
        require(self.start >= 0, f"{prefix}start: must be >= 0 s, got {self.start}")
        require(self.duration > 0, f"{prefix}duration: must be > 0 s, got {self.duration}")
        require(
            self.magnitude >= 0,
            f"{prefix}magnitude: must be >= 0 N (set the sign "
            f"with direction), got {self.magnitude}",
        )
        check_pulse(self.shape, self.direction, self.module, prefix, self.side)


@dc.dataclass
class LimitsConfig:
    """When a run counts as diverged (it then stops; logs up to then are kept)."""

    max_penetration: float = 0.05  # m a module's shell may sink into the ground
    max_speed: float = 100.0  # m/s or rad/s of any generalized velocity

    def validate(self, prefix: str = "limits.") -> None:
        finite_fields(self, prefix)
        for name, unit in (("max_penetration", "m"), ("max_speed", "m/s or rad/s")):
            require(
                getattr(self, name) > 0,
                f"{prefix}{name}: must be > 0 {unit}, got {getattr(self, name)}",
            )


@dc.dataclass
class OutputConfig:
    """What a run records."""

    topple_tilt_deg: float = 60.0  # loop plane's tilt from upright that counts as toppled
    log_period: float = 1.0e-3  # s between rows of timeseries.csv
    recording: bool = True  # Meshcat recording.html
    recording_fps: float = 30.0  # frames per second of the recording
    figures: bool = True  # write the figures/ folder
    # The time series' file: "csv", "parquet", or "auto" (Parquet above 200 000 rows).
    table_format: str = "auto"

    def validate(self, prefix: str = "output.") -> None:
        finite_fields(self, prefix)
        require(
            0 < self.topple_tilt_deg < 90,
            f"{prefix}topple_tilt_deg: must be in (0, 90) deg, got {self.topple_tilt_deg}",
        )
        require(self.log_period > 0, f"{prefix}log_period: must be > 0 s, got {self.log_period}")
        require(
            self.recording_fps > 0, f"{prefix}recording_fps: must be > 0, got {self.recording_fps}"
        )
        require(
            self.table_format in ("auto", "csv", "parquet"),
            f"{prefix}table_format: unknown '{self.table_format}' (choose from auto, csv, parquet)",
        )


@dc.dataclass
class ObserverConfig:
    """Momentum observers of the contact (systems/centroidal_observer.py,
    generalized_observer.py; docs/contact-estimation.md): a centroidal one (contact
    wrench, centre of pressure, contacting module; works latched) and a joint-space one
    (generalised forces, open chain)."""

    enabled: bool = True  # add the observers and their log columns
    generalized: bool = True  # also the joint-space (De Luca) observer
    gain: float = 3000.0  # 1/s, K_O: the residual's bandwidth (first-order filter)
    # On a discrete plant the observers update once per plant step (their exact
    # discrete form) unless match_plant_step is false; `rate` applies otherwise.
    match_plant_step: bool = True
    rate: float = 1000.0  # Hz, update rate; on a discrete plant 1/rate must be whole steps
    noise_position: float = 0.0  # std of noise on each position the observers see, rad or m
    noise_velocity: float = 0.0  # std of noise on each velocity, rad/s or m/s
    seed: int = 0  # of that noise
    told_kicks: bool = True  # the configured kicks are known to the centroidal observer
    contact_threshold: float = 2.0  # N of normal force that counts as contact
    # In their discrete form (once per plant step) the estimates are computed after the
    # run from the states logged at every step: the same numbers, at a fraction of the
    # cost of the observers as systems in the diagram (false: as systems, online).
    after_run: bool = True

    def validate(self, integrator: IntegratorConfig, prefix: str = "observer.") -> None:
        """Raises ConfigError for an impossible observer setting."""
        finite_fields(self, prefix)
        check_gain_rate(self.gain, self.rate, prefix)
        for name in ("noise_position", "noise_velocity"):
            require(
                getattr(self, name) >= 0, f"{prefix}{name}: must be >= 0, got {getattr(self, name)}"
            )
        require(self.seed >= 0, f"{prefix}seed: must be >= 0, got {self.seed}")
        require(
            self.contact_threshold > 0,
            f"{prefix}contact_threshold: must be > 0 N, got {self.contact_threshold}",
        )
        if integrator.scheme == "discrete" and not self.match_plant_step:
            # The discrete plant's state changes only at its steps: a period that is not
            # a whole number of steps would see momentum jumps at irregular intervals.
            steps = 1.0 / (self.rate * integrator.time_step)
            require(
                round(steps) >= 1 and abs(steps - round(steps)) < 1e-6,
                f"{prefix}rate: the period 1/rate = {1.0 / self.rate:.6g} s must be a "
                f"whole number of integrator.time_step = {integrator.time_step} s",
            )

    def update_rate(self, integrator: IntegratorConfig) -> float:
        """Hz at which the observers update: once per plant step on a discrete plant
        (`match_plant_step`, the exact discrete form), else `rate`."""
        if integrator.scheme == "discrete" and self.match_plant_step:
            return 1.0 / integrator.time_step
        return self.rate


# --- From snake to wheel (station/maneuver.py; docs/snake-to-wheel.md) ---

MANEUVER_MODES = (
    "open_chain",
    "curling",
    "latching",
    "latched",
    "initiating",
    "tumbling",
    "unlatching",
)
# The modes a command starts, in the only order they can come; the others the
# supervisor enters by itself (latching, latched, tumbling) or after unlatching.
MANEUVER_COMMANDS = ("curling", "initiating", "unlatching")


@dc.dataclass
class ManeuverCommand:
    """Start `mode` at `at` s, or as soon after as the supervisor is in a mode it can
    come from (initiating and unlatching wait for the latch)."""

    mode: str = "curling"  # the mode to start: curling, initiating or unlatching
    at: float = 0.0  # s, earliest time of the command


@dc.dataclass
class ManeuverConfig:
    """The robot starts as an open chain lying on its side on the slope (head uphill),
    curls into the hexagon, latches, shifts its CoM downhill to start the tumble, and
    unlatches on command. A mode supervisor (systems/mode_supervisor.py) drives the
    posture controller's set-points and the latch."""

    enabled: bool = False  # off: the latched loop of `initial`, a constant posture
    # "lying": the open chain on its side, curling first. "standing": the latched hexagon
    # standing still on side (L06, L07) as the real robot starts a tumble; the commands
    # then start with initiating (its CoM shift tips the loop, then back to the hexagon).
    start: str = "lying"
    commands: list[ManeuverCommand] = dc.field(
        default_factory=lambda: [
            ManeuverCommand("curling", 0.3),
            ManeuverCommand("initiating", 0.3),
        ]
    )
    period: float = 0.01  # s between the supervisor's decisions (and latch switching)
    # Curl: fold the outer yaw joints (J01, J03, J09, J11) first, so that the bottom
    # joints (J05, J07) then lift a compact half; then lift to the approach posture with
    # the plug `approach_offset` outside the socket on its axis; then insert.
    fold_deg: float = 80.0  # bend of the outer yaw joints after the fold
    fold_duration: float = 1.0  # s, of the fold
    lift_duration: float = 2.0  # s, of the lift to the approach posture
    approach_offset: float = 0.08  # m, > latch_insertion: the head's tip is outside
    insert_duration: float = 0.6  # s, of the insertion along the socket's axis
    # Latch: the fins engage only with the plug within these of the socket pose.
    latch_tolerance: float = 0.01  # m, plug position in the socket frame
    latch_angle_tolerance_deg: float = 5.0  # deg, plug axis-angle from the socket's
    engagement_time: float = 0.3  # s the fins take to unfold (and to retract)
    # Starting the tumble: lean the loop downhill (a centrally symmetric hexagon with
    # the joints at the downhill contact vertex, J07, and its opposite, J01, bent
    # `shift_vertex_deg`, and J05, J11 bent `shift_opposite_deg`; J03, J09 close it),
    # then back to the hexagon once the spin passes `return_spin`.
    shift_vertex_deg: float = 30.0  # deg (hexagon: 60)
    shift_opposite_deg: float = 85.0  # deg (hexagon: 60)
    shift_duration: float = 0.6  # s, of the lean downhill
    return_spin: float = 1.0  # rad/s, rolling downhill
    return_duration: float = 0.3  # s, of the return to the hexagon
    # Unlatch: the fins retract (`engagement_time`), then the loop opens to
    # `open_yaw_deg` on every yaw joint.
    open_yaw_deg: float = 40.0  # deg
    open_duration: float = 1.0  # s, of the opening after unlatching

    def validate(self, joint_limit_deg: float, prefix: str = "maneuver.") -> None:
        """Raises ConfigError for a bad manoeuvre: tolerances, durations, set-points
        beyond the joint limit, commands out of order."""
        finite_fields(self, prefix)
        for name in (
            "latch_tolerance",
            "latch_angle_tolerance_deg",
            "period",
            "fold_duration",
            "lift_duration",
            "insert_duration",
            "engagement_time",
            "shift_duration",
            "return_duration",
            "open_duration",
            "approach_offset",
        ):
            value = getattr(self, name)
            require(value > 0, f"{prefix}{name}: must be > 0, got {value}")
        require(
            self.latch_angle_tolerance_deg < 90,
            f"{prefix}latch_angle_tolerance_deg: "
            f"must be < 90 deg, got {self.latch_angle_tolerance_deg}",
        )
        require(
            self.return_spin > 0, f"{prefix}return_spin: must be > 0 rad/s, got {self.return_spin}"
        )
        for name in ("fold_deg", "shift_vertex_deg", "shift_opposite_deg", "open_yaw_deg"):
            value = getattr(self, name)
            require(
                abs(value) <= joint_limit_deg,
                f"{prefix}{name}: set-point {value} deg "
                f"is outside the joint limit +-{joint_limit_deg} deg",
            )
        require(
            self.start in MANEUVER_STARTS,
            f"{prefix}start: unknown '{self.start}' (choose from {', '.join(MANEUVER_STARTS)})",
        )
        check_commands(self.commands, f"{prefix}commands", self.start)


MANEUVER_STARTS = ("lying", "standing")


def check_commands(
    commands: list[ManeuverCommand], prefix: str = "maneuver.commands", start: str = "lying"
) -> None:
    """Raises ConfigError unless the commands go curling -> initiating -> unlatching
    (each at most once, curling first, later ones optional) at non-decreasing times;
    from a standing start (latched already) initiating comes first."""
    if start == "standing":
        for k, command in enumerate(commands):
            require(
                command.mode != "curling",
                f"{prefix}[{k}].mode: 'curling' is for a lying start; a standing start "
                "(maneuver.start: standing) is latched already: command initiating",
            )
        commands = [ManeuverCommand("curling", -math.inf)] + list(commands)
    previous, t_previous = None, -math.inf
    for k, command in enumerate(commands):
        name = f"{prefix}[{k}]"
        require(
            command.mode in MANEUVER_MODES,
            f"{name}.mode: unknown '{command.mode}' (choose from {', '.join(MANEUVER_COMMANDS)})",
        )
        require(
            command.mode in MANEUVER_COMMANDS,
            f"{name}.mode: '{command.mode}' is "
            f"entered by the supervisor, not commanded (command "
            f"{', '.join(MANEUVER_COMMANDS)})",
        )
        order = MANEUVER_COMMANDS.index(command.mode)
        expected = MANEUVER_COMMANDS.index(previous) + 1 if previous else 0
        require(
            order >= expected and (previous or order == 0),
            f"{name}.mode: '{command.mode}' is out of order (after "
            f"{repr(previous) if previous else 'the start'} the commands go "
            f"{' -> '.join(MANEUVER_COMMANDS)}, each at most once, curling first)",
        )
        require(
            command.at >= t_previous,
            f"{name}.at: {command.at} s is before the previous command's {t_previous} s",
        )
        previous, t_previous = command.mode, command.at


TOPPLE_SEARCHES = ("bisect", "interpolate", "scan")


@dc.dataclass
class ToppleConfig:
    """The kick and the topple criterion of a threshold search (`cobra-drake topple`,
    cobra_drake/studies/topple.py). A plain run ignores this group; a search runs to
    `kick_time + horizon` with this one kick instead of the scenario's `kicks`."""

    kick_time: float = 1.0  # s of tumbling before the kick starts
    duration: float = 0.05  # s, length of the pulse
    shape: str = "half_sine"  # "half_sine" or "constant"
    direction: list[float] = dc.field(default_factory=list)  # [] = loop normal at the kick
    # +1: along `direction` (or the loop normal); -1: against it, from the other side
    # (docs/topple.md: a threshold can depend on the side the loop leans to at the kick).
    side: int = 1
    module: str = "top"  # "top" (highest module at the kick's start) or "L01".."L12"
    # s after the kick's start within which the tilt must pass tilt_deg (docs/topple.md:
    # why the horizon is finite).
    horizon: float = 1.5
    tilt_deg: float = 60.0  # loop plane's tilt from upright that counts as toppled
    rel_tol: float = 0.02  # bisection stops when (upper - lower) <= rel_tol * upper
    initial_force: float = 20.0  # N, peak magnitude of the first probe
    bracket_factor: float = 2.0  # the bracket grows (or shrinks) by this factor a probe
    # true: a sweep starts each case's search at a finished neighbour's threshold (the
    # case that differs in one numeric field, nearest in it), first stepping by
    # seed_factor. Off by default: where the outcome is not monotonic in the force, a
    # search from elsewhere finds another of its flips (docs/performance.md).
    seed_from_neighbours: bool = False
    seed_factor: float = 1.25  # > 1: the first step of a seeded bracket, up or down
    max_force: float = 5000.0  # N; no topple up to here is reported as no threshold
    min_force: float = 0.05  # N; below this the search tries a zero kick
    check_period: float = 2.0e-3  # s between tilt checks while simulating
    # "bisect": grow the bracket by bracket_factor, then halve it (main's search);
    # "interpolate": grow it as the probes' measured tilts predict, then interpolate on
    # their tilt scores, halving whenever that is slow: fewer probes, the same tolerance
    # (docs/performance.md); "scan": every magnitude from initial_force by scan_step up
    # to the first that topples, the smallest toppling force on that grid, where the
    # outcome flips more than once in the force (docs/topple.md).
    search: str = "bisect"
    scan_step: float = 5.0  # N between the scan's magnitudes (search: scan only)

    def validate(self, prefix: str = "topple.") -> None:
        finite_fields(self, prefix)
        require(
            self.search in TOPPLE_SEARCHES,
            f"{prefix}search: must be one of {', '.join(TOPPLE_SEARCHES)}, got '{self.search}'",
        )
        require(self.kick_time > 0, f"{prefix}kick_time: must be > 0 s, got {self.kick_time}")
        require(self.duration > 0, f"{prefix}duration: must be > 0 s, got {self.duration}")
        check_pulse(self.shape, self.direction, self.module, prefix, self.side)
        require(
            self.horizon >= self.duration,
            f"{prefix}horizon: must be >= the pulse "
            f"duration ({self.duration} s), got {self.horizon}",
        )
        require(
            0 < self.tilt_deg < 90, f"{prefix}tilt_deg: must be in (0, 90) deg, got {self.tilt_deg}"
        )
        require(0 < self.rel_tol < 1, f"{prefix}rel_tol: must be in (0, 1), got {self.rel_tol}")
        require(
            self.initial_force > 0,
            f"{prefix}initial_force: must be > 0 N, got {self.initial_force}",
        )
        require(
            self.bracket_factor > 1,
            f"{prefix}bracket_factor: must be > 1, got {self.bracket_factor}",
        )
        require(
            self.seed_factor > 1,
            f"{prefix}seed_factor: must be > 1, got {self.seed_factor}",
        )
        require(
            self.max_force >= self.initial_force,
            f"{prefix}max_force: must be >= "
            f"initial_force ({self.initial_force} N), got {self.max_force}",
        )
        require(
            0 < self.min_force < self.initial_force,
            f"{prefix}min_force: must be in "
            f"(0, initial_force = {self.initial_force}) N, got {self.min_force}",
        )
        require(
            self.check_period > 0, f"{prefix}check_period: must be > 0 s, got {self.check_period}"
        )
        require(self.scan_step > 0, f"{prefix}scan_step: must be > 0 N, got {self.scan_step}")
        require(
            self.search != "scan" or not self.seed_from_neighbours,
            f"{prefix}seed_from_neighbours: a scan starts from initial_force, not from a "
            "neighbour's threshold; set it false with search: scan",
        )


# --- Steering and balancing by posture (station/steering.py; docs/steering.md) ---

STEERING_FAMILIES = ("lateral_shift", "closed_bend", "fold")
STEERING_MODES = ("closed_loop", "open_loop", "predictive")
# Phase schedules of the bend (steering.phase_pattern): a weight per contacting module
# L01..L12. The hexagon's sides are (L02, L03) with J02 at their middle, (L04, L05) J04,
# (L06, L07) J06, (L08, L09) J08, (L10, L11) J10, (L12, L01) the latch; a pitch joint on
# the ground side has its axis along the slope normal (a bend there yaws the loop about
# the contact). "sides_1_4": bend while the side of J02 or of J08 touches (the fold's two
# joints), "sides_1_4_alt": + on J02's side, - on J08's, "sides_1_3_5": while a side of
# J02, J06 or J10 touches (the lateral shift's joints), "alternate": + on those, - on the
# others.
STEERING_PHASE_PATTERNS = {
    "none": (1.0,) * 12,
    "sides_1_4": (0, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0),
    "sides_1_4_alt": (0, 1, 1, 0, 0, 0, 0, -1, -1, 0, 0, 0),
    "sides_1_3_5": (0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 1, 0),
    "alternate": (1, 1, 1, -1, -1, 1, 1, -1, -1, 1, 1, -1),
}
STEERING_PHASE_SOURCES = ("sensors", "observer")
WAYPOINT_PATHS = ("pursuit", "legs", "spline")
WAYPOINT_AIMS = ("carrot", "tangent")
WAYPOINT_STARTS = ("natural", "heading")


@dc.dataclass
class ImuConfig:
    """The IMU on one module (systems/robot_sensors.py, NoisyImu): attitude and gyro."""

    module: str = "L01"  # the module carrying it
    rate: float = 200.0  # Hz, a new noise sample each 1/rate s
    orientation_noise_deg: float = 0.5  # std per axis of the attitude's error
    rate_noise: float = 0.02  # rad/s, std per axis of the gyro's noise
    # deg per axis, a constant error of the attitude
    orientation_bias_deg: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # rad/s per axis, the gyro's constant bias
    rate_bias: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    seed: int = 0  # of the IMU's noise (same seed, same noise)

    def validate(self, prefix: str = "steering.imu.") -> None:
        finite_fields(self, prefix)
        require(
            self.module in MODULES,
            f"{prefix}module: unknown '{self.module}' (choose L01..L12)",
        )
        require(self.rate > 0, f"{prefix}rate: must be > 0 Hz, got {self.rate}")
        for name in ("orientation_noise_deg", "rate_noise"):
            value = getattr(self, name)
            require(value >= 0, f"{prefix}{name}: must be >= 0, got {value}")
        for name in ("orientation_bias_deg", "rate_bias"):
            value = getattr(self, name)
            require(len(value) == 3, f"{prefix}{name}: expected 3 values, got {value}")
        require(self.seed >= 0, f"{prefix}seed: must be >= 0, got {self.seed}")


@dc.dataclass
class HeadingStep:
    """Command `heading_deg` (from the fall line, about the slope normal) from `at` s on."""

    at: float = 0.0  # s, when this command starts
    heading_deg: float = 0.0  # deg from the fall line, about the slope normal


@dc.dataclass
class PredictiveConfig:
    """The predictive bend (`steering.mode: predictive`; station/predictive.py): every
    `decision_period` s the robot rebuilds the plant's state from its own sensors (the
    IMU's attitude through a complementary filter with the gyro, the encoders, rolling
    without slip at the lowest point), simulates each candidate bend held for `horizon`
    s on its own model of the loop (the nominal slope, no kicks), and commands the one
    of least cost: integral of (lean - lean asked for)^2 + heading_weight x heading
    error^2 + effort_weight x bend^2 (deg^2 s), sampled every `sample_period` s, plus
    terminal_weight x (lean - lean asked for + terminal_lead x lean rate)^2 at the
    horizon's end; the lean asked for is upright, or with turn_gain > 0 the lean that
    turns the loop to its heading; a rollout whose |lean| passes `fallen_deg` counts 90
    deg from then on."""

    horizon: float = 1.2  # s, how long each candidate bend is held on the model
    decision_period: float = 0.15  # s, a multiple of steering.period and sample_period
    sample_period: float = 0.05  # s between the cost's samples of a rollout
    # the candidates, as fractions of u_max_deg: finer near 0, where a small lean wants
    # a small bend (the oracle's "graded" set, docs/steering-bound.md)
    bend_fractions: list[float] = dc.field(
        default_factory=lambda: (
            [0.0, 1 / 16, -1 / 16, 1 / 8, -1 / 8, 1 / 4, -1 / 4]
            + [1 / 2, -1 / 2, 3 / 4, -3 / 4, 1.0, -1.0]
        )
    )
    # more candidates, as fractions of u_max_deg added to the bend held until now
    # (clipped to u_max_deg; those already among bend_fractions dropped): finer steps
    # near the bend the loop is balanced on, wherever that is (none by default)
    bend_deltas: list[float] = dc.field(default_factory=list)
    # Two-segment candidates: each candidate bend is also tried switching, from the
    # controller's update `switch_after` s into the rollout, to each of these bends
    # (fractions of u_max_deg): a pulse, then a counter-bend or a release, which a held
    # bend cannot plan. Only the first segment is commanded; the next decision plans
    # again. [] (default): held bends only.
    switch_fractions: list[float] = dc.field(default_factory=list)
    switch_after: float = 0.3  # s into the rollout the second segment starts
    # deg: the two-segment plans are tried only at decisions where the lean is at least
    # this far from the lean asked for (as the cost weighs it), held bends alone below:
    # switches while the loop is knocked over, not while it balances. 0: at every one.
    switch_above_deg: float = 0.0
    effort_weight: float = 0.001  # per deg^2 of bend (a 10 deg bend costs a 0.3 deg lean)
    heading_weight: float = 0.0  # per deg^2 of heading error
    # The lean the cost weighs: "slope", the loop plane's tilt from the slope's normal
    # (the time series' lean_deg), or "vertical", its tilt from the vertical, about
    # lean + slope x sin(heading): the lean that turns the loop (docs/steering-predictive.md,
    # "Which lean")
    lean_from: str = "slope"
    fallen_deg: float = 60.0  # deg; a rollout past this |lean| counts 90 deg from then
    # s: the weight of the lean the rollout is heading for at the horizon's end, lean +
    # terminal_lead x lean rate (deg; the rate over its last sample period): a held bend
    # that leaves the loop falling at the end scores worse than its integral says
    terminal_weight: float = 0.0
    terminal_lead: float = 0.0  # s ahead the terminal lean is projected by its rate
    # Heading by a lean reference (lean_from vertical): the cost's lean is measured from
    # the lean that turns the loop toward the command at turn_gain (1/s) x the heading
    # error, by the turn law turn rate = turn_per_lean (deg/s per deg) x lean
    # (steering_metrics.turn_fit measured -4.3 to -6.8 on 10 deg; docs/steering-predictive.md,
    # "Heading by a lean reference"), held within turn_lean_max_deg; 0: upright
    turn_gain: float = 0.0
    turn_per_lean: float = -6.0  # deg/s of turn per deg of lean from the vertical
    turn_lean_max_deg: float = 2.0  # deg, the largest lean asked for to turn
    # 1/s^2: the outer loop's integral, turn_integral_gain x the integral of the heading
    # error (deg s) more turn asked for, so that the turn law's offset (the loop turns
    # at zero lean; turn_fit measured -5.6 to +0.6 deg/s) leaves no steady error; the
    # integral grows only while the proportional part is inside the lean limit, and its
    # part alone never asks for more than that limit (anti-windup); 0: off
    turn_integral_gain: float = 0.0
    # deg/s: the turn law's offset, the loop's turn at zero lean from the vertical
    # (turn_fit's d: -5.6 to +0.6 on 10 deg), taken off the turn asked for; with
    # turn_offset_time_constant > 0 only the first estimate, then filtered online from
    # each decision period's turn less what the law gives for its lean (no heading error
    # in it, so a step does not wind it up as it does the integral); 0 and 0: no offset
    turn_offset_deg_s: float = 0.0
    turn_offset_time_constant: float = 0.0  # s; 0: the offset fixed at turn_offset_deg_s
    # 1/s: a trim added to the lean asked for, grown by lean_trim_gain x (the lean asked
    # for - the rebuilt lean) while the lean asked for is inside the limit, held within
    # it: takes out a lean that stays off its reference (the search's own bias), which
    # the offset's estimate cannot see; 0: off
    lean_trim_gain: float = 0.0
    # The heading command's rate (deg/s; the change since the last decision over the
    # period, held within turn_per_lean x turn_lean_max_deg) fed forward: the turn asked
    # for is that rate - turn_gain x the error, and in a rollout the command moves on at
    # that rate. For a path's command, which turns as the loop goes; a step's jump is one
    # period's rate (docs/steering-predictive.md, "The waypoint course along a path").
    command_rate_feedforward: bool = False
    # The fed-forward rate's lean (rate / turn_per_lean) added after the feedback's clip
    # to +-turn_lean_max_deg, not inside it: the feedback keeps its limit while the lean
    # that follows the path's own turn comes on top (the total within twice the limit).
    # Off: one clip of both, so on a turn the feedback has only what the path leaves it.
    command_rate_outside_limit: bool = False
    # Stop a rollout once its running cost passes the best so far (every term of the
    # cost is >= 0, so it cannot be the least): the same decisions, fewer simulated
    # seconds; the plan's worst_cost and fallen are then of what was simulated.
    prune: bool = True
    # s, the attitude filter's time constant (the IMU attitude's weight per second is
    # 1 / tau, the gyro carries the rest); 0: the IMU's attitude as it comes
    attitude_time_constant: float = 0.5
    # m, how deep the rebuilt state puts the lowest point into the ground (point
    # contact's compliance at the loop's weight; docs/steering-predictive.md)
    contact_depth: float = 0.0
    # How far (0..1) the rebuilt CoM height and velocity move toward those the last
    # decision's best rollout predicted for now: rolling without slip at the lowest
    # point misses the bounce, the model's own prediction carries it; 0: sensors only.
    prediction_weight: float = 0.0
    # Where the planner's state comes from: "sensors", rebuilt from the IMU and the
    # encoders (the controller); "plant", the plant's TRUE state, a diagnostic that
    # splits what the rebuilt state costs from the rest (not a controller the robot has,
    # never counted for a target; docs/steering-predictive.md, "The kick")
    state_source: str = "sensors"

    def validate(self, period: float, prefix: str = "steering.predictive.") -> None:
        finite_fields(self, prefix)
        for name in ("horizon", "decision_period", "sample_period"):
            value = getattr(self, name)
            require(value > 0, f"{prefix}{name}: must be > 0 s, got {value}")
        for name, b, what in (
            ("horizon", self.sample_period, "sample_period"),
            ("decision_period", self.sample_period, "sample_period"),
            ("decision_period", period, "steering.period"),
        ):
            k = getattr(self, name) / b
            require(
                abs(k - round(k)) < 1e-6,
                f"{prefix}{name}: {getattr(self, name):g} s must be a multiple of {what} ({b:g} s)",
            )
        require(
            self.decision_period <= self.horizon + 1e-9,
            f"{prefix}decision_period: {self.decision_period} s is longer than the horizon "
            f"({self.horizon} s)",
        )
        require(
            self.bend_fractions and all(abs(f) <= 1 for f in self.bend_fractions),
            f"{prefix}bend_fractions: expected fractions of u_max_deg in [-1, 1], "
            f"got {self.bend_fractions}",
        )
        require(
            all(0 < abs(f) <= 1 for f in self.bend_deltas),
            f"{prefix}bend_deltas: expected non-zero fractions of u_max_deg in [-1, 1], "
            f"got {self.bend_deltas}",
        )
        require(
            all(abs(f) <= 1 for f in self.switch_fractions),
            f"{prefix}switch_fractions: expected fractions of u_max_deg in [-1, 1], "
            f"got {self.switch_fractions}",
        )
        if self.switch_fractions:
            k = self.switch_after / self.sample_period
            require(
                abs(k - round(k)) < 1e-6 and 0 < round(k) * self.sample_period < self.horizon,
                f"{prefix}switch_after: {self.switch_after:g} s must be a multiple of "
                f"sample_period ({self.sample_period:g} s) inside the horizon "
                f"(0, {self.horizon:g}) s",
            )
        for name in (
            "switch_above_deg",
            "effort_weight",
            "heading_weight",
            "attitude_time_constant",
            "terminal_weight",
            "terminal_lead",
            "turn_gain",
            "turn_integral_gain",
            "turn_offset_time_constant",
            "lean_trim_gain",
        ):
            value = getattr(self, name)
            require(value >= 0, f"{prefix}{name}: must be >= 0, got {value}")
        require(
            self.turn_integral_gain == 0 or self.turn_gain > 0,
            f"{prefix}turn_integral_gain: an integral needs the proportional part, "
            f"turn_gain > 0 (got turn_gain: {self.turn_gain})",
        )
        for name in ("turn_offset_deg_s", "turn_offset_time_constant", "lean_trim_gain"):
            require(
                getattr(self, name) == 0 or self.turn_gain > 0,
                f"{prefix}{name}: needs the lean reference, turn_gain > 0 "
                f"(got turn_gain: {self.turn_gain})",
            )
        require(
            abs(self.turn_offset_deg_s) <= abs(self.turn_per_lean) * self.turn_lean_max_deg,
            f"{prefix}turn_offset_deg_s: {self.turn_offset_deg_s} deg/s is more than the lean "
            f"limit can undo (turn_per_lean x turn_lean_max_deg = "
            f"{abs(self.turn_per_lean) * self.turn_lean_max_deg:g} deg/s)",
        )
        require(
            self.turn_per_lean < 0,
            f"{prefix}turn_per_lean: must be < 0 deg/s per deg (the loop turns against its "
            f"lean from the vertical), got {self.turn_per_lean}",
        )
        require(
            0 < self.turn_lean_max_deg < self.fallen_deg,
            f"{prefix}turn_lean_max_deg: must be in (0, fallen_deg = {self.fallen_deg}) deg, "
            f"got {self.turn_lean_max_deg}",
        )
        require(
            not self.command_rate_outside_limit or self.command_rate_feedforward,
            f"{prefix}command_rate_outside_limit: needs the rate fed forward, "
            f"command_rate_feedforward: true",
        )
        require(
            self.turn_gain == 0 or self.lean_from == "vertical",
            f"{prefix}turn_gain: a lean reference needs lean_from: vertical (the lean that "
            f"turns the loop), got lean_from: {self.lean_from}",
        )
        require(
            self.lean_from in ("slope", "vertical"),
            f"{prefix}lean_from: expected slope or vertical, got {self.lean_from!r}",
        )
        require(
            0 < self.fallen_deg <= 90,
            f"{prefix}fallen_deg: must be in (0, 90] deg, got {self.fallen_deg}",
        )
        require(
            self.state_source in ("sensors", "plant"),
            f"{prefix}state_source: expected sensors or plant, got {self.state_source!r}",
        )
        require(
            0 <= self.prediction_weight <= 1,
            f"{prefix}prediction_weight: must be in [0, 1], got {self.prediction_weight}",
        )
        require(
            0 <= self.contact_depth < 0.01,
            f"{prefix}contact_depth: must be in [0, 0.01) m, got {self.contact_depth}",
        )


@dc.dataclass
class SteeringConfig:
    """The tumbling controller (systems/tumble_controller.py): a heading or a path of
    waypoints, lean regulation inside, posture set-points of one bend family solved for
    closure, fed to the posture PID. Sees only the IMU, the encoders (and what it
    estimates from them)."""

    enabled: bool = False  # off: the constant posture (or the manoeuvre's)
    family: str = "lateral_shift"  # the bend it commands (robot/posture.py, BEND_FAMILIES)
    period: float = 0.01  # s between its updates
    start: float = 0.0  # s; before, it holds the rolling posture (u = 0)
    # "closed_loop" (the feedback below), "open_loop": the fixed bend `bend_deg` from
    # `start` on (ramped at u_rate_max_deg), no feedback (`cobra-drake steer-map`), or
    # "predictive": the bend chosen by simulating candidates on the robot's own model
    # from its sensors (`predictive`, station/predictive.py).
    mode: str = "closed_loop"
    bend_deg: float = 0.0  # deg, the open-loop bend amplitude
    # u = -K . [lean rad, lean rate rad/s, heading error rad, heading rate rad/s,
    # integral of the heading error rad s] (u: the bend amplitude, rad). The default:
    # the best balance measured (docs/steering.md), no heading feedback.
    gains: list[float] = dc.field(default_factory=lambda: [12.0, 5.0, 0.0, 0.0, 0.0])
    # Optional gain schedule: `gains_near` (5 values) for |lean| <= schedule_lean_deg[0],
    # `gains` beyond schedule_lean_deg[1], blended linearly between; [] is no schedule.
    gains_near: list[float] = dc.field(default_factory=list)
    # deg, the lean band [a, b] of that schedule
    schedule_lean_deg: list[float] = dc.field(default_factory=lambda: [2.0, 5.0])
    # The rate law (when given, 6 values; replaces `gains`): du/dt = -K . [lean, lean
    # rate, heading error, heading rate, integral, u], the LQR of the identified model
    # with the bend's rate as its input (analysis/lean_model.py); [] is the `gains` law.
    rate_gains: list[float] = dc.field(default_factory=list)
    # deg, a PRBS of +-excitation_deg added to the bend from `start` (identification)
    excitation_deg: float = 0.0
    excitation_period: float = 0.2  # s, the PRBS's switching period (a new sign each)
    excitation_seed: int = 0  # of the PRBS's signs
    # The curvature law ("steer into the lean"): when > 0, the family's direct turn per
    # degree of bend (deg/m per deg, from the steer map) and `gains` act on a
    # lean-equivalent: u = -(g / (v^2 kappa_u)) K . z, v the estimated speed; 0 is off.
    curvature_per_deg: float = 0.0
    # Phase-scheduled bend: the bend times the weight of the contacting module
    # (STEERING_PHASE_PATTERNS); "none" is no schedule.
    phase_pattern: str = "none"
    # Where the contacting module comes from: "sensors" (the estimator's, from the IMU
    # attitude and the encoders: the lowest module) or "observer" (the centroidal
    # observer's, which must then run in the diagram: observer.enabled, after_run false).
    phase_source: str = "sensors"
    u_max_deg: float = 60.0  # largest bend amplitude
    u_rate_max_deg: float = 200.0  # deg/s, the bend's fastest change
    integral_limit: float = 1.0  # rad s, the heading integral's clamp
    torque_margin: float = 0.8  # the predicted PID command is kept under this x effort limit
    table_knots: int = 17  # closed postures solved across [-u_max, u_max]
    heading_deg: float = 0.0  # the commanded heading (when no steps, no waypoints)
    heading_steps: list[HeadingStep] = dc.field(default_factory=list)
    # Waypoints [x, y] m on the slope plane from the start (x downhill, y across); when
    # given, they replace the heading command.
    waypoints: list[list[float]] = dc.field(default_factory=list)
    waypoint_radius: float = 1.0  # m, a waypoint within this distance counts as passed
    # how the waypoints are steered to: "pursuit", straight at the next one; "legs", along
    # the straight legs between them; "spline", along a natural cubic spline through them
    # (the start included). Along a path the command is the bearing to the point
    # `waypoint_lookahead` m ahead of the nearest point on it (waypoint_aim "carrot"), or
    # the path's direction there less atan(cross-track error / waypoint_lookahead)
    # ("tangent": no inside cut on a curve; systems/tumble_controller.py, WaypointPath)
    waypoint_path: str = "pursuit"
    waypoint_lookahead: float = 4.0  # m, along the path (legs or spline)
    waypoint_aim: str = "carrot"  # "carrot" or "tangent", along a path (the comment above)
    # the spline's start: "natural" (no curvature), or "heading", leaving the start along
    # initial.heading_deg, the way the loop rolls off (no step in the command at t = 0)
    waypoint_start: str = "natural"
    encoder_resolution_deg: float = 360.0 / 4096  # the XH540's 12-bit encoder
    encoder_velocity_resolution: float = 0.229 * 2 * math.pi / 60  # rad/s (0.229 rev/min)
    imu: ImuConfig = dc.field(default_factory=ImuConfig)
    predictive: PredictiveConfig = dc.field(default_factory=PredictiveConfig)

    def validate(self, joint_limit_deg: float, prefix: str = "steering.") -> None:
        finite_fields(self, prefix)
        require(
            self.family in STEERING_FAMILIES,
            f"{prefix}family: unknown '{self.family}' (choose from {', '.join(STEERING_FAMILIES)})",
        )
        require(self.period > 0, f"{prefix}period: must be > 0 s, got {self.period}")
        require(
            self.mode in STEERING_MODES,
            f"{prefix}mode: unknown '{self.mode}' (choose from {', '.join(STEERING_MODES)})",
        )
        self.predictive.validate(self.period, f"{prefix}predictive.")
        require(
            abs(self.bend_deg) <= self.u_max_deg,
            f"{prefix}bend_deg: {self.bend_deg} deg is beyond u_max_deg = {self.u_max_deg}",
        )
        require(self.start >= 0, f"{prefix}start: must be >= 0 s, got {self.start}")
        require(len(self.gains) == 5, f"{prefix}gains: expected 5 values, got {self.gains}")
        require(
            len(self.rate_gains) in (0, 6),
            f"{prefix}rate_gains: expected [] or 6 values, got {self.rate_gains}",
        )
        require(
            self.curvature_per_deg >= 0,
            f"{prefix}curvature_per_deg: must be >= 0 deg/m per deg, got {self.curvature_per_deg}",
        )
        require(
            self.phase_pattern in STEERING_PHASE_PATTERNS,
            f"{prefix}phase_pattern: unknown '{self.phase_pattern}' (choose from "
            f"{', '.join(STEERING_PHASE_PATTERNS)})",
        )
        require(
            self.phase_source in STEERING_PHASE_SOURCES,
            f"{prefix}phase_source: unknown '{self.phase_source}' (choose sensors or observer)",
        )
        require(
            self.excitation_deg >= 0,
            f"{prefix}excitation_deg: must be >= 0 deg, got {self.excitation_deg}",
        )
        require(
            self.excitation_period > 0,
            f"{prefix}excitation_period: must be > 0 s, got {self.excitation_period}",
        )
        require(
            self.excitation_seed >= 0,
            f"{prefix}excitation_seed: must be >= 0, got {self.excitation_seed}",
        )
        require(
            len(self.gains_near) in (0, 5),
            f"{prefix}gains_near: expected [] or 5 values, got {self.gains_near}",
        )
        a = self.schedule_lean_deg
        require(
            len(a) == 2 and 0 <= a[0] <= a[1],
            f"{prefix}schedule_lean_deg: expected [a, b] deg with 0 <= a <= b, got {a}",
        )
        require(
            0 < self.u_max_deg < joint_limit_deg,
            f"{prefix}u_max_deg: must be in (0, {joint_limit_deg}) deg, got {self.u_max_deg}",
        )
        for name in ("u_rate_max_deg", "integral_limit", "waypoint_radius"):
            value = getattr(self, name)
            require(value > 0, f"{prefix}{name}: must be > 0, got {value}")
        require(
            0 < self.torque_margin <= 1,
            f"{prefix}torque_margin: must be in (0, 1], got {self.torque_margin}",
        )
        require(
            self.table_knots >= 3 and self.table_knots % 2 == 1,
            f"{prefix}table_knots: must be odd and >= 3 (0 is a knot), got {self.table_knots}",
        )
        for name in ("encoder_resolution_deg", "encoder_velocity_resolution"):
            value = getattr(self, name)
            require(value >= 0, f"{prefix}{name}: must be >= 0, got {value}")
        for k, step in enumerate(self.heading_steps):
            require(step.at >= 0, f"{prefix}heading_steps[{k}].at: must be >= 0 s, got {step.at}")
        require(
            self.waypoint_path in WAYPOINT_PATHS,
            f"{prefix}waypoint_path: unknown '{self.waypoint_path}' (one of {WAYPOINT_PATHS})",
        )
        require(
            self.waypoint_aim in WAYPOINT_AIMS,
            f"{prefix}waypoint_aim: unknown '{self.waypoint_aim}' (one of {WAYPOINT_AIMS})",
        )
        require(
            self.waypoint_aim == "carrot" or self.waypoint_path != "pursuit",
            f"{prefix}waypoint_aim: 'tangent' needs a path (waypoint_path legs or spline), "
            "not pursuit",
        )
        require(
            self.waypoint_start in WAYPOINT_STARTS,
            f"{prefix}waypoint_start: unknown '{self.waypoint_start}' (one of {WAYPOINT_STARTS})",
        )
        require(
            self.waypoint_start == "natural" or self.waypoint_path == "spline",
            f"{prefix}waypoint_start: 'heading' needs waypoint_path spline, "
            f"not {self.waypoint_path}",
        )
        require(
            self.waypoint_lookahead > 0,
            f"{prefix}waypoint_lookahead: must be > 0 m, got {self.waypoint_lookahead}",
        )
        before = [0.0, 0.0]
        for k, w in enumerate(self.waypoints):
            require(len(w) == 2, f"{prefix}waypoints[{k}]: expected [x, y] m, got {w}")
            require(
                math.dist(w, before) > 0,
                f"{prefix}waypoints[{k}]: {w} is where the leg to it starts (the start or "
                "the waypoint before): a leg needs a length",
            )
            before = w
        self.imu.validate(f"{prefix}imu.")


@dc.dataclass
class ScenarioConfig:
    """A whole tumbling scenario: robot, ground, control, start, kicks and outputs."""

    name: str = "scenario"  # shown in progress lines and summaries
    duration: float = 10.0  # s of simulated time
    model: ModelConfig = dc.field(default_factory=ModelConfig)
    environment: EnvironmentConfig = dc.field(default_factory=EnvironmentConfig)
    contact: ContactConfig = dc.field(default_factory=ContactConfig)
    integrator: IntegratorConfig = dc.field(default_factory=IntegratorConfig)
    posture: PostureConfig = dc.field(default_factory=PostureConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    initial: InitialConfig = dc.field(default_factory=InitialConfig)
    kicks: list[KickConfig] = dc.field(default_factory=list)
    limits: LimitsConfig = dc.field(default_factory=LimitsConfig)
    output: OutputConfig = dc.field(default_factory=OutputConfig)
    observer: ObserverConfig = dc.field(default_factory=ObserverConfig)
    maneuver: ManeuverConfig = dc.field(default_factory=ManeuverConfig)
    topple: ToppleConfig = dc.field(default_factory=ToppleConfig)
    steering: SteeringConfig = dc.field(default_factory=SteeringConfig)

    def validate(self) -> None:
        """Raises ConfigError naming the first field whose value is impossible."""
        require(
            math.isfinite(self.duration) and self.duration > 0,
            f"duration: must be > 0 s, got {self.duration}",
        )
        self.model.validate()
        self.environment.validate()
        self.contact.validate()
        require(
            self.environment.terrain.is_flat() or self.contact.model != "paper",
            "environment.terrain: rough ground needs Drake's contact (contact.model: point "
            "or hydroelastic); the paper's ground law knows only the plane",
        )
        self.integrator.validate()
        # Drake 1.58 rejects constraints (the latch's weld) on a continuous plant under
        # every integrator but CENIC; a discrete plant would apply the law once per step.
        require(
            self.contact.model != "paper" or self.integrator.scheme == "cenic",
            "contact.model: 'paper' runs on a continuous plant with error-controlled "
            "integration; set integrator.scheme: cenic (the only Drake 1.58 integrator "
            "that accepts the latch's weld constraint on a continuous plant)",
        )
        self.posture.validate(self.model.joint_limit_deg)
        self.controller.validate()
        self.initial.validate()
        for j, kick in enumerate(self.kicks):
            kick.validate(f"kicks[{j}].")
        self.limits.validate()
        self.output.validate()
        self.observer.validate(self.integrator)
        self.maneuver.validate(self.model.joint_limit_deg)
        if self.maneuver.enabled and self.maneuver.start == "standing":
            require(
                self.initial.resting_side == 3 and self.initial.latched,
                "maneuver.start: standing starts latched on side (L06, L07), whose "
                "downhill vertex J07 the CoM shift leans over: set initial.resting_side: 3 "
                "and initial.latched: true",
            )
        self.topple.validate()
        self.steering.validate(self.model.joint_limit_deg)
        # The observers' contact estimate as the phase: only from observers that run in
        # the diagram (with observer.after_run they are computed after the run).
        require(
            not (self.steering.enabled and self.steering.phase_source == "observer")
            or (self.observer.enabled and not self.observer.after_run),
            "steering.phase_source: 'observer' needs the observers online in the diagram: "
            "set observer.enabled: true and observer.after_run: false (or phase_source: "
            "sensors, the estimator's own contact phase)",
        )
        require(
            not (self.steering.enabled and self.maneuver.enabled),
            "steering.enabled: the controller steers the latched loop; it cannot run with "
            "maneuver.enabled (both would set the posture)",
        )
