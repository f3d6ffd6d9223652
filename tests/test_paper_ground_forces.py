"""The paper's ground as a system on the whole robot: which body points it pushes, how
fast they move, and the per-module summary it reports.

The bases, each computed here apart from the system: a cylinder's lowest point toward
the plane by hand; the contact point's velocity from Drake's own spatial-velocity
shift; the summary (normal and friction per module, total force, its moment, the
centre of pressure) from the `spatial_forces` the same system hands the plant; the
spring energy as the work of the law's normal force, integrated numerically."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from cobra_drake.config import load_scenario
from cobra_drake.robot.plant import cobra_parts, cylinder_dimensions, make_plant
from cobra_drake.robot.posture import hexagon_posture
from cobra_drake.systems import contact_forces
from cobra_drake.systems.paper_ground import (
    PaperGround,
    creep_speed_bound,
    ground_law,
    ground_spring_energy,
    layout,
)

PARAMS = load_scenario(data="contact: {paper: {preset: measured}}").contact.paper
# An inclined ground whose origin is not the world's: the plane's offset must count.
X_WG = RigidTransform(RotationMatrix.MakeYRotation(math.radians(12.0)), [0.3, -0.2, 0.1])


@pytest.fixture(scope="module")
def pressed_loop():
    """The hexagon tilted and pushed through the plane, moving and spinning: several
    modules below it, some above."""
    builder = DiagramBuilder()
    robot = make_plant(builder=builder)
    plant = robot.plant
    bodies, joints = cobra_parts(plant, robot.instance)
    lengths, radii = cylinder_dimensions(plant, robot.scene_graph, bodies)
    ground = builder.AddSystem(PaperGround(plant, list(zip(bodies, lengths, radii)), X_WG, PARAMS))
    builder.Connect(plant.get_body_poses_output_port(), ground.GetInputPort("body_poses"))
    builder.Connect(
        plant.get_body_spatial_velocities_output_port(),
        ground.GetInputPort("body_spatial_velocities"),
    )
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    for joint, q in zip(joints, hexagon_posture().q):
        joint.set_angle(plant_context, q)
    # head placed so the loop stands on the plane, cut 1 cm into it, tilted 20 deg
    X_GH = RigidTransform(RollPitchYaw(math.radians(20), 0.3, 0.2), [0.0, 0.0, 0.25])
    plant.SetFreeBodyPose(plant_context, bodies[0], X_WG @ X_GH)
    rng = np.random.default_rng(3)
    plant.SetVelocities(plant_context, rng.normal(scale=0.3, size=plant.num_velocities()))
    return (
        plant,
        plant_context,
        ground,
        ground.GetMyContextFromRoot(context),
        bodies,
        lengths,
        radii,
    )


def lowest_point_by_hand(X_WB, length, radius, n):
    a = X_WB.rotation().matrix()[:, 2]
    across = -n + (n @ a) * a  # the radial direction pointing most down the normal
    across /= np.linalg.norm(across)
    return X_WB.translation() - 0.5 * length * np.sign(a @ n) * a + radius * across


def test_it_pushes_the_lowest_point_of_each_touching_module_and_no_other(pressed_loop):
    plant, pc, ground, gc, bodies, lengths, radii = pressed_loop
    n = X_WG.rotation().matrix()[:, 2]
    forces = ground.GetOutputPort("spatial_forces").Eval(gc)
    depth = ground.GetOutputPort("penetration").Eval(gc)
    pushed = {int(f.body_index): f for f in forces}
    touching = 0
    for k, body in enumerate(bodies):
        X_WB = plant.EvalBodyPoseInWorld(pc, body)
        p_C = lowest_point_by_hand(X_WB, lengths[k], radii[k], n)
        height = (p_C - X_WG.translation()) @ n
        assert depth[k] == pytest.approx(max(-height, 0.0), abs=1e-12)
        if height < 0:
            touching += 1
            f = pushed[int(body.index())]
            np.testing.assert_allclose(X_WB.multiply(f.p_BoBq_B), p_C, atol=1e-12)
            # the law at that point, with the body point's velocity from Drake
            V = plant.EvalBodySpatialVelocityInWorld(pc, body)
            v_C = V.Shift(p_C - X_WB.translation()).translational()
            R_WG = X_WG.rotation().matrix()
            expected = ground_law(np.array([height]), (v_C @ R_WG)[None, :], PARAMS)[0]
            np.testing.assert_allclose(f.F_Bq_W.translational(), R_WG @ expected, atol=1e-9)
            assert np.all(f.F_Bq_W.rotational() == 0)
        else:
            assert int(body.index()) not in pushed
    assert 2 <= touching < len(bodies)  # the case tests both kinds


def test_the_module_summary_is_the_sum_of_the_forces_it_applies(pressed_loop):
    plant, pc, ground, gc, bodies, *_ = pressed_loop
    n = X_WG.rotation().matrix()[:, 2]
    L = layout(len(bodies))
    out = ground.GetOutputPort("module_forces").Eval(gc)
    assert len(out) == L["SIZE"] == contact_forces.SIZE  # the layout Drake's contact uses
    for key in ("FN", "FT", "FORCE", "MOMENT", "COP"):
        assert L[key] == getattr(contact_forces, key)
    fn, ft = np.zeros(len(bodies)), np.zeros(len(bodies))
    total, moment, weighted = np.zeros(3), np.zeros(3), np.zeros(3)
    index = {int(b.index()): k for k, b in enumerate(bodies)}
    for f in ground.GetOutputPort("spatial_forces").Eval(gc):
        k = index[int(f.body_index)]
        X_WB = plant.EvalBodyPoseInWorld(pc, bodies[k])
        p = X_WB.multiply(f.p_BoBq_B)
        F = f.F_Bq_W.translational()
        fn[k] = F @ n
        ft[k] = np.linalg.norm(F - (F @ n) * n)
        total += F
        moment += np.cross(p, F)
        weighted += fn[k] * p
    np.testing.assert_allclose(out[L["FN"]], fn, atol=1e-9)
    np.testing.assert_allclose(out[L["FT"]], ft, atol=1e-9)
    np.testing.assert_allclose(out[L["FORCE"]], total, atol=1e-9)
    np.testing.assert_allclose(out[L["MOMENT"]], moment, atol=1e-9)
    np.testing.assert_allclose(out[L["COP"]], weighted / fn.sum(), atol=1e-12)
    assert fn.sum() > 1.0 and ft.max() > 0.1  # pressed and sliding: every part is exercised


def test_off_the_ground_there_is_no_force_and_no_centre_of_pressure(pressed_loop):
    plant, pc, ground, gc, bodies, *_ = pressed_loop
    X = plant.EvalBodyPoseInWorld(pc, bodies[0])
    plant.SetFreeBodyPose(
        pc, bodies[0], RigidTransform(X.rotation(), X.translation() + [0, 0, 5.0])
    )
    try:
        assert len(ground.GetOutputPort("spatial_forces").Eval(gc)) == 0
        np.testing.assert_array_equal(ground.GetOutputPort("module_forces").Eval(gc), 0.0)
    finally:
        plant.SetFreeBodyPose(pc, bodies[0], X)


def test_a_light_touch_has_its_centre_of_pressure_at_the_touching_point(pressed_loop):
    """The loop at rest, lowered so that only its lowest module reaches 1 um into the
    plane: a normal force well below 1 N, and the centre of pressure at that module's
    lowest point (found by hand), as for any force."""
    plant, pc, ground, gc, bodies, lengths, radii = pressed_loop
    n = X_WG.rotation().matrix()[:, 2]
    X, v = plant.EvalBodyPoseInWorld(pc, bodies[0]), plant.GetVelocities(pc)

    def lowest():
        heights = []
        for k, body in enumerate(bodies):
            p_C = lowest_point_by_hand(plant.EvalBodyPoseInWorld(pc, body), lengths[k], radii[k], n)
            heights.append(((p_C - X_WG.translation()) @ n, p_C))
        return sorted(heights, key=lambda h: h[0])

    try:
        plant.SetVelocities(pc, np.zeros(plant.num_velocities()))
        height = lowest()[0][0]
        plant.SetFreeBodyPose(
            pc, bodies[0], RigidTransform(X.rotation(), X.translation() - (height + 1e-6) * n)
        )
        (first, p_C), (second, _) = lowest()[:2]
        assert first == pytest.approx(-1e-6, abs=1e-12) and second > 0  # one module touches
        out = ground.GetOutputPort("module_forces").Eval(gc)
        L = layout(len(bodies))
        assert 0 < out[L["FN"]].sum() < 1.0
        np.testing.assert_allclose(out[L["COP"]], p_C, atol=1e-12)
    finally:
        plant.SetFreeBodyPose(pc, bodies[0], X)
        plant.SetVelocities(pc, v)


def test_spring_energy_is_the_work_of_the_normal_force_without_a_ramp():
    bare = type(PARAMS)(**{**PARAMS.__dict__, "transition_width": 0.0})
    depths = np.array([0.0, 2e-3, 5e-3, -1e-3])  # the last is above the plane: no energy
    d = np.linspace(0.0, depths.max(), 20001)
    fz = ground_law(-d, np.zeros((len(d), 3)), bare)[:, 2]
    work = [np.trapezoid(fz[d <= x], d[d <= x]) if x > 0 else 0.0 for x in depths]
    assert ground_spring_energy(depths, bare) == pytest.approx(sum(work), rel=1e-6)


def test_creep_has_no_bound_at_or_beyond_the_friction_angle():
    friction_angle = math.degrees(math.atan(PARAMS.mu_s))
    assert creep_speed_bound(friction_angle + 1.0, PARAMS) == math.inf
    assert creep_speed_bound(min(89.0, friction_angle * 1.5), PARAMS) == math.inf
    assert math.isfinite(creep_speed_bound(friction_angle - 1.0, PARAMS))
