"""The paper's kick (cobra_drake.analysis.kick): the moment d sigma/dt along the
prescribed tilt, its scaling laws, and two independent confirmations (Drake's inverse
dynamics; a forward simulation with the kick applied)."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from conftest import twice_as_heavy

from cobra_drake.analysis import kick as K
from cobra_drake.analysis import kick_checks as KC
from cobra_drake.cli.main import main
from cobra_drake.errors import ConfigError


@pytest.fixture(scope="module")
def paper():
    return K.kick_analysis(K.KickSettings())


def peak(**kw) -> float:
    settings = K.KickSettings(**kw)
    return K.kick_analysis(settings).summary["per_k"][0]["peak_moment"]


def test_peak_is_linear_in_the_tilt():
    """M is proportional to theta' and theta'' (the theta'^2 terms are ~tilt k / spin
    smaller)."""
    base = peak(tilt_deg=1.0, k=[5.0])
    for tilt in (0.5, 2.0, 5.0):
        assert peak(tilt_deg=tilt, k=[5.0]) / base == pytest.approx(tilt, rel=1e-4)


@pytest.mark.parametrize("spin", [5.0, 10.0, -10.0, 20.0])
@pytest.mark.parametrize("k", [1.0, 5.0, 20.0, 50.0, 100.0])
def test_peak_matches_first_order_theory(spin, k):
    """Peak |M| = max_t tilt |spin I_n s'(t) (e x n) + I_e s''(t) e|: the gyroscopic term
    (linear in spin and k) and the tilt's own angular acceleration (~ k^2). Within 3 %:
    the hexagon's two in-plane moments differ by ~4 %, which the theory averages."""
    settings = K.KickSettings(spin=spin, k=[k])
    result = K.kick_analysis(settings)
    theory = K.first_order_peak(result.loop, settings, k)
    assert result.summary["per_k"][0]["peak_moment"] == pytest.approx(theory, rel=0.03)


def test_scaling_regimes():
    """Below k* = sqrt(2) spin I_n / I_e (about 28 /s at 10 rad/s) the peak is the
    gyroscopic spin I_n tilt k / 4: it doubles with k and with the spin. Far above, the
    k^2 term takes over."""
    assert peak(k=[2.0]) / peak(k=[1.0]) == pytest.approx(2.0, rel=0.03)
    assert peak(k=[10.0], spin=20.0) / peak(k=[10.0], spin=10.0) == pytest.approx(2.0, rel=0.03)
    settings = K.KickSettings(k=[1.0])
    loop = K.kick_analysis(settings).loop
    assert peak(k=[1.0]) == pytest.approx(K.gyroscopic_peak(loop, settings, 1.0), rel=0.03)
    high = peak(k=[200.0], spin=5.0, dt=2e-4) / peak(k=[100.0], spin=5.0, dt=2e-4)
    assert high == pytest.approx(4.0, rel=0.05)


def test_gyroscopic_direction(paper):
    """To lean a spinning loop (tilt about the rolling direction x) the moment at the
    inflection is about the vertical z, not about x."""
    fn = paper.function
    out = fn(paper.settings.t0, 5.0, paper.settings.spin, math.radians(1.0), paper.settings.t0)
    M = out["moment"][:, 0]
    assert abs(M[2]) > 0.99 * np.linalg.norm(M)


@pytest.mark.parametrize("k", [1.0, 20.0])
def test_inverse_dynamics_agrees(paper, k):
    check = KC.inverse_dynamics_check(paper, k, samples=40)
    assert check["max_error_rel_peak"] < 1e-9


def test_euler_equations_agree(paper):
    for k in paper.settings.k:
        assert KC.euler_equations_check(paper, k, samples=100) < 1e-9


def test_simulation_with_the_kick_tilts_the_axis(paper):
    """The welded loop, spun up and given the computed moment, tilts by the prescribed
    amount; 10 % less moment and it falls short (the check can fail)."""
    good = KC.simulate_kick(paper, 10.0)
    assert good["passed"]
    assert good["measured_tilt_change_deg"] == pytest.approx(1.0, rel=0.03)
    assert good["max_tracking_error_fraction_of_tilt"] < 1e-3
    assert good["com_drift_m"] < 1e-4
    weak = KC.simulate_kick(paper, 10.0, scale=0.9)
    assert not weak["passed"]
    assert weak["measured_tilt_change_deg"] == pytest.approx(0.9, rel=0.03)


