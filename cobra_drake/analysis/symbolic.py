"""Compact symbolic kinematics, energy and momentum of COBRA's floating serial chain.

`plant.ToSymbolic()` builds one expression DAG per quantity; with all 11 joint angles
symbolic the DAG is shared so heavily that printing the mass matrix gives a 2.4 GB string
and differentiating K does not finish. Here the same quantities are built from the
chain's structure as a *tape*: a straight-line program of short assignments
`z_k = e_k(inputs, z_1..z_{k-1})`, one per rotation entry, position, velocity and energy
term, which is common-subexpression elimination by construction. Derivatives go through
the tape by forward mode (the chain rule over assignments, each differentiated with
`Expression.Differentiate`), and the tape prints as Python source (code generation).

With numeric joint angles (the fixed tumbling posture) every position-only assignment
folds to a number and a `Tape(inline=True)` keeps whole, short expressions instead.

Frames: H is the head module's frame (body L01, the floating base); A_i = R_HLi and
d_i = p_H,Lcm_i (module i's CoM in H). Joint k joins body k (parent) and k+1 (child).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Expression, ExpressionKind, Variable, cos, sin

# Object-array arithmetic on Expressions raises numpy's floating-point "invalid" flag
# (Drake's internals touch NaN); nothing numeric is wrong, so builders run quietly.
quiet = np.errstate(invalid="ignore")


# ------------------------------------------------------------------ the tape


def as_expression(x) -> Expression:
    """An Expression from an Expression, a Variable or a number."""
    if isinstance(x, Expression):
        return x
    if isinstance(x, Variable):
        return Expression(x)
    return Expression(float(x))


def _is_zero(e: Expression) -> bool:
    return e.get_kind() == ExpressionKind.Constant and e.Evaluate() == 0.0


class Tape:
    """A straight-line program of symbolic assignments.

    `let(name, e)` records `z = e` and returns the new variable z as an Expression;
    constants and bare variables are passed through. With `inline=True` nothing is
    recorded and `let` returns `e` itself (for short, numeric-posture expressions).
    """

    def __init__(self, inline: bool = False):
        self.inline = inline
        self.assignments: list[tuple[Variable, Expression]] = []
        self.partials: dict[int, dict] = {}
        self._count = 0

    def let(self, name: str, expr) -> Expression:
        e = as_expression(expr)
        if self.inline or e.get_kind() in (ExpressionKind.Constant, ExpressionKind.Var):
            return e
        return self._record(name, e)

    def let_with_partials(self, name: str, expr, partials_of) -> Expression:
        """Records z = expr with its partial derivatives given, as `partials_of(z)` ->
        {Variable: Expression}, instead of differentiating expr: for an elementary
        function whose derivative is best written in its value (a sigmoid,
        s' = k s (1 - s), bounded where differentiating exp would overflow)."""
        if self.inline:
            raise ValueError("let_with_partials needs a recording tape")
        z = self._record(name, as_expression(expr))
        (zv,) = list(z.GetVariables())
        self.partials[zv.get_id()] = {v: as_expression(d) for v, d in partials_of(z).items()}
        return z

    def _record(self, name: str, e: Expression) -> Expression:
        self._count += 1
        z = Variable(f"{name}_{self._count}")
        self.assignments.append((z, e))
        return Expression(z)

    def vec(self, name: str, exprs) -> np.ndarray:
        return np.array([self.let(name, e) for e in np.ravel(exprs)], dtype=object).reshape(
            np.shape(exprs)
        )

    def derivatives(
        self, ys: Sequence[Expression], wrt: Sequence[Variable], name: str = "d"
    ) -> np.ndarray:
        """d ys / d wrt (len(ys) x len(wrt)) through the tape, by forward mode: each
        assignment's derivative is recorded as new assignments, so cost grows with the
        tape's length, not with the size of the expanded expression."""
        index = {v.get_id(): j for j, v in enumerate(wrt)}
        n = len(wrt)
        tangents: dict[int, list[Expression]] = {}

        def grad(e: Expression, partials: dict | None = None):
            g = [Expression(0.0) for _ in range(n)]
            depends = False
            if partials is not None:  # an elementary assignment: its given partials
                pairs = list(partials.items())
                known = {v.get_id() for v, _ in pairs}
                for v in e.GetVariables():
                    if (v.get_id() in index or v.get_id() in tangents) and v.get_id() not in known:
                        raise ValueError(f"no partial derivative given for {v.get_name()}")
            else:
                pairs = [(v, None) for v in e.GetVariables()]
            for v, dv in pairs:
                vid = v.get_id()
                if vid in index:
                    g[index[vid]] += e.Differentiate(v) if dv is None else dv
                    depends = True
                elif vid in tangents:
                    de = e.Differentiate(v) if dv is None else dv
                    for j, t in enumerate(tangents[vid]):
                        if not _is_zero(t):
                            g[j] += de * t
                    depends = True
            return g if depends else None

        for z, e in list(self.assignments):
            g = grad(e, self.partials.get(z.get_id()))
            if g is not None:
                tangents[z.get_id()] = [self.let(f"{name}{j}", gj) for j, gj in enumerate(g)]
        out = np.empty((len(ys), n), dtype=object)
        for i, y in enumerate(ys):
            g = grad(as_expression(y)) or [Expression(0.0)] * n
            out[i] = [self.let(f"{name}{j}", gj) for j, gj in enumerate(g)]
        return out

    def needed(self, outputs: Sequence[Expression]) -> list[tuple[Variable, Expression]]:
        """The assignments the outputs depend on, in order (dead code removed)."""
        need = {v.get_id() for y in outputs for v in as_expression(y).GetVariables()}
        keep = []
        for z, e in reversed(self.assignments):
            if z.get_id() in need:
                keep.append((z, e))
                need.update(v.get_id() for v in e.GetVariables())
        return keep[::-1]


# ------------------------------------------------------------------ code generation


def python_source(
    tape: Tape,
    name: str,
    inputs: dict[str, Sequence[Variable]],
    outputs: Sequence[Expression],
    doc: str = "",
) -> str:
    """Python source of `def name(*inputs)` returning the tuple of `outputs`. Each input
    argument is a sequence unpacked into the named variables."""
    lines = [f"def {name}({', '.join(inputs)}):"]
    if doc:
        lines.append(f'    """{doc}"""')
    for arg, variables in inputs.items():
        lines.append(f"    {', '.join(v.get_name() for v in variables)}, = {arg}")
    for z, e in tape.needed(outputs):
        lines.append(f"    {z.get_name()} = {_square(str(e))}")
    body = ",\n        ".join(_square(str(as_expression(y))) for y in outputs)
    lines.append(f"    return (\n        {body},\n    )")
    return "\n".join(lines) + "\n"


def _square(text: str) -> str:
    """pow(x, 2) -> (x * x): the same number, about twice as fast in Python."""
    return re.sub(r"pow\((\w+), 2\)", r"(\1 * \1)", text)


_MATH = {
    "cos": math.cos,
    "sin": math.sin,
    "exp": math.exp,
    "sqrt": math.sqrt,
    "tan": math.tan,
    "tanh": math.tanh,
    "atan2": math.atan2,
    "abs": abs,
    "pow": pow,
}
_NUMPY = {
    "cos": np.cos,
    "sin": np.sin,
    "exp": np.exp,
    "sqrt": np.sqrt,
    "tan": np.tan,
    "tanh": np.tanh,
    "atan2": np.arctan2,
    "abs": np.abs,
    "pow": np.power,
}


def compile_source(source: str, name: str, vectorized: bool = False):
    """Compiles generated source to a function; `vectorized` evaluates with numpy so
    inputs may be arrays (e.g. a time grid)."""
    namespace = dict(_NUMPY if vectorized else _MATH)
    exec(compile(source, f"<generated {name}>", "exec"), namespace)
    return namespace[name]


# ------------------------------------------------------------------ the chain


@dataclass(frozen=True)
class ChainData:
    """Numeric structure of a floating chain of revolute joints, read from a plant.

    Body 0 is the floating base (the head); joint k joins body k and body k+1. Poses of
    the joint frames F (on the parent) and M (on the child) are in the body frames;
    `axes[k]` is the revolute axis in F (= in M).
    """

    names: tuple[str, ...]
    masses: np.ndarray  # (n,) kg
    coms: np.ndarray  # (n, 3) m, CoM in the body frame
    inertias: np.ndarray  # (n, 3, 3) kg m^2, about the CoM, in the body frame
    R_PF: np.ndarray  # (n-1, 3, 3)
    p_PF: np.ndarray  # (n-1, 3) m
    R_CM: np.ndarray  # (n-1, 3, 3)
    p_CM: np.ndarray  # (n-1, 3) m
    axes: np.ndarray  # (n-1, 3) unit

    @property
    def total_mass(self) -> float:
        return float(self.masses.sum())


def chain_data(plant, bodies, joints) -> ChainData:
    """Reads masses, inertias and joint frames from a plant whose `joints[k]` joins
    `bodies[k]` (parent) and `bodies[k+1]` (child), all revolute."""
    masses, coms, inertias = [], [], []
    for body in bodies:
        M = body.default_spatial_inertia()
        com = M.get_com()
        masses.append(M.get_mass())
        coms.append(com)
        inertias.append(M.Shift(com).CalcRotationalInertia().CopyToFullMatrix3())
    R_PF, p_PF, R_CM, p_CM, axes = [], [], [], [], []
    for k, joint in enumerate(joints):
        if (
            joint.parent_body().index() != bodies[k].index()
            or joint.child_body().index() != bodies[k + 1].index()
        ):
            raise ValueError(
                f"{joint.name()} does not join {bodies[k].name()} and "
                f"{bodies[k + 1].name()}: not a serial chain in this order"
            )
        X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
        X_CM = joint.frame_on_child().GetFixedPoseInBodyFrame()
        R_PF.append(X_PF.rotation().matrix())
        p_PF.append(X_PF.translation())
        R_CM.append(X_CM.rotation().matrix())
        p_CM.append(X_CM.translation())
        axes.append(np.asarray(joint.revolute_axis()) / np.linalg.norm(joint.revolute_axis()))
    return ChainData(
        tuple(b.name() for b in bodies),
        np.array(masses),
        np.array(coms),
        np.array(inertias),
        np.array(R_PF),
        np.array(p_PF),
        np.array(R_CM),
        np.array(p_CM),
        np.array(axes),
    )


def _cross(a, b):
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
        dtype=object,
    )


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@quiet
def axis_rotation(axis, c, s):
    """Rotation by the angle with cosine c and sine s about the numeric unit `axis`
    (Rodrigues: I + s [a]x + (1 - c) [a]x^2), as an object array."""
    ax = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    ax2 = ax @ ax
    return np.eye(3) + s * ax + (1 - c) * ax2


