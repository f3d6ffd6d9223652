"""The gearmotor model (model.actuator; systems/gearmotor.py): reflected inertia, the
torque-speed limit and back-driving, each against its analytic answer on one joint."""

import math

import numpy as np
import pytest
from conftest import SCENARIOS
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import RevoluteJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from cobra_drake import constants as C
from cobra_drake.config import ActuatorConfig, ModelConfig, load_scenario
from cobra_drake.errors import ConfigError
from cobra_drake.robot.plant import make_plant
from cobra_drake.systems.gearmotor import GearmotorDrive, drive_torque

STALL = 10.6  # N m at 12 V (ROBOTIS e-Manual), typed here independently of the code
W0 = 30 * 2 * math.pi / 60  # rad/s, no-load speed at 12 V
N = 272.5
J_LOAD = 2.0e-3  # kg m^2, the load on the test joint


def test_reflected_inertia_is_on_the_joint_diagonal_of_the_mass_matrix():
    """Drake adds J N^2 to each actuated joint's diagonal entry of M, nothing else."""
    J = 1.3e-6
    with_rotor = make_plant(ModelConfig(actuator=ActuatorConfig(rotor_inertia=J)))
    bare = make_plant(ModelConfig(actuator=ActuatorConfig(rotor_inertia=0.0)))
    M = [r.plant.CalcMassMatrix(r.plant.CreateDefaultContext()) for r in (with_rotor, bare)]
    difference = M[0] - M[1]
    expected = np.zeros_like(difference)
    nv_base = 6  # the floating head
    expected[range(nv_base, nv_base + 11), range(nv_base, nv_base + 11)] = J * N**2
    np.testing.assert_allclose(difference, expected, rtol=1e-12, atol=1e-15)


def test_default_gearmotor_reflects_the_estimated_rotor_through_the_published_ratio():
    """The default model (XH540-W270): the estimated 1e-6 kg m^2 rotor seen through the
    published 272.5:1 gear, J N^2 = 0.0743 kg m^2 on each joint's diagonal (both numbers
    typed here, with their sources in constants.py)."""
    default = make_plant(ModelConfig())
    bare = make_plant(ModelConfig(actuator=ActuatorConfig(rotor_inertia=0.0)))
    M = [r.plant.CalcMassMatrix(r.plant.CreateDefaultContext()) for r in (default, bare)]
    reflected = np.diag(M[0] - M[1])[6:]
    np.testing.assert_allclose(reflected, 1.0e-6 * 272.5**2, rtol=1e-12)
    assert reflected[0] == pytest.approx(0.0743, abs=5e-5)


