"""``curves.png``: what a training run did, over simulated hours, in one picture a person can follow.

Three panels share the x axis (simulated hours trained):

* the greedy policy's fraction of the ceiling at each evaluation (the figure the brain is picked by),
  beside the sampled policy's (its finished training episodes), with the ceiling at 1;
* the PPO losses (value and surrogate) per iteration;
* the policy's entropy per iteration (how much it still explores).
"""

from __future__ import annotations

from pathlib import Path


def plot_curves(history: list[dict], curve: list[dict], out: str | Path, title: str = "") -> Path:
    """Draw the run's evaluations (``history``) and per-iteration figures (``curve``) to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, gridspec_kw={"height_ratios": [2, 1, 1]})
    ax = axes[0]
    ax.axhline(1.0, color="#555555", linewidth=1, linestyle="--", label="ceiling")
    sampled = [(c["sim_hours"], c["sampled_fraction"]) for c in curve if c.get("sampled_fraction") is not None]
    if sampled:
        ax.plot(*zip(*sampled, strict=True), color="#9ec5f0", linewidth=1, label="sampled (training episodes)")
    if history:
        xs = [e["sim_hours_trained"] for e in history]
        ax.plot(xs, [e["fraction_of_bound"] for e in history], "o-", color="#2f7ed8", markersize=3, label="greedy (evaluation)")
        lossy = [(e["sim_hours_trained"], e["fraction_of_bound"]) for e in history if e["lost"] > 0]
        if lossy:
            ax.plot(*zip(*lossy, strict=True), "x", color="#c0392b", markersize=7, label="evaluation lost glass")
    ax.set_ylabel("fraction of the ceiling")
    ax.set_ylim(0, 1.05)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title or "training")
    xs = [c["sim_hours"] for c in curve]
    axes[1].plot(xs, [c["loss_value"] for c in curve], color="#3cbf5a", linewidth=1, label="value loss")
    axes[1].plot(xs, [c["loss_surrogate"] for c in curve], color="#f0962a", linewidth=1, label="surrogate loss")
    axes[1].legend(loc="upper right", fontsize=8)
    axes[1].grid(alpha=0.3)
    axes[1].set_yscale("symlog", linthresh=1e-3)
    axes[2].plot(xs, [c["loss_entropy"] for c in curve], color="#8e6fc1", linewidth=1)
    axes[2].set_ylabel("entropy")
    axes[2].set_xlabel("simulated hours trained")
    axes[2].grid(alpha=0.3)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return Path(out)
