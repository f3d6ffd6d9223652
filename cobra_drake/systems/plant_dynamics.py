"""The plant's dynamics at a measured state, shared by the momentum observers, and the
Coriolis terms the joint-space observer needs (Drake gives C v, not C^T v)."""

from __future__ import annotations

import numpy as np


def quaternion_starts(plant) -> list[int]:
    """Position indices where a floating body's quaternion (w, x, y, z) starts."""
    starts = []
    for index in plant.GetFloatingBaseBodies():
        body = plant.get_body(index)
        if body.has_quaternion_dofs():
            starts.append(body.floating_positions_start())
    return starts


class PlantDynamics:
    """The plant's quantities at one measured state [q; v], each computed at most once
    and shared by the observers that see that state (they update at the same
    instants): mass matrix, tau_g - C v, velocities, the robot's CoM, in world.
    `at(x)` selects the state; the getters evaluate lazily. Plain Python, keyed by the
    state's bytes, so the answer is right whichever context asks."""

    def __init__(self, plant, instance=None):
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self._instances = None if instance is None else [instance]
        self.key = None
        self.memo: dict = {}  # values at the selected state, cleared when it changes
        self._along = None  # (key, arrays) of the last `along`

    def at(self, x: np.ndarray) -> PlantDynamics:
        key = x.tobytes()
        if key != self.key:
            self.plant.SetPositionsAndVelocities(self.context, x)
            self.key, self.memo = key, {}
        return self

    def base(self):
        """The floating base body (the instance's, if given)."""
        if self._instances is not None:
            return self.plant.GetUniqueFloatingBaseBodyOrThrow(self._instances[0])
        return self.plant.get_body(sorted(self.plant.GetFloatingBaseBodies())[0])

    def mass_matrix(self) -> np.ndarray:
        memo = self.memo
        if "M" not in memo:
            memo["M"] = self.plant.CalcMassMatrix(self.context)
        return memo["M"]

    def velocities(self) -> np.ndarray:
        memo = self.memo
        if "v" not in memo:
            memo["v"] = self.plant.GetVelocities(self.context)
        return memo["v"]

    def gravity_minus_bias(self) -> np.ndarray:
        """tau_g(q) - C(q, v) v, generalized (N m or N); do not modify in place."""
        memo = self.memo
        if "g-Cv" not in memo:
            memo["g-Cv"] = self.plant.CalcGravityGeneralizedForces(
                self.context
            ) - self.plant.CalcBiasTerm(self.context)
        return memo["g-Cv"]

    def com(self) -> np.ndarray:
        """The CoM of the instance given at construction (else of all bodies), m."""
        memo = self.memo
        if "com" not in memo:
            memo["com"] = (
                self.plant.CalcCenterOfMassPositionInWorld(self.context)
                if self._instances is None
                else self.plant.CalcCenterOfMassPositionInWorld(self.context, self._instances)
            )
        return memo["com"]

    def along(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """The quantities above at every row of `states` (n, nq + nv), as arrays: "M"
        (n, nv, nv), "g-Cv" (n, nv), "com" (n, 3), "v" (n, nv) and "p_Bo" (n, 3), the
        origin of the floating base body (of the instance, if given), m. The same Drake
        calls as the getters, in one loop (the observers computed after a run). The
        last answer is kept: both observers ask for the same states."""
        key = (states.shape, hash(states.tobytes()))
        if self._along is not None and self._along[0] == key:
            return self._along[1]
        plant, context = self.plant, self.context
        base = self.base()
        n, nv = len(states), plant.num_velocities()
        out = {
            "M": np.empty((n, nv, nv)),
            "g-Cv": np.empty((n, nv)),
            "com": np.empty((n, 3)),
            "p_Bo": np.empty((n, 3)),
            "v": np.ascontiguousarray(states[:, plant.num_positions() :]),
        }
        M, gcv, com, p_Bo = out["M"], out["g-Cv"], out["com"], out["p_Bo"]
        instances = self._instances
        for k, x in enumerate(states):
            plant.SetPositionsAndVelocities(context, x)
            M[k] = plant.CalcMassMatrix(context)
            gcv[k] = plant.CalcGravityGeneralizedForces(context) - plant.CalcBiasTerm(context)
            com[k] = (
                plant.CalcCenterOfMassPositionInWorld(context)
                if instances is None
                else plant.CalcCenterOfMassPositionInWorld(context, instances)
            )
            p_Bo[k] = plant.EvalBodyPoseInWorld(context, base).translation()
        self.key, self.memo = None, {}  # the context has moved on
        self._along = (key, out)
        return out


def mdot_times_v(plant, context, scratch, relative_step: float = 1e-6) -> np.ndarray:
    """dM/dt v = sum_j (dM/dq_j) qdot_j v at the state of `context` (qdot = N(q) v),
    by a central difference of M along qdot (error ~1e-9 relative; see
    `mdot_times_v_autodiff` for the exact value, 20x slower). `scratch` is a context of
    `plant` this may overwrite."""
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    qdot = plant.MapVelocityToQDot(context, v)
    speed = np.max(np.abs(qdot))
    if speed == 0.0:
        return np.zeros_like(v)
    eps = relative_step / speed  # the positions move by about 1e-6 (rad or m)
    plant.SetPositions(scratch, q + eps * qdot)
    M_plus = plant.CalcMassMatrix(scratch)
    plant.SetPositions(scratch, q - eps * qdot)
    M_minus = plant.CalcMassMatrix(scratch)
    return (M_plus - M_minus) @ v / (2.0 * eps)


def mdot_times_v_autodiff(plant, context, ad_plant=None, ad_context=None) -> np.ndarray:
    """Exact dM/dt v by forward-mode AutoDiffXd (one derivative direction, qdot)."""
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    ad_plant = ad_plant or plant.ToAutoDiffXd()
    ad_context = ad_context or ad_plant.CreateDefaultContext()
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    qdot = plant.MapVelocityToQDot(context, v)
    ad_plant.SetPositions(ad_context, InitializeAutoDiff(q, qdot.reshape(-1, 1)))
    return ExtractGradient(ad_plant.CalcMassMatrix(ad_context) @ v)[:, 0]


def coriolis_transpose_times_v(plant, context, scratch) -> np.ndarray:
    """C(q, v)^T v = dM/dt v - C(q, v) v (N m or N): the velocity term of
    d(M v)/dt = tau + C^T v + tau_g + tau_ext. CalcBiasTerm gives C v, which differs."""
    return mdot_times_v(plant, context, scratch) - plant.CalcBiasTerm(context)
