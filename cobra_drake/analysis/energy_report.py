"""The energy analysis written out: timings, the fixed-posture expressions as text and
LaTeX, `write_energy` (the `cobra-drake energy` command's outputs)."""

from __future__ import annotations

import time

import numpy as np
from pydrake.symbolic import Expression, Polynomial, Variable

from cobra_drake.analysis.energy import (
    FixedPosture,
    ToSymbolicPosture,
    cobra,
    fixed_posture_expressions,
    generate_chain,
    tidy,
    tosymbolic_energy,
    tosymbolic_posture,
)
from cobra_drake.analysis.energy_checks import (
    energy_checks,
    random_state,
)
from cobra_drake.analysis.symbolic import (
    as_expression,
)
from cobra_drake.config import ModelConfig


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
