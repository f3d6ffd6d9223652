"""The paper's ground law (systems/paper_ground.py) against what it predicts.

Law tests use one module on the inclined plane, integrated by CENIC with error control
(the integrator the paper's law runs with in scenarios) and, as a cross-check, by
Drake's explicit Runge-Kutta 3. A single cylinder with one contact point cannot rest
on a slope lying flat (nothing balances the friction's pitching moment: the point
jumps from end to end and the module walks downhill), so the resting and sliding tests
hold the module's orientation fixed, as the posture controller holds the robot's:
the classical block on an inclined plane, on three prismatic joints along the ground
axes. The free-body tests (flat ground, energy) let it rotate.
"""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from cobra_drake import constants as C
from cobra_drake.config import ActuatorConfig, PaperGroundConfig, load_scenario
from cobra_drake.errors import ConfigError
from cobra_drake.kinematics import lowest_points
from cobra_drake.robot.plant import ground_frame
from cobra_drake.systems.paper_ground import (
    PaperGround,
    creep_speed_bound,
    ground_law,
    ground_spring_energy,
    stribeck,
)

G = 9.81
MASS = C.MODULE_MASS
LENGTH, RADIUS = C.BODY_LENGTH, C.BODY_DIAMETER / 2
R_GB = RotationMatrix.MakeYRotation(math.pi / 2)  # lying flat, axis downhill (G's x)


