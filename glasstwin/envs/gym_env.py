"""Gymnasium adapter over the dm_control environment (so it holds no cell rule of its own).

Observation: the ``state`` vector (which ends with the action mask). Action: ``Discrete(K)``.
``info["action_mask"]`` and :meth:`GlassTwinGymEnv.action_masks` follow the Gymnasium and
sb3-contrib MaskablePPO conventions; ``info["reward_terms"]`` and ``info["duration_s"]`` carry the
reward split and the simulated seconds of the step.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from glasstwin.envs.dm import make_env
from glasstwin.recipe import Recipe


class GlassTwinGymEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, recipe: Recipe, episode_hours: float = 1.0, render_mode: str | None = None) -> None:
        self.recipe = recipe
        self.episode_hours = episode_hours
        self.render_mode = render_mode
        self._env = make_env(recipe, episode_hours=episode_hours)
        spec = self._env.observation_spec()["state"]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=spec.shape, dtype=np.float32)
        self.action_space = gym.spaces.Discrete(self._env.action_spec().num_values)
        self._mask = np.ones(self.action_space.n, dtype=np.int8)

    @property
    def dm_env(self):
        return self._env

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        ts = self._env.reset()
        self._mask = ts.observation["action_mask"]
        return ts.observation["state"].copy(), {"action_mask": self._mask.copy()}

    def step(self, action):
        ts = self._env.step(int(action))
        self._mask = ts.observation["action_mask"]
        task = self._env.task
        terminated = ts.last() and ts.discount == 0.0
        truncated = ts.last() and not terminated
        info = {
            "action_mask": self._mask.copy(),
            "reward_terms": dict(task.last_terms),
            "duration_s": task.last_duration_s,
        }
        return ts.observation["state"].copy(), float(ts.reward or 0.0), terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        return self._mask.astype(bool)

    def render(self):
        if self.render_mode == "rgb_array":
            return self._env.physics.render(480, 640, camera_id="overview")
        return None
