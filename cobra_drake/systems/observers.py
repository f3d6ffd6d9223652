"""Momentum observers: estimate the external forces on COBRA from its state alone.

Both observers are first-order residual filters (De Luca and Mattone). For a momentum
p that obeys dp/dt = known(t) + ext(t), the residual

    r(t) = K [p(t) - p(0) - integral_0^t (known + r) ds]

obeys dr/dt = K (ext - r): a first-order low-pass of the unknown `ext` with gain K
(1/s, the bandwidth), computed from momenta without differentiating velocities. Here it
runs on a discrete clock of period h = 1/rate as the exact discretisation of that ODE,

    r_k+1 = r_k + (1 - exp(-K h)) [(p_k+1 - p_k) / h - known_k - r_k],

with `known_k` held over the period (zero-order hold, as a discrete plant applies it).
For K h << 1 this is the residual form above; K h >> 1 makes it deadbeat (the mean
external force over the last period). The output is evaluated from the current state
(direct feedthrough of p), so an estimate at time t uses the momentum at t: no sample
of delay.

- `CentroidalMomentumObserver`: p = (P, sigma), the robot's linear momentum and its
  angular momentum about its CoM. dP/dt = m g + F_ext and dsigma/dt = M_ext about the
  CoM: joint torques and the latch's weld forces are internal and cancel, so it works
  with the loop closed. On a discrete plant stepping at the observer's rate it uses the
  plant's own discrete balance instead (see the class), where the cancellation is exact.
  From the contact wrench it finds the centre of pressure on the ground plane and the
  module touching the ground.
- `GeneralizedMomentumObserver`: p = M(q) v for the open chain, dp/dt = tau + C^T v +
  tau_g + tau_ext, estimating tau_ext (generalised). Latched, the weld's constraint
  forces are not in tau, so they appear in its estimate.
- `NoisyStateSensor`: the state plus seeded Gaussian noise, the state an observer sees.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from cobra_drake.errors import ConfigError
from cobra_drake.geometry import cross
from cobra_drake.model import MODULE_NAMES

# Layout of the centroidal observer's "estimate" output.
FORCE = slice(0, 3)  # contact force on the robot, world frame, N
MOMENT = slice(3, 6)  # its moment about the robot's CoM, world frame, N m
COP = slice(6, 9)  # centre of pressure on the ground plane, m (NaN without contact)
MODULE = 9  # contacting module, 1..12 (L01..L12), 0 without contact
SIZE = 10


def check_gain_rate(gain: float, rate: float, prefix: str = "observer.") -> None:
    """Raises ConfigError unless gain (1/s) and rate (Hz) are finite and > 0."""
    for name, value, unit in (("gain", gain, "1/s"), ("rate", rate, "Hz")):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"{prefix}{name}: must be a finite number > 0 {unit}, got {value!r}")


def quaternion_starts(plant) -> list[int]:
    """Position indices where a floating body's quaternion (w, x, y, z) starts."""
    starts = []
    for index in plant.GetFloatingBaseBodies():
        body = plant.get_body(index)
        if body.has_quaternion_dofs():
            starts.append(body.floating_positions_start())
    return starts


class PlantDynamics:
    """The plant's quantities at one measured state [q; v], each computed at most once
    and shared by the observers that see that state (they update at the same
    instants): mass matrix, tau_g - C v, velocities, the robot's CoM, in world.
    `at(x)` selects the state; the getters evaluate lazily. Plain Python, keyed by the
    state's bytes, so the answer is right whichever context asks."""

    def __init__(self, plant, instance=None):
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self._instances = None if instance is None else [instance]
        self.key = None
        self.memo: dict = {}  # values at the selected state, cleared when it changes

    def at(self, x: np.ndarray) -> "PlantDynamics":
        key = x.tobytes()
        if key != self.key:
            self.plant.SetPositionsAndVelocities(self.context, x)
            self.key, self.memo = key, {}
        return self

    def mass_matrix(self) -> np.ndarray:
        memo = self.memo
        if "M" not in memo:
            memo["M"] = self.plant.CalcMassMatrix(self.context)
        return memo["M"]

    def velocities(self) -> np.ndarray:
        memo = self.memo
        if "v" not in memo:
            memo["v"] = self.plant.GetVelocities(self.context)
        return memo["v"]

    def gravity_minus_bias(self) -> np.ndarray:
        """tau_g(q) - C(q, v) v, generalized (N m or N); do not modify in place."""
        memo = self.memo
        if "g-Cv" not in memo:
            memo["g-Cv"] = (self.plant.CalcGravityGeneralizedForces(self.context)
                            - self.plant.CalcBiasTerm(self.context))
        return memo["g-Cv"]

    def com(self) -> np.ndarray:
        """The CoM of the instance given at construction (else of all bodies), m."""
        memo = self.memo
        if "com" not in memo:
            memo["com"] = (self.plant.CalcCenterOfMassPositionInWorld(self.context)
                           if self._instances is None else
                           self.plant.CalcCenterOfMassPositionInWorld(self.context,
                                                                      self._instances))
        return memo["com"]