def module_on_slope(slope_deg, params, free=False, scheme="cenic", accuracy=1e-4, log_period=0.005):
    """(simulator, plant, body, ground system, state log, force log) for one body
    module on the plane: orientation fixed (three prismatic joints along G's axes) or
    `free`."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(0.0))
    inertia = UnitInertia(*(np.array(C.BODY_INERTIA) / MASS))
    body = plant.AddRigidBody("module", SpatialInertia(MASS, np.zeros(3), inertia))
    X_WG = ground_frame(slope_deg)
    if not free:
        parent = plant.AddFrame(_fixed_frame(plant, "G", X_WG))
        # Near-massless sliders (CENIC refuses zero-mass bodies): 1e-6 of the module.
        massless = SpatialInertia(1e-6 * MASS, np.zeros(3), UnitInertia(1e-4, 1e-4, 1e-4))
        for axis, name in ((np.array([1.0, 0, 0]), "x"), (np.array([0, 1.0, 0]), "y")):
            link = plant.AddRigidBody(f"slider_{name}", massless)
            plant.AddJoint(PrismaticJoint(f"p{name}", parent, link.body_frame(), axis))
            parent = link.body_frame()
        child = plant.AddFrame(_fixed_frame(plant, "B0", RigidTransform(R_GB.inverse()), body))
        plant.AddJoint(PrismaticJoint("pz", parent, child, np.array([0, 0, 1.0])))
    plant.mutable_gravity_field().set_gravity_vector([0, 0, -G])
    plant.Finalize()
    ground = builder.AddSystem(PaperGround(plant, [(body, LENGTH, RADIUS)], X_WG, params))
    builder.Connect(plant.get_body_poses_output_port(), ground.GetInputPort("body_poses"))
    builder.Connect(
        plant.get_body_spatial_velocities_output_port(),
        ground.GetInputPort("body_spatial_velocities"),
    )
    builder.Connect(
        ground.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port()
    )
    state_log = LogVectorOutput(plant.get_state_output_port(), builder, log_period)
    force_log = LogVectorOutput(ground.GetOutputPort("module_forces"), builder, log_period)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme=scheme, accuracy=accuracy, max_step_size=0.01, use_error_control=True
        ),
        simulator,
    )
    return simulator, plant, body, ground, state_log, force_log


def _fixed_frame(plant, name, X, body=None):
    from pydrake.multibody.tree import FixedOffsetFrame

    return FixedOffsetFrame(name, (body or plant.world_body()).body_frame(), X)


def settle_depth(slope_deg, params):
    return MASS * G * math.cos(math.radians(slope_deg)) / params.k1


def run_block(slope_deg, params, duration, depth0=None, v0=0.0, **kwargs):
    """Runs the orientation-locked module from rest (or downhill speed v0) at the
    predicted depth; returns (t, positions in G (n x 3), velocities in G, forces log)."""
    sim, plant, body, ground, state_log, force_log = module_on_slope(slope_deg, params, **kwargs)
    context = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(context)
    depth0 = settle_depth(slope_deg, params) if depth0 is None else depth0
    plant.SetPositions(pc, [0.0, 0.0, RADIUS - depth0])
    plant.SetVelocities(pc, [v0, 0.0, 0.0])
    sim.AdvanceTo(duration)
    log = state_log.FindLog(context)
    x = log.data()
    return log.sample_times(), x[:3].T, x[3:].T, force_log.FindLog(context).data()


# ---------------------------------------------------------------- the law itself


def test_lowest_point_of_a_cylinder():
    n = np.array([0.0, 0.0, 1.0])
    lengths, radii = np.array([0.2]), np.array([0.05])
    # Axis tilted 30 deg from vertical in the x-z plane: the lowest point is on the
    # lower end's rim, on the side the axis leans away from.
    a = np.array([math.sin(math.radians(30)), 0.0, math.cos(math.radians(30))])
    R = np.column_stack([np.cross([0, 1.0, 0], a), [0, 1.0, 0], a])[None]
    p = lowest_points(R[:, :, 2], np.zeros((1, 3)), lengths, radii, n)[0]
    expected_z = -0.1 * math.cos(math.radians(30)) - 0.05 * math.sin(math.radians(30))
    assert p[2] == pytest.approx(expected_z, abs=1e-12)
    # Brute force over the surface agrees.
    theta = np.linspace(0, 2 * math.pi, 3601)
    rims = [
        s * 0.1 * a
        + 0.05 * (np.outer(np.cos(theta), R[0, :, 0]) + np.outer(np.sin(theta), R[0, :, 1]))
        for s in (-1, 1)
    ]
    assert min(r[:, 2].min() for r in rims) == pytest.approx(expected_z, abs=1e-6)
    # Lying flat: the middle of the bottom line; standing: the end face's centre.
    flat = lowest_points(R_GB.matrix()[None][:, :, 2], np.zeros((1, 3)), lengths, radii, n)[0]
    np.testing.assert_allclose(flat, [0, 0, -0.05], atol=1e-12)
    standing = lowest_points(np.eye(3)[None][:, :, 2], np.zeros((1, 3)), lengths, radii, n)[0]
    np.testing.assert_allclose(standing, [0, 0, -0.1], atol=1e-12)


def test_law_normal_force_never_pulls_and_is_zero_above_the_plane():
    params = PaperGroundConfig(k2=400.0)
    rng = np.random.default_rng(0)
    height = rng.uniform(-0.01, 0.01, 2000)
    v = rng.normal(0, 2.0, (2000, 3))
    f = ground_law(height, v, params)
    assert np.all(f[:, 2] >= 0)
    assert np.all(f[height >= 0] == 0)
    # Penetrating and still: the spring alone, k1 * depth.
    f0 = ground_law(np.array([-1e-3]), np.zeros((1, 3)), params)
    np.testing.assert_allclose(f0[0], [0, 0, params.k1 * 1e-3])
    # Separating fast: k2 * dp_z exceeds the spring, and the force is zero, not negative.
    f1 = ground_law(np.array([-1e-4]), np.array([[0, 0, 1.0]]), params)
    assert f1[0, 2] == 0.0


def test_law_friction_follows_the_stribeck_curve_and_opposes_sliding():
    for axes in ("per_axis", "isotropic"):
        params = PaperGroundConfig(
            mu_s=0.9, mu_c=0.5, v_s=0.01, sign_velocity=1e-5, mu_v=0.3, friction_axes=axes
        )
        fz = params.k1 * 1e-3
        for speed in (1e-3, 0.01, 0.05, 1.0):
            f = ground_law(np.array([-1e-3]), np.array([[speed, 0.0, 0.0]]), params)[0]
            s = stribeck(speed, params.mu_s, params.mu_c, params.v_s)
            assert f[0] == pytest.approx(-s * fz * math.tanh(speed / 1e-5) - 0.3 * speed)
            assert f[1] == 0.0
        # Both ends of the curve: mu_s at rest, mu_c when fast.
        assert stribeck(0.0, 0.9, 0.5, 0.01) == 0.9
        assert stribeck(1.0, 0.9, 0.5, 0.01) == pytest.approx(0.5)
        # Between them the paper's Gaussian exp(-(v / v_s)^2), worked out by hand at
        # half and twice v_s (where an exp(-v / v_s) would give 0.703 and 0.554).
        assert stribeck(0.005, 0.9, 0.5, 0.01) == pytest.approx(0.5 + 0.4 * 0.778801, rel=1e-6)
        assert stribeck(0.02, 0.9, 0.5, 0.01) == pytest.approx(0.5 + 0.4 * 0.0183156, rel=1e-6)
        v = np.random.default_rng(1).normal(0, 0.5, (500, 3))
        f = ground_law(np.full(500, -1e-3), v, params)
        assert np.all(np.einsum("ij,ij->i", f[:, :2], v[:, :2]) <= 0)  # dissipative


def test_paper_ground_config_presets_and_errors():
    config = load_scenario(
        data="contact: {model: paper, paper: {preset: paper}}\nintegrator: {scheme: cenic}\n"
    )
    # The paper's printed values, typed here ("100 Nm", "1e-3 N/(m/s)", transition
    # region width 1e-4 m), not the constants that fill the preset.
    assert config.contact.paper.k1 == 100.0
    assert config.contact.paper.k2 == 1e-3
    assert config.contact.paper.transition_width == 1e-4
    assert config.contact.paper.friction_axes == "per_axis"  # the equation as printed
    # Given fields win over the preset.
    config = load_scenario(
        data="contact: {model: paper, paper: {preset: paper, k1: 500}}\n"
        "integrator: {scheme: cenic}\n"
    )
    assert config.contact.paper.k1 == 500 and config.contact.paper.k2 == C.PAPER_GROUND_DAMPING
    with pytest.raises(ConfigError, match="integrator.scheme: cenic"):
        load_scenario(data="contact: {model: paper}\n")
    with pytest.raises(ConfigError, match="contact.paper.preset"):
        load_scenario(data="contact: {paper: {preset: soft}}\n")
    with pytest.raises(ConfigError, match="contact.paper.k1"):
        load_scenario(data="contact: {paper: {k1: 0}}\n")
    with pytest.raises(ConfigError, match="contact.paper.sign_velocity"):
        load_scenario(data="contact: {paper: {sign_velocity: 0}}\n")
    with pytest.raises(ConfigError, match="contact.paper.friction_axes"):
        load_scenario(data="contact: {paper: {friction_axes: diagonal}}\n")
    with pytest.raises(ConfigError, match="contact.paper.v_s"):
        load_scenario(data="contact: {paper: {v_s: -1}}\n")


def test_spring_energy_is_the_integral_of_the_ramped_spring():
    params = PaperGroundConfig(k1=1e4, transition_width=1e-3)
    depths = np.linspace(0, 3e-3, 3001)
    fz = ground_law(-depths, np.zeros((len(depths), 3)), params)[:, 2]
    integral = np.concatenate([[0], np.cumsum(0.5 * (fz[1:] + fz[:-1]) * np.diff(depths))])
    for k in (500, 1000, 2000, 3000):
        assert ground_spring_energy([depths[k]], params) == pytest.approx(integral[k], rel=1e-5)


# ---------------------------------------------------------------- one module, simulated


@pytest.mark.parametrize("scheme", ["cenic", "runge_kutta3"])
def test_resting_module_settles_at_the_predicted_penetration(scheme):
    """Dropped from 1 mm above the plane, it settles at m g cos(slope) / k1."""
    params = PaperGroundConfig()
    slope = 10.0
    # The landing is over in ~20 ms (k2 damps at 0.6 of critical); explicit RK3 needs
    # small steps for the stiff friction at rest, so it runs shorter.
    duration = 0.5 if scheme == "cenic" else 0.15
    t, p, v, f = run_block(slope, params, duration, depth0=-1e-3, scheme=scheme)
    depth = RADIUS - p[-1, 2]
    assert depth == pytest.approx(settle_depth(slope, params), rel=1e-3)
    assert f[0, -1] == pytest.approx(MASS * G * math.cos(math.radians(slope)), rel=1e-3)
    assert np.all(f[0] >= 0)  # the normal force never pulls


def test_paper_stiffness_sinks_a_module_by_mg_over_k1():
    """The paper's k1 = 100 N/m: one 0.5 kg module sinks m g / k1 = 4.9 cm into flat ground."""
    params = load_scenario(data="contact: {paper: {preset: paper}}\n").contact.paper
    t, p, v, f = run_block(0.0, params, 3.0, depth0=0.0, accuracy=1e-5)
    assert RADIUS - p[-1, 2] == pytest.approx(MASS * G / 100.0, rel=2e-3)  # 0.049 m


