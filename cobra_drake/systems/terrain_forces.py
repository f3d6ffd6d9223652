"""The ground's contact force on the robot split by terrain feature: plane, rock,
crack, bump (robot/terrain.py)."""

from __future__ import annotations

import bisect
import math

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import LeafSystem

from cobra_drake.robot.terrain import CRACK, KINDS, PLANE, ROCK

# Layout of the output vector, for each of the kinds (plane, rock, crack, bump).
N_KINDS = len(KINDS)
FORCE = slice(0, N_KINDS)  # |contact force| on the robot from that kind's geometry, N
COUNT = slice(N_KINDS, 2 * N_KINDS)  # number of contacts (points or surfaces)
ROCK_HEIGHT = 2 * N_KINDS  # highest rock contact point above the ground plane, m (0: none)
SIZE = 2 * N_KINDS + 1
CRACK_MARGIN = 0.01  # m: a ground contact this close to a crack's opening is the crack's


class TerrainContactForces(LeafSystem):
    """Input `contact_results` (ContactResults); output `terrain_forces` (layout
    above). `kinds` maps the terrain's collision GeometryIds to their kind; any other
    geometry the robot touches is the ground (half-space or slab), counted as a crack's
    when the contact point lies over a crack's opening (`cracks`: (x0, x1, depth) m in
    the ground frame `X_WG`, within CRACK_MARGIN), else as the plane's. `robot_ids` are
    the robot's collision geometries."""

    def __init__(self, kinds: dict, robot_ids, cracks, X_WG):
        super().__init__()
        self._kinds = dict(kinds)
        self._robot = set(robot_ids)
        spans = sorted((a - CRACK_MARGIN, b + CRACK_MARGIN) for a, b, _ in cracks)
        self._starts = [a for a, _ in spans]
        self._ends = [b for _, b in spans]
        R = X_WG.rotation().matrix()
        self._x_G = [float(c) for c in R[:, 0]]
        self._n_G = [float(c) for c in R[:, 2]]
        self._o = [float(c) for c in X_WG.translation()]
        self.DeclareAbstractInputPort("contact_results", Value(ContactResults()))
        self.DeclareVectorOutputPort("terrain_forces", SIZE, self._calc)

    def _over_crack(self, x: float) -> bool:
        k = bisect.bisect_right(self._starts, x) - 1
        return k >= 0 and x <= self._ends[k]

    def _kind(self, other, p) -> int:
        kind = self._kinds.get(other, PLANE)
        if kind in (PLANE, CRACK) and self._starts:
            x = sum((p[i] - self._o[i]) * self._x_G[i] for i in range(3))
            return CRACK if self._over_crack(x) else PLANE
        return kind

    def _height(self, p) -> float:
        return sum((p[i] - self._o[i]) * self._n_G[i] for i in range(3))

    def _calc(self, context, output):
        results = self.get_input_port(0).Eval(context)
        out = [0.0] * SIZE
        rock_top = 0.0

        def add(other, f, p):
            nonlocal rock_top
            kind = self._kind(other, p)
            out[FORCE.start + kind] += math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
            out[COUNT.start + kind] += 1
            if kind == ROCK:
                rock_top = max(rock_top, self._height(p))

        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pair = info.point_pair()
            other = pair.id_B if pair.id_A in self._robot else pair.id_A
            add(other, info.contact_force().tolist(), info.contact_point().tolist())
        for i in range(results.num_hydroelastic_contacts()):
            surface = results.hydroelastic_contact_info(i).contact_surface()
            other = surface.id_N() if surface.id_M() in self._robot else surface.id_M()
            f = results.hydroelastic_contact_info(i).F_Ac_W().translational().tolist()
            add(other, f, surface.centroid().tolist())
        out[ROCK_HEIGHT] = rock_top
        output.SetFromVector(np.array(out))
