"""What a training run logs to TensorBoard (``tb/``): each PPO iteration's figures under ``train/`` and each
greedy evaluation's KPIs under ``eval/``.

The evaluation's scalars are the KPIs of the registry's ``train`` view
(:func:`glasstwin.metrics.registry.kpis_for`), so a KPI shown there is one entry in the registry.
"""

from __future__ import annotations

from pathlib import Path

from glasstwin.metrics.registry import kpis_for

# Iteration figures that are not a scalar of the run: the phase's name and the iteration target.
NOT_SCALARS = ("phase", "total")


def open_writer(out: Path, purge_step: int | None = None):
    """A TensorBoard writer on ``out / "tb"``; ``purge_step`` drops the events a resumed run writes again."""
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(out / "tb"), purge_step=purge_step)


def log_iteration(writer, stats: dict, iteration: int) -> None:
    """Each numeric figure of a PPO iteration as ``train/<name>``."""
    for k, v in stats.items():
        if isinstance(v, int | float) and k not in NOT_SCALARS:
            writer.add_scalar(f"train/{k}", v, iteration)


def log_evaluation(writer, ev: dict, iteration: int) -> None:
    """A greedy evaluation's KPIs of the registry's ``train`` view as ``eval/<name>``."""
    for kpi in kpis_for("train"):
        writer.add_scalar(f"eval/{kpi.name}", ev[kpi.name], iteration)


def curve_point(iteration: int, sim_hours: float, sampled: float | None, losses: dict, lost: int) -> dict:
    """One iteration's point of ``curves.png``: the sampled fraction of the ceiling, the losses, the rollout's losses."""
    return {
        "iteration": iteration,
        "sim_hours": sim_hours,
        "sampled_fraction": sampled,
        "loss_value": losses["value"],
        "loss_surrogate": losses["surrogate"],
        "loss_entropy": losses["entropy"],
        "lost_in_rollout": lost,
    }
