"""The loop's geometry, in one place: vector helpers, the loop normal, each module's
lowest point and depth below the ground plane, the loop's tilt and spin.

Every function works on plain numpy arrays (positions in m, world frame), so the
per-step systems, the post-processing of whole logs (vectorized over samples) and the
studies share one definition. numpy's general routines (np.cross, np.roll) cost tens of
microseconds on 3-vectors; the plain forms here cost a few.
"""

from __future__ import annotations

import math

import numpy as np


def cross(a, b) -> np.ndarray:
    """a x b for 3-vectors, or row by row for (n, 3) arrays."""
    a, b = np.asarray(a), np.asarray(b)
    if a.ndim == 1 and b.ndim == 1:
        return np.array(
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        )
    a, b = np.broadcast_arrays(np.atleast_2d(a), np.atleast_2d(b))
    return np.column_stack(
        [
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ]
    )


# ---------------------------------------------------------------- the loop's plane


def loop_normal(positions: np.ndarray) -> np.ndarray:
    """Unit normal of the loop through the points (rows of `positions`, in order round
    the loop), oriented by the circulation: the polygon's area vector, normalized.
    (0, 1, 0) for a degenerate loop."""
    d = positions - positions.mean(axis=0)
    nxt = np.concatenate([d[1:], d[:1]])
    n = np.array(
        [
            (d[:, 1] * nxt[:, 2] - d[:, 2] * nxt[:, 1]).sum(),
            (d[:, 2] * nxt[:, 0] - d[:, 0] * nxt[:, 2]).sum(),
            (d[:, 0] * nxt[:, 1] - d[:, 1] * nxt[:, 0]).sum(),
        ]
    )
    norm = math.sqrt(n @ n)
    return n / norm if norm > 0 else np.array([0.0, 1.0, 0.0])


def loop_normals(positions: np.ndarray) -> np.ndarray:
    """`loop_normal` of every sample of (samples, modules, 3) positions."""
    d = positions - positions.mean(axis=1, keepdims=True)
    n = np.cross(d, np.roll(d, -1, axis=1)).sum(axis=1)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.tile([0.0, 1.0, 0.0], (len(n), 1)), where=norm > 0)


def rolling_axis(R_WG) -> np.ndarray:
    """The ground's y axis in world, n_G x downhill: positive spin about it rolls
    downhill. `R_WG` is the ground frame's rotation (G's x downhill, z the normal)."""
    R = np.asarray(R_WG.matrix() if hasattr(R_WG, "matrix") else R_WG)
    return cross(R[:, 2], R[:, 0])


def tilt_deg(normals: np.ndarray, n_ground: np.ndarray) -> np.ndarray:
    """Signed tilt (deg) of the loop plane from upright: the angle between the plane and
    the ground normal, for loop normals (..., 3)."""
    return np.degrees(np.arcsin(np.clip(normals @ n_ground, -1.0, 1.0)))


def spin(normals: np.ndarray, mean_omegas: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Spin (rad/s) about the loop normal, positive rolling downhill (the normal taken
    on the side of `axis`, `rolling_axis`), from the modules' mean angular velocity
    (..., 3)."""
    sign = np.where(normals @ axis >= 0, 1.0, -1.0)
    return sign * np.einsum("...i,...i->...", mean_omegas, normals)


def loop_tilt(positions: np.ndarray, n_ground: np.ndarray) -> float:
    """Signed tilt (deg) of one sample's loop plane from upright: module centres (12, 3)."""
    return _tilt(loop_normal(positions), n_ground)


def _tilt(normal: np.ndarray, n_ground: np.ndarray) -> float:
    return math.degrees(math.asin(min(max(float(normal @ n_ground), -1.0), 1.0)))


def tilt_and_spin(
    positions: np.ndarray, omegas: np.ndarray, n_ground: np.ndarray, axis: np.ndarray
) -> tuple[float, float]:
    """(tilt deg, spin rad/s) of one sample: module centres and angular velocities
    (12, 3)."""
    normal = loop_normal(positions)
    w = omegas.mean(axis=0)
    return _tilt(normal, n_ground), float(w @ (normal if normal @ axis >= 0 else -normal))


# ---------------------------------------------------------------- modules and the ground


def lowest_points(
    axes: np.ndarray, centres: np.ndarray, lengths: np.ndarray, radii: np.ndarray, n: np.ndarray
) -> np.ndarray:
    """Lowest points (m, world) toward the plane with unit normal `n` of cylinders with
    unit axes `axes` and centres `centres` (any leading shape, ... x 3; lengths and
    radii broadcast against axes[..., 0]).

    The support point in direction -n: the end of the axis that is lower, then the rim
    point furthest along -n. A cylinder lying exactly flat touches along a line; then
    the line's midpoint is taken (within 1e-9 of flat, so that round-off does not pick
    an end), and one standing on an end face touches with the face's centre."""
    a_n = axes @ n
    a_n = np.where(np.abs(a_n) > 1e-9, a_n, 0.0)
    radial = n - a_n[..., None] * axes
    norm = np.linalg.norm(radial, axis=-1, keepdims=True)
    u = np.divide(radial, norm, out=np.zeros_like(radial), where=norm > 1e-12)
    return centres - (0.5 * lengths * np.sign(a_n))[..., None] * axes - radii[..., None] * u


def depths(
    axes: np.ndarray,
    centres: np.ndarray,
    lengths: np.ndarray,
    radii: np.ndarray,
    n: np.ndarray,
    origin: np.ndarray,
) -> np.ndarray:
    """Depth (m, >= 0) of each cylinder's lowest point below the plane through `origin`
    with normal `n` (the shapes of `lowest_points`, less the last axis)."""
    return np.maximum(-((lowest_points(axes, centres, lengths, radii, n) - origin) @ n), 0.0)


def lowest_point_height(X_GB, length: float, radius: float) -> float:
    """Height above the ground plane (G's z) of the lowest point of a cylinder whose
    axis is B's z, centred at B's origin; `X_GB` its pose in the ground frame."""
    R, p = X_GB.rotation().matrix(), X_GB.translation()
    low = lowest_points(R[:, 2], p, np.float64(length), np.float64(radius), _UP)
    return float(low[2])


_UP = np.array([0.0, 0.0, 1.0])
