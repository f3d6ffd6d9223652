"""The observers' geometry on a wrench, from constructions whose answer is known: the
centre of pressure of forces placed at chosen points of an offset, inclined plane, and
the module nearest a point placed on, inside or beyond a chosen shell."""

import math

import numpy as np
import pytest
from pydrake.common.value import Value
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, ExternallyAppliedSpatialForce_
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, LogVectorOutput
from scipy.spatial import cKDTree

from cobra_drake.config import ModelConfig, ObserverConfig
from cobra_drake.errors import ConfigError
from cobra_drake.robot.model import MODEL_URL, PACKAGE_XML, modules
from cobra_drake.robot.plant import cobra_parts, latch_frames, make_plant
from cobra_drake.robot.posture import hexagon_posture
from cobra_drake.systems.centroidal_observer import (
    COP,
    FORCE,
    MODULE,
    CentroidalMomentumObserver,
    center_of_pressure,
    nearest_module,
)
from cobra_drake.systems.generalized_observer import GeneralizedMomentumObserver
from cobra_drake.systems.residual_observer import residuals_after_run

X_WG = RigidTransform(RotationMatrix.MakeYRotation(math.radians(15.0)), [0.4, -0.3, 0.2])
R, O = X_WG.rotation().matrix(), X_WG.translation()
RNG = np.random.default_rng(11)


def plane_point(x, y):
    return O + x * R[:, 0] + y * R[:, 1]


def test_two_forces_on_the_plane_act_at_their_normal_weighted_mean():
    points = [plane_point(0.3, -0.1), plane_point(-0.2, 0.25)]
    forces = [R @ [1.0, -2.0, 30.0], R @ [-3.0, 0.5, 10.0]]
    p_cm = np.array([1.0, 2.0, 0.7])  # anywhere: the moment is taken about it
    force = sum(forces)
    moment = sum(np.cross(p - p_cm, f) for p, f in zip(points, forces))
    expected = (30.0 * points[0] + 10.0 * points[1]) / 40.0
    cop = center_of_pressure(force, moment, p_cm, X_WG, threshold=2.0)[0]
    np.testing.assert_allclose(cop, expected, atol=1e-12)


def test_a_moment_about_the_normal_does_not_move_it():
    point = plane_point(0.1, 0.2)
    f = R @ [0.0, 0.0, 20.0]
    p_cm = np.array([0.0, 0.0, 1.0])
    twist = 3.0 * R[:, 2]  # friction's torque about the plane normal
    cop = center_of_pressure(f, np.cross(point - p_cm, f) + twist, p_cm, X_WG, 2.0)[0]
    np.testing.assert_allclose(cop, point, atol=1e-12)


def test_below_the_threshold_there_is_no_point_and_at_it_there_is():
    f = np.array([R @ [0, 0, 1.999], R @ [0, 0, 2.0], R @ [0, 0, -5.0]])
    moment = np.zeros((3, 3))
    p_cm = np.tile(O, (3, 1))
    cop = center_of_pressure(f, moment, p_cm, X_WG, threshold=2.0)
    assert np.isnan(cop[0]).all() and np.isnan(cop[2]).all()
    np.testing.assert_allclose(cop[1], O, atol=1e-12)


def shells():
    """Three modules: along x at the origin, along y at (1, 0, 0), along z at (0, 1, 0)."""
    positions = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 1.0, 0]])
    axes = np.array([[1.0, 0, 0], [0.0, 1, 0], [0.0, 0, 1]])
    half_lengths = np.array([0.1, 0.2, 0.15])
    radii = np.array([0.05, 0.04, 0.06])
    return positions, axes, half_lengths, radii


def ask(points):
    positions, axes, half_lengths, radii = shells()
    n = len(points)
    return nearest_module(
        np.array(points),
        np.tile(positions, (n, 1, 1)),
        np.tile(axes, (n, 1, 1)),
        half_lengths,
        radii,
    )