class _ResidualObserver(LeafSystem):
    """The residual filter shared by both observers. A subclass provides the momentum
    p(x) (`_momentum`) and the known rate of change (`_known`), or overrides `_sample`
    and `_external` for another discrete form; this class keeps the discrete state
    [t_k, r_k, sample_k] (sample = [p_k, known_k, extra]) and evaluates r at any time.
    The plant is evaluated through `dynamics` (a PlantDynamics, shared with other
    observers of the same state, else its own)."""

    def __init__(self, plant, size: int, gain: float, rate: float, extra: int = 0,
                 dynamics: PlantDynamics | None = None):
        super().__init__()
        check_gain_rate(gain, rate)
        self._plant = plant
        self._dyn = dynamics if dynamics is not None else PlantDynamics(plant)
        self._scratch = self._dyn.context
        self._n = size
        self.gain = float(gain)
        self.rate = float(rate)
        self._nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("state", self._nx)
        self._xd = self.DeclareDiscreteState(1 + 3 * size + extra)
        # Unrestricted, not discrete, updates: a discrete MultibodyPlant advances its
        # state in an unrestricted update, which Drake runs before discrete ones, so a
        # discrete update here would see the state of the next step. Unrestricted
        # updates at one instant all see the same (pre-update) context.
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / self.rate, 0.0, self._update)
        self._r_key = None
        self._r = None

    def _measured(self, context) -> PlantDynamics:
        """The plant at the measured state: the logger and the update at one instant
        see the same state, so it is evaluated once."""
        return self._dyn.at(self._state_port.Eval(context))

    def _momentum(self, dyn) -> np.ndarray:  # p at the measured state, size n
        raise NotImplementedError

    def _known(self, context, dyn) -> np.ndarray:  # dp/dt of the known forces, size n
        raise NotImplementedError

    def _sample(self, context, dyn) -> np.ndarray:
        """What an update stores: [p, known]."""
        return np.concatenate([self._momentum(dyn), self._known(context, dyn)])

    def _external(self, context, dyn, sample, dt) -> np.ndarray:
        """The mean unknown rate of change of p since the last update, dt s ago."""
        n = self._n
        return (self._momentum(dyn) - sample[:n]) / dt - sample[n:2 * n]

    def residual(self, context, dyn: PlantDynamics | None = None) -> np.ndarray:
        """The estimate r of the unknown rate of change of p, at the context's time."""
        z = context.get_discrete_state(self._xd).get_value()
        n, t = self._n, context.get_time()
        dt = t - z[0]
        if dt <= 1e-12:
            return z[1:1 + n].copy()
        dyn = self._measured(context) if dyn is None else dyn
        key = (dyn.key, t, z.tobytes())
        if key != self._r_key:
            r_k = z[1:1 + n]
            beta = -math.expm1(-self.gain * dt)  # 1 - exp(-K dt), accurate for small K dt
            self._r = r_k + beta * (self._external(context, dyn, z[1 + n:], dt) - r_k)
            self._r_key = key
        return self._r

    def _initialize(self, context, state):
        dyn = self._measured(context)
        z = np.concatenate([[context.get_time()], np.zeros(self._n), self._sample(context, dyn)])
        state.get_mutable_discrete_state(self._xd).SetFromVector(z)

    def _update(self, context, state):
        dyn = self._measured(context)
        z = np.concatenate([[context.get_time()], self.residual(context, dyn),
                            self._sample(context, dyn)])
        state.get_mutable_discrete_state(self._xd).SetFromVector(z)


