"""Rough ground on the incline: the layout of cracks, rocks and bumps drawn from a
seed (`terrain_layout`, plain numpy, deterministic), and its geometry in the plant
(`register_terrain`). docs/terrain.md describes the physics and the fields.

Frames: everything is laid out in the ground frame G (x downhill, z the normal, the
origin under the loop's start). Features lie only in the lane, `length` m from `start`
along x and `width` m across: the geometry the loop can reach, nothing far from it.

Representation, the same for point and hydroelastic contact:
- rocks: half-buried ellipsoids or boxes, anchored (rigid, immovable);
- bumps: flattened ellipsoids buried but for a low cap;
- cracks: the ground half-space sinks to the deepest crack's floor and boxes (slabs)
  form the surface between the cracks, with a floor box in each shallower crack (a
  half-space cannot be carved).
Under hydroelastic contact every terrain shape is compliant (the robot's shells are
rigid): a compliant box or ellipsoid against a rigid mesh is a supported pair.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, Ellipsoid
from pydrake.math import RigidTransform, RotationMatrix

from cobra_drake.config import ContactConfig, TerrainConfig
from cobra_drake.config.schema import Spread
from cobra_drake.robot.plant import feature_properties

# Kinds of terrain geometry (the terrain's contact forces are summed per kind).
PLANE, ROCK, CRACK, BUMP = range(4)
KINDS = ("plane", "rock", "crack", "bump")
SLAB_THICKNESS = 0.5  # m, the boxes between cracks (below them the half-space)
ROCK_COLOR = np.array([0.45, 0.43, 0.4, 1.0])
BUMP_COLOR = np.array([0.6, 0.55, 0.45, 1.0])
CRACK_COLOR = np.array([0.12, 0.1, 0.08, 1.0])


@dataclass
class Feature:
    """One piece of terrain geometry: `shape` "ellipsoid" (semi-axes `half`) or "box"
    (half-sizes `half`), centred at `centre` (m, ground frame) and turned `yaw` rad
    about the normal."""

    kind: int
    shape: str
    half: tuple[float, float, float]
    centre: tuple[float, float, float]
    yaw: float = 0.0

    def top(self) -> float:
        """Height (m) of its highest point above the ground plane."""
        return self.centre[2] + self.half[2]

    def pose(self) -> RigidTransform:
        """X_GF."""
        return RigidTransform(RotationMatrix.MakeZRotation(self.yaw), list(self.centre))


@dataclass
class TerrainLayout:
    """The terrain's features and cracks (ground frame; m)."""

    rocks: list[Feature] = field(default_factory=list)
    bumps: list[Feature] = field(default_factory=list)
    slabs: list[Feature] = field(default_factory=list)  # the surface between cracks
    floors: list[Feature] = field(default_factory=list)  # in the shallower cracks
    cracks: list[tuple[float, float, float]] = field(default_factory=list)  # (x0, x1, depth)
    floor_depth: float = 0.0  # m below the plane of the half-space's surface

    def features(self) -> list[Feature]:
        return self.rocks + self.bumps + self.slabs + self.floors


def draw(spread: Spread, rng: np.random.Generator, n: int | None = None):
    """`n` draws (or one) of a Spread (config/schema.py)."""
    m, s = spread.mean, spread.spread
    if spread.law == "fixed":
        out = np.full(n, m) if n is not None else m
    elif spread.law == "uniform":
        out = rng.uniform(m - s, m + s, n)
    elif spread.law == "lognormal":  # mean m, coefficient of variation s
        sigma = math.sqrt(math.log1p(s * s))
        out = rng.lognormal(math.log(m) - 0.5 * sigma * sigma, sigma, n)
    else:  # exponential
        out = rng.exponential(m, n)
    return out if n is not None else float(out)


