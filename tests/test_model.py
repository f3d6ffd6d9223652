"""The generated COBRA model: one source of truth, the paper's numbers, a closed loop."""

import math
from pathlib import Path

import numpy as np
import pytest

from cobra_drake import constants as C
from cobra_drake.config import ModelConfig
from cobra_drake.errors import ConfigError
from cobra_drake.robot.model import (
    JOINT_NAMES,
    MODEL_PATH,
    MODULE_NAMES,
    PITCH_JOINTS,
    YAW_JOINTS,
    generate_sdf,
    total_mass,
    write_sdf,
)
from cobra_drake.robot.plant import cobra_parts, make_plant
from cobra_drake.robot.posture import closure_error, hexagon_posture, solve_closed_posture


def test_checked_in_sdf_is_the_generators_default_output():
    """The packaged SDF (what package://cobra_drake/models/sdf/cobra.sdf resolves to) and
    the user-facing copy in models/sdf are both the generator's output."""
    assert MODEL_PATH.read_text() == generate_sdf(), (
        "cobra_drake/models/sdf/cobra.sdf is stale: run `make model`"
    )
    user_copy = Path(__file__).resolve().parents[1] / "models" / "sdf" / "cobra.sdf"
    assert user_copy.read_text() == generate_sdf(), (
        "models/sdf/cobra.sdf is stale: run `make model`"
    )


def test_mass_and_inertias_are_the_papers():
    robot = make_plant()
    plant, instance = robot.plant, robot.instance
    context = plant.CreateDefaultContext()
    bodies, _ = cobra_parts(plant, instance)
    assert plant.CalcTotalMass(context) == pytest.approx(12 * 0.5, rel=1e-12)
    assert total_mass(ModelConfig()) == pytest.approx(6.0)
    # The paper's table ("Results and Discussion"), typed here: not constants.py, which
    # wrote the SDF.
    head = (9.2362e-4, 8.70128e-4, 5.79548e-4)
    body = (8.51775e-4, 8.18543e-4, 5.89313e-4)
    tail = (22.3399e-4, 21.8196e-4, 13.1895e-4)
    expected = [head] + [body] * 10 + [tail]
    for body, inertia in zip(bodies, expected):
        I = body.default_rotational_inertia().CopyToFullMatrix3()
        np.testing.assert_allclose(np.diag(I), inertia, rtol=1e-9)
        np.testing.assert_allclose(I - np.diag(np.diag(I)), 0, atol=1e-15)
        # The module frame is at the CoM.
        np.testing.assert_allclose(body.default_com(), 0, atol=1e-15)


def test_module_lengths_and_diameters_are_the_papers():
    """The parsed SDF's shells (Drake's collision cylinders) and joint spacing against the
    paper's text ("Results and Discussion"), typed here: modules 19.1 cm long, the head
    17.5 cm, the tail 26.4 cm; 10 cm in diameter, the tail 14 cm. Each joint sits at the
    interface of its two modules, so consecutive joints are one module length apart."""
    from pydrake.systems.framework import DiagramBuilder

    robot = make_plant(builder=DiagramBuilder())
    plant, inspector = robot.plant, robot.scene_graph.model_inspector()
    bodies, joints = cobra_parts(plant, robot.instance)
    lengths = [0.175] + [0.191] * 10 + [0.264]
    diameters = [0.10] * 11 + [0.14]
    for body, length, diameter in zip(bodies, lengths, diameters, strict=True):
        shape = inspector.GetShape(plant.GetCollisionGeometriesForBody(body)[0])
        assert shape.length() == pytest.approx(length, abs=1e-12), body.name()
        assert 2 * shape.radius() == pytest.approx(diameter, abs=1e-12), body.name()
    # joint J_i-1 and J_i on module L_i: their frames are one module length apart
    for i in range(1, 11):
        inboard = joints[i - 1].frame_on_child().GetFixedPoseInBodyFrame().translation()
        outboard = joints[i].frame_on_parent().GetFixedPoseInBodyFrame().translation()
        assert np.linalg.norm(outboard - inboard) == pytest.approx(0.191, abs=1e-12)
    # the head and the tail: their joint is at the end of the module facing the body
    head_end = joints[0].frame_on_parent().GetFixedPoseInBodyFrame().translation()
    tail_end = joints[-1].frame_on_child().GetFixedPoseInBodyFrame().translation()
    assert np.linalg.norm(head_end) == pytest.approx(0.175 / 2, abs=1e-12)
    assert np.linalg.norm(tail_end) == pytest.approx(0.264 / 2, abs=1e-12)