def center_of_pressure(force, moment_cm, p_cm, X_WG, threshold: float) -> np.ndarray:
    """Rows of the points on the ground plane (X_WG: its z is the normal, its origin on
    the plane) where `force` (N, world) with `moment_cm` (N m, about `p_cm`, m) acts as
    one force plus a moment about the plane normal (force-plate centre of pressure);
    NaN where the normal force is below `threshold` (N). Arguments are rows (n, 3)."""
    R, o = X_WG.rotation().matrix(), X_WG.translation()
    force, moment_cm, p_cm = (np.atleast_2d(np.asarray(a, float)) for a in (force, moment_cm, p_cm))
    f_G = force @ R  # rows of R_GW f
    m_G = (moment_cm + cross(p_cm - o, force)) @ R
    ok = f_G[:, 2] >= threshold
    fz = np.where(ok, f_G[:, 2], 1.0)
    cop = o + np.outer(-m_G[:, 1] / fz, R[:, 0]) + np.outer(m_G[:, 0] / fz, R[:, 1])
    cop[~ok] = np.nan
    return cop


def nearest_module(points, positions, axes, half_lengths, radii) -> np.ndarray:
    """For each row of `points` (n, 3), the 1-based index of the module whose shell is
    nearest it, 0 where the point is NaN. `positions` and `axes` (n, modules, 3) are the
    shells' centres and unit axes in world, `half_lengths` and `radii` (modules,) their
    sizes, m. Distance to a cylinder: radial beyond the shell, axial beyond the end
    faces. (A capsule would not do: at a hexagon vertex the neighbour's end cap reaches
    the rim where the contact is.)"""
    points = np.atleast_2d(np.asarray(points, float))
    d = points[:, None, :] - positions
    s = np.einsum("nmk,nmk->nm", d, axes)
    d2 = np.einsum("nmk,nmk->nm", d, d)
    radial = np.sqrt(np.maximum(d2 - s * s, 0.0)) - radii
    axial = np.abs(s) - half_lengths
    gap = (np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
           + np.minimum(np.maximum(radial, axial), 0.0))
    finite = np.isfinite(points).all(axis=1)
    best = np.argmin(np.where(finite[:, None], gap, 0.0), axis=1) + 1
    return np.where(finite, best, 0)


