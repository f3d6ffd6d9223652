"""The paper's ground law: a penalty normal force with Stribeck and viscous friction,
applied at one contact point per module (paper, "Results and Discussion").

For a contact point C with height p_z above the inclined plane (G's z) and velocity
dp = (dp_x, dp_y, dp_z) in the ground frame G, while p_z < 0:

    F_z = -k1 p_z - k2 dp_z                      (clamped at 0: the ground never pulls)
    F_i = -s_i F_z sgn(dp_i) - mu_v dp_i,  i = x, y
    s_i = mu_c - (mu_c - mu_s) exp(-|dp_i|^2 / v_s^2)

and zero force when p_z >= 0. Two choices the equation leaves open, as fields of
`PaperGroundConfig`:

- sgn is regularized as tanh(v / sign_velocity): an exact sign has no continuous-time
  solution at rest (sticking needs a set-valued law), and error-controlled integration
  of a jump at v = 0 chatters. With sign_velocity well below v_s the Stribeck curve's
  static peak mu_s is kept; a module held by friction creeps at about
  sign_velocity * atanh(tan(slope) / mu_s).
- The paper's "transition region width" (1e-4 m) is read as Simscape Multibody's
  Spatial Contact Force parameter of that name: the penetration over which the normal
  force ramps smoothly from 0 to the full spring-damper law (a cubic smoothstep here).
  0 gives the bare equation.

The paper writes friction per ground axis (x downhill, y across); `friction_axes:
isotropic` applies the same law to the tangential velocity vector instead.

The contact point of a module (a cylinder of length L, radius r, axis B's z, centred at
Bo) is the lowest point of its surface toward the plane; the force acts on the body
point that coincides with it.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import LeafSystem

from cobra_drake.kinematics import cross, lowest_points
from cobra_drake.systems.force_sum import ForceList


def layout(n: int) -> dict[str, slice]:
    """Slices of the `module_forces` vector for n modules; for 12 modules it is the
    layout of `systems.contact_forces` (FN, FT, FORCE, MOMENT, COP)."""
    return {
        "FN": slice(0, n),
        "FT": slice(n, 2 * n),
        "FORCE": slice(2 * n, 2 * n + 3),
        "MOMENT": slice(2 * n + 3, 2 * n + 6),
        "COP": slice(2 * n + 6, 2 * n + 9),
        "SIZE": 2 * n + 9,
    }


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def stribeck(speed: np.ndarray, mu_s: float, mu_c: float, v_s: float) -> np.ndarray:
    """The paper's friction factor s(v) = mu_c - (mu_c - mu_s) exp(-|v|^2 / v_s^2):
    mu_s at rest, mu_c when sliding fast."""
    return mu_c - (mu_c - mu_s) * np.exp(-((speed / v_s) ** 2))


def ground_law(height: np.ndarray, v_G: np.ndarray, params) -> np.ndarray:
    """The paper's ground force (N, in the ground frame G) on k contact points with
    heights above the plane (m, k) and velocities in G (m/s, k x 3). `params` is a
    PaperGroundConfig. Rows of points above the plane are zero."""
    f = np.zeros_like(v_G)
    touching = height < 0.0
    if not touching.any():
        return f
    d = -height[touching]
    v = v_G[touching]
    fz = params.k1 * d - params.k2 * v[:, 2]
    if params.transition_width > 0:
        fz = fz * _smoothstep(d / params.transition_width)
    fz = np.maximum(fz, 0.0)
    vt = v[:, :2]
    if params.friction_axes == "isotropic":
        speed = np.linalg.norm(vt, axis=1)
        s = stribeck(speed, params.mu_s, params.mu_c, params.v_s)
        # tanh(|v|/eps) v/|v|, written so that it is v/eps (not 0/0) at rest.
        scale = np.where(
            speed > 1e-300,
            np.tanh(speed / params.sign_velocity) / np.maximum(speed, 1e-300),
            1.0 / params.sign_velocity,
        )
        ft = -(s * fz * scale)[:, None] * vt - params.mu_v * vt
    else:
        s = stribeck(np.abs(vt), params.mu_s, params.mu_c, params.v_s)
        ft = -s * fz[:, None] * np.tanh(vt / params.sign_velocity) - params.mu_v * vt
    f[touching, :2] = ft
    f[touching, 2] = fz
    return f


class PaperGround(LeafSystem):
    """Applies the paper's ground law to each of a list of cylindrical bodies.

    Inputs `body_poses` and `body_spatial_velocities` (the plant's). Outputs:
    `spatial_forces` (list of ExternallyAppliedSpatialForce, into the plant),
    `module_forces` (vector laid out as `layout(len(bodies))`: normal force and friction
    magnitude per body, N; total force, N, and its moment about the world origin, N m;
    normal-force-weighted contact point, m) and `penetration` (depth of each body's
    lowest point below the plane, m, 0 when above).

    `cylinders` is a list of (body, length, radius) in m with the cylinder axis along
    the body's z; `X_WG` the ground frame (z the plane normal, origin on the plane);
    `params` a PaperGroundConfig.
    """

    def __init__(self, plant, cylinders, X_WG, params):
        super().__init__()
        self._params = params
        self._bodies = [body for body, _, _ in cylinders]
        self._index = [int(b.index()) for b in self._bodies]
        self._lengths = np.array([length for _, length, _ in cylinders], dtype=float)
        self._radii = np.array([radius for _, _, radius in cylinders], dtype=float)
        self._R_WG = X_WG.rotation().matrix()
        self._o_W = X_WG.translation()
        self._n = self._R_WG[:, 2]
        self._layout = layout(len(self._bodies))
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", plant.get_body_spatial_velocities_output_port().Allocate()
        )
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: Value[ForceList](), self._calc_forces
        )
        self.DeclareVectorOutputPort(
            "module_forces", self._layout["SIZE"], self._calc_module_forces
        )
        self.DeclareVectorOutputPort("penetration", len(self._bodies), self._calc_depth)

    def _contacts(self, context):
        """(contact points p_C (k x 3), world forces on them (k x 3), heights (k),
        body centres (k x 3), rotations (k x 3 x 3))."""
        poses = self._poses.Eval(context)
        velocities = self._velocities.Eval(context)
        X = np.array([poses[i].GetAsMatrix34() for i in self._index])
        V = np.array([velocities[i].get_coeffs() for i in self._index])  # [w; v]
        R, p = X[:, :, :3], X[:, :, 3]
        p_C = lowest_points(R[:, :, 2], p, self._lengths, self._radii, self._n)
        height = (p_C - self._o_W) @ self._n
        v_C = V[:, 3:] + cross(V[:, :3], p_C - p)  # of the body point at C
        f_G = ground_law(height, v_C @ self._R_WG, self._params)
        return p_C, f_G @ self._R_WG.T, height, p, R

    def _calc_forces(self, context, output):
        p_C, f_W, height, p, R = self._contacts(context)
        forces = []
        for k in np.flatnonzero(height < 0.0):
            applied = ExternallyAppliedSpatialForce_[float]()
            applied.body_index = self._bodies[k].index()
            applied.p_BoBq_B = R[k].T @ (p_C[k] - p[k])
            applied.F_Bq_W = SpatialForce(np.zeros(3), f_W[k])
            forces.append(applied)
        output.set_value(forces)

    def _calc_module_forces(self, context, output):
        p_C, f_W, _, _, _ = self._contacts(context)
        L = self._layout
        fn = f_W @ self._n
        out = np.zeros(L["SIZE"])
        out[L["FN"]] = fn
        out[L["FT"]] = np.linalg.norm(f_W - np.outer(fn, self._n), axis=1)
        out[L["FORCE"]] = f_W.sum(axis=0)
        out[L["MOMENT"]] = cross(p_C, f_W).sum(axis=0)
        total = fn.sum()
        if total > 0:
            out[L["COP"]] = (fn[:, None] * p_C).sum(axis=0) / total
        output.SetFromVector(out)

    def _calc_depth(self, context, output):
        _, _, height, _, _ = self._contacts(context)
        output.SetFromVector(np.maximum(-height, 0.0))


def ground_spring_energy(depth: np.ndarray, params) -> float:
    """Energy stored in the ground's springs (J) at the given depths (m): sum of
    k1 d^2 / 2 (with the transition ramp, the integral of the ramped spring)."""
    d = np.maximum(np.asarray(depth, dtype=float), 0.0)
    w = params.transition_width
    if w <= 0:
        return float(0.5 * params.k1 * np.sum(d * d))
    # integral of k1 x smoothstep(x / w) dx: closed form inside the ramp, plus the rest.
    inside = np.minimum(d, w)
    x = inside / w
    ramp = params.k1 * w * w * (0.75 * x**4 - 0.4 * x**5)
    beyond = 0.5 * params.k1 * (d * d - inside * inside)
    return float(np.sum(ramp + beyond))


def creep_speed_bound(slope_deg: float, params) -> float:
    """Speed (m/s) at which the regularized static friction of the paper's law holds a
    block on a slope below its friction angle: mu_s F_z tanh(v / sign_velocity) =
    m g sin(slope), so v = sign_velocity * atanh(tan(slope) / mu_s). Viscous friction
    only slows it; the Stribeck factor at that speed is mu_s to within
    (v / v_s)^2 (mu_s - mu_c)."""
    ratio = math.tan(math.radians(slope_deg)) / params.mu_s
    if ratio >= 1.0:
        return math.inf
    return params.sign_velocity * math.atanh(ratio)
