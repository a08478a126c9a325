"""The dm_control environment: one cell, the paper's actions, ``dm_env`` time steps.

It follows dm_control's suite pattern: a :class:`CellPhysics` (a dm_control ``Physics`` with named
accessors) and a :class:`GlassFlowTask` (``initialize_episode``, ``get_observation``,
``get_reward``), joined by ``control.Environment(..., legacy_step=False)``.

A decision step is a macro action of variable length: ``Physics.step`` runs the pending action
through the shared cell model on the physics engine (N = 1 of
:class:`~glasstwin.engines.physics.PhysicsCell`) and then mirrors the cell's state into
dm_control's ``MjData`` so that its renderer and named indexing show the truth.
The simulated seconds of each step are in ``task.last_duration_s``; its reward terms in
``task.last_terms`` (they sum to the reward).

Episodes end at ``episode_hours`` of simulated time (a truncation: discount 1.0) or when physics
diverges (a termination: discount 0.0, with a ``divergence`` event in the log).
"""

from __future__ import annotations

import collections
import copy

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from glasstwin.engines.physics import PhysicsCell
from glasstwin.envs.episode import episode_end
from glasstwin.recipe import Recipe
from glasstwin.scene.compiler import CompiledScene, compile_recipe
from glasstwin.twin.model import StepResult
from glasstwin.twin.observations import observation_size, observe


class CellPhysics(dm_mujoco.Physics):
    """dm_control Physics whose ``step`` is one macro action of the shared cell logic."""

    cell: PhysicsCell
    pending_action: int | None = None
    last_result: StepResult | None = None

    def attach(self, scene: CompiledScene, skip_idle: bool = True) -> None:
        self.cell = PhysicsCell(scene, 1, nthread=1, skip_idle=skip_idle)
        self.scene = scene

    def step(self, nstep: int = 1) -> None:  # noqa: ARG002 - a decision step is one macro action
        if self.pending_action is None:
            return
        self.last_result = self.cell.step([self.pending_action])
        self.pending_action = None
        self.sync()

    def sync(self) -> None:
        """Copy the cell's state into dm_control's MjData (qpos, qvel, ctrl, time)."""
        d = self.data
        d.qpos[:] = self.cell.qpos[0]
        d.qvel[:] = self.cell.qvel[0]
        d.ctrl[:] = self.cell.ctrl[0]
        d.time = float(self.cell.time[0])
        self.model.body_gravcomp[:] = self.cell.gravcomp[0]
        self.forward()

    # Named accessors, in the spirit of dm_control's suite.
    def chamber_presence(self) -> np.ndarray:
        """Rangefinder distance per chamber (-1 when nothing is above the stage)."""
        return self.data.sensordata[self.cell.chamber_sensor_adr].copy()

    def hand_presence(self) -> np.ndarray:
        return self.data.sensordata[self.cell.hand_sensor_adr].copy()

    def robot_heading_rad(self) -> float:
        return float(self.named.data.qpos["theta"][0])

    def glass_positions(self) -> np.ndarray:
        return np.stack([self.named.data.xpos[b] for b in self.scene.names.glass_bodies])


class GlassFlowTask(base.Task):
    """The glass-flow control task of one cell."""

    def __init__(self, recipe: Recipe, episode_hours: float = 1.0, random: int | None = None) -> None:
        super().__init__(random=random)
        self.recipe = recipe
        self.episode_s = episode_hours * 3600.0
        self.last_terms: dict[str, float] = {}
        self.last_duration_s = 0.0
        self._seed = random if isinstance(random, int) else None

    def initialize_episode(self, physics: CellPhysics) -> None:
        physics.cell.reset(seed=self._seed)
        physics.pending_action = None
        physics.last_result = None
        self.last_terms = {}
        self.last_duration_s = 0.0
        physics.sync()

    def action_spec(self, physics: CellPhysics) -> specs.DiscreteArray:
        return specs.DiscreteArray(physics.cell.actions.n, name="action")

    def observation_spec(self, physics: CellPhysics) -> collections.OrderedDict:
        cell = physics.cell
        kind = self.recipe.observation
        return collections.OrderedDict(
            state=specs.Array((observation_size(cell, kind),), np.float32, name="state"),
            action_mask=specs.BoundedArray((cell.actions.n,), np.int8, 0, 1, name="action_mask"),
        )

    def before_step(self, action, physics: CellPhysics) -> None:
        a = int(np.asarray(action).reshape(()))
        physics.cell.actions.decode(a)  # raises a clear error when out of range
        physics.pending_action = a

    def after_step(self, physics: CellPhysics) -> None:
        res = physics.last_result
        if res is not None:
            self.last_terms = {k: float(v[0]) for k, v in res.terms.items()}
            self.last_duration_s = float(res.duration_s[0])

    def get_observation(self, physics: CellPhysics) -> collections.OrderedDict:
        mask = physics.cell.valid_mask()
        return collections.OrderedDict(
            state=observe(physics.cell, self.recipe.observation, mask)[0],
            action_mask=mask[0].astype(np.int8),
        )

    def get_reward(self, physics: CellPhysics) -> float:
        return float(physics.last_result.reward[0]) if physics.last_result is not None else 0.0

    def get_termination(self, physics: CellPhysics) -> float | None:
        terminated, truncated = episode_end(physics.cell, self.episode_s)
        if terminated[0]:
            return 0.0
        if truncated[0]:
            return 1.0
        return None


def make_env(recipe: Recipe, episode_hours: float = 1.0, seed: int | None = None, skip_idle: bool = True) -> control.Environment:
    """A dm_control environment of the recipe's cell (``legacy_step=False``)."""
    scene = compile_recipe(recipe)
    physics = CellPhysics.from_model(dm_mujoco.wrapper.MjModel(copy.copy(scene.model)))  # its own copy of the model
    physics.attach(scene, skip_idle=skip_idle)
    task = GlassFlowTask(recipe, episode_hours=episode_hours, random=seed)
    return control.Environment(physics, task, legacy_step=False, n_sub_steps=1)
