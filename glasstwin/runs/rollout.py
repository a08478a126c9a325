"""The one rollout loop behind ``run``, ``eval``, ``sweep``, the timetable and the training evaluations.

A dispatcher is any ``decide(cell, ids) -> actions``: the actions of the cells ``ids`` now.
:func:`scripted` turns a per-cell scripted policy (``policy(cell, c) -> action``) into one;
:func:`from_chooser` turns a learned policy's ``choose(obs, mask) -> actions`` (a brain through
onnxruntime, or a torch actor) into one. Cells act in lock step until each episode ends
(:func:`glasstwin.envs.episode.episode_end`: the time limit, or a divergence); the glass count is
checked after every step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from glasstwin.envs.episode import episode_end
from glasstwin.twin.model import CellModel, StepResult
from glasstwin.twin.observations import observe

Decide = Callable[[CellModel, np.ndarray], np.ndarray]
Chooser = Callable[[np.ndarray, np.ndarray], np.ndarray]
StepHook = Callable[[CellModel, StepResult], None]


def scripted(policy: Callable[[CellModel, int], int]) -> Decide:
    """A per-cell scripted policy as a dispatcher."""
    return lambda cell, ids: np.array([policy(cell, int(c)) for c in ids], dtype=np.int64)


def from_chooser(choose: Chooser, observation: str) -> Decide:
    """A learned policy (observation and mask in, actions out) as a dispatcher."""

    def decide(cell: CellModel, ids: np.ndarray) -> np.ndarray:
        mask = cell.valid_mask()
        obs = observe(cell, observation, mask)
        return np.asarray(choose(obs[ids], mask[ids]), dtype=np.int64).reshape(-1)

    return decide


def rollout(
    cell: CellModel,
    decide: Decide,
    hours: float,
    on_step: StepHook | None = None,
    progress: Callable[[float], None] | None = None,
    max_decisions: int | None = None,
) -> int:
    """Step every cell with ``decide`` for ``hours`` of simulated time; returns the decisions made."""
    horizon_s = hours * 3600.0
    decisions = 0
    last_report = -np.inf
    while True:
        terminated, truncated = episode_end(cell, horizon_s)
        active = np.flatnonzero(~(terminated | truncated))
        if len(active) == 0:
            break
        res = cell.step(decide(cell, active), ids=active)
        cell.check_conservation()
        decisions += len(active)
        if on_step is not None:
            on_step(cell, res)
        now = float(np.minimum(cell.time, horizon_s).min())
        if progress is not None and now - last_report >= 60.0:
            progress(now)
            last_report = now
        if max_decisions is not None and decisions >= max_decisions:
            break
    return decisions
