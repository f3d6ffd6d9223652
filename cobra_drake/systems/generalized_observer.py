"""The joint-space (De Luca) momentum observer: the external generalised forces on the
open chain (see residual_observer.py for the filter)."""

from __future__ import annotations

import numpy as np

from cobra_drake.systems.plant_dynamics import (
    PlantDynamics,
    coriolis_transpose_times_v,
)
from cobra_drake.systems.residual_observer import (
    ResidualObserver,
    residuals_after_run,
    step_differences,
)


class GeneralizedMomentumObserver(ResidualObserver):
    """Joint-space momentum observer (De Luca): estimates the external generalised
    force tau_ext (nv; N m for joints, [moment; force] of the floating base in world for
    its six velocities) from p = M(q) v, dp/dt = B u + tau_g - D v + C^T v + tau_ext.

    Inputs: `state` ([q; v]) and `actuation` (the applied actuator efforts, N m, in the
    plant's actuator order). Output: `generalized_force` (nv). Known terms: B u, gravity
    tau_g(q), joint damping -D v and C^T v (`coriolis_transpose_times_v`). Meant for
    the open chain: the latch's weld forces are unknown to it and show up in tau_ext.

    Discrete form. As for the centroidal observer, a discrete plant stepping at the
    observer's rate integrates M(q_k)(v_k+1 - v_k) = dt (B u - C v + tau_g)(q_k, v_k) -
    dt D v_k+1 + ...; the continuous form above is off from it by O(time step) of the
    joint dynamics (tens of N m at 15 deg posture errors). With `time_step` equal to the
    period it measures that balance instead (C v then enters, as the plant has it);
    `discrete_form` says which is in use.
    """

    def __init__(
        self,
        plant,
        gain: float,
        rate: float,
        time_step: float = 0.0,
        dynamics: PlantDynamics | None = None,
    ):
        nv = plant.num_velocities()
        discrete = bool(time_step > 0 and rate > 0 and abs(rate * time_step - 1.0) < 1e-9)
        super().__init__(plant, nv, gain, rate, extra=nv * nv if discrete else 0, dynamics=dynamics)
        self.discrete_form = discrete
        self._fd = plant.CreateDefaultContext()
        self._B = plant.MakeActuationMatrix()
        self._damping = np.zeros(nv)
        for index in plant.GetJointIndices():
            joint = plant.get_joint(index)
            if joint.num_velocities() > 0:
                start = joint.velocity_start()
                self._damping[start : start + joint.num_velocities()] = (
                    joint.default_damping_vector()
                )
        self._actuation_port = self.DeclareVectorInputPort("actuation", plant.num_actuators())
        self.DeclareVectorOutputPort(
            "generalized_force", nv, lambda context, out: out.SetFromVector(self.residual(context))
        )

    def _momentum(self, dyn):
        memo = dyn.memo
        if "Mv" not in memo:
            memo["Mv"] = dyn.mass_matrix() @ dyn.velocities()
        return memo["Mv"]

    def _known(self, context, dyn):
        plant, ctx = self._plant, self._scratch
        u = self._actuation_port.Eval(context)
        return (
            self._B @ u
            + plant.CalcGravityGeneralizedForces(ctx)
            - self._damping * dyn.velocities()
            + coriolis_transpose_times_v(plant, ctx, self._fd)
        )

    # Discrete form: sample = [M v, B u + tau_g - C v, M flattened].
    def _sample(self, context, dyn):
        if not self.discrete_form:
            return super()._sample(context, dyn)
        known = self._B @ self._actuation_port.Eval(context) + dyn.gravity_minus_bias()
        return np.concatenate([self._momentum(dyn), known, dyn.mass_matrix().ravel()])

    def _external(self, context, dyn, sample, dt):
        if not self.discrete_form:
            return super()._external(context, dyn, sample, dt)
        n = self._n
        v = dyn.velocities()
        M_k = sample[2 * n :].reshape(n, n)
        # Joint damping acts implicitly, on the new velocity.
        return (M_k @ v - sample[:n]) / dt - sample[n : 2 * n] + self._damping * v

    def force_after_run(self, times, states, actuation) -> np.ndarray:
        """The `generalized_force` rows (n, nv) the observer gives at each of `times`
        (n, s: its every update, from its initialization on), computed after the run
        from the states it saw then (n, nx) and the actuation (n, actuators, N m): the
        arithmetic of `_sample`, `_external` and `residual`, vectorized over the
        samples. The discrete form only."""
        if not self.discrete_form:
            raise ValueError("force_after_run: the observer is not in its discrete form")
        a = self._dyn.along(states)
        M, v = a["M"], a["v"]
        known = actuation @ self._B.T + a["g-Cv"]
        Mv = np.einsum("nij,nj->ni", M, v)
        external = np.zeros_like(Mv)
        external[1:] = (
            (np.einsum("nij,nj->ni", M[:-1], v[1:]) - Mv[:-1]) / step_differences(times)
            - known[:-1]
            + self._damping * v[1:]
        )
        return residuals_after_run(times, external, self.gain)