def test_below_the_friction_angle_a_module_only_creeps():
    """10 deg < atan(mu_s) = 38.7 deg: static friction holds it, up to the creep of the
    regularized sgn, sign_velocity * atanh(tan(slope) / mu_s) = 0.022 mm/s."""
    params = PaperGroundConfig()
    slope = 10.0
    t, p, v, f = run_block(slope, params, 1.0)
    creep = creep_speed_bound(slope, params)
    # By hand: 1e-4 m/s x atanh(tan 10 deg / 0.8) = 1e-4 x atanh(0.220416) = 22.41 um/s.
    assert creep == pytest.approx(1e-4 * math.atanh(math.tan(math.radians(10)) / 0.8), rel=1e-9)
    assert creep == pytest.approx(2.2407e-5, rel=1e-4)
    late = np.abs(v[t > 0.2, 0])
    assert late.max() < 1.05 * creep  # m/s: no faster than the bound
    assert late.min() > 0.9 * creep  # and it does creep at it: the regularized sgn
    assert np.abs(p[-1, 0] - p[0, 0]) < 1.05 * creep * t[-1]


@pytest.mark.parametrize("axes", ["isotropic", "per_axis"])
def test_above_the_friction_angle_a_module_slides_with_the_coulomb_acceleration(axes):
    """45 deg > atan(mu_s): it slides, and once past the Stribeck velocity with
    a = g (sin - mu_c cos)."""
    params = PaperGroundConfig(friction_axes=axes)
    slope = 45.0
    t, p, v, f = run_block(slope, params, 0.4)
    expected = G * (math.sin(math.radians(slope)) - params.mu_c * math.cos(math.radians(slope)))
    fast = v[:, 0] > 20 * params.v_s
    acceleration = np.polyfit(t[fast], v[fast, 0], 1)[0]
    assert acceleration == pytest.approx(expected, rel=2e-3)
    # At the start, below v_s, friction is nearer mu_s: slower than mu_c predicts.
    slow = (v[:, 0] > 0) & (v[:, 0] < 0.5 * params.v_s)
    assert slow.sum() >= 1
    assert v[1, 0] / t[1] < expected
    assert np.all(f[0] >= 0)


