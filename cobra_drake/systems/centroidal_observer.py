"""The centroidal momentum observer: the contact wrench on the whole robot, its centre of
pressure on the ground and the contacting module (see residual_observer.py for the
filter)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector

from cobra_drake.config.schema import require
from cobra_drake.kinematics import cross
from cobra_drake.robot.model import MODULE_NAMES
from cobra_drake.systems.plant_dynamics import PlantDynamics
from cobra_drake.systems.residual_observer import (
    ResidualObserver,
    residuals_after_run,
    step_differences,
)

# Layout of the centroidal observer's "estimate" output.
FORCE = slice(0, 3)  # contact force on the robot, world frame, N
MOMENT = slice(3, 6)  # its moment about the robot's CoM, world frame, N m
COP = slice(6, 9)  # centre of pressure on the ground plane, m (NaN without contact)
MODULE = 9  # contacting module, 1..12 (L01..L12), 0 without contact
SIZE = 10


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
    gap = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0)) + np.minimum(
        np.maximum(radial, axial), 0.0
    )
    finite = np.isfinite(points).all(axis=1)
    best = np.argmin(np.where(finite[:, None], gap, 0.0), axis=1) + 1
    return np.where(finite, best, 0)


class CentroidalMomentumObserver(ResidualObserver):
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

    def __init__(
        self,
        plant,
        instance,
        X_WG,
        module_shapes,
        gain: float,
        rate: float,
        contact_threshold: float = 2.0,
        time_step: float = 0.0,
        dynamics: PlantDynamics | None = None,
    ):
        discrete = bool(time_step > 0 and rate > 0 and abs(rate * time_step - 1.0) < 1e-9)
        super().__init__(
            plant,
            6,
            gain,
            rate,
            extra=6 * plant.num_velocities() + 3 if discrete else 0,
            dynamics=dynamics if dynamics is not None else PlantDynamics(plant, instance),
        )
        self.discrete_form = discrete
        require(
            contact_threshold > 0,
            f"observer.contact_threshold: must be > 0 N, got {contact_threshold!r}",
        )
        self._instance = [instance]
        self._mass = plant.CalcTotalMass(self._scratch, self._instance)
        self._gravity_force = self._mass * plant.gravity_field().gravity_vector()
        self.contact_threshold = float(contact_threshold)
        self.X_WG = X_WG
        self._bodies = [plant.GetBodyByName(n, instance) for n in MODULE_NAMES]
        base = plant.GetUniqueFloatingBaseBodyOrThrow(instance)
        self._base = base
        self._base_v = slice(
            base.floating_velocities_start_in_v(), base.floating_velocities_start_in_v() + 6
        )  # [w; v] in world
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
                self._scratch, self._instance, dyn.com()
            )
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

    def wrench_after_run(self, times, states, kicks=None) -> np.ndarray:
        """The `contact_wrench` rows (n, 6) the observer gives at each of `times` (n, s:
        its every update, from its initialization on), computed after the run from the
        states it saw then (n, nx) and the known kick (n, 6, as `kick_force`; None when
        it is not told): the arithmetic of `_sample`, `_external` and `residual`,
        vectorized over the samples. The discrete form only."""
        if not self.discrete_form:
            raise ValueError("wrench_after_run: the observer is not in its discrete form")
        a = self._dyn.along(states)
        v, p_Bo = a["v"], a["p_Bo"]
        M_base = a["M"][:, self._base_v, :]
        known = a["g-Cv"][:, self._base_v].copy()
        if kicks is not None:
            force, point = kicks[:, :3], kicks[:, 3:]
            known[:, :3] += cross(point - p_Bo, force)
            known[:, 3:] += force
        h = np.einsum("nij,nj->ni", M_base, v)
        w = (np.einsum("nij,nj->ni", M_base[:-1], v[1:]) - h[:-1]) / step_differences(
            times
        ) - known[:-1]
        external = np.zeros((len(times), 6))
        external[1:, :3] = w[:, 3:]
        external[1:, 3:] = w[:, :3] - cross(a["com"][1:] - p_Bo[:-1], w[:, 3:])
        return residuals_after_run(times, external, self.gain)

    def estimates_from(self, wrench, p_cm, positions, axes):
        """(centre of pressure rows (n, 3), module (n,)) for wrench rows (n, 6: force,
        moment about the CoM) at states with CoM `p_cm` (n, 3) and module centres and
        axes `positions`, `axes` (n, 12, 3): the outputs' geometry, for logged samples."""
        wrench = np.atleast_2d(wrench)
        cop = center_of_pressure(
            wrench[:, FORCE], wrench[:, MOMENT], p_cm, self.X_WG, self.contact_threshold
        )
        return cop, nearest_module(cop, positions, axes, self.half_lengths, self.radii)

    def estimate(self, context) -> np.ndarray:
        """The `estimate` vector (FORCE, MOMENT, COP, MODULE) at the context's time."""
        dyn = self._measured(context)
        r = self.residual(context, dyn)
        memo = dyn.memo
        if "module frames" not in memo:
            poses = [self._plant.EvalBodyPoseInWorld(self._scratch, b) for b in self._bodies]
            memo["module frames"] = (
                np.array([X.translation() for X in poses])[None],
                np.array([X.rotation().col(2) for X in poses])[None],
            )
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
