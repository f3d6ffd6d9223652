"""The closure solver and the closure error, against geometry computed apart from them.

The basis: a revolute joint turned by delta rotates everything beyond it rigidly about
its axis, so from a closed posture the plug leaves the socket by the chord
2 r sin(delta/2) (r: the latch point's distance from the axis) and turns by |delta|.
The axis and the latch point come from Drake's forward kinematics of the joint's own
frames, not from `closure_error`.
"""

import math

import numpy as np
import pytest

from cobra_drake.config import ModelConfig, PostureConfig
from cobra_drake.errors import ConfigError
from cobra_drake.robot.model import PITCH_JOINTS, YAW_JOINTS
from cobra_drake.robot.plant import cobra_parts, latch_frames, make_plant
from cobra_drake.robot.posture import (
    bend_target,
    closed_bend_table,
    hexagon_posture,
    latch_residual,
    posture_angles,
    solve_closed_posture,
    solve_latch_pose,
)


def kinematics(model, q):
    """(plant, context, instance, joints) with the joints at q (rad)."""
    robot = make_plant(model)
    plant, instance = robot.plant, robot.instance
    context = plant.CreateDefaultContext()
    _, joints = cobra_parts(plant, instance)
    for joint, angle in zip(joints, q):
        joint.set_angle(context, angle)
    return plant, context, instance, joints


def chord_and_turn(model, q_closed, k, delta):
    """The rigid-rotation prediction (m, rad) for turning joint k by delta from q_closed."""
    plant, context, instance, joints = kinematics(model, q_closed)
    X_WC = joints[k].frame_on_child().CalcPoseInWorld(context)
    axis = X_WC.rotation().matrix() @ joints[k].revolute_axis()
    socket, _ = latch_frames(plant, instance)
    d = socket.CalcPoseInWorld(context).translation() - X_WC.translation()
    r = np.linalg.norm(d - (d @ axis) * axis)
    return 2 * r * abs(math.sin(delta / 2)), abs(delta)


@pytest.mark.parametrize("k, delta_deg", [(YAW_JOINTS[2], 3.0), (PITCH_JOINTS[1], -5.0)])
def test_explicit_angles_report_the_closure_error_of_a_rigid_rotation(k, delta_deg):
    model = ModelConfig()
    q = np.array(hexagon_posture(model).q)
    q[k] += math.radians(delta_deg)
    posture = PostureConfig(shape="explicit", joint_positions_deg=list(np.degrees(q)))
    got = posture_angles(posture, model)
    chord, turn = chord_and_turn(model, hexagon_posture(model).q, k, math.radians(delta_deg))
    np.testing.assert_allclose(got.q, q, rtol=0, atol=1e-12)  # measured, not corrected
    assert got.position_error == pytest.approx(chord, rel=1e-6)
    assert got.angle_error == pytest.approx(turn, rel=1e-6)


def test_the_solver_closes_to_round_off_with_its_defaults():
    model = ModelConfig()
    seed = np.zeros(11)
    seed[YAW_JOINTS] = math.radians(55.0)
    q, r = solve_latch_pose(model, seed)
    plant, context, instance, _ = kinematics(model, q)
    assert np.linalg.norm(latch_residual(plant, context, instance)) < 1e-11
    np.testing.assert_allclose(
        np.linalg.norm(r), np.linalg.norm(latch_residual(plant, context, instance)), atol=1e-15
    )
    # only the yaw joints moved (the default free set)
    np.testing.assert_array_equal(q[PITCH_JOINTS], seed[PITCH_JOINTS])


def test_a_target_residual_is_met_not_its_negative():
    model = ModelConfig()
    target = np.array([0.01, -0.004, 0.0, 0.0, 0.0, 0.0])  # plug 1 cm out of the socket
    free = list(range(11))
    q, _ = solve_latch_pose(model, np.array(hexagon_posture(model).q), target=target, free=free)
    plant, context, instance, _ = kinematics(model, q)
    np.testing.assert_allclose(latch_residual(plant, context, instance), target, atol=1e-10)


def test_joints_left_out_of_free_keep_their_seed_angles():
    model = ModelConfig()
    seed = np.array(hexagon_posture(model).q)
    seed[YAW_JOINTS[0]] += 0.05
    free = YAW_JOINTS[1:]
    q, r = solve_latch_pose(model, seed, free=free)
    assert np.linalg.norm(r) < 1e-11
    held = [j for j in range(11) if j not in free]
    np.testing.assert_array_equal(q[held], seed[held])


