"""The kick analysis' settings and geometry: every resting side, the lever arm's shell
extents and the settings' limits.

The bases: the shells' extents from SceneGraph's own collision cylinders, sampled on
their rims (not the analysis' reach formula); the hexagon's sides from the module
order (side s is L(2s), L(2s+1); side 6 the latch, L12 and L1); the limits as the
analysis' docs state them (t0 >= 0, duration > 0, dt in (0, duration/10], side 1..6).
"""

import dataclasses as dc
import functools
import math

import numpy as np
import pytest
from pydrake.geometry import Cylinder
from pydrake.systems.framework import DiagramBuilder

from cobra_drake.analysis.energy import cobra
from cobra_drake.analysis.kick import KickSettings, kick_analysis, make_loop, validate
from cobra_drake.errors import ConfigError
from cobra_drake.robot.plant import cobra_parts, make_plant


@functools.cache
def shells_at_kick_pose():
    """(centre, axis, half length, radius) of every module's collision cylinder at the
    kick analysis' posture, head frame at the origin (as the analysis poses it)."""
    c = cobra()
    builder = DiagramBuilder()
    robot = make_plant(builder=builder)
    plant, instance = robot.plant, robot.instance
    inspector = robot.scene_graph.model_inspector()
    context = plant.CreateDefaultContext()
    bodies, joints = cobra_parts(plant, instance)
    for joint, q in zip(joints, c.posture):
        joint.set_angle(context, float(q))
    X_WH = plant.EvalBodyPoseInWorld(context, bodies[0])
    shells = []
    for body in bodies:
        (geometry,) = [
            g
            for g in plant.GetCollisionGeometriesForBody(body)
            if isinstance(inspector.GetShape(g), Cylinder)
        ]
        shape = inspector.GetShape(geometry)
        X_HG = (
            X_WH.inverse()
            @ plant.EvalBodyPoseInWorld(context, body)
            @ inspector.GetPoseInFrame(geometry)
        )
        shells.append(
            (X_HG.translation(), X_HG.rotation().matrix()[:, 2], shape.length() / 2, shape.radius())
        )
    return shells


def rim_extent(shells, origin, direction, n=3600):
    """Largest (p - origin) . direction over the shells' two rim circles (a cylinder's
    extreme point along any direction lies on a rim)."""
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    best = -np.inf
    for centre, axis, half, radius in shells:
        e1 = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        ring = radius * (np.outer(np.cos(phi), e1) + np.outer(np.sin(phi), e2))
        for end in (-half, half):
            points = centre + end * axis + ring
            best = max(best, float(np.max((points - origin) @ direction)))
    return best


@pytest.mark.parametrize("side", [1, 3, 6])
def test_lever_extents_are_the_shells_extents(side):
    loop = make_loop(resting_side=side)
    shells = shells_at_kick_pose()
    up = loop.R_WH0[2]
    assert loop.top == pytest.approx(rim_extent(shells, loop.com_H, up), abs=1e-6)
    assert loop.bottom == pytest.approx(rim_extent(shells, loop.com_H, -up), abs=1e-6)


# module indices (0-based) of each side: L2-L3, L4-L5, ..., L10-L11, L12-L1 (the latch)
SIDES = {1: (1, 2), 2: (3, 4), 3: (5, 6), 4: (7, 8), 5: (9, 10), 6: (11, 0)}


@pytest.mark.parametrize("side", sorted(SIDES))
def test_each_resting_side_lies_flat_at_the_bottom(side):
    """The side the analysis rests the loop on is that side's two modules, lowest of all
    and lying along the ground. "Up" is taken through the CoM, which the paper's uneven
    hexagon puts off each side's bisector: by a fraction of a degree for the body sides,
    by about 3 deg for the latch side, whose head (0.175 m) and tail overlap in the
    latch; a neighbouring module in place of one of the side's tilts it by over 15 deg."""
    loop = make_loop(resting_side=side)
    shells = shells_at_kick_pose()
    up = loop.R_WH0[2]
    heights = [float((centre - loop.com_H) @ up) for centre, *_ in shells]
    assert set(np.argsort(heights)[:2]) == set(SIDES[side])
    flat_within = 4.0 if side == 6 else 1.0  # deg
    for m in SIDES[side]:
        assert abs(shells[m][1] @ up) < math.sin(math.radians(flat_within))


VALID = KickSettings()


@pytest.mark.parametrize(
    "changes",
    [
        {"t0": 0.0},
        {"t0": 0.5, "duration": 1.0},
        {"duration": 0.5, "dt": 0.05},  # dt exactly duration / 10
        {"dt": 1e-6},
        {"resting_side": 1},
        {"resting_side": 6},
        {"lever": "contact"},
        {"tilt_about": "vertical"},
    ],
)
def test_settings_at_their_limits_are_accepted(changes):
    validate(dc.replace(VALID, **changes))


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"t0": -1e-9}, "t0 (--t0)"),
        ({"duration": 0.0}, "duration (--duration)"),
        ({"dt": 0.0}, "dt (--dt)"),
        ({"duration": 0.5, "dt": 0.0500001}, "dt (--dt)"),
        ({"resting_side": 0}, "resting_side (--resting-side)"),
        ({"resting_side": 7}, "resting_side (--resting-side)"),
        ({"resting_side": 2.5}, "resting_side (--resting-side)"),
        ({"lever": "tip"}, "lever (--lever)"),
        ({"tilt_about": "sideways"}, "tilt_about (--tilt-about)"),
    ],
)
def test_settings_beyond_their_limits_name_the_argument(changes, field):
    with pytest.raises(ConfigError) as error:
        validate(dc.replace(VALID, **changes))
    message = str(error.value)
    assert message.startswith(field) and "\n" not in message
    if "lever" in changes:
        assert "com, contact" in message
    if "tilt_about" in changes:
        assert "travel, vertical" in message


