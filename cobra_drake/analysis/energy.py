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

import dataclasses as dc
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
    """The free COBRA plant for `model` and its closed tumbling posture: the paper's
    chain of links, without the motors' rotors (the paper's derivation has none; their
    reflected inertia would add 1/2 J N^2 qdot_i^2 per joint to Drake's mass matrix)."""
    model = model or ModelConfig()
    model = dc.replace(model, actuator=dc.replace(model.actuator, rotor_inertia=0.0))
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