def test_the_closed_posture_is_the_one_nearest_the_seed():
    """First-order optimality: with every joint free, q - seed has no component along the
    closure constraint's null space (any closed neighbour is farther from the seed)."""
    model = ModelConfig()
    seed = np.array(hexagon_posture(model).q) + np.radians(np.linspace(-4, 4, 11))
    free = list(range(11))
    q, r = solve_latch_pose(model, seed, free=free)
    assert np.linalg.norm(r) < 1e-11
    plant, context, instance, joints = kinematics(model, q)
    h = 1e-6
    J = np.empty((6, 11))
    for j in range(11):
        rows = []
        for sign in (1, -1):
            joints[j].set_angle(context, q[j] + sign * h)
            rows.append(latch_residual(plant, context, instance))
        joints[j].set_angle(context, q[j])
        J[:, j] = (rows[0] - rows[1]) / (2 * h)
    null = np.eye(11) - np.linalg.pinv(J) @ J
    step = q - seed
    # The solver stops once closed, with the pull towards the seed converged to about
    # 1e-5 of the step: a distance from the seed larger than the minimum by ~1e-10.
    assert np.linalg.norm(null @ step) < 1e-3 * np.linalg.norm(step)


def test_a_loop_that_cannot_close_names_the_closure_error():
    # One yaw joint alone cannot fold a nearly straight chain into a loop.
    model = ModelConfig()
    seed = np.zeros(11)
    seed[YAW_JOINTS] = math.radians(20.0)
    with pytest.raises(ConfigError, match=r"does not close.*closure error .* m, .* deg"):
        solve_closed_posture(model, seed, free=[YAW_JOINTS[0]])


@pytest.mark.parametrize(
    "residual",
    [[0, 0, 0, 0.01, 0, 0], [0, 0, 2e-6, 0, 0, 0], [0, 0, 0, 0, 0, 0]],
    ids=["turned_only", "apart_only", "closed"],
)
def test_closure_needs_the_position_and_the_angle(monkeypatch, residual):
    """The plug at the mouth but turned 0.6 deg, or aligned but 2 um away, is not closed:
    each of the two is a condition (the solver is replaced to pose exactly these)."""
    q = np.array(hexagon_posture().q)
    monkeypatch.setattr(
        "cobra_drake.robot.posture.solve_latch_pose",
        lambda *args, **kwargs: (q, np.array(residual, dtype=float)),
    )
    if any(residual):
        with pytest.raises(ConfigError, match="does not close"):
            solve_closed_posture(ModelConfig(), q)
    else:
        assert solve_closed_posture(ModelConfig(), q).q == tuple(q)


def test_a_closed_loop_beyond_the_joint_limit_is_refused():
    model = ModelConfig(joint_limit_deg=59.0)  # the hexagon needs about 60 deg
    seed = np.zeros(11)
    seed[YAW_JOINTS] = math.radians(60.0)
    with pytest.raises(ConfigError, match="beyond the joint limit"):
        solve_closed_posture(model, seed)


def test_a_solved_posture_closes_and_reports_it():
    seed = np.array(hexagon_posture().q)
    seed[YAW_JOINTS] += 0.01
    closed = solve_closed_posture(ModelConfig(), seed)
    plant, context, instance, _ = kinematics(ModelConfig(), closed.q)
    assert np.linalg.norm(latch_residual(plant, context, instance)) < 1e-11
    assert 0 <= closed.position_error < 1e-11 and 0 <= closed.angle_error < 1e-11


def test_a_scenarios_posture_follows_its_model_and_yaw():
    model = ModelConfig(body_length=0.2)
    solved = posture_angles(PostureConfig(yaw_deg=62.0), model)
    assert solved.q == hexagon_posture(model, 62.0).q
    assert solved.q != hexagon_posture(ModelConfig(), 62.0).q
    assert solved.q != hexagon_posture(model, 60.0).q
    # explicit angles are measured on the scenario's own model: that model's hexagon closes
    explicit = PostureConfig(shape="explicit", joint_positions_deg=list(np.degrees(solved.q)))
    measured = posture_angles(explicit, model)
    assert measured.position_error < 1e-9 and measured.angle_error < 1e-9


def test_the_closed_postures_errors_are_the_residuals_distance_and_angle(monkeypatch):
    """Closed within the 1e-6 limits but not exactly: the position error is the plug's
    distance from the socket (the residual's first three entries, m), the angle error its
    rotation (the last three, rad), each alone (3-4-5 triangles: 2e-7 m and 5e-7 rad)."""
    q = np.array(hexagon_posture().q)
    residual = np.array([1.2e-7, 0.0, 1.6e-7, 3e-7, 0.0, 4e-7])
    monkeypatch.setattr(
        "cobra_drake.robot.posture.solve_latch_pose", lambda *args, **kwargs: (q, residual)
    )
    closed = solve_closed_posture(ModelConfig(), q)
    assert closed.position_error == pytest.approx(2e-7, rel=1e-12)
    assert closed.angle_error == pytest.approx(5e-7, rel=1e-12)


