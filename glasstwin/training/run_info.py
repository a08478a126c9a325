"""What a training run says about how its brain was made: the engine of each phase and what the brain saw in
training (the brain's sidecar, ``trained.trained_on``, and ``summary.json``), so a figure can be traced to
the engine and the cells it came from.
"""

from __future__ import annotations

from glasstwin.recipe import Recipe
from glasstwin.training.config import TrainConfig

# The chamber fields that make a cell vary from run to run, or stop it: the brain's sidecar names those set.
VARIATION_FIELDS = ("process_time_cv", "clean_every", "max_wait_s", "mtbf_h")


def phase_engines(cfg: TrainConfig) -> dict:
    """The engine each phase ran on: what the figures of the run come from."""
    e = {"imitation": None, "ppo": cfg.env.engine, "evaluation": cfg.runner.eval_engine}
    if cfg.imitation.teacher is not None:
        e["imitation"] = cfg.env.engine
    return e


def trained_on(cfg: TrainConfig, recipe: Recipe, seed: int, teacher: str | None) -> dict:
    """What the brain saw in training: engines, start states, and the recipe's variation and incidents."""
    varies = {
        ch.name: {k: getattr(ch, k) for k in VARIATION_FIELDS if getattr(ch, k, None) not in (None, 0, 0.0)}
        for ch in recipe.chambers
    }
    return {
        "engines": phase_engines(cfg),
        "teacher": teacher,
        "from_random_weights": cfg.imitation.teacher is None,
        "random_start_decisions": cfg.env.random_start_decisions,
        "process_time_scale": cfg.env.process_time_scale,
        "seed": seed,
        "chamber_variation": {k: v for k, v in varies.items() if v},
        "input_jitter_s": recipe.line.input_jitter_s,
    }


def training_glass(counts: dict[str, int]) -> dict:
    """A run's glass over all its training episodes (the paper counts 10,409 in, 8,326 delivered and 2,165 lost,
    a best delivered:lost ratio of 40:1), with ``delivered_per_lost`` (None while nothing was lost)."""
    lost = counts.get("lost", 0)
    return {**counts, "delivered_per_lost": round(counts.get("delivered", 0) / lost, 2) if lost else None}