def test_the_table_starts_at_zero_and_ends_at_the_duration():
    s = dc.replace(VALID, k=[5.0], duration=1.0, t0=0.5, dt=0.01)
    t = kick_analysis(s).table.t.to_numpy()
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.0) and len(t) == 101
    np.testing.assert_allclose(np.diff(t), 0.01, rtol=1e-9)


def test_the_sigmoids_derivative_peaks_are_its_numerical_ones():
    """theta = tilt / (1 + exp(-k (t - t0))): max theta' = tilt k / 4 and max |theta''|
    = tilt k^2 / (6 sqrt 3), against central differences on a fine grid."""
    from cobra_drake.analysis.kick import sigmoid_derivative_peaks

    for k, tilt in ((5.0, 0.02), (40.0, 0.3)):
        t = np.linspace(-12 / k, 12 / k, 400001)
        theta = tilt / (1 + np.exp(-k * t))
        d1 = np.gradient(theta, t)
        d2 = np.gradient(d1, t)
        rate, accel = sigmoid_derivative_peaks(k, tilt)
        assert rate == pytest.approx(d1.max(), rel=1e-6)
        assert accel == pytest.approx(np.abs(d2).max(), rel=1e-5)


@pytest.mark.parametrize("k, t0, duration", [(5.0, None, None), (20.0, 0.3, 0.6)])
def test_the_reported_peak_is_the_moments_maximum_not_the_grids(k, t0, duration):
    """On a coarse 10 ms grid the peak is refined to the maximum of |M(t)|, as a bounded
    scalar optimizer finds it (to 1e-6 s and 1e-10 of the moment), also for a tilt whose
    peak comes within the first second."""
    from scipy.optimize import minimize_scalar

    s = dc.replace(VALID, k=[k], dt=0.01)
    if t0 is not None:
        s = dc.replace(s, t0=t0, duration=duration)
    result = kick_analysis(s)
    row = result.summary["per_k"][0]
    args = (k, s.spin, math.radians(s.tilt_deg), s.t0)

    def minus_moment(t):
        return -float(np.linalg.norm(result.function(t, *args)["moment"][:, 0]))

    best = minimize_scalar(
        minus_moment,
        bounds=(row["t_peak"] - 0.02, row["t_peak"] + 0.02),
        method="bounded",
        options={"xatol": 1e-12},
    )
    assert abs(row["t_peak"] - best.x) < 1e-6
    assert row["peak_moment"] == pytest.approx(-best.fun, rel=1e-10)
    assert result.table.moment.max() < row["peak_moment"] * (1 - 1e-7)  # the grid misses it


@pytest.mark.parametrize("t0, spin_sign, edge", [(1.0, 1, "end"), (0.0, -1, "start")])
def test_a_peak_beyond_the_window_is_reported_at_its_edge(t0, spin_sign, edge):
    """The window is [0, duration]: where |M| keeps growing past an edge, the reported
    peak is the maximum over the window, at that edge (on a dense grid of the window
    including both edges). Past the end: the sigmoid's inflection t0 = 1 s after a
    0.5 s window. Before the start: t0 = 0 with the spin reversed, where the moment's
    maximum comes just before the inflection."""
    s = dc.replace(VALID, k=[5.0], t0=t0, duration=0.5, dt=0.01, spin=spin_sign * VALID.spin)
    result = kick_analysis(s)
    row = result.summary["per_k"][0]
    args = (5.0, s.spin, math.radians(s.tilt_deg), s.t0)
    t = np.linspace(0.0, s.duration, 50001)
    m = np.linalg.norm(result.function(t, *args)["moment"], axis=0)
    outside = s.duration + 0.01 if edge == "end" else -0.01
    assert np.linalg.norm(result.function(outside, *args)["moment"]) > m.max()  # grows past it
    assert row["t_peak"] == (s.duration if edge == "end" else 0.0) == t[m.argmax()]
    assert row["peak_moment"] == pytest.approx(m.max(), rel=1e-12)


def test_the_gyroscopic_estimate_is_the_peak_force_where_spin_dominates():
    """For a slow tilt (k = 0.5 /s at 10 rad/s, far below k* = sqrt 2 spin I_n / I_e)
    the whole kick is the gyroscopic spin I_n max(theta') over the lever arm, within the
    3 % by which the hexagon's unequal in-plane moments move it (as in test_kick)."""
    row = kick_analysis(dc.replace(VALID, k=[0.5], spin=10.0)).summary["per_k"][0]
    assert row["gyroscopic_estimate_force"] == pytest.approx(row["peak_force"], rel=0.03)
