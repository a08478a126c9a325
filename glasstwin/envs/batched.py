"""N cells stepped together for training: the batched twin over the same cell logic.

``step(actions)`` carries out one macro action in every cell (in native threads through
``mujoco.batch``), returns observations, rewards, terminations, truncations and per-cell step
durations, and resets the cells whose episode ended inside the same call, as rsl-rl expects. The
observation returned for a reset cell is its fresh first observation; the reward and flags belong
to the step that ended the episode.
"""

from __future__ import annotations

import numpy as np

from glasstwin.cell import CellBatch
from glasstwin.compiler import CompiledScene
from glasstwin.observations import observation_size, observe


class BatchedCells:
    def __init__(
        self,
        scene: CompiledScene,
        n_cells: int,
        episode_hours: float = 0.5,
        nthread: int = 0,
        seed: int = 0,
        skip_idle: bool = True,
    ) -> None:
        self.scene = scene
        self.cell = CellBatch(scene, n_cells, nthread=nthread, skip_idle=skip_idle, log_events=True)
        self.cell.reset(seed=seed)
        self.kind = scene.recipe.observation
        self.episode_s = episode_hours * 3600.0
        self.n = n_cells
        self.obs_size = observation_size(self.cell, self.kind)
        self.n_actions = self.cell.actions.n
        self.episode_steps = np.zeros(n_cells, dtype=np.int64)

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        mask = self.cell.valid_mask()
        return observe(self.cell, self.kind, mask), mask

    def step(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        res = self.cell.step(np.asarray(actions, dtype=np.int64))
        self.episode_steps += 1
        terminated = res.fault.copy()
        truncated = (self.cell.time >= self.episode_s) & ~terminated
        done = terminated | truncated
        finished = {
            "delivered": self.cell.counters.delivered[done].copy(),
            "lost": (self.cell.counters.broken + self.cell.counters.dropped)[done].copy(),
            "sim_s": self.cell.time[done].copy(),
        }
        if done.any():
            self.cell.check_conservation()
            self.cell.reset(np.flatnonzero(done))
            self.episode_steps[done] = 0
        obs, mask = self.observe()
        return {
            "obs": obs,
            "mask": mask,
            "reward": res.reward,
            "terms": res.terms,
            "terminated": terminated,
            "truncated": truncated,
            "duration_s": res.duration_s,
            "finished": finished,
        }
