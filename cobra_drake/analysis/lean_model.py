"""A linear model of the tumbling loop's lean and turning, identified from runs, and
the LQR gains designed on it (docs/steering.md, "Model-based design").

State z = [lean phi (rad), lean rate (rad/s), heading error e (rad), heading rate r
(rad/s), integral of e (rad s)]; input u, the bend amplitude (rad). The identified part:

    phi'' = a_phi phi + a_dphi phi' + a_r r + b u
    r'    = c_phi phi + c_dphi phi' + c_r r + d u

from the truth columns of runs (lean_deg, heading_deg, bend_deg; differentiated
after a Savitzky-Golay smoothing), by least squares; e' = r and (integral)' = e
complete it. The tumbling controller's law u = -K z is the LQR of this model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter


@dataclass(frozen=True)
class LeanModel:
    """The identified coefficients (SI, rad) and the fit's R^2 of each equation."""

    a_phi: float
    a_dphi: float
    a_r: float
    b: float
    c_phi: float
    c_dphi: float
    c_r: float
    d: float
    r2_lean: float
    r2_turn: float
    samples: int
    # The bend's rate as a second input (the wrong-way start: a fast bend first tips
    # the lean against its settled direction): phi'' += b_rate u', r' += d_rate u'.
    b_rate: float = 0.0
    d_rate: float = 0.0

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A 5x5, B 5x1) of z' = A z + B u."""
        A = np.zeros((5, 5))
        A[0, 1] = 1.0
        A[1, [0, 1, 3]] = self.a_phi, self.a_dphi, self.a_r
        A[2, 3] = 1.0
        A[3, [0, 1, 3]] = self.c_phi, self.c_dphi, self.c_r
        A[4, 2] = 1.0
        B = np.array([[0.0], [self.b], [0.0], [self.d], [0.0]])
        return A, B

    def rate_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A 6x6, B 6x1) of the model with the bend u as a state and its rate v = u' as
        the input: [z; u]' = A [z; u] + B v (z as in `matrices`)."""
        A5, B5 = self.matrices()
        A = np.zeros((6, 6))
        A[:5, :5], A[:5, 5] = A5, B5[:, 0]
        B = np.zeros((6, 1))
        B[1, 0], B[3, 0], B[5, 0] = self.b_rate, self.d_rate, 1.0
        return A, B


def _derivatives(df, window: int, order: int = 3):
    t = df["t"].to_numpy()
    dt = float(np.median(np.diff(t)))
    phi = np.radians(df["lean_deg"].to_numpy())
    psi = np.radians(df["heading_deg"].to_numpy())
    u = np.radians(df["bend_deg"].to_numpy())
    smooth = lambda x, k: savgol_filter(x, window, order, deriv=k, delta=dt)  # noqa: E731
    # u through the same filter: the regression compares like with like (a step in u
    # is smeared in the smoothed phi'' as it would be in a smoothed u).
    return (
        smooth(phi, 0),
        smooth(phi, 1),
        smooth(phi, 2),
        smooth(psi, 1),
        smooth(psi, 2),
        smooth(u, 0),
    )


def identify_lean_model(
    runs, max_lean_deg: float = 25.0, window: int = 15, with_rate: bool = False
) -> LeanModel:
    """Least-squares fit of the model's coefficients from the time series `runs` (each a
    DataFrame with t, lean_deg, heading_deg, bend_deg; samples evenly spaced), using
    the samples with |lean| below `max_lean_deg` (the linear range, before a fall);
    `with_rate` also fits b_rate, d_rate (the bend's rate as an input: from open-loop
    runs with an excitation, where u and u' are not tied to the state)."""
    rows_lean, rows_turn, y_lean, y_turn = [], [], [], []
    for df in runs:
        phi, dphi, ddphi, r, dr, u = _derivatives(df, window)
        keep = np.abs(np.degrees(phi)) < max_lean_deg
        # Only up to the first sample outside the range: what follows is a fall.
        stop = np.flatnonzero(~keep)
        end = stop[0] if len(stop) else len(phi)
        sl = slice(window, max(end - window, window))
        columns = [phi, dphi, r, u] + ([np.gradient(u, df["t"].to_numpy())] if with_rate else [])
        X = np.column_stack(columns)[sl]
        rows_lean.append(X)
        rows_turn.append(X)
        y_lean.append(ddphi[sl])
        y_turn.append(dr[sl])
    X = np.vstack(rows_lean)
    yl, yt = np.concatenate(y_lean), np.concatenate(y_turn)
    cl, *_ = np.linalg.lstsq(X, yl, rcond=None)
    ct, *_ = np.linalg.lstsq(X, yt, rcond=None)
    r2 = lambda y, c: 1.0 - np.sum((y - X @ c) ** 2) / np.sum((y - y.mean()) ** 2)  # noqa: E731
    rates = dict(b_rate=cl[4], d_rate=ct[4]) if with_rate else {}
    return LeanModel(
        *cl[:4],
        *ct[:4],
        r2_lean=float(r2(yl, cl)),
        r2_turn=float(r2(yt, ct)),
        samples=len(yl),
        **rates,
    )


def rate_lqr_gains(model: LeanModel, Q, R: float) -> np.ndarray:
    """The LQR gains K (6,) of the rate law v = u' = -K [z; u] (`rate_matrices`), weights
    Q (6 diagonal entries or 6x6) and R (on the bend's rate, (rad/s)^-2): the design
    penalises the bend's speed, which the joints' PID and gearmotors limit."""
    from pydrake.systems.controllers import LinearQuadraticRegulator

    A, B = model.rate_matrices()
    Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q)
    K, _ = LinearQuadraticRegulator(A, B, Q, np.array([[R]]))
    return K.ravel()


def lqr_gains(model: LeanModel, Q, R: float) -> np.ndarray:
    """The LQR gains K (5,) of u = -K z for the model, weights Q (5 diagonal entries or
    5x5) and R (on u, rad^-2), by Drake's LinearQuadraticRegulator."""
    from pydrake.systems.controllers import LinearQuadraticRegulator

    A, B = model.matrices()
    Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q)
    K, _ = LinearQuadraticRegulator(A, B, Q, np.array([[R]]))
    return K.ravel()
