"""The ToSymbolic route and the symbolic helpers away from their defaults: any head pose
and joint angles, another model, another posture.

The basis is Drake's numeric plant at the same state: its mass matrix, its centre of
mass and its kinetic energy (a second computation, not the symbolic layer's)."""

import math
import time

import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from pydrake.symbolic import Expression, Variable

from cobra_drake.analysis import energy
from cobra_drake.config import ModelConfig
from cobra_drake.robot.plant import make_plant
from cobra_drake.robot.posture import closure_error, hexagon_posture

RNG = np.random.default_rng(17)


def random_state(c):
    R = RollPitchYaw(*RNG.uniform(-math.pi, math.pi, 3)).ToRotationMatrix().matrix()
    p = RNG.uniform(-1, 1, 3)
    q_joints = np.array(c.posture) + np.radians(RNG.uniform(-20, 20, 11))
    v = RNG.normal(size=c.plant.num_velocities())
    return q_joints, R, p, v


def test_context_at_places_the_head_and_sets_joints_and_velocities(cobra):
    q_joints, R, p, v = random_state(cobra)
    context = cobra.context_at(q_joints, R, p, v)
    X_WH = cobra.plant.EvalBodyPoseInWorld(context, cobra.bodies[0])
    np.testing.assert_allclose(X_WH.rotation().matrix(), R, atol=1e-12)
    np.testing.assert_allclose(X_WH.translation(), p, atol=1e-12)
    np.testing.assert_allclose([j.get_angle(context) for j in cobra.joints], q_joints, atol=0)
    np.testing.assert_allclose(cobra.plant.GetVelocities(context), v, atol=0)


def test_tosymbolic_hessian_is_drakes_mass_matrix_at_any_state(cobra):
    q_joints, R, p, v = random_state(cobra)
    context = cobra.context_at(q_joints, R, p)
    q = cobra.plant.GetPositions(context)
    start = time.perf_counter()
    K, v_vars, H, timings = energy.tosymbolic_energy(cobra, q)
    wall = time.perf_counter() - start
    M = cobra.plant.CalcMassMatrix(context)
    np.testing.assert_allclose(H, M, rtol=1e-10, atol=1e-13)
    K_at_v = K.Evaluate(dict(zip(v_vars, v)))
    assert K_at_v == pytest.approx(0.5 * v @ M @ v, rel=1e-10)
    # the reported timings are the call's own parts
    assert 0 <= timings["build_s"] <= wall and 0 <= timings["hessian_s"] <= wall
    assert timings["build_s"] + timings["hessian_s"] <= wall


def test_tosymbolic_posture_com_is_drakes_at_any_head_pose(cobra):
    result = energy.tosymbolic_posture(cobra)
    assert [str(x) for x in result.pose] == ["roll", "pitch", "yaw", "px", "py", "pz"]
    rpy, p = RNG.uniform(-1, 1, 3), RNG.uniform(-1, 1, 3)
    rpy_plant = make_plant(base_joint="rpy").plant
    context = rpy_plant.CreateDefaultContext()
    rpy_plant.SetPositions(context, np.concatenate([rpy, p, cobra.posture]))
    com = rpy_plant.CalcCenterOfMassPositionInWorld(context)
    env = dict(zip(result.pose, np.concatenate([rpy, p])))
    np.testing.assert_allclose([x.Evaluate(env) for x in result.com_W], com, atol=1e-12)
    for k in ("com_upsilon_s", "sigma_s"):
        assert 0 <= result.timings[k] < 600


def test_cobra_takes_its_model_and_posture():
    model = ModelConfig(body_length=0.2)
    c = energy.cobra(model)
    robot = make_plant(model)
    context = robot.plant.CreateDefaultContext()
    robot.plant.SetPositions(context, c.plant.GetPositions(c.context_at()))
    pos, ang = closure_error(robot.plant, context, robot.instance)
    assert pos < 1e-9 and ang < 1e-9  # that model's own hexagon, closed
    assert c.data.total_mass == pytest.approx(sum(b.default_mass() for b in c.bodies))
    np.testing.assert_allclose(energy.cobra().posture, hexagon_posture().q, atol=0)
    bent = energy.cobra(yaw_deg=62.0)
    np.testing.assert_allclose(bent.posture, hexagon_posture(yaw_deg=62.0).q, atol=0)


def test_tidy_drops_terms_relative_to_the_largest_not_absolutely():
    x, y = Variable("x"), Variable("y")
    e = 1e6 * x + 1e-9 * y  # 1e-9 is below 1e-12 of 1e6: dropped
    t = energy.tidy(e)
    assert "y" not in str(t) and t.Evaluate({x: 1.0}) == pytest.approx(1e6)
    small = 1e-6 * x + 1e-9 * y  # here 1e-9 is 1e-3 of the largest: kept
    assert energy.tidy(small).Evaluate({x: 0.0, y: 1.0}) == pytest.approx(1e-9)
    assert energy.tidy(Expression(0.0) * x).Evaluate({x: 3.0}) == 0.0