def test_steering_tilt_and_contact_lever():
    """Tilting about the vertical needs (nearly) the same moment; the contact lever arm
    is the loop's height, so the force is smaller by top / height."""
    lean = K.kick_analysis(K.KickSettings(k=[5.0]))
    steer = K.kick_analysis(K.KickSettings(k=[5.0], tilt_about="vertical", lever="contact"))
    a, b = lean.summary["per_k"][0], steer.summary["per_k"][0]
    assert b["peak_moment"] == pytest.approx(a["peak_moment"], rel=0.05)
    loop = lean.loop
    assert steer.summary["lever_arm"]["length_m"] == pytest.approx(loop.top + loop.bottom)
    assert b["peak_force"] * (loop.top + loop.bottom) == pytest.approx(b["peak_moment"])
    assert 0.3 < loop.top < 0.5 and 0.3 < loop.bottom < 0.5  # a ~0.8 m tall hexagon


@pytest.mark.parametrize(
    "kwargs, flag",
    [
        (dict(k=[0.0]), "--k"),
        (dict(k=[-2.0]), "--k"),
        (dict(k=[]), "--k"),
        (dict(spin=0.0), "--spin"),
        (dict(tilt_deg=90.0), "--tilt-deg"),
        (dict(tilt_deg=135.0), "--tilt-deg"),
        (dict(tilt_deg=0.0), "--tilt-deg"),
        (dict(lever="top"), "--lever"),
        (dict(tilt_about="sideways"), "--tilt-about"),
        (dict(duration=-1.0), "--duration"),
        (dict(spin=float("nan")), "--spin"),
    ],
)
def test_bad_input_is_a_clear_error(kwargs, flag):
    with pytest.raises(ConfigError, match=flag):
        K.kick_analysis(K.KickSettings(**kwargs))


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--k", "0,5"], "--k"),
        (["--spin", "0"], "--spin"),
        (["--tilt-deg", "90"], "--tilt-deg"),
        (["--k", "fast"], "--k"),
    ],
)
def test_cli_bad_input_exits_2(tmp_path, capsys, argv, flag):
    assert main(["kick", "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert flag in err and "Traceback" not in err


def test_kick_command_writes_table_summary_and_figure(tmp_path, capsys):
    assert (
        main(["kick", "--spin", "10", "--tilt-deg", "1", "--k", "5,20", "--out", str(tmp_path)])
        == 0
    )
    df = pd.read_csv(tmp_path / "kick.csv")
    assert list(df.columns) == [
        "t",
        "k",
        "theta_deg",
        "moment_x",
        "moment_y",
        "moment_z",
        "moment",
        "force",
    ]
    assert sorted(df.k.unique()) == [5.0, 20.0]
    summary = json.loads((tmp_path / "summary.json").read_text())
    arm = summary["lever_arm"]["length_m"]
    np.testing.assert_allclose(df.force * arm, df.moment, rtol=1e-8)
    np.testing.assert_allclose(
        np.hypot(np.hypot(df.moment_x, df.moment_y), df.moment_z), df.moment, rtol=1e-7
    )
    rows = {r["k"]: r for r in summary["per_k"]}
    for k in (5.0, 20.0):
        d = df[df.k == k]
        assert rows[k]["peak_moment"] >= d.moment.max() * (1 - 1e-9)
        assert abs(rows[k]["t_peak"] - d.t[d.moment.idxmax()]) < 1e-3
    assert rows[20.0]["peak_force"] / rows[5.0]["peak_force"] == pytest.approx(4.0, rel=0.03)
    assert summary["inertia"]["about_spin_axis_kg_m2"] == pytest.approx(0.7209, rel=1e-3)
    assert all(c["passed"] for c in summary["checks"]["simulation"])
    assert all(c["max_error_rel_peak"] < 1e-9 for c in summary["checks"]["inverse_dynamics"])
    assert (tmp_path / "figures" / "kick_force.png").stat().st_size > 10_000


def test_extreme_growth_rate_stays_finite():
    """The sigmoid's derivatives are written in s itself: no overflow at k = 2000 /s."""
    result = K.kick_analysis(K.KickSettings(k=[2000.0], dt=1e-4))
    assert np.isfinite(result.table[["moment", "force"]].to_numpy()).all()
    theory = K.first_order_peak(result.loop, result.settings, 2000.0)
    assert result.summary["per_k"][0]["peak_moment"] == pytest.approx(theory, rel=0.03)


def test_lever_arm_is_the_hexagons_geometry():
    """The kick acts at the top of the loop standing on (L6, L7): the latched side
    (L12 + L1) is on top, one apothem of the regular hexagon of side 2 x 19.1 cm above
    the centre, plus the tail's 7 cm radius; the resting side's bottom is the apothem
    plus the body's 5 cm. Worked out by hand, the CoM taken at the centre (it lies
    within 1 mm of it)."""
    loop = K.make_loop()
    apothem = 2 * 0.191 * math.sqrt(3) / 2
    assert loop.top == pytest.approx(apothem + 0.07, rel=5e-3)
    assert loop.bottom == pytest.approx(apothem + 0.05, rel=1e-2)
    result = K.kick_analysis(K.KickSettings(k=[5.0]))
    assert result.summary["lever_arm"]["length_m"] == pytest.approx(apothem + 0.07, rel=5e-3)


def test_kick_follows_the_model_a_robot_twice_as_heavy_needs_twice_the_moment():
    """The moment is d sigma/dt with sigma = I w: doubling every module's mass and
    inertia (same geometry) doubles it exactly, and the lever arm, set by the geometry
    alone, is unchanged."""
    heavy = twice_as_heavy()
    settings = K.KickSettings(k=[5.0])
    one = K.kick_analysis(settings).summary
    two = K.kick_analysis(settings, heavy).summary
    assert two["per_k"][0]["peak_moment"] == pytest.approx(
        2 * one["per_k"][0]["peak_moment"], rel=1e-9
    )
    assert two["lever_arm"]["length_m"] == pytest.approx(one["lever_arm"]["length_m"], rel=1e-12)
    assert two["inertia"]["mass_kg"] == pytest.approx(12.0)


@pytest.mark.parametrize("k", [1.0, 20.0])
def test_topple_figures_paper_curve_is_the_first_order_moment_over_the_lever(k):
    """The topple figure's dashed curve (`paper_virtual_force`) is the paper's virtual
    force for a 1 deg tilt at each spin: the first-order moment max |tilt (spin I_n s' u
    + I_e s'' e)| (closed form, no symbolic layer) over the lever from the CoM to the top,
    one apothem of the hexagon of side 2 x 19.1 cm plus the tail's 7 cm (by hand). Within
    3 % (the theory averages the two in-plane moments) and 0.5 % (the CoM off-centre)."""
    from cobra_drake.studies.topple import paper_virtual_force

    spins = [4.0, -15.0]
    forces = paper_virtual_force(spins, k)
    loop = K.make_loop()
    arm = 2 * 0.191 * math.sqrt(3) / 2 + 0.07
    for spin, force in zip(spins, forces, strict=True):
        settings = K.KickSettings(spin=spin, tilt_deg=1.0, k=[k])
        theory = K.first_order_peak(loop, settings, k) / arm
        assert force == pytest.approx(theory, rel=0.035)


def test_topple_figures_paper_curve_follows_the_model():
    """A robot twice as heavy (every mass and inertia doubled, same geometry) needs
    twice the virtual force: sigma = I w doubles, the lever is the geometry's."""
    from cobra_drake.studies.topple import paper_virtual_force

    heavy = twice_as_heavy()
    one = paper_virtual_force([6.0], 5.0)
    two = paper_virtual_force([6.0], 5.0, heavy)
    assert two[0] == pytest.approx(2 * one[0], rel=1e-9)


def test_topple_figures_paper_curve_is_for_1_deg_whatever_the_kicks_default(monkeypatch):
    """The curve is labelled "1 deg tilt": it must not follow KickSettings' default."""
    import dataclasses

    from cobra_drake.studies.topple import paper_virtual_force

    @dataclasses.dataclass
    class ThreeDegrees(K.KickSettings):
        tilt_deg: float = 3.0

    one_degree = paper_virtual_force([6.0], 5.0)
    monkeypatch.setattr(K, "KickSettings", ThreeDegrees)
    assert paper_virtual_force([6.0], 5.0) == pytest.approx(one_degree, rel=1e-12)
