"""Ground contact force per module, from the plant's ContactResults."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import LeafSystem

from cobra_drake.robot.model import MODULE_NAMES

N = len(MODULE_NAMES)
# Layout of the output vector.
FN = slice(0, N)  # normal force on each module, N
FT = slice(N, 2 * N)  # friction force magnitude on each module, N
FORCE = slice(2 * N, 2 * N + 3)  # total ground force on the robot, world frame, N
MOMENT = slice(2 * N + 3, 2 * N + 6)  # its moment about the world origin, N m
COP = slice(2 * N + 6, 2 * N + 9)  # normal-force-weighted contact point, m (0 if none)
SIZE = 2 * N + 9
_ZERO = (0.0, 0.0, 0.0)


class ModuleContactForces(LeafSystem):
    """Sums the ground contact on each module (point or hydroelastic contact).

    Input `contact_results` (ContactResults); output `module_forces`, a vector laid out
    as FN, FT, FORCE, MOMENT, COP above. `n_W` is the ground normal in world.
    """

    def __init__(self, plant, instance, n_W):
        super().__init__()
        self._n_list = [float(c) for c in n_W]
        self._module_of_body = {}
        self._module_of_geometry = {}
        for k, name in enumerate(MODULE_NAMES):
            body = plant.GetBodyByName(name, instance)
            self._module_of_body[int(body.index())] = k
            for gid in plant.GetCollisionGeometriesForBody(body):
                self._module_of_geometry[gid] = k
        self.DeclareAbstractInputPort("contact_results", Value(ContactResults()))
        self.DeclareVectorOutputPort("module_forces", SIZE, self._calc)

    def _calc(self, context, output):
        # Plain floats: with a few contacts, numpy's per-call cost would dominate (this
        # runs at every log sample).
        results = self.get_input_port(0).Eval(context)
        nx, ny, nz = self._n_list
        touched = {}  # module -> [fx, fy, fz]
        moment = [0.0, 0.0, 0.0]
        weighted = [0.0, 0.0, 0.0]
        normal_sum = 0.0

        def add(k, f, m, p):
            nonlocal normal_sum
            acc = touched.setdefault(k, [0.0, 0.0, 0.0])
            fx, fy, fz = f
            px, py, pz = p
            acc[0] += fx
            acc[1] += fy
            acc[2] += fz
            moment[0] += m[0] + py * fz - pz * fy
            moment[1] += m[1] + pz * fx - px * fz
            moment[2] += m[2] + px * fy - py * fx
            fn = max(fx * nx + fy * ny + fz * nz, 0.0)
            normal_sum += fn
            weighted[0] += fn * px
            weighted[1] += fn * py
            weighted[2] += fn * pz

        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            f_B = info.contact_force().tolist()  # on body B, applied at the contact point
            k = self._module_of_body.get(int(info.bodyB_index()))
            if k is None:
                k, f_B = self._module_of_body.get(int(info.bodyA_index())), [-c for c in f_B]
            if k is not None:
                add(k, f_B, _ZERO, info.contact_point().tolist())
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            F = info.F_Ac_W()  # on the body of geometry M, at the centroid
            k = self._module_of_geometry.get(surface.id_M())
            f, m = F.translational().tolist(), F.rotational().tolist()
            if k is None:
                k = self._module_of_geometry.get(surface.id_N())
                f, m = [-c for c in f], [-c for c in m]
            if k is not None:
                add(k, f, m, surface.centroid().tolist())
        out = [0.0] * SIZE
        total = [0.0, 0.0, 0.0]
        for k, (fx, fy, fz) in touched.items():
            fn = fx * nx + fy * ny + fz * nz
            tx, ty, tz = fx - fn * nx, fy - fn * ny, fz - fn * nz
            out[FN.start + k] = fn
            out[FT.start + k] = math.sqrt(tx * tx + ty * ty + tz * tz)
            total[0] += fx
            total[1] += fy
            total[2] += fz
        out[FORCE] = total
        out[MOMENT] = moment
        if normal_sum > 0:
            out[COP] = [w / normal_sum for w in weighted]
        output.SetFromVector(np.array(out))