def test_the_closure_tolerance_is_where_the_solver_stops():
    """From 0.01 rad off the hexagon a Gauss-Newton step brings the plug to about 3e-7 m
    and the next to round-off: with tol = 1e-5 the solve stops after the first (the loop
    counts as closed below 1e-6), with the default it goes on; the posture's reported
    error is Drake's plug-to-socket distance at the angles it returns."""
    model = ModelConfig()
    seed = np.array(hexagon_posture(model).q)
    seed[YAW_JOINTS] += 0.01
    for tol, low, high in ((1e-5, 1e-8, 1e-6), (1e-12, 0.0, 1e-12)):
        closed = solve_closed_posture(model, seed, tol=tol)
        plant, context, instance, _ = kinematics(model, closed.q)
        distance = np.linalg.norm(latch_residual(plant, context, instance)[:3])
        assert low < distance < high, tol
        assert closed.position_error == pytest.approx(distance, rel=1e-9)


def test_a_seed_of_whole_radians_is_a_seed():
    """Angles given as integers (rad) are solved as the same floats would be."""
    model = ModelConfig()
    seed = np.zeros(11, dtype=int)
    seed[YAW_JOINTS] = 1  # 57 deg: the hexagon is near
    q_int, r_int = solve_latch_pose(model, seed)
    q_float, r_float = solve_latch_pose(model, seed.astype(float))
    np.testing.assert_array_equal(q_int, q_float)
    assert np.linalg.norm(r_int) < 1e-12 and q_int.dtype == float


def latch_gap(model, q):
    """(m, rad): the plug's offset and turn from the socket, by Drake's frames."""
    plant, context, instance, _ = kinematics(model, q)
    socket, plug = latch_frames(plant, instance)
    X = plug.CalcPose(context, socket)
    angle = X.rotation().ToAngleAxis().angle()
    return float(np.linalg.norm(X.translation())), float(angle)


def test_a_bend_adds_its_pitch_pattern_to_any_base():
    """The families as the steering docs define them: lateral shift bends pitch joints
    2, 6, 10 (0-based 1, 5, 9) by u; fold bends 2 and 8 by u. Added to the base, which is
    left untouched, in floats even from a base of integers."""
    base = np.linspace(-0.2, 0.3, 11)
    q = bend_target(base, "lateral_shift", 0.4)
    expected = base.copy()
    expected[[1, 5, 9]] += 0.4
    assert np.allclose(q, expected, atol=1e-15)
    assert np.allclose(base, np.linspace(-0.2, 0.3, 11), atol=0)
    folded = bend_target([0] * 11, "fold", 0.5)
    assert folded.tolist() == [0, 0.5, 0, 0, 0, 0, 0, 0.5, 0, 0, 0]


def test_a_lateral_shift_table_keeps_its_pitch_and_closes_with_the_yaw_joints():
    """Each row is a closed loop (Drake's latch frames meet to round-off) whose pitch
    joints are exactly the base's plus the bend: only the yaw joints are solved."""
    model = ModelConfig()
    base = np.array(hexagon_posture(model).q)
    u = np.radians([-30.0, 0.0, 20.0])
    table = closed_bend_table(model, base, "lateral_shift", u)
    assert table.shape == (3, 11)
    for q, a in zip(table, u, strict=True):
        gap, turn = latch_gap(model, q)
        assert gap < 1e-9 and turn < 1e-7
        pitch = np.array(base)[PITCH_JOINTS]
        bend = np.array([a if j in (1, 5, 9) else 0.0 for j in PITCH_JOINTS])
        assert np.allclose(q[PITCH_JOINTS], pitch + bend, atol=1e-14)
    assert np.allclose(table[1], base, atol=1e-9)  # no bend: the base itself
    assert not np.allclose(table[2][YAW_JOINTS], base[YAW_JOINTS], atol=1e-3)


def test_a_closed_bend_moves_every_joint_to_the_nearest_closed_loop():
    """The "closed_bend" family frees all 11 joints: the loop closes, and with more joints free the
    closed posture is nearer its target than the yaw-only one (brute force: both solved)."""
    model = ModelConfig()
    base = np.array(hexagon_posture(model).q)
    a = math.radians(25.0)
    (q,) = closed_bend_table(model, base, "closed_bend", np.array([a]))
    gap, turn = latch_gap(model, q)
    assert gap < 1e-9 and turn < 1e-7
    target = bend_target(base, "closed_bend", a)
    yaw_only = np.array(solve_closed_posture(model, target).q)
    assert np.linalg.norm(q - target) < 0.9 * np.linalg.norm(yaw_only - target)


def test_a_bend_table_names_an_unknown_family_and_a_bend_that_cannot_close():
    model = ModelConfig()
    base = np.array(hexagon_posture(model).q)
    with pytest.raises(ConfigError, match=r"steering.family: unknown 'twist'.*lateral_shift"):
        closed_bend_table(model, base, "twist", np.array([0.1]))
    stiff = ModelConfig(joint_limit_deg=70.0)  # the fold's pitch joints past the limit
    with pytest.raises(ConfigError, match=r"the fold bend of 75.0 deg does not close"):
        closed_bend_table(stiff, base, "fold", np.radians([10.0, 75.0]))
