"""Figures of a tumbling run (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cobra_drake.run.files import atomic_path, commit  # noqa: E402


def contact_period(df: pd.DataFrame, module: str = "L10", threshold: float = 1.0):
    """(start, end) time (s) of the contact of `module` with the largest peak normal
    force, padded by half its length on each side; None if it never touches."""
    fn = df[f"fn_{module}"].to_numpy()
    t = df["t"].to_numpy()
    touching = fn > threshold
    if not touching.any():
        return None
    edges = np.flatnonzero(np.diff(np.concatenate([[0], touching.astype(int), [0]])))
    segments = list(zip(edges[::2], edges[1::2]))
    i0, i1 = max(segments, key=lambda s: fn[s[0] : s[1]].max())
    t0, t1 = t[i0], t[min(i1, len(t) - 1)]
    pad = max(0.5 * (t1 - t0), 0.02)
    return t0 - pad, t1 + pad


def torque_and_ground_force(
    df: pd.DataFrame,
    path: str | Path,
    joint: str = "J10",
    module: str = "L10",
    extra_joint: str | None = "J09",
) -> Path:
    """The paper's figure: torque of `joint` and normal and friction force on `module`,
    over one contact period (left) and the whole run (right). With J1 yaw, J10 is a
    pitch joint, which a planar roll barely loads, so the yaw joint J09 at L10's other
    end is drawn beside it."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex="col")
    window = contact_period(df, module)
    views = [(0, window), (1, None)]
    for col, span in views:
        d = df if span is None else df[(df.t >= span[0]) & (df.t <= span[1])]
        axes[0, col].plot(d.t, d[f"tau_{joint}"], color="C0", label=joint)
        if extra_joint:
            axes[0, col].plot(
                d.t, d[f"tau_{extra_joint}"], color="C3", alpha=0.7, label=extra_joint
            )
        axes[0, col].set_ylabel("joint torque (N m)")
        axes[0, col].legend(loc="upper right")
        axes[1, col].plot(d.t, d[f"fn_{module}"], color="C1", label="normal")
        axes[1, col].plot(d.t, d[f"ft_{module}"], color="C2", label="friction magnitude")
        axes[1, col].set_ylabel(f"ground force on {module} (N)")
        axes[1, col].set_xlabel("time (s)")
        axes[1, col].legend(loc="upper right")
    axes[0, 0].set_title("one contact period" if window else f"{module} never touches")
    axes[0, 1].set_title("whole run")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def rolling(df: pd.DataFrame, path: str | Path) -> Path:
    """Downhill travel, rolling speed, spin rate and tilt over time."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    t = df.t.to_numpy()
    speed = np.gradient(df.downhill.to_numpy(), t) if len(t) > 1 else np.zeros_like(t)
    axes[0].plot(t, df.downhill)
    axes[0].set_ylabel("downhill (m)")
    axes[1].plot(t, speed, label="CoM speed downhill (m/s)")
    axes[1].plot(t, df.spin, label="spin rate (rad/s)")
    axes[1].legend(loc="upper right")
    axes[2].plot(t, df.tilt_deg)
    axes[2].set_ylabel("tilt from upright (deg)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def save_figure(fig, path) -> Path:
    """Writes `fig` as a PNG at `path` (making its folder; atomically) and closes it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = atomic_path(path)
    try:
        fig.savefig(tmp, dpi=110, format="png")
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return commit(tmp, path)