class CentroidalMomentumObserver(_ResidualObserver):
    """Estimates the contact wrench on the whole robot from its centroidal momentum.

    Inputs: `state` (the plant's [q; v], possibly noisy) and `kick_force` (optional, 6:
    a known applied force in world, N, and its point of application, m, as KickSource
    gives it; unconnected means none is known). Outputs:

    - `contact_wrench` (6): [force (N); moment about the CoM (N m)], world frame: all
      external forces except gravity and the known kick.
    - `center_of_pressure` (3, m): the point of the ground plane through which the
      wrench acts as a single force plus a moment about the plane normal (force-plate
      centre of pressure); NaN while the estimated normal force is below
      `contact_threshold`.
    - `contact_module` (1): the module whose shell is nearest that point, 1..12, else 0.
    - `estimate` (10): all of the above, laid out as FORCE, MOMENT, COP, MODULE.

    The wrench is the filter; the point and the module are geometry on it at the same
    state, also available for logged samples (`estimates_from`).

    `gain` K (1/s) and `rate` (Hz) as in the module docstring. `X_WG` is the ground
    frame (its z is the normal; its origin lies on the ground plane); `module_shapes` is
    [(length, radius)] of L01..L12 (m), the shells as cylinders along each body's z.

    Discrete form. A discrete plant (`time_step` > 0) does not conserve the continuous
    momentum exactly: its step M(q_n)(v_n+1 - v_n) = dt (tau_g - C v)(q_n, v_n) + ...
    then moves q, so (P, sigma) drift by O(time step) of the internal (joint, weld)
    forces, which then leak into the estimate. When the observer's period equals the
    plant's step it therefore measures the same balance the plant integrates: the
    floating base's rows of M(q_k) times (v - v_k) against dt [tau_g - C v]_base(q_k,
    v_k), i.e. the change of the total spatial momentum about the base origin at fixed
    configuration; internal forces have no component there. `discrete_form` says
    which form is in use.
    """

    def __init__(self, plant, instance, X_WG, module_shapes, gain: float, rate: float,
                 contact_threshold: float = 2.0, time_step: float = 0.0,
                 dynamics: PlantDynamics | None = None):
        discrete = bool(time_step > 0 and rate > 0 and abs(rate * time_step - 1.0) < 1e-9)
        super().__init__(plant, 6, gain, rate,
                         extra=6 * plant.num_velocities() + 3 if discrete else 0,
                         dynamics=dynamics if dynamics is not None
                         else PlantDynamics(plant, instance))
        self.discrete_form = discrete
        if not contact_threshold > 0:
            raise ConfigError(f"observer.contact_threshold: must be > 0 N, "
                              f"got {contact_threshold!r}")
        self._instance = [instance]
        self._mass = plant.CalcTotalMass(self._scratch, self._instance)
        self._gravity_force = self._mass * plant.gravity_field().gravity_vector()
        self.contact_threshold = float(contact_threshold)
        self.X_WG = X_WG
        self._bodies = [plant.GetBodyByName(n, instance) for n in MODULE_NAMES]
        base = plant.GetUniqueFloatingBaseBodyOrThrow(instance)
        self._base = base
        self._base_v = slice(base.floating_velocities_start_in_v(),
                             base.floating_velocities_start_in_v() + 6)  # [w; v] in world
        shapes = np.asarray(module_shapes, dtype=float)
        self.half_lengths, self.radii = shapes[:, 0] / 2, shapes[:, 1].copy()
        self._kick_port = self.DeclareVectorInputPort("kick_force", 6)
        self.DeclareVectorOutputPort("contact_wrench", 6, self._calc_wrench)
        self.DeclareVectorOutputPort("center_of_pressure", 3, self._calc_cop)
        self.DeclareVectorOutputPort("contact_module", 1, self._calc_module)
        self.DeclareVectorOutputPort("estimate", SIZE, self._calc_estimate)

    def _kick(self, context):
        """(force N, point m) of the known kick, or None."""
        if not self._kick_port.HasValue(context):
            return None
        kick = self._kick_port.Eval(context)
        return kick[:3], kick[3:]

    # --- Continuous form: p = [P; sigma about the CoM].
    def _momentum(self, dyn):
        memo = dyn.memo
        if "P,sigma" not in memo:
            h = self._plant.CalcSpatialMomentumInWorldAboutPoint(
                self._scratch, self._instance, dyn.com())
            memo["P,sigma"] = np.concatenate([h.translational(), h.rotational()])
        return memo["P,sigma"]

    def _known(self, context, dyn):
        known = np.concatenate([self._gravity_force, np.zeros(3)])
        kick = self._kick(context)
        if kick is not None:
            known[:3] += kick[0]
            known[3:] += cross(kick[1] - dyn.com(), kick[0])
        return known

    # --- Discrete form: sample = [h_Bo (6), known (6), base rows of M (6 nv), p_Bo (3)],
    # wrenches as [moment about the base origin Bo; force], world frame.
    def _sample(self, context, dyn):
        if not self.discrete_form:
            return super()._sample(context, dyn)
        b = self._base_v
        M_base = dyn.mass_matrix()[b]
        known = dyn.gravity_minus_bias()[b].copy()
        p_Bo = self._plant.EvalBodyPoseInWorld(self._scratch, self._base).translation()
        kick = self._kick(context)
        if kick is not None:
            known[:3] += cross(kick[1] - p_Bo, kick[0])
            known[3:] += kick[0]
        return np.concatenate([M_base @ dyn.velocities(), known, M_base.ravel(), p_Bo])

    def _external(self, context, dyn, sample, dt):
        if not self.discrete_form:
            return super()._external(context, dyn, sample, dt)
        M_base = sample[12:-3].reshape(6, -1)
        w = (M_base @ dyn.velocities() - sample[:6]) / dt - sample[6:12]
        force = w[3:]
        return np.concatenate([force, w[:3] - cross(dyn.com() - sample[-3:], force)])

    def estimates_from(self, wrench, p_cm, positions, axes):
        """(centre of pressure rows (n, 3), module (n,)) for wrench rows (n, 6: force,
        moment about the CoM) at states with CoM `p_cm` (n, 3) and module centres and
        axes `positions`, `axes` (n, 12, 3): the outputs' geometry, for logged samples."""
        wrench = np.atleast_2d(wrench)
        cop = center_of_pressure(wrench[:, FORCE], wrench[:, MOMENT], p_cm, self.X_WG,
                                 self.contact_threshold)
        return cop, nearest_module(cop, positions, axes, self.half_lengths, self.radii)

    def estimate(self, context) -> np.ndarray:
        """The `estimate` vector (FORCE, MOMENT, COP, MODULE) at the context's time."""
        dyn = self._measured(context)
        r = self.residual(context, dyn)
        memo = dyn.memo
        if "module frames" not in memo:
            poses = [self._plant.EvalBodyPoseInWorld(self._scratch, b) for b in self._bodies]
            memo["module frames"] = (np.array([X.translation() for X in poses])[None],
                                     np.array([X.rotation().col(2) for X in poses])[None])
        cop, module = self.estimates_from(r, dyn.com()[None], *memo["module frames"])
        out = np.empty(SIZE)
        out[FORCE], out[MOMENT], out[COP], out[MODULE] = r[:3], r[3:], cop[0], module[0]
        return out

    def _calc_wrench(self, context, output: BasicVector):
        output.SetFromVector(self.residual(context))

    def _calc_cop(self, context, output):
        output.SetFromVector(self.estimate(context)[COP])

    def _calc_module(self, context, output):
        output.SetFromVector([self.estimate(context)[MODULE]])

    def _calc_estimate(self, context, output):
        output.SetFromVector(self.estimate(context))


