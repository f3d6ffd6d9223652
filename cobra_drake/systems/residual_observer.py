"""The residual filter of the momentum observers: estimate the external forces on COBRA
from its state alone.

Both observers are first-order residual filters (De Luca and Mattone). For a momentum
p that obeys dp/dt = known(t) + ext(t), the residual

    r(t) = K [p(t) - p(0) - integral_0^t (known + r) ds]

obeys dr/dt = K (ext - r): a first-order low-pass of the unknown `ext` with gain K
(1/s, the bandwidth), computed from momenta without differentiating velocities. Here it
runs on a discrete clock of period h = 1/rate as the exact discretisation of that ODE,

    r_k+1 = r_k + (1 - exp(-K h)) [(p_k+1 - p_k) / h - known_k - r_k],

with `known_k` held over the period (zero-order hold, as a discrete plant applies it).
For K h << 1 this is the residual form above; K h >> 1 makes it deadbeat (the mean
external force over the last period). The output is evaluated from the current state
(direct feedthrough of p), so an estimate at time t uses the momentum at t: no sample
of delay.

- `CentroidalMomentumObserver`: p = (P, sigma), the robot's linear momentum and its
  angular momentum about its CoM. dP/dt = m g + F_ext and dsigma/dt = M_ext about the
  CoM: joint torques and the latch's weld forces are internal and cancel, so it works
  with the loop closed. On a discrete plant stepping at the observer's rate it uses the
  plant's own discrete balance instead (see the class), where the cancellation is exact.
  From the contact wrench it finds the centre of pressure on the ground plane and the
  module touching the ground.
- `GeneralizedMomentumObserver`: p = M(q) v for the open chain, dp/dt = tau + C^T v +
  tau_g + tau_ext, estimating tau_ext (generalised). Latched, the weld's constraint
  forces are not in tau, so they appear in its estimate.
- `NoisyStateSensor`: the state plus seeded Gaussian noise, the state an observer sees.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from cobra_drake.config.schema import check_gain_rate
from cobra_drake.systems.plant_dynamics import PlantDynamics


def residuals_after_run(times: np.ndarray, external: np.ndarray, gain: float) -> np.ndarray:
    """The residual r_k at every update time t_k (`times`, n) given `external` (n, size),
    row k the mean unknown rate of change of p from t_k-1 to t_k (row 0 unused): the
    recursion of `ResidualObserver.residual`, r_0 = 0."""
    r = np.zeros_like(external)
    for k in range(1, len(times)):
        dt = times[k] - times[k - 1]
        if dt <= 1e-12:
            r[k] = r[k - 1]
            continue
        beta = -math.expm1(-gain * dt)  # 1 - exp(-K dt), accurate for small K dt
        r[k] = r[k - 1] + beta * (external[k] - r[k - 1])
    return r


def step_differences(times: np.ndarray) -> np.ndarray:
    """t_k - t_k-1 for k >= 1, as a column (n - 1, 1)."""
    return np.diff(times)[:, None]


class ResidualObserver(LeafSystem):
    """The residual filter shared by both observers. A subclass provides the momentum
    p(x) (`_momentum`) and the known rate of change (`_known`), or overrides `_sample`
    and `_external` for another discrete form; this class keeps the discrete state
    [t_k, r_k, sample_k] (sample = [p_k, known_k, extra]) and evaluates r at any time.
    The plant is evaluated through `dynamics` (a PlantDynamics, shared with other
    observers of the same state, else its own)."""

    def __init__(
        self,
        plant,
        size: int,
        gain: float,
        rate: float,
        extra: int = 0,
        dynamics: PlantDynamics | None = None,
    ):
        super().__init__()
        check_gain_rate(gain, rate)
        self._plant = plant
        self._dyn = dynamics if dynamics is not None else PlantDynamics(plant)
        self._scratch = self._dyn.context
        self._n = size
        self.gain = float(gain)
        self.rate = float(rate)
        self._nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("state", self._nx)
        self._xd = self.DeclareDiscreteState(1 + 3 * size + extra)
        # Unrestricted, not discrete, updates: a discrete MultibodyPlant advances its
        # state in an unrestricted update, which Drake runs before discrete ones, so a
        # discrete update here would see the state of the next step. Unrestricted
        # updates at one instant all see the same (pre-update) context.
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / self.rate, 0.0, self._update)
        self._r_key = None
        self._r = None

    def _measured(self, context) -> PlantDynamics:
        """The plant at the measured state: the logger and the update at one instant
        see the same state, so it is evaluated once."""
        return self._dyn.at(self._state_port.Eval(context))

    def _momentum(self, dyn) -> np.ndarray:  # p at the measured state, size n
        raise NotImplementedError

    def _known(self, context, dyn) -> np.ndarray:  # dp/dt of the known forces, size n
        raise NotImplementedError

    def _sample(self, context, dyn) -> np.ndarray:
        """What an update stores: [p, known]."""
        return np.concatenate([self._momentum(dyn), self._known(context, dyn)])

    def _external(self, context, dyn, sample, dt) -> np.ndarray:
        """The mean unknown rate of change of p since the last update, dt s ago."""
        n = self._n
        return (self._momentum(dyn) - sample[:n]) / dt - sample[n : 2 * n]

    def residual(self, context, dyn: PlantDynamics | None = None) -> np.ndarray:
        """The estimate r of the unknown rate of change of p, at the context's time."""
        z = context.get_discrete_state(self._xd).get_value()
        n, t = self._n, context.get_time()
        dt = t - z[0]
        if dt <= 1e-12:
            return z[1 : 1 + n].copy()
        dyn = self._measured(context) if dyn is None else dyn
        key = (dyn.key, t, z.tobytes())
        if key != self._r_key:
            r_k = z[1 : 1 + n]
            beta = -math.expm1(-self.gain * dt)  # 1 - exp(-K dt), accurate for small K dt
            self._r = r_k + beta * (self._external(context, dyn, z[1 + n :], dt) - r_k)
            self._r_key = key
        return self._r

    def _initialize(self, context, state):
        dyn = self._measured(context)
        z = np.concatenate([[context.get_time()], np.zeros(self._n), self._sample(context, dyn)])
        state.get_mutable_discrete_state(self._xd).SetFromVector(z)

    def _update(self, context, state):
        dyn = self._measured(context)
        z = np.concatenate(
            [[context.get_time()], self.residual(context, dyn), self._sample(context, dyn)]
        )
        state.get_mutable_discrete_state(self._xd).SetFromVector(z)