@pytest.mark.parametrize("posture", ["straight", "bent"])
def test_closure_error_is_the_plug_to_socket_distance_and_angle(posture):
    """closure_error against the same gap computed in the world frame: the distance
    between the plug and socket origins and the angle of R_WS^T R_WP."""
    from cobra_drake.robot.plant import latch_frames

    robot = make_plant()
    plant, instance = robot.plant, robot.instance
    context = plant.CreateDefaultContext()
    _, joints = cobra_parts(plant, instance)
    q = np.zeros(11) if posture == "straight" else np.array(hexagon_posture(ModelConfig()).q)
    if posture == "bent":
        q[[3, 10]] += [0.2, -0.1]  # open the loop: a pitch and a yaw joint off
    for joint, angle in zip(joints, q):
        joint.set_angle(context, float(angle))
    socket, plug = latch_frames(plant, instance)
    X_WS, X_WP = socket.CalcPoseInWorld(context), plug.CalcPoseInWorld(context)
    distance = np.linalg.norm(X_WP.translation() - X_WS.translation())
    R = X_WS.rotation().inverse().multiply(X_WP.rotation()).matrix()
    angle = math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    position_error, angle_error = closure_error(plant, context, instance)
    assert position_error == pytest.approx(distance, rel=1e-12)
    assert angle_error == pytest.approx(angle, rel=1e-9, abs=1e-12)
    assert distance > 0.05  # the loop really is open


def test_joints_alternate_yaw_and_pitch_with_limits():
    robot = make_plant()
    plant, instance = robot.plant, robot.instance
    _, joints = cobra_parts(plant, instance)
    assert len(joints) == 11 and plant.num_actuators() == 11
    assert [j.name() for j in joints] == JOINT_NAMES
    assert YAW_JOINTS == [0, 2, 4, 6, 8, 10] and PITCH_JOINTS == [1, 3, 5, 7, 9]
    for k, joint in enumerate(joints):
        assert joint.parent_body().name() == MODULE_NAMES[k]
        assert joint.child_body().name() == MODULE_NAMES[k + 1]
        axis = [1, 0, 0] if k in YAW_JOINTS else [0, 1, 0]
        np.testing.assert_allclose(joint.revolute_axis(), axis)
        assert joint.position_upper_limits()[0] == pytest.approx(math.pi / 2)
    for actuator_index in plant.GetJointActuatorIndices(instance):
        # The stall torque (published) plus the gear's friction (estimate), which the
        # drive adds to it (the plant clamps actuation at this limit).
        assert plant.get_joint_actuator(actuator_index).effort_limit() == pytest.approx(10.6 + 0.3)


def test_default_posture_is_a_closed_hexagon():
    posture = hexagon_posture()
    q = np.degrees(posture.q)
    np.testing.assert_allclose(q[YAW_JOINTS], 60.0, atol=1e-9)
    np.testing.assert_allclose(q[PITCH_JOINTS], 0.0, atol=1e-12)
    assert posture.position_error < 1e-9 and posture.angle_error < 1e-9
    # Independent check: the six sides of a planar hexagon with equal 60 deg turns.
    robot = make_plant()
    plant, instance = robot.plant, robot.instance
    context = plant.CreateDefaultContext()
    bodies, joints = cobra_parts(plant, instance)
    for joint, angle in zip(joints, posture.q):
        joint.set_angle(context, angle)
    joint_points = np.array(
        [j.frame_on_child().CalcPoseInWorld(context).translation() for j in joints[::2]]
    )  # the yaw joints are the vertices
    sides = np.linalg.norm(np.roll(joint_points, -1, axis=0) - joint_points, axis=1)
    np.testing.assert_allclose(sides, 2 * C.BODY_LENGTH, rtol=1e-9)
    assert closure_error(plant, context, instance)[0] < 1e-9


def test_solver_closes_other_geometry_and_refuses_impossible():
    posture = hexagon_posture(ModelConfig(latch_insertion=0.03))
    assert posture.position_error < 1e-9
    assert not np.allclose(np.degrees(posture.q)[YAW_JOINTS], 60.0, atol=0.1)
    with pytest.raises(ConfigError, match="joint limit"):
        solve_closed_posture(
            ModelConfig(joint_limit_deg=30.0),
            np.array([math.radians(60) if k % 2 == 0 else 0 for k in range(11)]),
        )


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("body_mass", -0.5, "model.body_mass: must be > 0"),
        ("head_length", 0.0, "model.head_length: must be > 0"),
        ("latch_insertion", 0.5, "model.latch_insertion"),
        ("head_diameter", 0.2, "model.head_diameter"),
        ("tail_inertia", [1e-3, 1e-3, 5e-3], "triangle inequality"),
    ],
)
def test_impossible_model_is_refused(field, value, message):
    with pytest.raises(ConfigError, match=message):
        generate_sdf(ModelConfig(**{field: value}))


def test_write_sdf_writes_the_given_model_where_asked(tmp_path):
    """`write_sdf` makes missing folders, overwrites, returns the path, and what it writes
    is the model it was given: Drake's parser reads it back with 12 x 0.75 kg."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    target = tmp_path / "new" / "dir" / "cobra.sdf"
    heavy = ModelConfig(head_mass=0.75, body_mass=0.75, tail_mass=0.75)
    write_sdf(target)
    assert write_sdf(str(target), heavy) == target  # again: the folder exists
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(target))
    plant.Finalize()
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) == pytest.approx(9.0, rel=1e-12)
