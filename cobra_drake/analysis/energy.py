"""Symbolic kinetic energy, CoM and the paper's Upsilon decomposition of COBRA.

Two forms (see `cobra_drake.analysis.symbolic` for why not `ToSymbolic` alone):

* `generate_chain()`: the full chain with the head pose, all 11 joint angles and all
  velocities symbolic, generated as two straight-line Python functions:
  `drake(q, v)` in Drake's own coordinates (q = head quaternion, head position, joint
  angles; v = head angular velocity and head-origin velocity in world, joint rates) and
  `com(q, nu)` with nu = (head angular velocity, CoM velocity, joint rates), where
  dK/d omega_H is exactly the angular momentum about the CoM (`momentum.py`).
* `fixed_posture_expressions()`: at a numeric posture (the tumbling hexagon) the same
  construction collapses to short expressions that print and render as LaTeX.

Units: SI; angular velocities in rad/s, world (W) components unless named _H.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.symbolic import Expression, Polynomial, Variable

from cobra_drake.analysis.symbolic import (
    ChainData,
    Tape,
    as_expression,
    build_chain,
    chain_data,
    compile_source,
    python_source,
    quaternion_rotation,
    quiet,
)
from cobra_drake.config import ModelConfig
from cobra_drake.robot.plant import cobra_parts, make_plant
from cobra_drake.robot.posture import hexagon_posture


@dataclass
class Cobra:
    """The free (no ground, no gravity) COBRA plant, its chain data and the tumbling
    posture (joint angles in rad)."""

    plant: object
    instance: object
    bodies: list
    joints: list
    data: ChainData
    posture: np.ndarray
    model: ModelConfig

    def context_at(self, q_joints=None, R_WH=None, p_WH=(0, 0, 0), v=None):
        """A plant context with the head at (R_WH, p_WH), joints at `q_joints` (default:
        the tumbling posture) and generalized velocities `v` (default zero)."""
        from pydrake.math import RigidTransform, RotationMatrix

        context = self.plant.CreateDefaultContext()
        q_joints = self.posture if q_joints is None else q_joints
        for k, joint in enumerate(self.joints):
            joint.set_angle(context, float(q_joints[k]))
        R = RotationMatrix() if R_WH is None else RotationMatrix(np.asarray(R_WH, float))
        X_WH = RigidTransform(R, np.asarray(p_WH, float))
        self.plant.SetFreeBodyPose(context, self.bodies[0], X_WH)
        if v is not None:
            self.plant.SetVelocities(context, np.asarray(v, float))
        return context


def cobra(model: ModelConfig | None = None, yaw_deg: float = 60.0) -> Cobra:
    """The free COBRA plant for `model` and its closed tumbling posture."""
    model = model or ModelConfig()
    robot = make_plant(model)
    plant, instance = robot.plant, robot.instance
    bodies, joints = cobra_parts(plant, instance)
    posture = np.array(hexagon_posture(model, yaw_deg).q)
    return Cobra(plant, instance, bodies, joints, chain_data(plant, bodies, joints), posture, model)


# ------------------------------------------------------------------ the full chain


def _drake_variables(plant, bodies, joints):
    """Variables named like Drake's q and v, in Drake's order."""
    floating = bodies[0].index()
    base = next(
        plant.get_joint(i)
        for i in plant.GetJointIndices()
        if plant.get_joint(i).child_body().index() == floating
    )
    q = [None] * plant.num_positions()
    v = [None] * plant.num_velocities()
    for i, name in enumerate(("qw", "qx", "qy", "qz", "px", "py", "pz")):
        q[base.position_start() + i] = Variable(name)
    for i, name in enumerate(("wx", "wy", "wz", "vx", "vy", "vz")):
        v[base.velocity_start() + i] = Variable(name)
    for k, joint in enumerate(joints):
        q[joint.position_start()] = Variable(f"q{k + 1}")
        v[joint.velocity_start()] = Variable(f"qd{k + 1}")
    qb = [q[j.position_start()] for j in joints]
    qdb = [v[j.velocity_start()] for j in joints]
    qs, vs = base.position_start(), base.velocity_start()
    return q, v, q[qs : qs + 4], q[qs + 4 : qs + 7], v[vs : vs + 3], v[vs + 3 : vs + 6], qb, qdb


@dataclass
class GeneratedChain:
    """The generated functions of the full chain and how to read their outputs.

    `energy_momentum(q, v)`: K, CoM, Upsilon and sigma_cm (Drake's q and v).
    `drake(q, v)`: those plus the K split, dUpsilon/dt, the identities and dK/dw.
    `com(q, nu)`: the same with nu = (w_WH, v_cm, qdot). All return dicts of numpy
    arrays (see `layouts`).
    """

    sources: dict[str, str]
    functions: dict[str, object]
    layouts: dict[str, dict[str, tuple]]
    generation_time: float  # s, building the tapes, differentiating, compiling
    assignments: dict[str, int] = field(default_factory=dict)

    def _call(self, name, *args):
        flat = np.asarray(self.functions[name](*args), dtype=float)
        out = {}
        for key, (start, shape) in self.layouts[name].items():
            size = int(np.prod(shape))
            out[key] = flat[start : start + size].reshape(shape) if shape else flat[start]
        return out

    def drake(self, q, v) -> dict:
        """Drake coordinates: q (quaternion, position, joints), v (w_W, v_WHo_W, rates)."""
        return self._call("drake", q, v)

    def com(self, q, nu) -> dict:
        """CoM coordinates: nu = (w_W, v_cm_W, joint rates)."""
        return self._call("com", q, nu)


def _flatten(outputs: dict):
    flat, layout = [], {}
    for key, value in outputs.items():
        arr = np.asarray(value, dtype=object)
        layout[key] = (len(flat), arr.shape)
        flat.extend(np.ravel(arr))
    return flat, layout


@quiet
def generate_chain(c: Cobra) -> GeneratedChain:
    """Builds, differentiates and compiles the full-chain programs (all joint angles,
    the head pose and all velocities symbolic). Takes well under a second."""
    start = time.perf_counter()
    q, v, quat, p, w, lin, qb, qdb = _drake_variables(c.plant, c.bodies, c.joints)
    R = quaternion_rotation(*[Expression(x) for x in quat])
    sources, functions, layouts, counts = {}, {}, {}, {}
    for name, linear in (("drake", "head"), ("com", "com")):
        tape = Tape()
        e = build_chain(
            c.data, R, [Expression(x) for x in p], qb, w, lin, qdb, linear=linear, tape=tape
        )
        dK = tape.derivatives([e.K], list(w) + list(lin), name="dK")[0]
        outputs = {
            "K": e.K,
            "K_cm": e.K_cm,
            "K_rel": e.K_rel,
            "K_cross": e.K_cross,
            "com": e.com_W,
            "v_cm": e.v_cm_W,
            "upsilon": e.upsilon_W,
            "upsilon_dot": e.upsilon_dot_W,
            "sum_m_upsilon": e.sum_m_upsilon_W,
            "sum_m_upsilon_dot": e.sum_m_upsilon_dot_W,
            "sigma_cm": e.sigma_cm_W,
            "dK_domega": dK[:3],
            "dK_dlinear": dK[3:],
        }
        programs = [(name, outputs)]
        if name == "drake":  # the four quantities alone: the fast everyday call
            programs.append(
                ("energy_momentum", {k: outputs[k] for k in ("K", "com", "upsilon", "sigma_cm")})
            )
        for fname, outs in programs:
            flat, layouts[fname] = _flatten(outs)
            doc = (
                f"COBRA full chain ({linear} linear velocity coordinates): "
                f"{', '.join(outs)}. Generated by cobra_drake.analysis.energy."
            )
            sources[fname] = python_source(tape, fname, {"q": q, "v": v}, flat, doc)
            functions[fname] = compile_source(sources[fname], fname)
            counts[fname] = len(tape.needed(flat))
    return GeneratedChain(sources, functions, layouts, time.perf_counter() - start, counts)


# ------------------------------------------------------------------ fixed posture


def tidy(e, digits: int = 6, floor: float = 1e-12) -> Expression:
    """`e` expanded as a polynomial in its variables, coefficients rounded to `digits`
    significant digits and those below `floor` times the largest dropped (display only:
    numeric checks use the full-precision expressions)."""
    e = as_expression(e)
    if not e.GetVariables().size():
        return Expression(float(f"{e.Evaluate():.{digits}g}"))
    poly = Polynomial(e.Expand(), e.GetVariables())
    terms = poly.monomial_to_coefficient_map()
    biggest = max((abs(c.Evaluate()) for c in terms.values()), default=0.0)
    out = Expression(0.0)
    for mono, coeff in terms.items():
        value = coeff.Evaluate()
        if abs(value) > floor * biggest:
            out += float(f"{value:.{digits}g}") * mono.ToExpression()
    return out


@dataclass
class FixedPosture:
    """Short symbolic expressions of the loop at a numeric posture.

    Velocity symbols are head-frame components: w (head angular velocity), v (CoM
    velocity), qd1..qd11 (joint rates). Head pose symbols: px, py, pz and cr, sr, cp,
    sp, cy, sy (cos and sin of the paper's roll, pitch, yaw; R = Rz Ry Rx).
    """

    w: list
    v: list
    qd: list
    pose: list
    K: Expression  # K(w, v, qd), J
    K_rigid: Expression  # K with the joints still (qd = 0): 1/2 m |v|^2 + 1/2 w.I w
    sigma_cm_H: np.ndarray  # sigma_cm in H, linear in (w, qd), N m s
    dK_dw: np.ndarray  # dK/dw by differentiation of K: equals sigma_cm_H
    com_W: np.ndarray  # CoM in world as a function of the head pose, m
    upsilon_W: np.ndarray  # (12, 3) Upsilon_i in world, m
    locked_inertia_H: np.ndarray  # (3, 3) numbers: d sigma_cm_H / d w, kg m^2
    com_H: np.ndarray  # (3,) numbers, m
    upsilon_H: np.ndarray  # (12, 3) numbers: Upsilon_i in H, m
    mass: float


@quiet
def fixed_posture_expressions(data: ChainData, q_joints) -> FixedPosture:
    """The posture-fixed expressions (inline: every number folded in)."""
    n = len(q_joints)
    w = [Variable(f"w{a}") for a in "xyz"]
    v = [Variable(f"v{a}") for a in "xyz"]
    qd = [Variable(f"qd{k + 1}") for k in range(n)]
    # Velocities in H components: put the world on H (R = I) for the energy part.
    e = build_chain(
        data, np.eye(3), np.zeros(3), list(q_joints), w, v, qd, linear="com", tape=Tape(inline=True)
    )
    dK = np.array([e.K.Differentiate(x) for x in w], dtype=object)
    sigma = e.sigma_cm_H
    inertia = np.array([[s.Differentiate(x).Expand().Evaluate() for x in w] for s in sigma])
    # Positions as a function of the head pose, with cos/sin as symbols.
    names = ("px", "py", "pz", "cr", "sr", "cp", "sp", "cy", "sy")
    pose = [Variable(nm) for nm in names]
    px, py, pz, cr, sr, cp, sp, cy, sy = [Expression(x) for x in pose]
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]], dtype=object)
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]], dtype=object)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]], dtype=object)
    R = Rz @ Ry @ Rx
    com_H = np.array([x.Evaluate() for x in e.com_H])
    ell = np.array(
        [[x.Evaluate() for x in row] for row in (np.asarray(e.upsilon_W))]
    )  # R = I above: these are H components
    com_W = np.array([px, py, pz], dtype=object) + R @ com_H.astype(object)
    ups_W = np.array([R @ row.astype(object) for row in ell])
    K_rigid = e.K.Substitute({x: 0.0 for x in qd})
    return FixedPosture(
        w, v, qd, pose, e.K, K_rigid, sigma, dK, com_W, ups_W, inertia, com_H, ell, data.total_mass
    )


def tosymbolic_energy(c: Cobra, q=None):
    """The ToSymbolic route where it is cheap: Drake's symbolic plant at numeric
    positions (default: tumbling posture, head at the world origin, unrotated) with
    all 17 generalized velocities symbolic. K(v) is then a quadratic form whose Hessian
    is the mass matrix. Returns (K expression, velocity variables, Hessian, timings)."""
    from pydrake.symbolic import Jacobian, MakeVectorVariable

    timings = {}
    start = time.perf_counter()
    plant = c.plant.ToSymbolic()
    context = plant.CreateDefaultContext()
    q = c.plant.GetPositions(c.context_at()) if q is None else np.asarray(q, float)
    v = MakeVectorVariable(c.plant.num_velocities(), "v")
    plant.SetPositions(context, np.array([Expression(x) for x in q]))
    plant.SetVelocities(context, v)
    K = plant.CalcKineticEnergy(context)
    timings["build_s"] = time.perf_counter() - start
    start = time.perf_counter()
    H = Jacobian(Jacobian([K], v).reshape(-1), v)
    H = np.array([[h.Evaluate() for h in row] for row in H])
    timings["hessian_s"] = time.perf_counter() - start
    timings["K_string_chars"] = len(str(K))
    return K, v, H, timings


@dataclass
class ToSymbolicPosture:
    """Drake's symbolic plant at the tumbling posture, on the RPY floating base: CoM and
    Upsilon_i with the head pose (roll, pitch, yaw, px, py, pz) symbolic, sigma_cm with
    the 17 velocities symbolic (head at the origin, unrotated). Expanded, all short."""

    pose: list  # Variables roll, pitch, yaw, px, py, pz
    v: np.ndarray  # velocity Variables (Drake's order: w_WH, v_WHo, qdot)
    com_W: np.ndarray
    upsilon_W: np.ndarray  # (12, 3)
    sigma_cm_W: np.ndarray
    timings: dict


def tosymbolic_posture(c: Cobra) -> ToSymbolicPosture:
    """CoM, Upsilon_i and sigma_cm from `plant.ToSymbolic()` at the tumbling posture."""
    from pydrake.symbolic import MakeVectorVariable

    start = time.perf_counter()
    numeric = make_plant(c.model, base_joint="rpy").plant
    plant = numeric.ToSymbolic()
    instance = plant.GetModelInstanceByName("cobra")
    bodies, _ = cobra_parts(plant, instance)
    context = plant.CreateDefaultContext()
    pose = [Variable(n) for n in ("roll", "pitch", "yaw", "px", "py", "pz")]
    joints = [Expression(float(a)) for a in c.posture]
    plant.SetPositions(context, np.array([Expression(x) for x in pose] + joints))
    com = plant.CalcCenterOfMassPositionInWorld(context)
    ups = np.array(
        [
            [
                (x - p_).Expand()
                for x, p_ in zip(plant.EvalBodyPoseInWorld(context, b).multiply(cm), com)
            ]
            for b, cm in zip(bodies, c.data.coms)
        ]
    )
    com = np.array([x.Expand() for x in com])
    built_pose = time.perf_counter() - start
    start = time.perf_counter()
    v = MakeVectorVariable(plant.num_velocities(), "v")
    plant.SetPositions(context, np.array([Expression(0.0)] * 6 + joints))
    plant.SetVelocities(context, v)
    p_cm = np.array([x.Evaluate() for x in plant.CalcCenterOfMassPositionInWorld(context)])
    sigma = np.array(
        [x.Expand() for x in plant.CalcSpatialMomentumInWorldAboutPoint(context, p_cm).rotational()]
    )
    timings = {
        "com_upsilon_s": built_pose,
        "sigma_s": time.perf_counter() - start,
        "com_chars": max(len(str(x)) for x in com),
        "upsilon_chars": max(len(str(x)) for x in ups.ravel()),
        "sigma_chars": max(len(str(x)) for x in sigma),
    }
    return ToSymbolicPosture(pose, v, com, ups, sigma, timings)


# ------------------------------------------------------------------ checks

TOLERANCE = 1e-9  # relative


def random_state(c: Cobra, rng, posture: bool = False, spin: float | None = None):
    """(q, v) in Drake's coordinates: a random head pose and velocities; joint angles
    uniform within the joint limits, or the tumbling posture (`posture=True`). With
    `spin`, the loop instead spins rigidly at `spin` rad/s about a random axis."""
    limit = np.radians(c.model.joint_limit_deg)
    qj = c.posture if posture else rng.uniform(-limit, limit, len(c.joints))
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    from pydrake.common.eigen_geometry import Quaternion

    R = Quaternion(quat).rotation()
    context = c.context_at(qj, R, rng.normal(size=3))
    v = rng.normal(size=c.plant.num_velocities())
    if spin is not None:
        axis = rng.normal(size=3)
        v[:] = 0.0
        v[:3] = spin * axis / np.linalg.norm(axis)
    c.plant.SetVelocities(context, v)
    return context


def plant_values(c: Cobra, context) -> dict:
    """The numeric plant's energy, CoM, Upsilon and momenta at `context`."""
    from cobra_drake.analysis.momentum import mass_matrix_in_com_coordinates, sigma_cm

    plant = c.plant
    p_cm = plant.CalcCenterOfMassPositionInWorld(context)
    v_cm = plant.CalcCenterOfMassTranslationalVelocityInWorld(context)
    ups, ups_dot = [], []
    for b, com in zip(c.bodies, c.data.coms):
        X = plant.EvalBodyPoseInWorld(context, b)
        V = plant.EvalBodySpatialVelocityInWorld(context, b)
        ups.append(X.multiply(com) - p_cm)
        ups_dot.append(V.Shift(X.rotation().multiply(com)).translational() - v_cm)
    p_Ho = plant.EvalBodyPoseInWorld(context, c.bodies[0]).translation()
    return {
        "K": plant.CalcKineticEnergy(context),
        "com": p_cm,
        "v_cm": v_cm,
        "upsilon": np.array(ups),
        "upsilon_dot": np.array(ups_dot),
        "sigma_cm": sigma_cm(plant, context),
        "h_Ho": plant.CalcSpatialMomentumInWorldAboutPoint(context, p_Ho).rotational(),
        "M_com": mass_matrix_in_com_coordinates(plant, context),
        "q": plant.GetPositions(context),
        "v": plant.GetVelocities(context),
        "R_WH": plant.EvalBodyPoseInWorld(context, c.bodies[0]).rotation().matrix(),
    }


def _rel(a, b, scale=None) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    s = np.linalg.norm(b) if scale is None else scale
    return float(np.linalg.norm(a - b) / s)


class _Worst:
    """Collects the worst error of each named check."""

    def __init__(self):
        self.errors: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def add(self, name: str, error: float):
        self.errors[name] = max(self.errors.get(name, 0.0), error)
        self.counts[name] = self.counts.get(name, 0) + 1


CHECKS = {
    "K_vs_plant": "kinetic energy of the generated full chain vs CalcKineticEnergy",
    "com_vs_plant": "CoM position vs CalcCenterOfMassPositionInWorld",
    "upsilon_vs_plant": "Upsilon_i = p_cm,i - p_cm vs the plant's module CoMs (max over i, "
    "relative to the largest |Upsilon_i|)",
    "upsilon_dot_vs_plant": "dUpsilon_i/dt vs the plant's module CoM velocities minus v_cm",
    "sigma_cm_vs_plant": "sigma_cm = sum m_i Upsilon_i x dUpsilon_i/dt + J_i w_i vs "
    "CalcSpatialMomentumInWorldAboutPoint(p_cm)",
    "sum_m_upsilon_is_zero": "|sum m_i Upsilon_i| / sum m_i |Upsilon_i|",
    "sum_m_upsilon_dot_is_zero": "|sum m_i dUpsilon_i/dt| / sum m_i |dUpsilon_i/dt|",
    "K_split": "K_cm + K_rel (= 1/2 m |v_cm|^2 + 1/2 sum m_i |dUpsilon_i/dt|^2 + "
    "1/2 sum w_i J_i w_i) vs CalcKineticEnergy",
    "cross_term_is_zero": "|sum m_i v_cm . dUpsilon_i/dt| / K",
    "dK_domega_is_sigma_cm": "CoM coordinates nu = (w_WH, v_cm, qdot), world components: "
    "dK/dw_WH (differentiated through the generated tape) vs the "
    "plant's sigma_cm",
    "dK_domega_drake_is_h_head_origin": "Drake's coordinates v = (w_WH, v_WHo, qdot): dK/dw_WH "
    "vs the plant's angular momentum about the head "
    "origin (not sigma_cm)",
    "dK_dv_cm_is_linear_momentum": "CoM coordinates: dK/dv_cm vs m v_cm",
    "mass_matrix_com_cross_block_is_zero": "Drake only: M_nu = T^T M T, the block coupling "
    "v_cm with (w_WH, qdot), relative to |M_nu|",
    "mass_matrix_com_momentum": "Drake only: (M_nu nu)[0:3], i.e. dK/dw_WH in CoM "
    "coordinates, vs sigma_cm",
    "fixed_posture_K": "tumbling posture: the short fixed-posture K(w, v, qd) vs the plant",
    "fixed_posture_sigma_cm": "tumbling posture: fixed-posture sigma_cm(w, qd) vs the plant",
    "fixed_posture_dK_dw_is_sigma_cm": "tumbling posture: d K(w, v, qd) / dw (symbolic "
    "derivative of the short expression) vs the plant's "
    "sigma_cm (head-frame components)",
    "fixed_posture_com_upsilon": "tumbling posture: CoM and Upsilon_i as functions of the head "
    "pose (roll, pitch, yaw, p) vs the plant",
    "dK_deuler_rates_is_E_T_sigma_cm": "the paper's q_H (roll, pitch, yaw; R = Rz Ry Rx) on "
    "Drake's RPY floating base, CoM velocity held: "
    "dK/dqdot_H (via Drake's MapQDotToVelocity and M) vs "
    "E(q_H)^T sigma_cm, w_WH = E qdot_H",
    "tosymbolic_com_upsilon_vs_fixed_posture": "ToSymbolic (RPY base) CoM and Upsilon_i at the "
    "posture, head pose symbolic, vs the "
    "structured fixed-posture expressions",
    "tosymbolic_sigma_cm_vs_fixed_posture": "ToSymbolic sigma_cm(v) at the posture vs the "
    "structured fixed-posture sigma_cm(w, qd)",
    "tosymbolic_hessian_is_mass_matrix": "ToSymbolic plant at the tumbling posture, velocities "
    "symbolic: Hessian of K(v) vs CalcMassMatrix",
    "tosymbolic_K_vs_fixed_posture_K": "ToSymbolic K(v) vs the structured fixed-posture K at "
    "the same velocities",
}


def _full_chain_checks(c, g, context, worst):
    ref = plant_values(c, context)
    q, v = ref["q"], ref["v"]
    out = g.drake(q, v)
    nu = np.concatenate([v[:3], ref["v_cm"], v[6:]])
    com = g.com(q, nu)
    m = c.data.masses
    worst.add("K_vs_plant", _rel(out["K"], ref["K"]))
    worst.add("com_vs_plant", _rel(out["com"], ref["com"]))
    scale_u = np.linalg.norm(ref["upsilon"], axis=1).max()
    worst.add(
        "upsilon_vs_plant", np.linalg.norm(out["upsilon"] - ref["upsilon"], axis=1).max() / scale_u
    )
    scale_ud = max(np.linalg.norm(ref["upsilon_dot"], axis=1).max(), 1e-300)
    worst.add(
        "upsilon_dot_vs_plant",
        np.linalg.norm(out["upsilon_dot"] - ref["upsilon_dot"], axis=1).max() / scale_ud,
    )
    worst.add("sigma_cm_vs_plant", _rel(out["sigma_cm"], ref["sigma_cm"]))
    worst.add(
        "sum_m_upsilon_is_zero",
        np.linalg.norm(out["sum_m_upsilon"]) / (m @ np.linalg.norm(out["upsilon"], axis=1)),
    )
    worst.add(
        "sum_m_upsilon_dot_is_zero",
        np.linalg.norm(out["sum_m_upsilon_dot"])
        / max(m @ np.linalg.norm(out["upsilon_dot"], axis=1), 1e-300),
    )
    worst.add("K_split", abs(out["K_cm"] + out["K_rel"] - ref["K"]) / ref["K"])
    worst.add("cross_term_is_zero", abs(out["K_cross"]) / ref["K"])
    worst.add("dK_domega_is_sigma_cm", _rel(com["dK_domega"], ref["sigma_cm"]))
    worst.add("dK_domega_drake_is_h_head_origin", _rel(out["dK_domega"], ref["h_Ho"]))
    worst.add(
        "dK_dv_cm_is_linear_momentum", _rel(com["dK_dlinear"], c.data.total_mass * ref["v_cm"])
    )
    M = ref["M_com"]
    cross = np.concatenate([M[3:6, :3], M[3:6, 6:]], axis=1)
    worst.add("mass_matrix_com_cross_block_is_zero", np.linalg.norm(cross) / np.linalg.norm(M))
    worst.add("mass_matrix_com_momentum", _rel((M @ nu)[:3], ref["sigma_cm"]))
    return ref, out


def _fixed_posture_checks(c, fixed: FixedPosture, context, worst):
    from pydrake.math import RollPitchYaw, RotationMatrix

    ref = plant_values(c, context)
    R = ref["R_WH"]
    w_H, v_H = R.T @ ref["v"][:3], R.T @ ref["v_cm"]
    env = {x: val for x, val in zip(fixed.w, w_H)}
    env.update({x: val for x, val in zip(fixed.v, v_H)})
    env.update({x: val for x, val in zip(fixed.qd, ref["v"][6:])})
    sigma_H = R.T @ ref["sigma_cm"]
    worst.add("fixed_posture_K", abs(fixed.K.Evaluate(env) - ref["K"]) / ref["K"])
    worst.add("fixed_posture_sigma_cm", _rel([s.Evaluate(env) for s in fixed.sigma_cm_H], sigma_H))
    worst.add(
        "fixed_posture_dK_dw_is_sigma_cm", _rel([d.Evaluate(env) for d in fixed.dK_dw], sigma_H)
    )
    rpy = RollPitchYaw(RotationMatrix(R))
    p = ref["q"][4:7]
    r, pi, y = rpy.roll_angle(), rpy.pitch_angle(), rpy.yaw_angle()
    values = [*p, np.cos(r), np.sin(r), np.cos(pi), np.sin(pi), np.cos(y), np.sin(y)]
    penv = dict(zip(fixed.pose, values))
    com = np.array([x.Evaluate(penv) for x in fixed.com_W])
    ups = np.array([[x.Evaluate(penv) for x in row] for row in fixed.upsilon_W])
    worst.add(
        "fixed_posture_com_upsilon",
        max(
            _rel(com, ref["com"]),
            np.linalg.norm(ups - ref["upsilon"], axis=1).max()
            / np.linalg.norm(ref["upsilon"], axis=1).max(),
        ),
    )
    return ref


def energy_checks(
    c: Cobra,
    g: GeneratedChain | None = None,
    fixed: FixedPosture | None = None,
    samples: int = 100,
    seed: int = 0,
) -> dict:
    """Every identity and cross-check. Returns {tolerance, all_passed, checks, contrast}:
    `checks` a list of {name, description, worst_error, tolerance, passed, samples};
    `contrast` how far the look-alikes are from sigma_cm (the coordinates matter).

    States: `samples` with random joint angles, head pose and velocities; as many at the
    tumbling posture (random head pose and velocities, a third a rigid 10 rad/s spin);
    samples/5 on Drake's RPY floating base; the ToSymbolic route at the posture."""
    from cobra_drake.analysis.momentum import euler_rate_map, euler_rate_momentum

    g = g or generate_chain(c)
    fixed = fixed or fixed_posture_expressions(c.data, c.posture)
    rng = np.random.default_rng(seed)
    worst = _Worst()
    h_vs_sigma = []
    for i in range(2 * samples):
        if i < samples:
            context = random_state(c, rng)
        else:
            context = random_state(c, rng, posture=True, spin=10.0 if i % 3 == 0 else None)
        ref, _ = _full_chain_checks(c, g, context, worst)
        h_vs_sigma.append(_rel(ref["h_Ho"], ref["sigma_cm"]))
        if i >= samples:
            _fixed_posture_checks(c, fixed, context, worst)
    # The paper's Euler-angle coordinates, on Drake's RPY floating base.
    rplant = make_plant(c.model, base_joint="rpy").plant
    rcontext = rplant.CreateDefaultContext()
    limit = np.radians(c.model.joint_limit_deg)
    e_vs_sigma = []
    for _ in range(max(3, samples // 5)):
        angles = rng.uniform(-1, 1, 3) * [np.pi, 0.45 * np.pi, np.pi]  # away from pitch 90
        q = np.concatenate([angles, rng.normal(size=3), rng.uniform(-limit, limit, len(c.joints))])
        rplant.SetPositions(rcontext, q)
        rplant.SetVelocities(rcontext, rng.normal(size=rplant.num_velocities()))
        p_rates, sigma = euler_rate_momentum(rplant, rcontext)
        E_T_sigma = euler_rate_map(*angles).T @ sigma
        worst.add("dK_deuler_rates_is_E_T_sigma_cm", _rel(p_rates, E_T_sigma))
        e_vs_sigma.append(_rel(E_T_sigma, sigma))
    # ToSymbolic at the posture (head at the origin, unrotated: there H = W).
    K_sym, v_sym, H, timings = tosymbolic_energy(c)
    context = c.context_at()
    M = c.plant.CalcMassMatrix(context)
    worst.add("tosymbolic_hessian_is_mass_matrix", np.linalg.norm(H - M) / np.linalg.norm(M))
    for _ in range(max(3, samples // 10)):
        v = rng.normal(size=c.plant.num_velocities())
        c.plant.SetVelocities(context, v)
        K_ts = K_sym.Evaluate(dict(zip(v_sym, v)))
        ref = plant_values(c, context)
        env = dict(zip(fixed.w, v[:3]))
        env.update(zip(fixed.v, ref["v_cm"]))
        env.update(zip(fixed.qd, v[6:]))
        worst.add("tosymbolic_K_vs_fixed_posture_K", abs(K_ts - fixed.K.Evaluate(env)) / K_ts)
    ts = tosymbolic_posture(c)
    for _ in range(max(3, samples // 10)):
        angles = rng.uniform(-1, 1, 3) * [np.pi, 0.45 * np.pi, np.pi]
        pos = rng.normal(size=3)
        env = dict(zip(ts.pose, [*angles, *pos]))
        r, p_, y = angles
        penv = dict(
            zip(
                fixed.pose,
                [*pos, np.cos(r), np.sin(r), np.cos(p_), np.sin(p_), np.cos(y), np.sin(y)],
            )
        )
        com_ts = np.array([x.Evaluate(env) for x in ts.com_W])
        ups_ts = np.array([[x.Evaluate(env) for x in row] for row in ts.upsilon_W])
        com_fx = np.array([x.Evaluate(penv) for x in fixed.com_W])
        ups_fx = np.array([[x.Evaluate(penv) for x in row] for row in fixed.upsilon_W])
        worst.add(
            "tosymbolic_com_upsilon_vs_fixed_posture",
            max(
                _rel(com_fx, com_ts),
                np.linalg.norm(ups_fx - ups_ts, axis=1).max()
                / np.linalg.norm(ups_ts, axis=1).max(),
            ),
        )
        v = rng.normal(size=c.plant.num_velocities())
        env = dict(zip(ts.v, v))
        fenv = dict(zip(fixed.w, v[:3]))  # head unrotated: H = W
        fenv.update(zip(fixed.qd, v[6:]))
        fenv.update(zip(fixed.v, rng.normal(size=3)))  # sigma_cm does not depend on v_cm
        worst.add(
            "tosymbolic_sigma_cm_vs_fixed_posture",
            _rel(
                [x.Evaluate(fenv) for x in fixed.sigma_cm_H],
                [x.Evaluate(env) for x in ts.sigma_cm_W],
            ),
        )
    timings.update({f"posture_{k}": val for k, val in ts.timings.items()})
    checks = [
        {
            "name": name,
            "description": CHECKS[name],
            "worst_error": worst.errors[name],
            "tolerance": TOLERANCE,
            "passed": bool(worst.errors[name] <= TOLERANCE),
            "samples": worst.counts[name],
        }
        for name in CHECKS
    ]
    contrast = {
        "h_Ho_vs_sigma_cm_median": float(np.median(h_vs_sigma)),
        "E_T_sigma_cm_vs_sigma_cm_median": float(np.median(e_vs_sigma)),
        "note": "relative differences: dK/dw in Drake's coordinates (h_Ho) and dK/dqdot_H in "
        "Euler rates (E^T sigma_cm) are NOT sigma_cm; only the CoM coordinates give "
        "sigma_cm exactly",
    }
    return {
        "tolerance": TOLERANCE,
        "all_passed": all(ch["passed"] for ch in checks),
        "checks": checks,
        "contrast": contrast,
        "tosymbolic": timings,
    }


# ------------------------------------------------------------------ writing


def time_per_call(function, *args, calls: int = 200, repeats: int = 5) -> float:
    """Median over `repeats` of the mean wall time (s) of `calls` calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            function(*args)
        times.append((time.perf_counter() - start) / calls)
    return float(np.median(times))


def _latex_names(fixed: FixedPosture) -> dict:
    names = {}
    for x, a in zip(fixed.w, "xyz"):
        names[x] = Variable(rf"\omega_{a}")
    for x, a in zip(fixed.v, "xyz"):
        names[x] = Variable(rf"v_{a}")
    for k, x in enumerate(fixed.qd):
        names[x] = Variable(rf"\dot{{q}}_{{{k + 1}}}")
    greek = {"r": r"\phi", "p": r"\theta", "y": r"\psi"}
    for x in fixed.pose:
        n = x.get_name()
        names[x] = Variable(f"p_{n[1]}" if n[0] == "p" else f"{n[0]}_{{{greek[n[1]]}}}")
    return names


def to_latex(fixed: FixedPosture, e, precision: int = 6) -> str:
    """LaTeX of a fixed-posture expression, tidied, with omega_x, \\dot q_k, c_phi, ..."""
    from pydrake.symbolic import ToLatex

    names = {k: Expression(v) for k, v in _latex_names(fixed).items()}
    return ToLatex(tidy(e).Substitute(names), precision)


def largest_coefficient(e) -> float:
    """The largest |coefficient| of `e` expanded as a polynomial (0 for 0)."""
    e = as_expression(e).Expand()
    if not e.GetVariables().size():
        return abs(e.Evaluate())
    terms = Polynomial(e, e.GetVariables()).monomial_to_coefficient_map()
    return max((abs(c.Evaluate()) for c in terms.values()), default=0.0)


def fixed_posture_text(
    fixed: FixedPosture, posture_deg, K_tosymbolic=None, ts: ToSymbolicPosture | None = None
) -> tuple[str, str]:
    """(plain text, LaTeX body) of the fixed-posture expressions, rounded to 6 digits."""
    from pydrake.symbolic import ToLatex

    def tex(e):
        return to_latex(fixed, e)

    I, c = fixed.locked_inertia_H, fixed.com_H
    items = [
        ("K_rigid(w, v) [J], joints still", "K_{\\mathrm{rigid}}", fixed.K_rigid),
        ("K(w, v, qd) [J]", "K", fixed.K),
    ]
    items += [
        (f"sigma_cm_H[{a}] [N m s]", f"\\sigma_{{cm,{a}}}", s)
        for a, s in zip("xyz", fixed.sigma_cm_H)
    ]
    items += [
        (f"dK/dw{a} [N m s] (= sigma_cm_H[{a}])", f"\\partial K/\\partial \\omega_{a}", d)
        for a, d in zip("xyz", fixed.dK_dw)
    ]
    items += [(f"p_cm[{a}] [m]", f"p_{{cm,{a}}}", e) for a, e in zip("xyz", fixed.com_W)]
    for i, row in enumerate(fixed.upsilon_W):
        items += [
            (f"Upsilon_{i + 1}[{a}] [m]", f"\\Upsilon_{{{i + 1},{a}}}", e)
            for a, e in zip("xyz", row)
        ]
    head = [
        "Symbols: w = (wx, wy, wz) head angular velocity [rad/s] and v = (vx, vy, vz) CoM",
        "velocity [m/s], both in head-frame (H) components; qd1..qd11 joint rates [rad/s];",
        "head pose: p = (px, py, pz) [m], cr = cos(roll), sr = sin(roll), cp, sp (pitch),",
        "cy, sy (yaw) with R_WH = Rz(yaw) Ry(pitch) Rx(roll). sigma_cm in world = R_WH sigma_cm_H.",
        f"Posture (deg, J01..J11): {', '.join(f'{x:.4f}' for x in posture_deg)}",
        f"mass m = {fixed.mass:.6g} kg; CoM in H: c_H = {np.array2string(c, precision=6)} m",
        "locked inertia about the CoM, H components (= d sigma_cm_H / dw) [kg m^2]:",
        np.array2string(I, precision=6),
        "",
    ]
    text = head + [f"{label} =\n    {tidy(e)}\n" for label, _, e in items]
    body = [
        r"\paragraph{Symbols.} $\omega$: head angular velocity, $v$: CoM velocity "
        r"(head-frame components); $\dot q_k$: joint rates; $p$: head origin; "
        r"$c_\phi=\cos\phi$, $s_\phi=\sin\phi$, ... with "
        r"$R_H^0 = R_z(\psi) R_y(\theta) R_x(\phi)$."
    ]
    body += [f"\\begin{{dmath*}}\n{sym} = {tex(e)}\n\\end{{dmath*}}" for _, sym, e in items]
    if K_tosymbolic is not None:
        text += [
            "ToSymbolic: Drake's K(v) at the posture, Drake's coordinates "
            "v0..v16 = (w_WH, v_WHo, qdot), head at the origin unrotated =",
            f"    {tidy(K_tosymbolic)}",
            "",
        ]
        body += [
            "\\paragraph{ToSymbolic, Drake's coordinates.}",
            f"\\begin{{dmath*}}\nK = {ToLatex(tidy(K_tosymbolic), 6)}\n\\end{{dmath*}}",
        ]
    if ts is not None:
        text += [
            "ToSymbolic on Drake's RPY floating base at the posture (expanded, full "
            "precision): CoM as a function of roll, pitch, yaw, px, py, pz; sigma_cm "
            "with the head at the origin, unrotated, v = Drake's velocities:"
        ]
        for a, x in zip("xyz", ts.com_W):
            text.append(f"p_cm[{a}] = {x}")
        for a, x in zip("xyz", ts.sigma_cm_W):
            text.append(f"sigma_cm[{a}] = {x}")
        text.append("")
        body.append("\\paragraph{ToSymbolic on the RPY base.}")
        body += [
            f"\\begin{{dmath*}}\np_{{cm,{a}}} = {ToLatex(x, 6)}\n\\end{{dmath*}}"
            for a, x in zip("xyz", ts.com_W)
        ]
        body += [
            f"\\begin{{dmath*}}\n\\sigma_{{cm,{a}}} = {ToLatex(x, 6)}\n\\end{{dmath*}}"
            for a, x in zip("xyz", ts.sigma_cm_W)
        ]
    return "\n".join(text), "\n".join(body)


def write_energy(
    out_dir, model: ModelConfig | None = None, samples: int = 100, seed: int = 0
) -> dict:
    """`cobra-drake energy`: writes expressions.txt and expressions.tex (fixed posture,
    rounded), chain_energy_momentum.py, chain_drake.py and chain_com.py (the generated
    full-chain functions) and checks.json (every identity: worst error, pass/fail;
    timings). Returns the report."""
    from pathlib import Path

    from cobra_drake.errors import ConfigError

    if samples < 1:
        raise ConfigError(f"samples (--samples): must be >= 1, got {samples}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    c = cobra(model)
    g = generate_chain(c)
    start = time.perf_counter()
    fixed = fixed_posture_expressions(c.data, c.posture)
    fixed_s = time.perf_counter() - start
    report = energy_checks(c, g, fixed, samples=samples, seed=seed)
    rng = np.random.default_rng(seed)
    context = random_state(c, rng)
    q, v = c.plant.GetPositions(context), c.plant.GetVelocities(context)
    K_sym, _, _, _ = tosymbolic_energy(c)
    text, body = fixed_posture_text(fixed, np.degrees(c.posture), K_sym, tosymbolic_posture(c))
    for name, source in g.sources.items():
        (out / f"chain_{name}.py").write_text(source)
    report["timings"] = {
        "full_chain_generation_s": g.generation_time,
        "full_chain_assignments": g.assignments,
        "full_chain_call_s": {name: time_per_call(g.functions[name], q, v) for name in g.functions},
        "fixed_posture_build_s": fixed_s,
    }
    report["samples"] = samples
    report["seed"] = seed
    t = report["timings"]
    (out / "expressions.txt").write_text(
        "COBRA kinetic energy, CoM, Upsilon and angular momentum about the CoM\n"
        "(cobra-drake energy; coefficients rounded to 6 digits for display)\n\n"
        "== At the tumbling posture ==\n" + text + "\n== Full chain, all joint angles symbolic ==\n"
        f"chain_energy_momentum.py: K, CoM, Upsilon_i, sigma_cm at Drake's (q, v); "
        f"{g.assignments['energy_momentum']} assignments, one call "
        f"{1e3 * t['full_chain_call_s']['energy_momentum']:.3f} ms\n"
        f"chain_drake.py: also the K split, dUpsilon_i/dt, the identities and dK/dw; "
        f"{g.assignments['drake']} assignments, {1e3 * t['full_chain_call_s']['drake']:.3f} ms\n"
        f"chain_com.py: the same with v = (w_WH, v_cm, qdot); {g.assignments['com']} "
        f"assignments, {1e3 * t['full_chain_call_s']['com']:.3f} ms\n"
        f"all three generated (tapes, derivatives, compiled) in "
        f"{t['full_chain_generation_s']:.3f} s\n"
    )
    (out / "expressions.tex").write_text(
        "\\documentclass{article}\n\\usepackage{amsmath,breqn}\n\\begin{document}\n"
        "\\section*{COBRA at the tumbling posture}\n" + body + "\n\\end{document}\n"
    )
    from cobra_drake.run.outputs import write_json

    write_json(out / "checks.json", report)
    return report
