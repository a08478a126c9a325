"""The Gymnasium environment of one cell, on either engine, registered as ``glasstwin/Cell-v0``.

    import gymnasium, glasstwin
    env = gymnasium.make("glasstwin/Cell-v0", recipe="layouts/extension.yaml", engine="timed")

Observation: the recipe's observation vector (:mod:`glasstwin.twin.observations`, ending with the
action mask). Action: ``Discrete(A)``, the paper's actions (:mod:`glasstwin.twin.actions`).
``info["action_mask"]`` and :meth:`GlassTwinGymEnv.action_masks` follow the Gymnasium and
sb3-contrib MaskablePPO conventions; ``info["reward_terms"]`` and ``info["duration_s"]`` carry the
reward split and the simulated seconds of the step; ``info["engine"]`` names the engine.

``reset(seed=s)`` seeds the cell (its arrival jitter), so two resets with the same seed give the
same trajectory under the same actions. An episode is truncated after ``episode_hours`` of
simulated time and terminated when the physics diverges (:mod:`glasstwin.envs.episode`). The
environment holds no rule of its own: it steps the shared cell model (N = 1).
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from glasstwin import GYM_ENV_ID as ENV_ID  # noqa: F401 - registered on ``import glasstwin``
from glasstwin.engines import make_cell
from glasstwin.engines.calibration import Calibration
from glasstwin.envs.episode import episode_end
from glasstwin.recipe import Recipe
from glasstwin.scene.compiler import compile_recipe
from glasstwin.twin.observations import observation_size, observe


class GlassTwinGymEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        recipe: Recipe | str | Path,
        episode_hours: float = 1.0,
        render_mode: str | None = None,
        engine: str = "physics",
        calibration: Calibration | None = None,
    ) -> None:
        """``calibration``: the timed engine's durations (``Calibration.from_planner(scene)`` for the planner's,
        which needs no physics); ``None`` reads them from the cache or measures them on the physics engine."""
        if not isinstance(recipe, Recipe):
            from glasstwin.scene.loading import load_recipe

            recipe = load_recipe(recipe)
        self.recipe = recipe
        self.episode_hours = episode_hours
        self.episode_s = episode_hours * 3600.0
        self.render_mode = render_mode
        self.scene = compile_recipe(recipe)
        self.cell = make_cell(self.scene, 1, engine=engine, nthread=1, calibration=calibration)
        self.engine = engine
        self.kind = recipe.observation
        size = observation_size(self.cell, self.kind)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(self.cell.actions.n)
        self._mask = np.ones(self.action_space.n, dtype=np.int8)
        self._renderer = None

    def _observe(self) -> np.ndarray:
        mask = self.cell.valid_mask()
        self._mask = mask[0].astype(np.int8)
        return observe(self.cell, self.kind, mask)[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.cell.reset(seed=seed)
        obs = self._observe()
        return obs, {"action_mask": self._mask.copy(), "engine": self.engine}

    def step(self, action):
        res = self.cell.step([int(action)])
        obs = self._observe()
        terminated, truncated = episode_end(self.cell, self.episode_s)
        info = {
            "action_mask": self._mask.copy(),
            "reward_terms": {k: float(v[0]) for k, v in res.terms.items()},
            "duration_s": float(res.duration_s[0]),
            "engine": self.engine,
        }
        return obs, float(res.reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def action_masks(self) -> np.ndarray:
        return self._mask.astype(bool)

    def render(self):
        """The overview camera (physics engine: the bodies as simulated)."""
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        if not hasattr(self.cell, "qpos"):
            raise RuntimeError("render: only the physics engine has bodies to draw; make the env with engine='physics'")
        m = self.scene.model
        if self._renderer is None:
            self._renderer = mujoco.Renderer(m, 480, 640)
            self._data = mujoco.MjData(m)
        self._data.qpos[:] = self.cell.qpos[0]
        mujoco.mj_forward(m, self._data)
        self._renderer.update_scene(self._data, camera="overview")
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