def mdot_times_v(plant, context, scratch, relative_step: float = 1e-6) -> np.ndarray:
    """dM/dt v = sum_j (dM/dq_j) qdot_j v at the state of `context` (qdot = N(q) v),
    by a central difference of M along qdot (error ~1e-9 relative; see
    `mdot_times_v_autodiff` for the exact value, 20x slower). `scratch` is a context of
    `plant` this may overwrite."""
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    qdot = plant.MapVelocityToQDot(context, v)
    speed = np.max(np.abs(qdot))
    if speed == 0.0:
        return np.zeros_like(v)
    eps = relative_step / speed  # the positions move by about 1e-6 (rad or m)
    plant.SetPositions(scratch, q + eps * qdot)
    M_plus = plant.CalcMassMatrix(scratch)
    plant.SetPositions(scratch, q - eps * qdot)
    M_minus = plant.CalcMassMatrix(scratch)
    return (M_plus - M_minus) @ v / (2.0 * eps)


def mdot_times_v_autodiff(plant, context, ad_plant=None, ad_context=None) -> np.ndarray:
    """Exact dM/dt v by forward-mode AutoDiffXd (one derivative direction, qdot)."""
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    ad_plant = ad_plant or plant.ToAutoDiffXd()
    ad_context = ad_context or ad_plant.CreateDefaultContext()
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    qdot = plant.MapVelocityToQDot(context, v)
    ad_plant.SetPositions(ad_context, InitializeAutoDiff(q, qdot.reshape(-1, 1)))
    return ExtractGradient(ad_plant.CalcMassMatrix(ad_context) @ v)[:, 0]


def coriolis_transpose_times_v(plant, context, scratch) -> np.ndarray:
    """C(q, v)^T v = dM/dt v - C(q, v) v (N m or N): the velocity term of
    d(M v)/dt = tau + C^T v + tau_g + tau_ext. CalcBiasTerm gives C v, which differs."""
    return mdot_times_v(plant, context, scratch) - plant.CalcBiasTerm(context)


