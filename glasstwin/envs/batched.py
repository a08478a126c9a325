"""N cells stepped together for training: the batched twin over the same cell logic.

``step(actions)`` carries out one macro action in every cell (in native threads through
``mujoco.batch``), returns observations, rewards, terminations, truncations and per-cell step
durations, and resets the cells whose episode ended inside the same call, as rsl-rl expects. The
observation returned for a reset cell is its fresh first observation; the reward and flags belong
to the step that ended the episode.

With ``random_start_decisions = N > 0`` every fresh episode begins from a mid-run state: after the
reset each cell plays between 0 and N uniformly random valid actions (their rewards are not
returned), so the learner also sees glass already in chambers and on hands, states an empty cell
reaches only once a policy is good. Episode length, deliveries and losses count from the end of
that prefix.
"""

from __future__ import annotations

import numpy as np

from glasstwin.engines import make_cell
from glasstwin.envs.episode import episode_end
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.events import COUNTERS, EXITS, LOST_EVENTS
from glasstwin.twin.observations import observation_size, observe


class BatchedCells:
    def __init__(
        self,
        scene: CompiledScene,
        n_cells: int,
        episode_hours: float = 0.5,
        nthread: int = 0,
        seed: int = 0,
        skip_idle: bool = True,
        random_start_decisions: int = 0,
        engine: str = "physics",
        log_events: bool = False,
        process_time_scale: tuple[float, float] | None = None,
    ) -> None:
        self.scene = scene
        self.cell = make_cell(scene, n_cells, engine=engine, nthread=nthread, skip_idle=skip_idle, log_events=log_events)
        self.cell.reset(seed=seed)
        self.engine = engine
        self.kind = scene.recipe.observation
        self.episode_s = episode_hours * 3600.0
        self.n = n_cells
        self.obs_size = observation_size(self.cell, self.kind)
        self.n_actions = self.cell.actions.n
        self.episode_steps = np.zeros(n_cells, dtype=np.int64)
        self.random_start_decisions = random_start_decisions
        self.rng = np.random.default_rng((seed, 1))
        self.start_s = np.zeros(n_cells)
        self.start_delivered = np.zeros(n_cells, dtype=np.int64)
        self.start_lost = np.zeros(n_cells, dtype=np.int64)
        self.process_time_scale = process_time_scale
        self.glass_before = dict.fromkeys(COUNTERS, 0)  # the glass counters of every episode that has ended
        self._new_episode(np.arange(n_cells))

    def resume_glass_counts(self, saved: dict[str, int]) -> None:
        """Carry a checkpoint's counts (:meth:`glass_counts`) into a resumed run's fresh cells."""
        for name in COUNTERS:
            self.glass_before[name] = int(saved.get(name, 0)) - int(getattr(self.cell.counters, name).sum())

    def glass_counts(self) -> dict[str, int]:
        """The glass of every episode so far, the running ones included (the paper's '10,409 glasses were input'):
        entered, each exit's count, ``lost`` (their sum over the lost ones), ``slipped`` and ``inside`` (in a cell
        when its episode ended, which a reset clears, or in a running one now)."""
        c = self.cell.counters
        out = {name: int(self.glass_before[name] + getattr(c, name).sum()) for name in COUNTERS}
        out["lost"] = sum(out[EXITS[e].counter] for e in LOST_EVENTS)
        out["inside"] = out["entered"] - sum(out[e.counter] for e in EXITS.values())
        return out

    def _new_episode(self, ids: np.ndarray) -> None:
        """Freshly reset cells ``ids``: draw their process-time scale (if randomised), then the mid-run start."""
        if self.process_time_scale is not None:
            lo, hi = self.process_time_scale
            self.cell.process_scale[ids] = self.rng.uniform(lo, hi, len(ids))
        self._start_mid_run(ids)

    def _start_mid_run(self, ids: np.ndarray) -> None:
        """Play 0..N random valid actions in the freshly reset cells ``ids``; mark where their episodes start."""
        left = {int(c): int(self.rng.integers(0, self.random_start_decisions + 1)) for c in ids}
        left = {c: n for c, n in left.items() if n > 0}
        while left:
            act = np.array(sorted(left), dtype=np.int64)
            mask = self.cell.valid_mask()
            self.cell.step([int(self.rng.choice(np.flatnonzero(mask[c]))) for c in act], ids=act)
            left = {c: n - 1 for c, n in left.items() if n > 1 and not self.cell.fault[c]}
        # A cell that diverged in the prefix stays faulted: its next step reports the termination.
        self.start_s[ids] = self.cell.time[ids]
        self.start_delivered[ids] = self.cell.counters.delivered[ids]
        self.start_lost[ids] = self.cell.lost()[ids]

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        mask = self.cell.valid_mask()
        return observe(self.cell, self.kind, mask), mask

    def step(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        lost_before = self.cell.lost()
        res = self.cell.step(np.asarray(actions, dtype=np.int64))
        lost_now = self.cell.lost() - lost_before
        self.episode_steps += 1
        terminated, truncated = episode_end(self.cell, self.episode_s, self.start_s)
        done = terminated | truncated
        finished = {
            "delivered": (self.cell.counters.delivered - self.start_delivered)[done],
            "lost": (self.cell.lost() - self.start_lost)[done],
            "sim_s": (self.cell.time - self.start_s)[done],
        }
        if done.any():
            self.cell.check_conservation()
            ids = np.flatnonzero(done)
            for name in COUNTERS:
                self.glass_before[name] += int(getattr(self.cell.counters, name)[ids].sum())
            self.cell.reset(ids)
            self._new_episode(ids)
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
            "lost": lost_now,
            "finished": finished,
        }
