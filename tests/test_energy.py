"""Symbolic energy and momentum (cobra_drake.analysis.energy/momentum/symbolic): the
paper's identities, and agreement with the numeric plant and with Drake's ToSymbolic."""

import json
import math

import numpy as np
import pytest
from pydrake.symbolic import Expression, Variable, cos, exp, sin

from cobra_drake.analysis import energy, energy_checks, momentum
from cobra_drake.analysis.symbolic import Tape, compile_source, python_source
from cobra_drake.cli.main import main
from cobra_drake.config import ModelConfig
from cobra_drake.robot.plant import make_plant


@pytest.fixture(scope="module")
def fixed(cobra):
    return energy.fixed_posture_expressions(cobra.data, cobra.posture)


def test_tape_derivatives_and_generated_code_match_direct_evaluation():
    """Forward mode through a tape and the generated code against the same function
    written out, and against central differences."""
    x, y = Variable("x"), Variable("y")
    tape = Tape()
    a = tape.let("a", cos(x) * y)
    b = tape.let("b", a * a + exp(-y) * sin(a))
    f = tape.let("f", b / (1 + a * a))
    ((dfdx, dfdy),) = tape.derivatives([f], [x, y])
    src = python_source(tape, "g", {"args": [x, y]}, [f, dfdx, dfdy])
    g = compile_source(src, "g")

    def direct(xv, yv):
        av = math.cos(xv) * yv
        bv = av * av + math.exp(-yv) * math.sin(av)
        return bv / (1 + av * av)

    for xv, yv in [(0.3, 1.2), (-2.0, 0.4), (1.1, -0.7)]:
        fv, gx, gy = g((xv, yv))
        h = 1e-6
        assert fv == pytest.approx(direct(xv, yv), rel=1e-14)
        assert gx == pytest.approx((direct(xv + h, yv) - direct(xv - h, yv)) / (2 * h), rel=1e-7)
        assert gy == pytest.approx((direct(xv, yv + h) - direct(xv, yv - h)) / (2 * h), rel=1e-7)


def test_all_identities_and_cross_checks_hold(cobra, chain, fixed):
    """Every check to 1e-9 relative at random states, at the tumbling posture, on the RPY
    base and through ToSymbolic: the plant and our expressions are independent."""
    report = energy_checks.energy_checks(cobra, chain, fixed, samples=8, seed=3)
    bad = {c["name"]: c["worst_error"] for c in report["checks"] if not c["passed"]}
    assert not bad, bad
    assert report["all_passed"]
    assert {c["name"] for c in report["checks"]} == set(energy_checks.CHECKS)
    assert all(c["samples"] >= 1 for c in report["checks"])


