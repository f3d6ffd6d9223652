"""Docs numbers (the README's, now on the docs pages) that were asserted nowhere
(docs/claims-audit.md), each against a basis the code under test does not provide: the
paper's module table and the hexagon's geometry worked out here by hand, Euler's
equations written out here, the textbook rolling-body law and the rimless-wheel balance
typed here. Tolerances are the precision the docs state (their last digit) unless a
docstring says why not."""

import math

import numpy as np
import pytest

# The paper's module table ("Results and Discussion"), typed here: length (m), mass (kg),
# principal moments (kg m^2) with x dorsal (the loop normal), y lateral, z the long axis.
HEAD = (0.175, 0.5, (9.2362e-4, 8.70128e-4, 5.79548e-4))
BODY = (0.191, 0.5, (8.51775e-4, 8.18543e-4, 5.89313e-4))
TAIL = (0.264, 0.5, (22.3399e-4, 21.8196e-4, 13.1895e-4))
BODY_RADIUS, TAIL_RADIUS = 0.05, 0.07  # m, half the paper's 10 and 14 cm diameters
INSERTION = 0.057  # m: tail + head - insertion = two body modules (README, the latch)
G_EARTH, G_MOON = 9.81, 1.62


def _hexagon_by_hand():
    """The 12 module centres, long axes and tables in the loop plane (2-D, resting side
    (L6, L7) at the bottom, horizontal), from a regular hexagon of side 2 x 19.1 cm with
    the yaw joints at its corners: side k (1..6) is (L2k, L2k+1), the sixth (L12 + L1),
    run from corner J(2k-1) to J(2k+1). Returns centres (12, 2), axes (12, 2), tables."""
    s = 2 * BODY[0]
    apothem = s * math.sqrt(3) / 2
    centres, axes, tables = [None] * 12, [None] * 12, [None] * 12
    for k in range(1, 7):
        normal_angle = math.radians(-90.0 + (k - 3) * 60.0)
        n = np.array([math.cos(normal_angle), math.sin(normal_angle)])
        t = np.array([-n[1], n[0]])  # along the side, counter-clockwise
        start = apothem * n - s / 2 * t
        if k < 6:
            at = {2 * k - 1: BODY[0] / 2, 2 * k: 1.5 * BODY[0]}  # 0-based module: distance
            for i, d in at.items():
                centres[i], axes[i], tables[i] = start + d * t, t, BODY
        else:  # from J11: the tail (L12), then the head (L1) inserted INSERTION into it
            centres[11], axes[11], tables[11] = start + TAIL[0] / 2 * t, t, TAIL
            centres[0], axes[0], tables[0] = start + (s - HEAD[0] / 2) * t, t, HEAD
    return np.array(centres), np.array(axes), tables


def _locked_inertia_by_hand():
    """Mass, CoM (2-D) and the 3x3 inertia about the CoM (axes: in-plane u, v, normal
    w), by the parallel-axis theorem from the paper's table."""
    centres, axes, tables = _hexagon_by_hand()
    mass = sum(m for _, m, _ in tables)
    com = sum(m * c for c, (_, m, _) in zip(centres, tables)) / mass
    inertia = np.zeros((3, 3))
    for c, a, (_, m, (ixx, iyy, izz)) in zip(centres, axes, tables):
        t = np.array([a[0], a[1], 0.0])
        w = np.array([0.0, 0.0, 1.0])
        p = np.cross(w, t)  # in-plane, across the module: its lateral y axis
        inertia += ixx * np.outer(w, w) + iyy * np.outer(p, p) + izz * np.outer(t, t)
        r = np.array([*(c - com), 0.0])
        inertia += m * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com, inertia


def test_locked_inertia_of_the_hexagon_is_the_papers_table_by_hand():
    """README (the kick): the rigid loop is 6 kg, its locked inertia about the CoM 0.721
    kg m^2 about its normal and 0.357 and 0.372 in its plane. Basis: the paper's table
    and the hexagon's geometry, parallel-axis theorem, here; against Drake's composite
    inertia of the plant (analysis.kick.make_loop). Tolerance: the README's last digit."""
    from cobra_drake.analysis import kick

    mass, _, inertia = _locked_inertia_by_hand()
    hand = np.linalg.eigvalsh(inertia)
    assert mass == 6.0
    assert hand == pytest.approx([0.357, 0.372, 0.721], abs=5e-4)  # the README's numbers

    loop = kick.make_loop()
    assert loop.mass == pytest.approx(mass, rel=1e-12)
    assert np.linalg.eigvalsh(loop.inertia_H) == pytest.approx(hand, rel=2e-4)
    # and the largest is about the loop normal
    assert loop.normal_H @ loop.inertia_H @ loop.normal_H == pytest.approx(hand[2], rel=2e-4)