class GeneralizedMomentumObserver(_ResidualObserver):
    """Joint-space momentum observer (De Luca): estimates the external generalised
    force tau_ext (nv; N m for joints, [moment; force] of the floating base in world for
    its six velocities) from p = M(q) v, dp/dt = B u + tau_g - D v + C^T v + tau_ext.

    Inputs: `state` ([q; v]) and `actuation` (the applied actuator efforts, N m, in the
    plant's actuator order). Output: `generalized_force` (nv). Known terms: B u, gravity
    tau_g(q), joint damping -D v and C^T v (`coriolis_transpose_times_v`). Meant for
    the open chain: the latch's weld forces are unknown to it and show up in tau_ext.

    Discrete form. As for the centroidal observer, a discrete plant stepping at the
    observer's rate integrates M(q_k)(v_k+1 - v_k) = dt (B u - C v + tau_g)(q_k, v_k) -
    dt D v_k+1 + ...; the continuous form above is off from it by O(time step) of the
    joint dynamics (tens of N m at 15 deg posture errors). With `time_step` equal to the
    period it measures that balance instead (C v then enters, as the plant has it);
    `discrete_form` says which is in use.
    """

    def __init__(self, plant, gain: float, rate: float, time_step: float = 0.0,
                 dynamics: PlantDynamics | None = None):
        nv = plant.num_velocities()
        discrete = bool(time_step > 0 and rate > 0 and abs(rate * time_step - 1.0) < 1e-9)
        super().__init__(plant, nv, gain, rate, extra=nv * nv if discrete else 0,
                         dynamics=dynamics)
        self.discrete_form = discrete
        self._fd = plant.CreateDefaultContext()
        self._B = plant.MakeActuationMatrix()
        self._damping = np.zeros(nv)
        for index in plant.GetJointIndices():
            joint = plant.get_joint(index)
            if joint.num_velocities() > 0:
                start = joint.velocity_start()
                self._damping[start:start + joint.num_velocities()] = joint.default_damping_vector()
        self._actuation_port = self.DeclareVectorInputPort("actuation", plant.num_actuators())
        self.DeclareVectorOutputPort("generalized_force", nv,
                                     lambda context, out: out.SetFromVector(self.residual(context)))

    def _momentum(self, dyn):
        memo = dyn.memo
        if "Mv" not in memo:
            memo["Mv"] = dyn.mass_matrix() @ dyn.velocities()
        return memo["Mv"]

    def _known(self, context, dyn):
        plant, ctx = self._plant, self._scratch
        u = self._actuation_port.Eval(context)
        return (self._B @ u + plant.CalcGravityGeneralizedForces(ctx)
                - self._damping * dyn.velocities()
                + coriolis_transpose_times_v(plant, ctx, self._fd))

    # Discrete form: sample = [M v, B u + tau_g - C v, M flattened].
    def _sample(self, context, dyn):
        if not self.discrete_form:
            return super()._sample(context, dyn)
        known = self._B @ self._actuation_port.Eval(context) + dyn.gravity_minus_bias()
        return np.concatenate([self._momentum(dyn), known, dyn.mass_matrix().ravel()])

    def _external(self, context, dyn, sample, dt):
        if not self.discrete_form:
            return super()._external(context, dyn, sample, dt)
        n = self._n
        v = dyn.velocities()
        M_k = sample[2 * n:].reshape(n, n)
        # Joint damping acts implicitly, on the new velocity.
        return (M_k @ v - sample[:n]) / dt - sample[n:2 * n] + self._damping * v