def test_dK_domega_is_sigma_cm_only_in_com_coordinates(cobra, chain):
    """With Drake's head-origin velocity as coordinate, dK/dw is the momentum about the
    head origin, h_Ho = sigma_cm + m (p_cm - p_Ho) x v_cm, not sigma_cm; with the CoM
    velocity it is sigma_cm."""
    rng = np.random.default_rng(7)
    context = energy_checks.random_state(cobra, rng)
    ref = energy_checks.plant_values(cobra, context)
    q, v = ref["q"], ref["v"]
    drake = chain.drake(q, v)
    com = chain.com(q, np.concatenate([v[:3], ref["v_cm"], v[6:]]))
    p_Ho = q[4:7]
    m = cobra.data.total_mass
    h_Ho = ref["sigma_cm"] + m * np.cross(ref["com"] - p_Ho, ref["v_cm"])
    np.testing.assert_allclose(drake["dK_domega"], h_Ho, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(com["dK_domega"], ref["sigma_cm"], rtol=1e-10, atol=1e-12)
    assert np.linalg.norm(drake["dK_domega"] - ref["sigma_cm"]) > 0.1 * np.linalg.norm(
        ref["sigma_cm"]
    )


def test_paper_euler_rates_give_E_transpose_sigma(cobra):
    """dK/d(roll', pitch', yaw') on Drake's RPY base is E^T sigma_cm, and differs from
    sigma_cm away from q_H = 0."""
    plant = make_plant(base_joint="rpy").plant
    context = plant.CreateDefaultContext()
    q = np.zeros(plant.num_positions())
    q[:3] = [0.4, -0.3, 1.1]
    q[6:] = cobra.posture
    plant.SetPositions(context, q)
    plant.SetVelocities(context, np.random.default_rng(1).normal(size=plant.num_velocities()))
    p_rates, sigma = momentum.euler_rate_momentum(plant, context)
    np.testing.assert_allclose(p_rates, momentum.euler_rate_map(*q[:3]).T @ sigma, rtol=1e-10)
    assert np.linalg.norm(p_rates - sigma) > 0.05 * np.linalg.norm(sigma)


def test_fixed_posture_expressions_are_short_and_physical(cobra, fixed):
    """At the hexagon the expressions print in a few lines; the rigid K is
    1/2 m |v|^2 + 1/2 w.I w with I Drake's composite inertia, and the loop normal
    (module x) is a principal axis (a planar loop)."""
    K_rigid = energy.tidy(fixed.K_rigid)
    assert len(str(K_rigid)) < 300
    assert len(str(energy.tidy(fixed.K))) < 3000
    assert all(len(str(energy.tidy(s))) < 300 for s in fixed.sigma_cm_H)
    context = cobra.context_at()
    I_drake = momentum.locked_inertia(cobra.plant, context, cobra.bodies)  # H = W here
    np.testing.assert_allclose(fixed.locked_inertia_H, I_drake, rtol=1e-12, atol=1e-14)
    assert fixed.mass == pytest.approx(6.0)
    assert abs(I_drake[0, 1]) < 1e-12 and abs(I_drake[0, 2]) < 1e-12
    # A ring of point masses would have I_n = I_y + I_z; the modules' own thickness
    # adds a little to the in-plane moments.
    assert I_drake[0, 0] == pytest.approx(I_drake[1, 1] + I_drake[2, 2], rel=0.02)


def test_tosymbolic_route_at_fixed_posture_gives_the_mass_matrix(cobra):
    K, v, H, timings = energy.tosymbolic_energy(cobra)
    M = cobra.plant.CalcMassMatrix(cobra.context_at())
    np.testing.assert_allclose(H, M, rtol=1e-12, atol=1e-14)
    assert timings["K_string_chars"] < 100_000  # short: positions are numbers


def test_generated_chain_follows_the_model_config():
    """A heavier tail changes K and sigma_cm, and the generated code still matches the
    plant (the chain is read from the plant, not hard-coded)."""
    c = energy.cobra(ModelConfig(tail_mass=0.9, body_length=0.2))
    report = energy_checks.energy_checks(c, samples=2, seed=5)
    assert report["all_passed"], [ch for ch in report["checks"] if not ch["passed"]]
    assert c.data.total_mass == pytest.approx(6.4)


def test_energy_command_writes_expressions_and_checks(tmp_path, capsys):
    assert main(["energy", "--out", str(tmp_path), "--samples", "3"]) == 0
    report = json.loads((tmp_path / "checks.json").read_text())
    assert report["all_passed"] and len(report["checks"]) == len(energy_checks.CHECKS)
    for ch in report["checks"]:
        assert set(ch) >= {"name", "worst_error", "passed", "tolerance"}
    assert report["timings"]["full_chain_generation_s"] > 0
    text = (tmp_path / "expressions.txt").read_text()
    assert "K_rigid(w, v)" in text and "Upsilon_12[z]" in text
    tex = (tmp_path / "expressions.tex").read_text()
    assert tex.count("\\begin{dmath*}") > 40 and "\\omega_x" in tex
    # The written generated code is the compiled one: it runs on its own.
    namespace = {
        "cos": math.cos,
        "sin": math.sin,
        "exp": math.exp,
        "sqrt": math.sqrt,
        "pow": pow,
        "abs": abs,
    }
    exec((tmp_path / "chain_energy_momentum.py").read_text(), namespace)
    c = energy.cobra()
    context = energy_checks.random_state(c, np.random.default_rng(0))
    q, v = c.plant.GetPositions(context), c.plant.GetVelocities(context)
    assert namespace["energy_momentum"](q, v)[0] == pytest.approx(
        c.plant.CalcKineticEnergy(context), rel=1e-12
    )


def test_energy_command_rejects_bad_samples(tmp_path, capsys):
    assert main(["energy", "--out", str(tmp_path), "--samples", "0"]) == 2
    assert "--samples" in capsys.readouterr().err


def test_expression_helpers_reject_nothing_silently():
    """tidy keeps the value of an expression (to its rounding)."""
    x = Variable("x")
    e = 0.123456789 * x * x + 1e-20 * x + 2.0
    t = energy.tidy(e)
    assert t.Evaluate({x: 2.0}) == pytest.approx(e.Evaluate({x: 2.0}), rel=1e-6)
    assert "1e-20" not in str(t)
    assert energy.tidy(Expression(3.14159265)).Evaluate() == pytest.approx(3.14159, abs=1e-6)