def test_points_on_inside_and_beyond_a_shell_belong_to_it():
    assert ask([[0.05, 0.0, -0.05]]).tolist() == [1]  # on module 1's side surface
    assert ask([[1.0, 0.0, 0.0]]).tolist() == [2]  # module 2's centre, inside
    assert ask([[0.0, 1.0, 0.4]]).tolist() == [3]  # beyond module 3's end face
    assert ask([[np.nan, 0, 0]]).tolist() == [0]  # no contact point, no module


def test_a_point_between_two_shells_goes_to_the_nearer_surface_not_centre():
    # 0.55 m along x: 0.45 beyond module 1's end face, 0.41 from module 2's side
    # (radius 0.04 about its axis through x = 1), so module 2 although its centre is
    # 0.45 away and module 1's 0.55.
    assert ask([[0.55, 0.0, 0.0]]).tolist() == [2]
    # beyond module 1's end, off its axis: the gap is the hypotenuse of the radial and
    # axial excesses; module 3's side is farther
    assert ask([[0.25, 0.2, 0.0]]).tolist() == [1]


def test_inside_a_shell_the_deepest_wins():
    """Two shells overlapping: a point inside both belongs to the one it is deeper in."""
    positions = np.array([[0.0, 0, 0], [0.0, 0.05, 0]])
    axes = np.array([[1.0, 0, 0], [1.0, 0, 0]])
    point = np.array([[0.0, 0.04, 0.0]])  # 0.04 off axis 1 (radius 0.06), 0.01 off axis 2
    got = nearest_module(
        point, positions[None], axes[None], np.array([0.2, 0.2]), np.array([0.06, 0.06])
    )
    assert got.tolist() == [2]


@pytest.mark.parametrize("seed", range(3))
def test_the_nearest_module_is_the_brute_force_nearest_surface(seed):
    """Against distances to points sampled densely on each closed cylinder's surface."""
    rng = np.random.default_rng(seed)
    positions, axes, half_lengths, radii = shells()
    points = rng.uniform(-0.3, 1.3, size=(60, 3))
    d = points[:, None, :] - positions
    along = np.einsum("nmk,mk->nm", d, axes)
    off_axis = np.linalg.norm(d - along[..., None] * axes, axis=2)
    inside = ((np.abs(along) <= half_lengths) & (off_axis <= radii)).any(axis=1)
    points = points[~inside]  # inside a shell the deepest wins (the test above)
    surfaces = []
    for c, a, h, r in zip(positions, axes, half_lengths, radii):
        e1 = np.cross(a, [0.3, 0.5, 0.8])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(a, e1)
        phi = np.linspace(0, 2 * np.pi, 180, endpoint=False)
        rim = np.outer(np.cos(phi), e1) + np.outer(np.sin(phi), e2)
        side = [c + s * a + r * rim for s in np.linspace(-h, h, 60)]
        caps = [c + s * a + rr * rim for s in (-h, h) for rr in np.linspace(0, r, 20)]
        surfaces.append(np.concatenate(side + caps))
    distance = np.array(
        [[np.min(np.linalg.norm(surf - p, axis=1)) for surf in surfaces] for p in points]
    )
    got = ask(points.tolist())
    best = distance.argmin(axis=1) + 1
    clear = np.sort(distance, axis=1)[:, 1] - distance.min(axis=1) > 0.02  # not a near tie
    assert clear.sum() > 20
    np.testing.assert_array_equal(got[clear], best[clear])


@pytest.mark.parametrize(
    "time_step, rate, discrete",
    [
        (1e-3, 1000.0, True),
        (2.0, 0.5, True),
        (1e-3, 500.0, False),
        (1e-3, 1500.0, False),
        (0.0, 1000.0, False),
    ],
)
def test_the_discrete_form_is_used_exactly_when_it_samples_once_per_plant_step(
    time_step, rate, discrete
):
    """The discrete form measures the balance the plant integrates over one of its steps:
    it applies only when the observer's period is the plant's step."""

    robot = make_plant()
    shapes = [(m.length, m.diameter / 2) for m in modules(ModelConfig())]
    cm = CentroidalMomentumObserver(
        robot.plant, robot.instance, X_WG, shapes, 300.0, rate, time_step=time_step
    )
    gm = GeneralizedMomentumObserver(robot.plant, 300.0, rate, time_step)
    assert cm.discrete_form is discrete and gm.discrete_form is discrete


@pytest.mark.parametrize("rate", [1.0, 1000.0])
def test_without_a_time_step_the_observers_are_continuous_at_any_rate(rate):
    """No time step given is a continuous plant's observer: the continuous form, also at
    1 Hz, the one rate a 1 s plant step would match."""
    robot = make_plant()
    shapes = [(m.length, m.diameter / 2) for m in modules(ModelConfig())]
    cm = CentroidalMomentumObserver(robot.plant, robot.instance, X_WG, shapes, 300.0, rate)
    gm = GeneralizedMomentumObserver(robot.plant, 300.0, rate)
    assert not cm.discrete_form and not gm.discrete_form


def test_two_robots_in_one_plant_each_observer_recovers_its_own_force():
    """Two COBRAs falling side by side in one discrete plant (the second's velocities
    come after the first's 17), a different constant force on a module of each: the
    discrete-form observer of each robot recovers the force on its own robot."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    parser.package_map().AddPackageXml(str(PACKAGE_XML))
    robots = [parser.AddModels(url=MODEL_URL)[0] for _ in range(2)]
    plant.Finalize()
    starts = [
        plant.GetUniqueFloatingBaseBodyOrThrow(r).floating_velocities_start_in_v() for r in robots
    ]
    assert starts == [0, 17]
    shapes = [(m.length, m.diameter / 2) for m in modules(ModelConfig())]
    pushes = [("L05", [4.0, -3.0, 6.0]), ("L03", [-2.0, 5.0, 1.0])]
    applied, logs = [], []
    for robot, (module, force) in zip(robots, pushes):
        f = ExternallyAppliedSpatialForce_[float]()
        f.body_index = plant.GetBodyByName(module, robot).index()
        f.p_BoBq_B = np.zeros(3)
        f.F_Bq_W = SpatialForce(np.zeros(3), np.array(force))
        applied.append(f)
        cm = builder.AddSystem(
            CentroidalMomentumObserver(plant, robot, X_WG, shapes, 3000.0, 1000.0, time_step=1e-3)
        )
        assert cm.discrete_form
        builder.Connect(plant.get_state_output_port(), cm.GetInputPort("state"))
        logs.append(LogVectorOutput(cm.GetOutputPort("contact_wrench"), builder, 1e-3))
    source = builder.AddSystem(ConstantValueSource(Value(applied)))
    builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.get_actuation_input_port().FixValue(plant_context, np.zeros(plant.num_actuators()))
    second = plant.GetUniqueFloatingBaseBodyOrThrow(robots[1])
    plant.SetFreeBodyPose(plant_context, second, RigidTransform([5.0, 0.0, 0.0]))
    simulator.AdvanceTo(0.03)
    for log, (_, force) in zip(logs, pushes):
        data = log.FindLog(context)
        settled = data.sample_times() > 0.01  # the filter's transient e^-30
        est = data.data()[FORCE][:, settled].T
        np.testing.assert_allclose(est, np.tile(force, (len(est), 1)), rtol=0, atol=1e-6 * 8)


def test_after_the_run_needs_the_discrete_form_and_says_so():
    """The after-run arithmetic is the discrete form's; a continuous-form observer refuses
    it in one line naming the method."""
    robot = make_plant()
    shapes = [(m.length, m.diameter / 2) for m in modules(ModelConfig())]
    cm = CentroidalMomentumObserver(robot.plant, robot.instance, X_WG, shapes, 300.0, 1000.0)
    gm = GeneralizedMomentumObserver(robot.plant, 300.0, 1000.0)
    assert not cm.discrete_form and not gm.discrete_form
    nx = robot.plant.num_positions() + robot.plant.num_velocities()
    times, states = np.array([0.0, 1e-3]), np.zeros((2, nx))
    with pytest.raises(
        ValueError, match=r"^wrench_after_run: the observer is not in its discrete form$"
    ):
        cm.wrench_after_run(times, states)
    with pytest.raises(
        ValueError, match=r"^force_after_run: the observer is not in its discrete form$"
    ):
        gm.force_after_run(times, states, np.zeros((2, robot.plant.num_actuators())))


@pytest.mark.parametrize("threshold, ok", [(0.5, True), (1e-6, True), (0.0, False), (-1.0, False)])
def test_the_contact_threshold_must_be_a_positive_force(threshold, ok):

    robot = make_plant()
    shapes = [(m.length, m.diameter / 2) for m in modules(ModelConfig())]

    def build():
        return CentroidalMomentumObserver(
            robot.plant, robot.instance, X_WG, shapes, 300.0, 1000.0, threshold
        )

    if ok:
        build()
    else:
        with pytest.raises(ConfigError, match="contact_threshold"):
            build()


def test_the_observers_shells_ports_and_defaults_are_the_models_and_the_configs():

    robot = make_plant()
    mods = modules(ModelConfig())
    shapes = [(m.length, m.diameter / 2) for m in mods]
    cm = CentroidalMomentumObserver(robot.plant, robot.instance, X_WG, shapes, 300.0, 1000.0)
    np.testing.assert_array_equal(cm.half_lengths, [m.length / 2 for m in mods])
    np.testing.assert_array_equal(cm.radii, [m.diameter / 2 for m in mods])
    assert cm.GetOutputPort("center_of_pressure").size() == 3
    assert cm.GetOutputPort("contact_module").size() == 1
    assert cm.GetOutputPort("contact_wrench").size() == 6
    # the system's defaults are the scenario's (the station passes them, a user may not)
    assert cm.contact_threshold == ObserverConfig().contact_threshold
    assert not cm.discrete_form  # no time step given: a continuous plant's observer


def test_the_after_run_filter_is_the_exact_first_order_response_and_holds_on_a_repeat():
    """A constant unknown rate e from t = 0 through r' = K (e - r), r(0) = 0, sampled at
    any steps: r(t) = e (1 - exp(-K t)) exactly (the zero-order hold is exact for a
    constant). A sample repeated at the same time (a log's last row at the end time)
    keeps the value it had."""

    gain = 300.0
    times = np.array([0.0, 0.001, 0.003, 0.003, 0.004, 0.0075, 0.0075, 0.01])
    e = np.array([2.0, -1.0, 0.5])
    external = np.tile(e, (len(times), 1))
    r = residuals_after_run(times, external, gain)
    expected = np.outer(1 - np.exp(-gain * times), e)
    np.testing.assert_allclose(r, expected, rtol=1e-12, atol=1e-15)


def _shell_surface(start, end, radius):
    """Points sampled on the closed cylinder from `start` to `end` (m), about 2 mm apart."""
    axis = end - start
    a = axis / np.linalg.norm(axis)
    e1 = np.cross(a, [0.3, 0.5, 0.8])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    phi = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    rim = np.outer(np.cos(phi), e1) + np.outer(np.sin(phi), e2)
    side = [start + s * axis + radius * rim for s in np.linspace(0, 1, 100)]
    caps = [c + rr * rim for c in (start, end) for rr in np.linspace(0, radius, 25)]
    return np.concatenate(side + caps)


def test_the_estimate_port_puts_a_force_in_the_loop_plane_on_the_nearest_shell():
    """The observer's online `estimate` at the hexagon posture, the loop placed and turned
    away from the world's origin, the ground plane taken as the loop's plane: a normal
    force through a point of the plane near the shells has that point as its centre of
    pressure and, as the contact module, the module whose shell surface is nearest by
    brute force. The shells are placed independently of the observer: each runs between
    the frames Drake puts at its end faces (the joints' frames; the latch's socket on
    L12 and plug on L01, latch_insertion inside its end face)."""
    model = ModelConfig()
    robot = make_plant(model)
    plant, instance = robot.plant, robot.instance
    context = plant.CreateDefaultContext()
    _, joints = cobra_parts(plant, instance)
    for joint, angle in zip(joints, hexagon_posture(model).q):
        joint.set_angle(context, angle)
    base = plant.GetUniqueFloatingBaseBodyOrThrow(instance)
    plant.SetFreeBodyPose(context, base, RigidTransform(RollPitchYaw(0.3, -0.2, 0.5), [3, -2, 1.5]))
    x = plant.GetPositionsAndVelocities(context)
    p_cm = plant.CalcCenterOfMassPositionInWorld(context, [instance])

    def at(frame):
        return frame.CalcPoseInWorld(context).translation()

    socket, plug = latch_frames(plant, instance)
    mods = modules(model)
    ends = [at(j.frame_on_parent()) for j in joints] + [at(socket)]
    starts = [None] + [at(j.frame_on_child()) for j in joints]
    u = (ends[0] - at(plug)) / np.linalg.norm(ends[0] - at(plug))
    starts[0] = at(plug) - model.latch_insertion * u
    for m, a, b in zip(mods, starts, ends):
        assert np.linalg.norm(b - a) == pytest.approx(m.length, abs=1e-9)
    surfaces = [_shell_surface(a, b, m.diameter / 2) for m, a, b in zip(mods, starts, ends)]
    # the loop's plane: through the shells' centres
    centres = np.array([(a + b) / 2 for a, b in zip(starts, ends)])
    _, _, vt = np.linalg.svd(centres - centres.mean(axis=0))
    ground = RigidTransform(RotationMatrix.MakeFromOneVector(vt[2], 2), centres.mean(axis=0))
    R_G, o_G = ground.rotation().matrix(), ground.translation()
    plane = RNG.uniform(-0.5, 0.5, size=(400, 2))
    points = o_G + plane @ R_G[:, :2].T
    distance = np.array([cKDTree(f).query(points)[0] for f in surfaces]).T
    d = np.sort(distance, axis=1)
    # near a shell, not a near tie, not inside one (there the deepest wins)
    clear = (d[:, 0] < 0.05) & (d[:, 1] - d[:, 0] > 0.006) & (d[:, 0] > 0.003)
    inside = [
        (np.abs((p - c) @ (b - a) / np.linalg.norm(b - a)) <= m.length / 2)
        & (np.linalg.norm(np.cross(p - c, (b - a) / np.linalg.norm(b - a))) <= m.diameter / 2)
        for p in points
        for m, a, b, c in zip(mods, starts, ends, centres)
    ]
    clear &= ~np.array(inside).reshape(len(points), len(mods)).any(axis=1)
    assert clear.sum() > 40

    shapes = [(m.length, m.diameter / 2) for m in mods]
    cm = CentroidalMomentumObserver(plant, instance, ground, shapes, 300.0, 1000.0)
    observer_context = cm.CreateDefaultContext()
    cm.GetInputPort("state").FixValue(observer_context, x)
    force = 20.0 * R_G[:, 2]
    got = []
    for point in points[clear]:
        z = np.zeros(observer_context.get_discrete_state(0).size())
        z[1:7] = np.concatenate([force, np.cross(point - p_cm, force)])  # r at t_k = t
        observer_context.get_mutable_discrete_state(0).SetFromVector(z)
        estimate = cm.GetOutputPort("estimate").Eval(observer_context)
        np.testing.assert_allclose(estimate[COP], point, atol=1e-12)
        got.append(estimate[MODULE])
    np.testing.assert_array_equal(got, distance[clear].argmin(axis=1) + 1)