def test_lateral_stability_numbers_by_hand():
    """README (Lateral stability): A = 0.364, C = 0.721 kg m^2, m = 6 kg, a = 0.415 m;
    Omega_c = 2.65 rad/s on Earth, 1.08 on the Moon; on the Moon sqrt(g / a) = 2.0 rad/s.
    Basis: the inertia by hand (above), the rounded hexagon's perimeter 6 s + 2 pi r
    (2.61 m, against 2.29 m for the bare hexagon), and the rolling-body law typed here
    (a hoop gives g / 4a: Omega_c^2 = A m g a / (C (C + m a^2))). Against the code's
    rolling_body and critical_spin; tolerance the README's last digit."""
    from cobra_drake.analysis.stability import critical_spin, rolling_body

    mass, _, inertia = _locked_inertia_by_hand()
    axial = inertia[2, 2]
    transverse = (inertia[0, 0] + inertia[1, 1]) / 2
    perimeter = 6 * 2 * BODY[0] + 2 * math.pi * BODY_RADIUS
    assert perimeter == pytest.approx(2.61, abs=5e-3)
    assert 6 * 2 * BODY[0] == pytest.approx(2.29, abs=5e-3)
    a = perimeter / (2 * math.pi)

    def omega_c(g):
        return math.sqrt(transverse * mass * g * a / (axial * (axial + mass * a * a)))

    assert (transverse, axial, a) == pytest.approx((0.364, 0.721, 0.415), abs=5e-4)
    assert omega_c(G_EARTH) == pytest.approx(2.65, abs=5e-3)
    assert omega_c(G_MOON) == pytest.approx(1.08, abs=5e-3)
    assert math.sqrt(G_MOON / a) == pytest.approx(2.0, abs=0.05)

    body = rolling_body()
    assert body.axial == pytest.approx(axial, rel=2e-4)
    assert body.transverse == pytest.approx(transverse, rel=2e-4)
    assert body.rolling_radius == pytest.approx(a, rel=1e-9)
    assert critical_spin(body, G_EARTH) == pytest.approx(omega_c(G_EARTH), rel=1e-3)
    assert critical_spin(body, G_MOON) == pytest.approx(omega_c(G_MOON), rel=1e-3)


def _euler_peak_moment(inertia_body, spin, tilt, k, t0=1.0):
    """max |dH/dt| (N m) for the README's prescribed motion, from Euler's equations
    written out here: R(t) = Rx(theta) Ry(spin t) (loop normal along world y, the tilt
    about the rolling direction x), theta = tilt / (1 + exp(-k (t - t0))),
    w = theta' x + spin Rx(theta) y, M = I_W w' + w x I_W w with I_W = R I_B R^T."""
    t = np.linspace(0.0, 2 * t0, 40001)
    s = 1.0 / (1.0 + np.exp(-k * (t - t0)))
    th, thd, thdd = tilt * s, tilt * k * s * (1 - s), tilt * k * k * s * (1 - s) * (1 - 2 * s)
    c, sn = np.cos(th), np.sin(th)
    n = np.stack([np.zeros_like(t), c, sn], axis=1)  # Rx(theta) y
    ex = np.array([1.0, 0.0, 0.0])
    w = thd[:, None] * ex + spin * n
    wd = thdd[:, None] * ex + spin * thd[:, None] * np.cross(ex, n)
    phi = spin * t
    Rx = np.zeros((t.size, 3, 3))
    Rx[:, 0, 0] = 1
    Rx[:, 1, 1], Rx[:, 1, 2], Rx[:, 2, 1], Rx[:, 2, 2] = c, -sn, sn, c
    Ry = np.zeros((t.size, 3, 3))
    Ry[:, 1, 1] = 1
    Ry[:, 0, 0], Ry[:, 0, 2], Ry[:, 2, 0], Ry[:, 2, 2] = (
        np.cos(phi),
        np.sin(phi),
        -np.sin(phi),
        np.cos(phi),
    )
    R = Rx @ Ry
    I_W = R @ inertia_body @ np.transpose(R, (0, 2, 1))
    M = np.einsum("nij,nj->ni", I_W, wd) + np.cross(w, np.einsum("nij,nj->ni", I_W, w))
    return float(np.linalg.norm(M, axis=1).max())