def _one_joint(
    actuator: ActuatorConfig,
    command: float,
    external: float = 0.0,
    duration: float = 0.3,
    time_step: float = 1e-4,
    locked: bool = False,
):
    """A load of inertia J_LOAD on one revolute joint, driven by the gearmotor model
    (reflected inertia and back-EMF damping in the plant, the drive in front of it) with
    a constant `command` (N m) and a constant `external` torque on the joint. Returns
    (times, joint speeds, drive torques, total inertia)."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=time_step), builder)
    body = plant.AddRigidBody(
        "load", SpatialInertia(1.0, np.zeros(3), UnitInertia(J_LOAD, J_LOAD, J_LOAD))
    )
    joint = plant.AddJoint(
        RevoluteJoint(
            "joint",
            plant.world_frame(),
            body.body_frame(),
            [0.0, 0.0, 1.0],
            damping=actuator.emf_damping(STALL),
        )
    )
    motor = plant.AddJointActuator("motor", joint)
    motor.set_default_rotor_inertia(actuator.rotor_inertia)
    motor.set_default_gear_ratio(actuator.gear_ratio)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    drive = builder.AddSystem(GearmotorDrive(np.array([[0.0, 1.0]]), STALL, actuator))
    source = builder.AddSystem(ConstantVectorSource([command]))
    builder.Connect(source.get_output_port(), drive.GetInputPort("command"))
    builder.Connect(plant.get_state_output_port(), drive.GetInputPort("state"))
    builder.Connect(drive.get_output_port(), plant.get_actuation_input_port())
    push = builder.AddSystem(ConstantVectorSource([external]))
    builder.Connect(push.get_output_port(), plant.get_applied_generalized_force_input_port())
    states = LogVectorOutput(plant.get_state_output_port(), builder, 1e-3)
    torques = LogVectorOutput(drive.get_output_port(), builder, 1e-3)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    if locked:
        joint.Lock(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()))
    simulator.AdvanceTo(duration)
    root = simulator.get_context()
    x = states.FindLog(root)
    return (
        x.sample_times(),
        x.data()[1],
        torques.FindLog(root).data()[0],
        J_LOAD + actuator.rotor_inertia * actuator.gear_ratio**2,
    )


def test_full_command_against_a_locked_load_gives_the_stall_torque_and_no_more():
    t, w, tau, _ = _one_joint(ActuatorConfig(), command=1e3, locked=True)
    assert np.allclose(w, 0.0)
    np.testing.assert_allclose(tau, STALL, rtol=1e-12)  # locked: no friction, no EMF


@pytest.mark.parametrize("drive", ["voltage", "current"])
def test_driven_joint_stays_on_the_torque_speed_line_and_reaches_the_no_load_speed(drive):
    """Full command, free load: J_tot dw/dt = tau_stall (1 - w / w_0) - friction, so the
    joint speeds up as w_ss (1 - exp(-t / T)), T = J_tot w_0 / tau_stall, to
    w_ss = w_0 (1 - c / tau_stall); the torque (drive plus back EMF) never leaves the
    line. For the current drive the band clamp is the same line at full command."""
    a = ActuatorConfig(drive=drive)
    t, w, tau, J = _one_joint(a, command=1e3, duration=0.6)
    emf = a.emf_damping(STALL) * w  # the plant's joint damping (voltage drive)
    total = tau - emf
    line = STALL * (1 - w / W0)
    assert np.all(total <= line + 1e-9)
    friction = C.ACTUATOR_COULOMB_FRICTION * np.tanh(w / a.friction_velocity)
    np.testing.assert_allclose(total, line - friction, atol=1e-9)
    w_ss = W0 * (1 - C.ACTUATOR_COULOMB_FRICTION / STALL)
    T = J * W0 / STALL
    late = t > 0.05  # the friction's tanh has saturated (w >> friction_velocity)
    # First-order time stepping at 0.1 ms: 2 % of the speed here.
    np.testing.assert_allclose(w[late], w_ss * (1 - np.exp(-t[late] / T)), rtol=0.02)
    assert w[-1] == pytest.approx(w_ss, rel=0.01)


def test_back_driven_joint_creeps_as_the_model_says():
    """No command, a constant external torque of 2 N m on the joint: under the voltage
    drive the back EMF brakes it to w = (2 - c) / b (b = tau_stall / w_0) with time
    constant J_tot / b; under the current drive (EMF compensated) only the friction
    resists, and it accelerates at (2 - c) / J_tot."""
    c = C.ACTUATOR_COULOMB_FRICTION
    t, w, _, J = _one_joint(ActuatorConfig(), command=0.0, external=2.0, duration=0.5)
    b = STALL / W0
    late = t > 0.05
    expected = (2.0 - c) / b * (1 - np.exp(-t[late] * b / J))
    np.testing.assert_allclose(w[late], expected, rtol=0.02)
    t, w, _, J = _one_joint(
        ActuatorConfig(drive="current"), command=0.0, external=2.0, duration=0.1
    )
    late = t > 0.02
    # Friction's tanh ramps in over the first ~0.05 rad/s: compare the acceleration.
    slope = np.polyfit(t[late], w[late], 1)[0]
    assert slope == pytest.approx((2.0 - c) / J, rel=0.02)


def test_bare_clamp_is_the_earlier_model():
    """The "clamp" preset: no rotor, no back EMF, no friction: the command clamped."""
    a = load_scenario(SCENARIOS / "paper_tumble.yaml", ["model.actuator.preset=clamp"]).model
    assert (a.actuator.rotor_inertia, a.actuator.coulomb_friction, a.damping()) == (0, 0, 0)
    np.testing.assert_array_equal(
        drive_torque([20.0, -3.0, -15.0], [1.0, 0.0, -2.0], STALL, a.actuator),
        [STALL, -3.0, -STALL],
    )


@pytest.mark.parametrize(
    "override, message",
    [
        ("model.actuator.preset=ideal", "model.actuator.preset: unknown 'ideal'"),
        ("model.actuator.rotor_inertia=-1e-6", "model.actuator.rotor_inertia: must be >= 0"),
        ("model.actuator.no_load_speed=0", "model.actuator.no_load_speed: must be > 0"),
        ("model.actuator.drive=pwm", "model.actuator.drive: unknown 'pwm'"),
    ],
)
def test_bad_actuator_settings_are_one_line_errors(override, message):
    with pytest.raises(ConfigError, match="^" + message.replace(".", r"\.")):
        load_scenario(SCENARIOS / "paper_tumble.yaml", [override])


def test_mujoco_peer_has_the_same_gearmotor():
    """The MJCF of the benchmark peer (robot/model_mjcf.py) models the gearmotor as the
    Drake plant does: MuJoCo's joint-space mass matrix gains J N^2 on the joints'
    diagonal and nothing else, its joint damping is the back EMF's STALL / W0, its dry
    friction the gear's, its servo force is limited at the stall torque; with the bare
    clamp, none of it."""
    mujoco = pytest.importorskip("mujoco")
    from cobra_drake.robot.model_mjcf import generate_mjcf

    def model(overrides):
        config = load_scenario(SCENARIOS / "paper_tumble.yaml", overrides)
        return mujoco.MjModel.from_xml_string(generate_mjcf(config))

    J = 1.3e-6
    gear, bare = (
        model([f"model.actuator.rotor_inertia={J}"]),
        model(["model.actuator.rotor_inertia=0"]),
    )
    M = []
    for m in (gear, bare):
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        M.append(full)
    expected = np.zeros_like(M[0])
    expected[range(6, 17), range(6, 17)] = J * N**2
    np.testing.assert_allclose(M[0] - M[1], expected, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(gear.dof_damping[6:], STALL / W0, rtol=1e-8)  # 9 digits in the XML
    np.testing.assert_allclose(gear.dof_frictionloss[6:], C.ACTUATOR_COULOMB_FRICTION)
    np.testing.assert_allclose(gear.actuator_forcerange, [[-STALL, STALL]] * 11)
    clamp = model(["model.actuator.preset=clamp"])
    assert not clamp.dof_armature.any() and not clamp.dof_damping.any()
    assert not clamp.dof_frictionloss.any()
    with pytest.raises(ConfigError, match="model.actuator.drive"):
        generate_mjcf(
            load_scenario(SCENARIOS / "paper_tumble.yaml", ["model.actuator.drive=current"])
        )


def test_a_joint_without_a_rotor_writes_no_rotor_to_the_sdf():
    """A joint without rotor inertia (as the clamp preset has) writes neither Drake's
    rotor tags nor stray text into the joints; the gearmotor writes both on every joint."""
    from cobra_drake.robot.model import generate_sdf

    bare = generate_sdf(ModelConfig(actuator=ActuatorConfig(rotor_inertia=0.0)))
    assert "rotor_inertia" not in bare and "gear_ratio" not in bare and "None" not in bare
    geared = generate_sdf(ModelConfig())
    assert geared.count("<drake:rotor_inertia>") == geared.count("<drake:gear_ratio>") == 11