def terrain_layout(terrain: TerrainConfig) -> TerrainLayout:
    """The features `terrain` describes, drawn from its seed: the same seed gives the
    same layout. Each feature family draws from its own stream, so turning one on does
    not move the others."""
    layout = TerrainLayout()
    x0, x1, w = terrain.start, terrain.start + terrain.length, terrain.width
    streams = np.random.SeedSequence(terrain.seed).spawn(3)
    rocks, bumps, cracks = (terrain.rocks, terrain.bumps, terrain.cracks)
    if rocks.density > 0:
        rng = np.random.default_rng(streams[0])
        n = rng.poisson(rocks.density * terrain.length * w)
        x = rng.uniform(x0, x1, n)
        y = rng.uniform(-w / 2, w / 2, n)
        size = draw(rocks.size, rng, n)
        elongation = rng.uniform(0.6, 1.0, n)  # the shorter horizontal axis / the longer
        yaw = rng.uniform(0.0, math.pi, n)
        keep = np.hypot(x, y) >= rocks.clear_start
        kept: list[int] = []
        for k in np.flatnonzero(keep):
            # A rock overlapping one already laid is dropped: rocks lie apart.
            if kept:
                j = np.asarray(kept)
                if np.any(np.hypot(x[j] - x[k], y[j] - y[k]) < 0.5 * (size[j] + size[k])):
                    continue
            kept.append(k)
            a = 0.5 * size[k]
            c = 0.5 * rocks.height_ratio * size[k]
            centre = (float(x[k]), float(y[k]), c * (1.0 - 2.0 * rocks.buried))
            half = (a, a * float(elongation[k]), c)
            layout.rocks.append(Feature(ROCK, rocks.shape, half, centre, float(yaw[k])))
    if bumps.height_rms > 0:
        rng = np.random.default_rng(streams[1])
        cell = bumps.correlation_length
        xs = np.arange(x0 + cell / 2, x1, cell)
        ys = np.arange(-w / 2 + cell / 2, w / 2, cell)
        gx, gy = (g.ravel() for g in np.meshgrid(xs, ys, indexing="ij"))
        jitter = rng.uniform(-cell / 4, cell / 4, (2, gx.size))
        height = np.abs(rng.normal(0.0, bumps.height_rms, gx.size))  # half-normal: RMS
        for cx, cy, h in zip(gx + jitter[0], gy + jitter[1], height):
            if h < 1e-3:  # below a millimetre: no mound
                continue
            # Semi-axes (A, A, 4h) centred 3h below: a cap h high, cell / 2 in radius,
            # its rim sloping at atan(3.5 h / A).
            c = 4.0 * h
            a = (cell / 2) / math.sqrt(1.0 - (1.0 - h / c) ** 2)
            layout.bumps.append(Feature(BUMP, "ellipsoid", (a, a, c), (cx, cy, h - c)))
    if cracks.enabled:
        rng = np.random.default_rng(streams[2])
        x = cracks.first
        while x < x1:
            width, depth = draw(cracks.width, rng), draw(cracks.depth, rng)
            layout.cracks.append((x, x + width, depth))
            x += width + draw(cracks.spacing, rng)
        layout.floor_depth = max(d for _, _, d in layout.cracks)
        edges = [x0] + [e for a, b, _ in layout.cracks for e in (a, b)] + [x1]
        for a, b in zip(edges[::2], edges[1::2]):
            if b > a:
                layout.slabs.append(
                    Feature(
                        PLANE,
                        "box",
                        ((b - a) / 2, w / 2, SLAB_THICKNESS / 2),
                        ((a + b) / 2, 0.0, -SLAB_THICKNESS / 2),
                    )
                )
        bottom = layout.floor_depth + 0.05
        for a, b, d in layout.cracks:
            if d < layout.floor_depth:
                layout.floors.append(
                    Feature(
                        CRACK,
                        "box",
                        ((b - a) / 2, w / 2, (bottom - d) / 2),
                        ((a + b) / 2, 0.0, -(d + bottom) / 2),
                    )
                )
    return layout


def _shape(feature: Feature):
    a, b, c = feature.half
    return Ellipsoid(a, b, c) if feature.shape == "ellipsoid" else Box(2 * a, 2 * b, 2 * c)


COLORS = {PLANE: None, ROCK: ROCK_COLOR, CRACK: CRACK_COLOR, BUMP: BUMP_COLOR}


def register_terrain(plant, X_WG: RigidTransform, layout: TerrainLayout, contact: ContactConfig):
    """Registers the layout's collision geometry (with the ground's materials; compliant
    for hydroelastic contact) and visuals on the world body. Call before Finalize.
    Returns {GeometryId: kind} of the collision geometries."""
    world = plant.world_body()
    kinds = {}
    names = {PLANE: "slab", ROCK: "rock", CRACK: "crack_floor", BUMP: "bump"}
    for k, feature in enumerate(layout.features()):
        shape = _shape(feature)
        X_WF = X_WG @ feature.pose()
        # Coarse: a fine compliant ellipsoid costs seconds to build (docs/terrain.md).
        hint = max(feature.half) / 2
        name = f"terrain_{names[feature.kind]}_{k}"
        gid = plant.RegisterCollisionGeometry(
            world, X_WF, shape, name, feature_properties(contact, hint)
        )
        kinds[gid] = feature.kind
        if COLORS[feature.kind] is not None:
            plant.RegisterVisualGeometry(world, X_WF, shape, name, COLORS[feature.kind])
    # The ground's drawn box covers the plane: draw each crack's opening on it, dark.
    for k, (a, b, _) in enumerate(layout.cracks):
        plant.RegisterVisualGeometry(
            world,
            X_WG @ RigidTransform([(a + b) / 2, 0.0, 0.001]),
            Box(b - a, layout_width(layout), 0.001),
            f"terrain_crack_{k}",
            CRACK_COLOR,
        )
    return kinds


def layout_width(layout: TerrainLayout) -> float:
    """The lane's width (m), from its slabs (cracks span the lane)."""
    return 2 * layout.slabs[0].half[1] if layout.slabs else 0.0