def test_viscous_friction_gives_the_terminal_speed():
    """With mu_v, sliding tends to v = m g (sin - mu_c cos) / mu_v."""
    params = PaperGroundConfig(mu_v=2.0)
    slope = 45.0
    t, p, v, f = run_block(slope, params, 2.0)
    expected = (
        MASS
        * G
        * (math.sin(math.radians(slope)) - params.mu_c * math.cos(math.radians(slope)))
        / params.mu_v
    )
    assert v[-1, 0] == pytest.approx(expected, rel=5e-3)


def test_free_module_on_flat_ground_settles_at_mg_over_k1():
    params = PaperGroundConfig()
    sim, plant, body, ground, state_log, force_log = module_on_slope(0.0, params, free=True)
    context = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(context)
    plant.SetFreeBodyPose(pc, body, RigidTransform(R_GB, [0, 0, RADIUS + 1e-3]))
    sim.AdvanceTo(0.5)
    depth = ground.GetOutputPort("penetration").Eval(ground.GetMyContextFromRoot(context))[0]
    assert depth == pytest.approx(MASS * G / params.k1, rel=1e-3)


def _block_energy(plant, x, params):
    """Kinetic + gravitational + ground spring energy (J) of the locked module, per
    column of states `x`."""
    probe = plant.CreateDefaultContext()
    energy = []
    for k in range(x.shape[1]):
        plant.SetPositionsAndVelocities(probe, x[:, k])
        # 1/2 v^T M v: the links' kinetic energy and the rotors' (reflected inertia)
        v = plant.GetVelocities(probe)
        energy.append(
            0.5 * v @ plant.CalcMassMatrix(probe) @ v
            + plant.CalcPotentialEnergy(probe)
            + ground_spring_energy([max(0.0, RADIUS - x[2, k])], params)
        )
    return np.array(energy)


@pytest.mark.parametrize("preset", ["measured", "paper"])
def test_energy_is_never_gained_by_a_module_thrown_onto_the_slope(preset):
    """Dropped from 2 cm with 1 m/s downhill and 0.5 m/s across: it lands, bounces
    (the paper's undamped ground keeps it bouncing), slides and sticks. Energy (kinetic
    + gravitational + ground spring) falls; any rise is integration error, bounded
    here at accuracy 1e-5."""
    params = load_scenario(data=f"contact: {{paper: {{preset: {preset}}}}}\n").contact.paper
    sim, plant, body, ground, state_log, force_log = module_on_slope(
        10.0, params, accuracy=1e-5, log_period=0.002
    )
    context = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(pc, [0.0, 0.0, RADIUS + 0.02])
    plant.SetVelocities(pc, [1.0, 0.5, 0.0])
    sim.AdvanceTo(1.5)
    energy = _block_energy(plant, state_log.FindLog(context).data(), params)
    rises = np.diff(energy)
    lost = energy[0] - energy[-1]
    assert lost > 0.5 * energy[0]
    assert rises.max() < 5e-4 * energy[0]
    assert rises[rises > 0].sum() < 2e-3 * lost
    assert np.all(force_log.FindLog(context).data()[0] >= 0)