def test_kick_peak_moments_and_forces_are_eulers_equations():
    """README (the kick): at 10 rad/s and 1 deg, peak moment 0.0321, 0.0642, 0.160, 0.320,
    0.641 N m and peak force 0.080, 0.160, 0.399, 0.798, 1.595 N for k = 1, 2, 5, 10, 20,
    about the CoM with the lever 0.402 m (apothem + the tail's radius). Basis: Euler's
    equations written out here with the inertia by hand (the loop standing on its
    resting side: the normal along y, the resting side's normal along -z), the lever
    from the hexagon by hand. Moments: the README's last digit. Forces: 0.5 %, because
    the code's "up" (CoM to the resting side's middle) is 0.6 deg off the resting side's
    normal, which lifts the top by 0.8 mm (0.4016 against 0.4008 m, 0.2 %)."""
    from cobra_drake.analysis import kick

    _, com, inertia_plane = _locked_inertia_by_hand()
    # plane axes (u across, v up, w normal; the chain runs counter-clockwise about w)
    # -> kick frame (x travel, y the loop normal, z up): a rotation, u -> -x
    P = np.array([[-1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    inertia_body = P @ inertia_plane @ P.T
    s = 2 * BODY[0]
    apothem = s * math.sqrt(3) / 2
    lever = apothem - com[1] + TAIL_RADIUS  # the tail's top shell line above the CoM
    assert lever == pytest.approx(0.402, abs=1.5e-3)

    readme_moment = {1.0: 0.0321, 2.0: 0.0642, 5.0: 0.160, 10.0: 0.320, 20.0: 0.641}
    readme_force = {1.0: 0.080, 2.0: 0.160, 5.0: 0.399, 10.0: 0.798, 20.0: 1.595}
    result = kick.kick_analysis(kick.KickSettings())
    rows = {r["k"]: r for r in result.summary["per_k"]}
    assert sorted(rows) == sorted(readme_moment)
    for k, stated in readme_moment.items():
        euler = _euler_peak_moment(inertia_body, 10.0, math.radians(1.0), k)
        digit = 5e-5 if stated < 0.1 else 5e-4
        assert euler == pytest.approx(stated, abs=digit), k
        assert rows[k]["peak_moment"] == pytest.approx(euler, rel=1e-3), k
        assert euler / lever == pytest.approx(readme_force[k], rel=5e-3), k
        assert rows[k]["peak_force"] == pytest.approx(euler / lever, rel=5e-3), k


def test_rimless_wheel_estimate_and_the_steady_tumble(paper_config):
    """README (Defaults and why): a rimless-wheel estimate for a hexagon with its mass
    on the perimeter (post-impact ratio of angular velocity 0.73, energy balance per
    60 deg step) gives 3.2 rad/s; the loop settles to about 3.0 rad/s on 10 deg. Basis:
    the rimless wheel worked out here (impact about the next corner conserves the
    angular momentum about it: ratio (I + m l^2 cos 60) / (I + m l^2), I = m (a^2 + s^2
    / 12) for mass spread on the sides, l = s the corner's distance from the centre;
    steady when the fall's 2 m g l sin 30 sin(slope) replaces the impact's loss). The
    simulated mean spin of a rimless wheel lies between its post- and pre-impact
    speeds: asserted on 3 s of the paper scenario (after 1 s)."""
    from cobra_drake.run.runner import run_scenario

    m, s = 6.0, 2 * BODY[0]
    apothem = s * math.sqrt(3) / 2
    inertia = m * (apothem**2 + s**2 / 12)
    pivot = inertia + m * s**2
    ratio = (inertia + m * s**2 * math.cos(math.radians(60))) / pivot
    gain = 2 * m * G_EARTH * s * math.sin(math.radians(30)) * math.sin(math.radians(10))
    before = math.sqrt(2 * gain / (pivot * (1 - ratio**2)))
    assert ratio == pytest.approx(0.73, abs=5e-3)
    assert before == pytest.approx(3.2, abs=0.05)

    paper_config.duration = 3.0
    paper_config.observer.enabled = False
    paper_config.output.log_period = 5e-3
    df = run_scenario(paper_config).timeseries
    steady = df[df.t > 1.0]["spin"].mean()
    assert ratio * before < steady < before


@pytest.mark.parametrize("k", [5.0, 20.0])
def test_kick_simulation_tilts_by_the_sigmoids_share(k):
    """README (the kick): the welded loop given the computed moment as a pure moment at
    the CoM tilts by 0.9951 deg over t0 +- 6/k, the prescribed 99.5 % of 1 deg, tracking
    it within 4e-7 of Delta, the CoM drifting < 1e-5 m; with 10 % less moment it falls
    10 % short. Basis: the sigmoid's share over +-6/k, 1 - 2 / (1 + e^6), typed here
    (the moment is linear in the tilt's derivatives, so 0.9 of it gives 0.9 of the tilt
    to first order); a forward simulation by Drake of the welded plant. Tolerances: the
    README's last digit (0.9951 deg), its 4e-7 and 1e-5 m; 0.5 % for the weak kick."""
    from cobra_drake.analysis import kick, kick_checks

    share = 1 - 2 / (1 + math.exp(6.0))
    assert share == pytest.approx(0.995, abs=5e-4)
    result = kick.kick_analysis(kick.KickSettings(k=[k]))
    good = kick_checks.simulate_kick(result, k)
    assert good["measured_tilt_change_deg"] == pytest.approx(share * 1.0, abs=5e-5)
    assert good["measured_tilt_change_deg"] == pytest.approx(0.9951, abs=5e-5)
    assert good["max_tracking_error_fraction_of_tilt"] < 4e-7
    assert good["com_drift_m"] < 1e-5
    weak = kick_checks.simulate_kick(result, k, scale=0.9)
    assert weak["measured_tilt_change_deg"] == pytest.approx(0.9 * share, rel=5e-3)


def test_hexagon_with_a_4_cm_insertion_is_the_nearest_closed_polygon():
    """README (the latch and the closed hexagon): with a 4 cm insertion the solver finds
    (60.74, 60.00, 59.27, 59.27, 60.00, 60.74) deg. Basis: the planar hexagon worked out
    here with scipy, independent of the solver in the code: sides J1->J3 ... J9->J11 of
    two body modules, J11->J1 the tail plus the head less the insertion, bends at the yaw
    joints, the bends nearest 60 deg (least squares) that close the polygon (both
    coordinates and a full turn). Tolerance: the README's last digit."""
    from scipy.optimize import minimize

    from cobra_drake.config import ModelConfig
    from cobra_drake.robot.model import YAW_JOINTS
    from cobra_drake.robot.posture import hexagon_posture

    insertion = 0.04
    sides = [2 * BODY[0]] * 5 + [TAIL[0] + HEAD[0] - insertion]

    def closure(bends):
        heading = np.cumsum(bends)
        return np.array(
            [
                np.sum(sides * np.cos(heading)),
                np.sum(sides * np.sin(heading)),
                heading[-1] - 2 * math.pi,
            ]
        )

    start = np.full(6, math.radians(60.0))
    solved = minimize(
        lambda b: np.sum((b - start) ** 2),
        start,
        constraints={"type": "eq", "fun": closure},
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 500},
    )
    assert solved.success and np.abs(closure(solved.x)).max() < 1e-12
    by_hand = np.degrees(solved.x)
    readme = [60.74, 60.00, 59.27, 59.27, 60.00, 60.74]
    assert by_hand == pytest.approx(readme, abs=5e-3)

    posture = hexagon_posture(ModelConfig(latch_insertion=insertion))
    assert posture.position_error < 1e-9
    code = np.degrees(np.asarray(posture.q))[YAW_JOINTS]
    assert code == pytest.approx(by_hand, abs=5e-3)


def test_joints_holding_the_spinning_loop_carry_the_centrifugal_moment():
    """README (the kick): in Drake's inverse dynamics of the articulated loop with the
    motion imposed (joints held) the joints carry up to 23 N m at 10 rad/s, more than
    the 10.6 N m servos. Basis: the centrifugal moment about each yaw joint of the
    modules outboard of it (towards the tail, the head being the floating base),
    m w^2 (r_j - p) x r_j summed, with the hexagon by hand (the 1 deg tilt adds nothing
    at this precision). Tolerance: the README's 23 to its digit; the code's value to
    0.1 %."""
    from cobra_drake.analysis import kick, kick_checks

    centres, _, tables = _hexagon_by_hand()
    _, com, _ = _locked_inertia_by_hand()
    s = 2 * BODY[0]
    apothem = s * math.sqrt(3) / 2
    spin = 10.0
    by_hand = []
    for k in range(1, 7):  # yaw joint J(2k-1) at the start corner of side k
        angle = math.radians(-90.0 + (k - 3) * 60.0)
        n = np.array([math.cos(angle), math.sin(angle)])
        corner = apothem * n - s / 2 * np.array([-n[1], n[0]]) - com
        moment = 0.0
        for j in range(2 * k - 1, 12):  # modules L(2k) .. L12, outboard of the joint
            r = centres[j] - com
            d = r - corner
            moment += tables[j][1] * spin**2 * (d[0] * r[1] - d[1] * r[0])
        by_hand.append(abs(moment))
    assert max(by_hand) == pytest.approx(23.0, abs=0.5)

    result = kick.kick_analysis(kick.KickSettings(k=[5.0]))
    check = kick_checks.inverse_dynamics_check(result, 5.0, samples=40)
    assert check["max_joint_torque_to_hold_posture_Nm"] == pytest.approx(max(by_hand), rel=1e-3)


def _free_open_chain_com_drift(accuracy):
    """Largest |v_cm| (m/s) over 1 s of the open chain (no latch, no ground, no gravity)
    spinning at 10 rad/s with its joints swinging, on a continuous plant under Drake's
    error-controlled RK3, started with the CoM at rest."""
    from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

    from cobra_drake.config import ModelConfig
    from cobra_drake.robot.plant import make_plant
    from cobra_drake.robot.posture import hexagon_posture

    robot = make_plant(ModelConfig())
    plant = robot.plant
    simulator = Simulator(plant)
    context = simulator.get_mutable_context()
    _, joints = robot.parts()
    for joint, angle in zip(joints, hexagon_posture(ModelConfig()).q):
        joint.set_angle(context, float(angle))
    v = np.zeros(plant.num_velocities())
    v[:3] = [10.0, 1.0, 0.5]  # rad/s, the head's angular velocity
    v[6:] = np.random.default_rng(1).normal(0.0, 1.0, v.size - 6)  # joints swinging
    plant.SetVelocities(context, v)
    v[3:6] -= plant.CalcCenterOfMassTranslationalVelocityInWorld(context)
    plant.SetVelocities(context, v)
    ResetIntegratorFromFlags(simulator, "runge_kutta3", 1e-3)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    simulator.Initialize()
    worst = 0.0
    for t in np.linspace(0.0, 1.0, 51)[1:]:
        simulator.AdvanceTo(t)
        v_cm = plant.CalcCenterOfMassTranslationalVelocityInWorld(context)
        worst = max(worst, float(np.linalg.norm(v_cm)))
    return worst


def test_continuous_plant_keeps_the_free_chains_com_at_rest():
    """README (what these taught us): the CoM drift of the free-flying loop under SAP
    and CENIC is the integrator's, not the model's: the same open chain on a continuous
    RK3 plant holds the CoM (to 1e-9 m/s). Basis: with no external force the CoM
    velocity is constant (Newton); an integration error shrinks with the accuracy. The
    README's 1e-9 m/s holds at an accuracy near 1e-9 (measured: 3e-7 m/s at accuracy
    1e-6, 6e-9 at 1e-8, 6e-11 at 1e-10): asserted as the drift below 1e-8 m/s at 1e-8
    (3e-9 of the 3.8 m/s rim speed) and falling at least 30x for 100x the accuracy."""
    coarse = _free_open_chain_com_drift(1e-6)
    fine = _free_open_chain_com_drift(1e-8)
    assert fine < 1e-8
    assert fine < coarse / 30


def _shell_extents(up):
    """The loop's extent (m) from the CoM along the in-plane unit vector `up` and
    against it: the farthest shell point of any module, each a cylinder of the paper's
    length and diameter (reach along u: L/2 |a.u| + r sqrt(1 - (a.u)^2)), by hand."""
    centres, axes, tables = _hexagon_by_hand()
    _, com, _ = _locked_inertia_by_hand()
    radius = {HEAD: BODY_RADIUS, BODY: BODY_RADIUS, TAIL: TAIL_RADIUS}
    top, bottom = [], []
    for c, a, table in zip(centres, axes, tables):
        along = abs(a @ up)
        reach = table[0] / 2 * along + radius[table] * math.sqrt(max(0.0, 1 - along**2))
        top.append((c - com) @ up + reach)
        bottom.append(-(c - com) @ up + reach)
    return max(top), max(bottom)


def test_kick_levers_are_the_loops_extent_along_its_up_direction_by_hand():
    """docs/energy-and-kick.md (the kick): the force acts at the top of the loop, 0.402 m
    from the CoM along the kick frame's up (`--lever com`); about the contact point the
    lever is the loop's height along it, 0.785 m (`--lever contact`). The kick frame's
    up runs from the middle of the resting modules (L6, L7) through the CoM, which lies
    3.7 mm along the side from the hexagon's centre, so it is 0.64 deg off the resting
    side's normal; with the resting side flat on the ground the top is 0.401 m above
    the CoM and the height 0.782 m (the docs state both). Basis: the hexagon and the
    shells by hand (`_shell_extents`), against `analysis.kick.make_loop` and the
    analysis' lever arms. Tolerances: the docs' last digit; the code to 1e-6."""
    from cobra_drake.analysis import kick

    centres, _, _ = _hexagon_by_hand()
    _, com, _ = _locked_inertia_by_hand()
    assert abs(com[0]) == pytest.approx(0.0037, abs=5e-5)
    middle = (centres[5] + centres[6]) / 2  # L6, L7
    up = (com - middle) / np.linalg.norm(com - middle)
    assert math.degrees(math.atan2(abs(up[0]), up[1])) == pytest.approx(0.64, abs=5e-3)
    top, bottom = _shell_extents(up)
    assert top == pytest.approx(0.402, abs=5e-4)
    assert top + bottom == pytest.approx(0.785, abs=5e-4)
    flat_top, flat_bottom = _shell_extents(np.array([0.0, 1.0]))
    assert flat_top == pytest.approx(0.401, abs=5e-4)
    assert flat_top + flat_bottom == pytest.approx(0.782, abs=5e-4)

    loop = kick.make_loop()
    assert loop.top == pytest.approx(top, rel=1e-6)
    assert loop.bottom == pytest.approx(bottom, rel=1e-6)
    for lever, length in (("com", top), ("contact", top + bottom)):
        result = kick.kick_analysis(kick.KickSettings(k=[5.0], lever=lever))
        assert result.summary["lever_arm"]["length_m"] == pytest.approx(length, rel=1e-6)


def _shifted_hexagon_by_hand(bends_deg):
    """Corners and module centres (2-D, the loop plane; x along the resting side from
    J05 to J07, y up from the ground, the modules' axes 5 cm above it) of the planar
    loop with the given yaw bends (deg, by joint name), the modules point masses at
    their centres: the body sides two body modules, the last the tail from J11 then
    the head, inserted so that the side is two body modules long."""
    s = 2 * BODY[0]
    order = ["J05", "J07", "J09", "J11", "J01", "J03", "J05"]
    corners = {"J05": np.array([0.0, BODY_RADIUS])}
    heading, centres, masses = 0.0, [], []
    for a, b in zip(order[:-1], order[1:]):
        t = np.array([math.cos(heading), math.sin(heading)])
        if a == "J11":
            at = [(TAIL[0] / 2, TAIL[1]), (s - HEAD[0] / 2, HEAD[1])]
        else:
            at = [(BODY[0] / 2, BODY[1]), (1.5 * BODY[0], BODY[1])]
        for d, m in at:
            centres.append(corners[a] + d * t)
            masses.append(m)
        end = corners[a] + s * t
        if b == "J05":
            assert np.abs(end - corners["J05"]).max() < 1e-12  # it closes
        else:
            corners[b] = end
        heading += math.radians(bends_deg[b])
    masses = np.array(masses)
    com = masses @ np.array(centres) / masses.sum()
    return corners, com


def test_shifted_loop_com_lies_beyond_the_downhill_edge_by_hand():
    """docs/snake-to-wheel.md (starting the tumble): leaning into the centrally
    symmetric closed hexagon with J07 and J01 at 30 deg, J05 and J11 at 85 deg and J03,
    J09 at 65 deg (closing it), the CoM on 10 deg lies 13 mm beyond the vertical through
    the downhill edge of the resting side (the end of L07's shell on the ground, below
    J07) and 4.4 mm beyond the vertical through J07's axis; standing as the hexagon it is
    126 mm short of that edge. Basis: point masses at the module centres of the planar
    polygon by hand (`_shifted_hexagon_by_hand`), against Drake's CoM and J05, J07 of the
    plant in the posture `maneuver.shift_targets` commands. Tolerance: the docs' last
    digit (0.5 mm; 0.05 mm for the 4.4); Drake against the hand to 0.1 mm."""
    from cobra_drake.analysis.energy import cobra
    from cobra_drake.station.maneuver import shift_targets

    slope = math.radians(10.0)
    horizontal = np.array([math.cos(slope), math.sin(slope)])  # downhill, in (x, y)

    def beyond(com, pivot):
        return float((com - pivot) @ horizontal)

    shifted = {"J07": 30, "J01": 30, "J05": 85, "J11": 85, "J03": 65, "J09": 65}
    corners, com = _shifted_hexagon_by_hand(shifted)
    edge = np.array([corners["J07"][0], 0.0])
    assert beyond(com, edge) == pytest.approx(0.013, abs=5e-4)
    assert beyond(com, corners["J07"]) == pytest.approx(0.0044, abs=5e-5)
    hexagon = {name: 60 for name in shifted}
    corners_hex, com_hex = _shifted_hexagon_by_hand(hexagon)
    assert beyond(com_hex, np.array([corners_hex["J07"][0], 0.0])) == pytest.approx(
        -0.126, abs=5e-4
    )

    c = cobra()
    q = shift_targets(c.posture, math.radians(30.0), math.radians(85.0), 1.0)
    context = c.context_at(q)
    plant = c.plant
    joint = {j.name(): j for j in c.joints}

    def at(name):
        return joint[name].frame_on_child().CalcPoseInWorld(context).translation()

    j05, j07 = at("J05"), at("J07")
    com_W = plant.CalcCenterOfMassPositionInWorld(context, [c.instance])
    x = (j07 - j05) / np.linalg.norm(j07 - j05)
    y = (com_W - j05) - ((com_W - j05) @ x) * x
    y /= np.linalg.norm(y)
    drake_com = np.array([(com_W - j05) @ x, (com_W - j05) @ y + BODY_RADIUS])
    assert np.linalg.norm(j07 - j05) == pytest.approx(2 * BODY[0], abs=1e-9)
    assert drake_com == pytest.approx(com, abs=1e-4)


@pytest.mark.parametrize("gravity", ["earth", "moon"])
def test_on_the_moon_the_rolling_loop_hops_on_earth_it_mostly_touches(paper_config, gravity):
    """docs/actuators.md (Lateral stability, the Moon): on 16 deg, leaning 2 deg, the
    loop's spin exceeds sqrt(g / a) on the Moon, so the centripetal acceleration of its
    rolling CoM passes gravity and it is off the ground (no module carrying any normal
    force) more than 90 % of the time after the first second; on Earth it stays below
    sqrt(g / a) and is off the ground less than half the time (it bounces after each
    vertex impact). Basis: the rolling-body argument, a = 0.415 m and g typed here;
    3 s of the paper scenario (8 s runs give 97 % and 40 %)."""
    from cobra_drake.run.runner import run_scenario

    g = {"earth": G_EARTH, "moon": G_MOON}[gravity]
    a = (6 * 2 * BODY[0] + 2 * math.pi * BODY_RADIUS) / (2 * math.pi)
    paper_config.duration = 3.0
    paper_config.environment.slope_deg = 16.0
    paper_config.environment.gravity = g
    paper_config.initial.lateral_tilt_deg = 2.0
    paper_config.observer.enabled = False
    df = run_scenario(paper_config).timeseries
    after = df["t"].to_numpy() > 1.0
    normal = df[[f"fn_L{i:02d}" for i in range(1, 13)]].to_numpy()[after]
    airborne = float(np.mean(normal.max(axis=1) <= 0.0))
    spin = float(df["spin"][after].mean())
    if gravity == "moon":
        assert spin > math.sqrt(g / a) and airborne > 0.9, (spin, airborne)
    else:
        assert spin < math.sqrt(g / a) and airborne < 0.5, (spin, airborne)


def test_virtual_force_over_the_grids_spins_is_eulers():
    """docs/topple.md: the paper's virtual force for a 1 deg tilt over the spins at the
    kick of the threshold grid, k = 1 to 20 /s, is 0.02-1.2 N for the gearmotor
    (2.72-7.41 rad/s), 0.02-1.4 N for the clamp (2.83-8.82 rad/s), 1.6 N at 10 rad/s.
    Basis: Euler's equations written out here (`_euler_peak_moment`, the inertia by
    hand) over the lever by hand (`_shell_extents`); the spins are the grid's
    (`benchmarks/results/topple.json`). Tolerances: the docs' last digit; the code's
    kick analysis to 0.5 %."""
    from cobra_drake.analysis import kick

    centres, _, _ = _hexagon_by_hand()
    _, com, inertia_plane = _locked_inertia_by_hand()
    P = np.array([[-1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    inertia_body = P @ inertia_plane @ P.T
    middle = (centres[5] + centres[6]) / 2
    lever, _ = _shell_extents((com - middle) / np.linalg.norm(com - middle))
    cases = [(2.72, 1.0, 0.02, 5e-3), (7.41, 20.0, 1.2, 0.05)]  # gearmotor
    cases += [(2.83, 1.0, 0.02, 5e-3), (8.82, 20.0, 1.4, 0.05), (10.0, 20.0, 1.6, 0.05)]
    for spin, k, stated, digit in cases:
        force = _euler_peak_moment(inertia_body, spin, math.radians(1.0), k) / lever
        assert force == pytest.approx(stated, abs=digit), (spin, k, force)
        code = kick.kick_analysis(kick.KickSettings(spin=spin, k=[k])).summary["per_k"][0]
        assert code["peak_force"] == pytest.approx(force, rel=5e-3), (spin, k)


def test_continuous_momentum_on_a_discrete_plant_is_off_by_the_time_step():
    """docs/contact-estimation.md: the continuous momentum balance run on a discrete plant
    (the observer at 500 Hz, `observer.match_plant_step: false`) is off by O(time step)
    of the internal forces, the more the harder the joints work, while the discrete
    balance (the default) has no such error (tests/test_observers.py: 1e-6). Basis: the
    plant's step is first order, so halving it halves the mismatch; a known constant
    force on the free-falling robot with its joints pulled back from 15 deg, at 1, 0.5
    and 0.25 ms. Tolerance: the force error halves per halving to 10 %; the moment error
    (about the CoM, against the force's moment at the end of each step) falls by over
    1.5x per halving."""
    from test_observers import _airborne, _moment_about_com

    from cobra_drake.systems import centroidal_observer as OB

    force = np.array([4.0, -3.0, 6.0])

    def errors(step, kp, kd):
        config, parts, log, state, _ = _airborne(
            [
                f"controller.kp={kp}",
                f"controller.kd={kd}",
                f"integrator.time_step={step}",
                "observer.match_plant_step=false",
                "observer.rate=500",
            ],
            force=force,
            latched=False,
            joint_offset_deg=15.0,
            duration=0.3,
        )
        settled = log.sample_times() > 30.0 / config.observer.gain
        est = log.data()[:, settled]
        moment = _moment_about_com(parts, state.data()[:, settled], force, "L05")
        return (
            float(np.abs(est[OB.FORCE] - force[:, None]).max()),
            float(np.abs(est[OB.MOMENT].T - moment).max()),
        )

    soft = [errors(step, 20.0, 0.5) for step in (1e-3, 5e-4, 2.5e-4)]
    for (f_coarse, m_coarse), (f_fine, m_fine) in zip(soft, soft[1:]):
        assert f_coarse / f_fine == pytest.approx(2.0, rel=0.1), soft
        assert m_coarse / m_fine > 1.5, soft
    assert soft[0][0] > 1e-2 * np.linalg.norm(force)  # a real error, not round-off
    stiff = errors(1e-3, 300.0, 8.0)
    assert stiff[0] > 1.5 * soft[0][0], (stiff, soft[0])