class NoisyStateSensor(LeafSystem):
    """The plant state plus zero-mean Gaussian noise: `state` in, `measured_state` out.

    Standard deviations: `noise_position` on every generalised position (rad or m; on a
    quaternion's components, which are then renormalised, ~2x that in rad of rotation)
    and `noise_velocity` on every generalised velocity (rad/s or m/s). A new sample is
    drawn every 1/`rate` s; sample k depends only on (`seed`, k), so runs repeat.
    """

    _BLOCK = 1024  # samples drawn at a time

    def __init__(self, plant, noise_position: float, noise_velocity: float, rate: float,
                 seed: int = 0):
        super().__init__()
        check_gain_rate(1.0, rate)
        for name, value in (("noise_position", noise_position), ("noise_velocity", noise_velocity)):
            if not value >= 0:
                raise ConfigError(f"observer.{name}: must be >= 0, got {value!r}")
        nq, nv = plant.num_positions(), plant.num_velocities()
        self._sigma = np.concatenate([np.full(nq, noise_position), np.full(nv, noise_velocity)])
        self._rate, self._seed = float(rate), int(seed)
        self._quaternions = quaternion_starts(plant)
        self._blocks: dict[int, np.ndarray] = {}
        self.DeclareVectorInputPort("state", nq + nv)
        self.DeclareVectorOutputPort("measured_state", nq + nv, self._calc)

    def noise(self, k: int) -> np.ndarray:
        """Noise sample k (standard deviations applied)."""
        block, i = divmod(k, self._BLOCK)
        if block not in self._blocks:
            rng = np.random.default_rng([self._seed, block])
            self._blocks[block] = rng.standard_normal((self._BLOCK, self._sigma.size))
        return self._sigma * self._blocks[block][i]

    def _calc(self, context, output):
        k = int(math.floor(context.get_time() * self._rate + 1e-6))
        x = self.get_input_port(0).Eval(context) + self.noise(k)
        for s in self._quaternions:
            x[s:s + 4] /= np.linalg.norm(x[s:s + 4])
        output.SetFromVector(x)


def observer_rate(config) -> float:
    """Hz at which the observers update: once per plant step on a discrete plant
    (`observer.match_plant_step`, the exact discrete form), else `observer.rate`."""
    o, integrator = config.observer, config.integrator
    if integrator.scheme == "discrete" and o.match_plant_step:
        return 1.0 / integrator.time_step
    return o.rate


def add_observers(builder, config, plant, instance, X_WG, actuation_port, kick_port):
    """Adds the observers of `config.observer` to a tumbling diagram, sharing one
    PlantDynamics (they see the same state), with their loggers: "observer_log" (the
    centroidal `contact_wrench`; the centre of pressure and module are computed from it
    after the run, `estimates_from`), "observer_state_log" (with sensor noise: the state
    the observers saw), "gm_observer_log" (the generalised observer's estimate) and
    "generalized_contact_log" (the plant's generalised contact forces, its ground
    truth). Returns the named systems added."""
    from pydrake.systems.primitives import LogVectorOutput

    from cobra_drake.model import modules

    o = config.observer
    rate = observer_rate(config)
    dt = config.output.log_period
    added = {}
    state = plant.get_state_output_port()
    if o.noise_position > 0 or o.noise_velocity > 0:
        sensor = builder.AddNamedSystem("state_sensor", NoisyStateSensor(
            plant, o.noise_position, o.noise_velocity, rate, o.seed))
        builder.Connect(state, sensor.get_input_port())
        state = sensor.GetOutputPort("measured_state")
        added["state_sensor"] = sensor
        LogVectorOutput(state, builder, dt).set_name("observer_state_log")
    dynamics = PlantDynamics(plant, instance)
    shapes = [(m.length, m.diameter / 2) for m in modules(config.model)]
    centroidal = builder.AddNamedSystem("centroidal_observer", CentroidalMomentumObserver(
        plant, instance, X_WG, shapes, o.gain, rate, o.contact_threshold,
        time_step=plant.time_step(), dynamics=dynamics))
    builder.Connect(state, centroidal.GetInputPort("state"))
    if o.told_kicks:
        builder.Connect(kick_port, centroidal.GetInputPort("kick_force"))
    added["centroidal_observer"] = centroidal
    LogVectorOutput(centroidal.GetOutputPort("contact_wrench"), builder, dt).set_name(
        "observer_log")
    if o.generalized:
        gm = builder.AddNamedSystem("generalized_observer", GeneralizedMomentumObserver(
            plant, o.gain, rate, plant.time_step(), dynamics=dynamics))
        builder.Connect(state, gm.GetInputPort("state"))
        builder.Connect(actuation_port, gm.GetInputPort("actuation"))
        added["generalized_observer"] = gm
        LogVectorOutput(gm.GetOutputPort("generalized_force"), builder, dt).set_name(
            "gm_observer_log")
        LogVectorOutput(plant.get_generalized_contact_forces_output_port(instance), builder,
                        dt).set_name("generalized_contact_log")
    return added