def _obj(a):
    return (
        np.array(a, dtype=float).astype(object)
        if not isinstance(a, np.ndarray) or a.dtype != object
        else a
    )


@quiet
def quaternion_rotation(qw, qx, qy, qz):
    """R_WH of the unit quaternion (w, x, y, z), Drake's convention."""
    return np.array(
        [
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
        ],
        dtype=object,
    )


@dataclass
class ChainExpressions:
    """Everything `build_chain` produces, as Expressions (tape variables or whole).

    Head-frame (H) components unless named _W. `linear` says which linear velocity
    was the input: "head" (Drake's: the head origin's velocity) or "com" (the CoM's).
    """

    tape: Tape
    linear: str
    K: Expression  # J, kinetic energy, summed module by module
    K_cm: Expression  # J, 1/2 m |v_cm|^2
    K_rel: Expression  # J, 1/2 sum m_i |dUpsilon_i/dt|^2 + 1/2 sum w_i J_i w_i
    K_cross: Expression  # J, sum m_i v_cm . dUpsilon_i/dt (the paper's vanishing term)
    com_H: np.ndarray  # (3,) CoM in H, m
    com_W: np.ndarray  # (3,) CoM in world, m
    v_cm_W: np.ndarray  # (3,) CoM velocity, world, m/s
    upsilon_W: np.ndarray  # (n, 3) Upsilon_i = p_cm,i - p_cm, world, m
    upsilon_dot_W: np.ndarray  # (n, 3) dUpsilon_i/dt, world, m/s
    sum_m_upsilon_W: np.ndarray  # (3,) kg m, the paper's identity: 0
    sum_m_upsilon_dot_W: np.ndarray  # (3,) kg m/s, the paper's identity: 0
    sigma_cm_W: np.ndarray  # (3,) N m s, angular momentum about the CoM, world
    sigma_cm_H: np.ndarray  # (3,) the same in head-frame components
    R_WH: np.ndarray  # (3, 3)


@quiet
def build_chain(
    data: ChainData, R_WH, p_WH, q, w_W, lin_W, qd, linear: str = "head", tape: Tape | None = None
) -> ChainExpressions:
    """Kinematics, energy and momentum of the chain by its structure.

    Inputs (numbers or Expressions): head pose R_WH (3x3), p_WH (3, m); joint angles q
    (rad); head angular velocity w_W (rad/s, world components); the linear velocity
    lin_W (m/s, world): of the head origin (`linear="head"`, Drake's coordinates) or of
    the CoM (`linear="com"`); joint rates qd (rad/s).
    """
    if linear not in ("head", "com"):
        raise ValueError(f"linear: 'head' or 'com', got {linear!r}")
    t = tape if tape is not None else Tape()
    n = len(data.masses)
    R_WH = t.vec("R", _obj(np.asarray(R_WH)))
    p_WH = _obj(np.asarray(p_WH))
    R_HW = R_WH.T
    w = t.vec("w", R_HW @ _obj(np.asarray(w_W)))  # head angular velocity, H components
    lin = t.vec("u", R_HW @ _obj(np.asarray(lin_W)))

    # Positions: rotations A_i = R_HLi and origins o_i of each body, joint axes a_k and
    # joint origins j_k, all in H, composed link by link.
    A = [np.eye(3, dtype=object) * Expression(1.0)]
    o = [np.zeros(3, dtype=object) * Expression(1.0)]
    axis_H, joint_H = [], []
    for k in range(n - 1):
        c = t.let("c", cos(as_expression(q[k])))
        s = t.let("s", sin(as_expression(q[k])))
        R_HF = A[k] @ data.R_PF[k]
        p_HF = t.vec("j", o[k] + A[k] @ data.p_PF[k])
        R_HM = t.vec("A", R_HF @ axis_rotation(data.axes[k], c, s))
        A_next = t.vec("A", R_HM @ data.R_CM[k].T)
        A.append(A_next)
        o.append(t.vec("o", p_HF - A_next @ data.p_CM[k]))
        axis_H.append(t.vec("a", R_HF @ data.axes[k]))
        joint_H.append(p_HF)
    d = [t.vec("d", o[i] + A[i] @ data.coms[i]) for i in range(n)]
    m = data.masses
    mass = float(m.sum())
    c_H = t.vec("cm", sum(m[i] * d[i] for i in range(n)) / mass)
    ell = [t.vec("l", d[i] - c_H) for i in range(n)]

    # Velocities relative to H (joint rates only), recursively: angular Wr_i, origin
    # velocity ro_i, CoM velocity dd_i; then the motion of H itself is added.
    zero = np.zeros(3, dtype=object) * Expression(1.0)
    Wr, ro = [zero], [zero]
    for k in range(n - 1):
        Wr.append(t.vec("wr", Wr[k] + axis_H[k] * as_expression(qd[k])))
        v_joint = ro[k] + _cross(Wr[k], joint_H[k] - o[k])
        ro.append(t.vec("vo", v_joint + _cross(Wr[k + 1], o[k + 1] - joint_H[k])))
    dd = [t.vec("dd", ro[i] + _cross(Wr[i], d[i] - o[i])) for i in range(n)]
    c_dot = t.vec("cmd", sum(m[i] * dd[i] for i in range(n)) / mass)
    ups_dot = [t.vec("ud", _cross(w, ell[i]) + dd[i] - c_dot) for i in range(n)]
    if linear == "head":
        v_cm = t.vec("vcm", lin + _cross(w, c_H) + c_dot)
    else:
        v_cm = lin
    v = [t.vec("v", v_cm + ups_dot[i]) for i in range(n)]
    w_body = [t.vec("wb", A[i].T @ (w + Wr[i])) for i in range(n)]
    Jw = [t.vec("Jw", data.inertias[i] @ w_body[i]) for i in range(n)]

    rot = [t.let("kr", 0.5 * _dot(w_body[i], Jw[i])) for i in range(n)]
    K = t.let("K", sum(0.5 * m[i] * _dot(v[i], v[i]) + rot[i] for i in range(n)))
    K_cm = t.let("Kcm", 0.5 * mass * _dot(v_cm, v_cm))
    K_rel = t.let("Krel", sum(0.5 * m[i] * _dot(ups_dot[i], ups_dot[i]) + rot[i] for i in range(n)))
    K_cross = t.let("Kx", sum(m[i] * _dot(v_cm, ups_dot[i]) for i in range(n)))
    # sigma_cm = sum m_i Upsilon_i x dUpsilon_i/dt + J_i w_i (the paper's
    # "total angular momentum around its CoM", rewritten with Upsilon).
    sigma_H = t.vec("sig", sum(m[i] * _cross(ell[i], ups_dot[i]) + A[i] @ Jw[i] for i in range(n)))
    ups_W = np.array([t.vec("U", R_WH @ ell[i]) for i in range(n)])
    ups_dot_W = np.array([R_WH @ ups_dot[i] for i in range(n)])
    return ChainExpressions(
        tape=t,
        linear=linear,
        K=K,
        K_cm=K_cm,
        K_rel=K_rel,
        K_cross=K_cross,
        com_H=c_H,
        com_W=t.vec("pcm", p_WH + R_WH @ c_H),
        v_cm_W=R_WH @ v_cm,
        upsilon_W=ups_W,
        upsilon_dot_W=ups_dot_W,
        sum_m_upsilon_W=R_WH @ sum(m[i] * ell[i] for i in range(n)),
        sum_m_upsilon_dot_W=R_WH @ sum(m[i] * ups_dot[i] for i in range(n)),
        sigma_cm_W=t.vec("sigW", R_WH @ sigma_H),
        sigma_cm_H=sigma_H,
        R_WH=R_WH,
    )
