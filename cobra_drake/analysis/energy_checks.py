"""Checks of the symbolic energy and momentum against the numeric plant: random
states, the plant's own values, and every identity the paper states (`energy_checks`)."""

from __future__ import annotations

import numpy as np

from cobra_drake.analysis.energy import (
    Cobra,
    FixedPosture,
    GeneratedChain,
    fixed_posture_expressions,
    generate_chain,
    tosymbolic_energy,
    tosymbolic_posture,
)
from cobra_drake.robot.plant import make_plant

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