def test_energy_is_never_gained_by_the_passive_robot(paper_config):
    """The whole loop with the paper's law, joints unactuated (PID gains 0), dropped
    rolling onto the slope: its energy never exceeds the start's, and what rises there
    are (CENIC at the scenario's accuracy 1e-3, a weld it holds compliantly) is a few
    per cent of what is lost."""
    from cobra_drake.run.runner import run_scenario
    from cobra_drake.studies.contact_comparison import penetration

    config = paper_config
    config.contact.model = "paper"
    config.integrator.scheme = "cenic"
    config.duration = 0.3
    config.controller.kp = config.controller.kd = config.controller.ki = 0.0
    # The bare clamp: under CENIC the voltage drive's joint damping shows energy rises
    # of about a quarter of what is lost here, not yet understood (docs/actuators.md).
    config.model.actuator = ActuatorConfig(
        preset="clamp", rotor_inertia=0.0, drive="none", coulomb_friction=0.0
    )
    result = run_scenario(config, record=False)
    assert result.error is None
    plant = result.station.plant
    probe = plant.CreateDefaultContext()
    energy = []
    for x, depth in zip(result.states, penetration(result)):
        plant.SetPositionsAndVelocities(probe, x)
        # 1/2 v^T M v: the links' kinetic energy and the rotors' (reflected inertia)
        v = plant.GetVelocities(probe)
        energy.append(
            0.5 * v @ plant.CalcMassMatrix(probe) @ v
            + plant.CalcPotentialEnergy(probe)
            + ground_spring_energy(depth, config.contact.paper)
        )
    energy = np.array(energy)
    rises = np.diff(energy)
    lost = energy[0] - energy[-1]
    assert lost > 1.0  # J
    assert energy.max() <= energy[0] + 1e-3 * abs(energy[0])
    assert rises[rises > 0].sum() < 0.1 * lost
    assert (result.timeseries[[f"fn_L{i:02d}" for i in range(1, 13)]].to_numpy() >= 0).all()


@pytest.mark.parametrize("axes", ["isotropic", "per_axis"])
def test_sliding_friction_by_hand_for_two_points_one_sliding_diagonally(axes):
    """ground_law on two penetrating points, by hand: normal force k1 d - k2 dz/dt; far
    past v_s and sign_velocity the Stribeck factor is mu_c and tanh is 1, so isotropic
    friction is mu_c N against the velocity (whatever its direction) and per-axis friction
    is mu_c N against each axis' sign: sqrt(2) mu_c N for a diagonal slide. Plus the
    viscous -mu_v v. A point above the plane carries nothing."""
    params = PaperGroundConfig(
        k1=1.0e4, k2=50.0, mu_s=0.9, mu_c=0.5, mu_v=0.3, v_s=0.01, friction_axes=axes
    )
    height = np.array([-0.002, -0.001, 0.01])
    v = np.array([[0.4, 0.4, -0.01], [0.0, -0.7, 0.02], [1.0, 0.0, -1.0]])
    f = ground_law(height, v, params)
    normal = np.array([1.0e4 * 0.002 + 50.0 * 0.01, 1.0e4 * 0.001 - 50.0 * 0.02])
    np.testing.assert_allclose(f[:2, 2], normal, rtol=1e-12)
    np.testing.assert_allclose(f[2], 0.0, atol=0)
    if axes == "isotropic":
        diagonal = -0.5 * normal[0] * np.array([1.0, 1.0]) / math.sqrt(2)
    else:
        diagonal = -0.5 * normal[0] * np.array([1.0, 1.0])
    np.testing.assert_allclose(f[0, :2], diagonal - 0.3 * v[0, :2], rtol=1e-9)
    # the second slides along y only: both laws agree
    np.testing.assert_allclose(f[1, :2], [0.0, 0.5 * normal[1]] - 0.3 * v[1, :2], atol=1e-12)
