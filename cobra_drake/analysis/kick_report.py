"""The kick analysis written out: the figure and `write_kick` (the `cobra-drake kick`
command's outputs)."""

from __future__ import annotations

from pathlib import Path

from cobra_drake.analysis.kick import (
    KickResult,
    KickSettings,
    kick_analysis,
)
from cobra_drake.analysis.kick_checks import (
    euler_equations_check,
    inverse_dynamics_check,
    simulate_kick,
)
from cobra_drake.config import ModelConfig


def kick_figure(result: KickResult, path) -> Path:
    """The paper's figure "force": kick force over time, one curve per k (with the
    prescribed tilt above it)."""
    import matplotlib.pyplot as plt

    from cobra_drake.run.figures import save_figure

    s = result.settings
    df = result.table
    fig, (ax_tilt, ax_force) = plt.subplots(
        2, 1, figsize=(8, 6.5), sharex=True, gridspec_kw={"height_ratios": [1, 2]}
    )
    for i, k in enumerate(s.k):
        d = df[df.k == k]
        ax_tilt.plot(d.t, d.theta_deg, color=f"C{i}", label=f"k = {k:g} 1/s")
        ax_force.plot(d.t, d.force, color=f"C{i}", label=f"k = {k:g} 1/s")
    ax_tilt.set_ylabel("axis tilt (deg)")
    ax_tilt.set_title(
        f"Kick to tilt the loop spinning at {s.spin:g} rad/s by {s.tilt_deg:g} deg "
        f"({'lean' if s.tilt_about == 'travel' else 'steer'})"
    )
    arm = result.summary["lever_arm"]
    ax_force.set_ylabel(
        f"kick force (N), lever {arm['length_m']:.3f} m about "
        f"{'CoM' if s.lever == 'com' else 'contact'}"
    )
    ax_force.set_xlabel("time (s)")
    ax_force.legend(loc="upper right")
    for ax in (ax_tilt, ax_force):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def write_kick(
    out_dir,
    settings: KickSettings | None = None,
    model: ModelConfig | None = None,
    simulate: bool = True,
) -> KickResult:
    """`cobra-drake kick`: kick.csv, summary.json (with the independent checks) and
    figures/kick_force.png."""
    from cobra_drake.run.outputs import write_json

    result = kick_analysis(settings, model)
    s = result.settings
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result.table.to_csv(out / "kick.csv", index=False, float_format="%.9g")
    checks = {
        "euler_equations_max_error_rel_peak": {
            str(k): euler_equations_check(result, k) for k in s.k
        },
        "inverse_dynamics": [inverse_dynamics_check(result, k, model=model) for k in s.k],
    }
    if simulate:
        sims = []
        for k in s.k:
            sim = simulate_kick(result, k, model=model)
            sim.pop("times")
            sim.pop("measured_tilt_deg")
            sims.append(sim)
        checks["simulation"] = sims
    result.summary["checks"] = checks
    write_json(out / "summary.json", result.summary)
    kick_figure(result, out / "figures" / "kick_force.png")
    return result
