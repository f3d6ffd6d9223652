"""The steering add-on's figures: the CoM's path on the slope plane with the waypoints,
and heading, lean and bend against time. Each returns a matplotlib Figure (no pyplot:
the writer that saves it owns the backend)."""

from __future__ import annotations

import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Circle


def path_figure(df: pd.DataFrame, waypoints=(), radius: float = 1.0, planned=None) -> Figure:
    """The CoM's path on the slope plane (x downhill, y across, m) with the waypoints
    (circles of `radius` m, the distance that counts as passed), the controller's
    dead-reckoned path beside it, and the path it follows (`planned`, (n, 2) m) if
    given."""
    fig = Figure(figsize=(9, 4.5))
    ax = fig.subplots()
    if planned is not None:
        x_end = max(df.path_x.max(), max((w[0] for w in waypoints), default=0.0)) + 2.0
        shown = planned[planned[:, 0] <= x_end]  # not the straight line on past the end
        ax.plot(shown[:, 0], shown[:, 1], ":", color="0.4", label="path followed")
    ax.plot(df.path_x, df.path_y, label="CoM (truth)")
    ax.plot(df.est_x, df.est_y, "--", label="controller's dead reckoning")
    for k, (x, y) in enumerate(waypoints):
        ax.add_patch(Circle((x, y), radius, fill=False, color="C3"))
        ax.plot([x], [y], "+", color="C3")
        ax.annotate(f"W{k + 1}", (x, y), textcoords="offset points", xytext=(6, 6))
    ax.set_xlabel("downhill (m)")
    ax.set_ylabel("across the slope (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def heading_and_lean_figure(df: pd.DataFrame) -> Figure:
    """Heading (true, estimated, commanded), lean (true, estimated) and the bend
    against time."""
    fig = Figure(figsize=(8, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
    t = df.t.to_numpy()
    axes[0].plot(t, df.heading_deg, label="heading (truth)")
    axes[0].plot(t, df.est_heading_deg, lw=0.8, alpha=0.7, label="estimate")
    axes[0].plot(t, df.heading_command_deg, "k--", label="commanded")
    axes[0].set_ylabel("heading from the fall line (deg)")
    axes[1].plot(t, df.lean_deg, label="lean (truth)")
    axes[1].plot(t, df.est_lean_deg, lw=0.8, alpha=0.7, label="estimate")
    axes[1].set_ylabel("lean (deg)")
    axes[2].plot(t, df.bend_deg)
    axes[2].set_ylabel("bend amplitude (deg)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig
