"""The rsl-rl ``VecEnv`` over the batched twin.

Observation groups: ``policy`` (the recipe's observation set, see :mod:`glasstwin.twin.observations`)
and ``action_mask`` (1 valid, 0 invalid). One action column holds the chosen action index.
Finished cells are reset inside :meth:`step`; a time limit is a truncation, reported in
``extras["time_outs"]``; each step's simulated duration goes to ``extras["duration_s"]`` for the
semi-Markov discount, and finished episodes' KPIs go to ``extras["log"]``.
"""

from __future__ import annotations

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from glasstwin.envs.batched import BatchedCells
from glasstwin.scene.compiler import CompiledScene
from glasstwin.training.model import MASK_GROUP


class CellVecEnv(VecEnv):
    def __init__(
        self,
        scene: CompiledScene,
        n_cells: int,
        episode_hours: float,
        nthread: int = 0,
        seed: int = 0,
        device: str = "cpu",
        random_start_decisions: int = 0,
        engine: str = "physics",
        process_time_scale: tuple[float, float] | None = None,
    ) -> None:
        self.cells = BatchedCells(
            scene,
            n_cells,
            episode_hours=episode_hours,
            nthread=nthread,
            seed=seed,
            random_start_decisions=random_start_decisions,
            engine=engine,
            process_time_scale=process_time_scale,
        )
        self.num_envs = n_cells
        self.num_actions = 1
        self.n_choices = self.cells.n_actions
        self.obs_size = self.cells.obs_size
        self.device = device
        self.cfg = {"recipe": scene.recipe.name, "n_cells": n_cells, "episode_hours": episode_hours, "engine": engine}
        # Episodes end on simulated time, not on a decision count; this is an upper bound for rsl-rl
        # (every decision lasts at least one physics substep).
        self.max_episode_length = int(episode_hours * 3600.0 / self.cells.cell.dt)
        self.episode_length_buf = torch.zeros(n_cells, dtype=torch.long)
        self.sim_s_total = 0.0
        self.decisions_total = 0
        self._obs, self._mask = self.cells.observe()

    def _pack(self) -> TensorDict:
        return TensorDict(
            {"policy": torch.from_numpy(self._obs), MASK_GROUP: torch.from_numpy(self._mask.astype(np.float32))},
            batch_size=[self.num_envs],
            device=self.device,
        )

    def get_observations(self) -> TensorDict:
        return self._pack()

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        a = actions.detach().cpu().numpy().reshape(self.num_envs, -1)[:, 0].astype(np.int64)
        out = self.cells.step(a)
        self._obs, self._mask = out["obs"], out["mask"]
        done = out["terminated"] | out["truncated"]
        self.episode_length_buf += 1
        self.episode_length_buf[torch.from_numpy(done)] = 0
        self.sim_s_total += float(out["duration_s"].sum())
        self.decisions_total += self.num_envs
        fin = out["finished"]
        log: dict[str, float] = {}
        if done.any():
            hours = np.maximum(fin["sim_s"], 1.0) / 3600.0
            log["/episode/delivered_per_h"] = float(np.mean(fin["delivered"] / hours))
            log["/episode/lost"] = float(np.mean(fin["lost"]))
        extras = {
            "time_outs": torch.from_numpy(out["truncated"].astype(np.float32)),
            "duration_s": torch.from_numpy(out["duration_s"].astype(np.float32)),
            "lost": out["lost"],
            "log": log,
            "finished": fin,
            "terms": out["terms"],
        }
        rewards = torch.from_numpy(out["reward"].astype(np.float32))
        return self._pack(), rewards, torch.from_numpy(done.astype(np.int64)), extras
