"""The training loop: rsl-rl PPO over the batched twin, with checkpoints, evaluations and logs.

The loop is rsl-rl's ``OnPolicyRunner.learn`` written out (collect ``num_steps_per_env`` decisions
per cell, compute returns, update), so that it can stop cleanly after ``--minutes`` of wall time,
checkpoint atomically, evaluate the greedy policy in fresh cells, keep the best brain, and report
simulated hours, throughput and glass lost instead of robot-locomotion figures. The greedy evaluations
and the ranking that picks the brain are :mod:`.selection`; the checkpoint file, :mod:`.checkpoint`; the
TensorBoard scalars and the curve, :mod:`.logs`; what the sidecar says the brain was trained on,
:mod:`.run_info`.

A run folder holds:

* ``config.yaml`` and ``recipe.yaml``: what the run was started with (``--resume`` reuses them);
* ``checkpoints/last.pt`` (every ``save_interval`` iterations and at the end) and
  ``checkpoints/best.pt`` (the best greedy evaluation), each written to a temporary file first and
  renamed, so a run killed while saving keeps its previous checkpoint;
* ``tb/``: TensorBoard logs; ``history.json``: the evaluations; ``curves.png``: the greedy and
  sampled fraction of the ceiling, the losses and the entropy over simulated hours;
* ``brain.onnx``, ``brain.pt``, ``brain.json``: the brain (from the best checkpoint);
* ``summary.json``: the final figures.
"""

from __future__ import annotations

import contextlib
import io
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import yaml

from glasstwin.engines import check_engine
from glasstwin.errors import GlasstwinError
from glasstwin.io import atomic_write_text
from glasstwin.metrics.bound import compute_bound
from glasstwin.metrics.kpis import fraction_of_bound
from glasstwin.policies.brain import recipe_fingerprint
from glasstwin.runs.best_rule import best_scripted
from glasstwin.scene.compiler import CompiledScene, compile_recipe
from glasstwin.scene.loading import load_recipe
from glasstwin.training.checkpoint import (
    CHECKPOINT_FORMAT,
    atomic_torch_save,
    export_from_checkpoint,  # noqa: F401  (glasstwin.cli imports it from here)
    read_checkpoint,
)
from glasstwin.training.config import TrainConfig, load_train_config, rsl_rl_config
from glasstwin.training.curves import plot_curves
from glasstwin.training.export import export_brain
from glasstwin.training.imitation import BEST, clone, collect_demonstrations
from glasstwin.training.logs import curve_point, log_evaluation, log_iteration, open_writer
from glasstwin.training.model import torch_chooser
from glasstwin.training.ppo import SemiMarkovPPO
from glasstwin.training.run_info import phase_engines, trained_on, training_glass
from glasstwin.training.selection import better_evaluation, greedy_evaluation, selection_seed
from glasstwin.training.vecenv import CellVecEnv


class Trainer:
    """One training run in one folder; see the module docstring for what the folder holds."""

    def __init__(
        self,
        recipe_path: str | Path,
        out_dir: str | Path,
        config_path: str | Path | None = None,
        seed: int = 0,
        resume: bool = False,
        n_cells: int | None = None,
        engine: str | None = None,
    ) -> None:
        self.out = Path(out_dir)
        self.ckpt_dir = self.out / "checkpoints"
        last = self.ckpt_dir / "last.pt"
        if resume:
            if not last.exists():
                raise GlasstwinError(f"--resume: no checkpoint to resume in {self.out} (expected {last})")
        elif last.exists():
            raise GlasstwinError(
                f"--out: {self.out} already holds a training run; pass --resume to continue it or choose another --out"
            )
        self.recipe = load_recipe(recipe_path)
        self.cfg: TrainConfig = load_train_config(config_path)
        if resume:
            ck = read_checkpoint(last)
            stored = TrainConfig.model_validate(ck["config"])
            if config_path is not None and stored != self.cfg:
                raise GlasstwinError(
                    f"--config: {config_path} differs from the configuration {self.out} was started with; "
                    "resume without --config, or start a new run"
                )
            self.cfg = stored
            seed = int(ck["seed"])
        if n_cells is not None:
            self.cfg.env.n_cells = n_cells
        if engine is not None:  # e.g. continue on physics a run that trained on the timed engine
            self.cfg.env.engine = check_engine(engine)
        self.seed = seed
        self.eval_seed = selection_seed(seed)  # a population evaluates every member on the same cells
        if self.cfg.env.observation is not None:
            self.recipe = self.recipe.model_copy(update={"observation": self.cfg.env.observation})
        self.observation = self.recipe.observation
        self.scene: CompiledScene = compile_recipe(self.recipe)
        torch.manual_seed(seed)
        self.env = CellVecEnv(
            self.scene,
            self.cfg.env.n_cells,
            self.cfg.env.episode_hours,
            self.cfg.env.nthread,
            seed,
            random_start_decisions=self.cfg.env.random_start_decisions,
            engine=self.cfg.env.engine,
            process_time_scale=self.cfg.env.process_time_scale,
        )
        self.fingerprint = {
            **{k: v for k, v in recipe_fingerprint(self.recipe).items() if k != "recipe"},
            "observation": self.observation,
            "obs_size": self.env.obs_size,
            "n_actions": self.env.n_choices,
            "masked": self.cfg.env.masked,
        }
        self.rsl_cfg = rsl_rl_config(self.cfg, self.env.n_choices)
        with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the models
            self.alg: SemiMarkovPPO = SemiMarkovPPO.construct_algorithm(
                self.env.get_observations(), self.env, self.rsl_cfg, "cpu"
            )
        self.iteration = 0
        self.wall_s = 0.0
        self._obs = None  # the cells' current observations, between iterations
        self._ep_delivered: list[float] = []  # finished training episodes' deliveries per hour
        self.history: list[dict] = []
        self.curve: list[dict] = []  # per iteration: sim hours, sampled fraction, losses, entropy
        self.best: dict | None = None
        self.imitation: dict | None = None
        self.bound = compute_bound(self.scene)
        if resume:
            self._restore(ck)
        else:
            self.out.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.out / "config.yaml", yaml.safe_dump(self.cfg.model_dump(), sort_keys=False))
            atomic_write_text(self.out / "recipe.yaml", yaml.safe_dump(self.recipe.stored_dump(), sort_keys=False))
        self.writer = open_writer(self.out, purge_step=self.iteration if resume else None)

    # -- checkpoints ---------------------------------------------------------------------------
    def _state(self) -> dict:
        return {
            "format": CHECKPOINT_FORMAT,
            "alg": self.alg.save(),
            "iteration": self.iteration,
            "seed": self.seed,
            "fingerprint": self.fingerprint,
            "config": self.cfg.model_dump(),
            "counters": {
                "sim_s": self.env.sim_s_total,
                "decisions": self.env.decisions_total,
                "wall_s": self.wall_s,
                "glass": self.env.cells.glass_counts(),
            },
            "history": self.history,
            "curve": self.curve,
            "best": self.best,
            "imitation": self.imitation,
            "rng": {"torch": torch.get_rng_state()},
        }

    def save(self, name: str = "last.pt") -> Path:
        path = self.ckpt_dir / name
        atomic_torch_save(self._state(), path)
        return path

    def _restore(self, ck: dict) -> None:
        if ck.get("format") != CHECKPOINT_FORMAT:
            raise GlasstwinError("not a glasstwin checkpoint", str(self.ckpt_dir / "last.pt"))
        diff = [
            f"{k}: checkpoint {ck['fingerprint'].get(k)!r}, now {v!r}"
            for k, v in self.fingerprint.items()
            if ck["fingerprint"].get(k) != v
        ]
        if diff:
            raise GlasstwinError(
                ["the checkpoint does not match this recipe (start a new run with another --out):", *diff],
                str(self.ckpt_dir / "last.pt"),
            )
        self.alg.load(ck["alg"], None, strict=True)
        self.iteration = int(ck["iteration"])
        self.env.sim_s_total = float(ck["counters"]["sim_s"])
        self.env.decisions_total = int(ck["counters"]["decisions"])
        self.wall_s = float(ck["counters"]["wall_s"])
        self.env.cells.resume_glass_counts(ck["counters"].get("glass", {}))
        self.history = list(ck["history"])
        self.curve = list(ck.get("curve", []))
        self.best = ck["best"]
        self.imitation = ck["imitation"]
        torch.set_rng_state(ck["rng"]["torch"])

    # -- evaluation ------------------------------------------------------------------------------
    def evaluate(self) -> dict:
        """The greedy evaluation of the current actor on the selection cells (recorded with ``runner.record_evals``)."""
        r = self.cfg.runner
        self.alg.eval_mode()
        rrd = self.out / "recordings" / f"iter_{self.iteration:04d}.rrd" if r.record_evals else None
        label = f"training iteration {self.iteration} (greedy)"
        figures = greedy_evaluation(self.scene, self.alg.actor, r, self.eval_seed, self.observation, self.bound, rrd, label)
        self.alg.train_mode()
        return {
            "iteration": self.iteration,
            "sim_hours_trained": self.env.sim_s_total / 3600.0,
            "wall_s": self.wall_s,
            **figures,
        }

    def _record_eval(self, ev: dict) -> None:
        self.history.append(ev)
        log_evaluation(self.writer, ev, self.iteration)
        if better_evaluation(ev, self.best):
            self.best = ev
            self.save("best.pt")
        atomic_write_text(self.out / "history.json", json.dumps(self.history, indent=2))

    # -- the loop --------------------------------------------------------------------------------
    def warm_start(self, report: Callable[[dict], None] | None = None) -> None:
        im = self.cfg.imitation
        if im.teacher is None or self.imitation is not None:
            return
        t0 = time.perf_counter()
        teacher, choice = im.teacher, None
        if teacher == BEST:
            if report is not None:
                report({"phase": "imitation", "decisions": 0, "total": 1, "teacher": "best (each rule, the cycle)"})
            teacher, choice = best_scripted(self.scene, with_cycle=True)
        record = im.steps_per_cell * self.env.num_envs
        total = record * (1 + im.dagger_rounds)
        a = self.cfg.algorithm
        demos: list[dict] = []
        agreement = []
        for r in range(1 + im.dagger_rounds):
            driver = None
            if r > 0:  # DAgger: the clone drives, the teacher labels
                self.alg.eval_mode()
                driver = torch_chooser(self.alg.actor)
            progress = None
            if report is not None:
                progress = lambda n, d=r * record: report(  # noqa: E731
                    {"phase": "imitation", "decisions": d + n, "total": total, "teacher": teacher}
                )
            demos.append(collect_demonstrations(self.env, teacher, im.steps_per_cell, progress, driver=driver))
            if r > 0:
                agreement.append(float((demos[-1]["took"] == demos[-1]["act"]).mean()))
            self.alg.train_mode()
            self.imitation = clone(self.alg, demos, im, a.gamma, a.discount_unit_s, self.seed + r)
        self.imitation["dagger_rounds"] = im.dagger_rounds
        # Before each refit, how often the clone did what the teacher would have done, in the states it reached.
        self.imitation["clone_agreement_in_its_own_states"] = agreement
        self.imitation["teacher"] = teacher
        self.imitation["teacher_choice"] = choice  # with teacher: best, what each scripted dispatcher delivered
        self.imitation["wall_s"] = time.perf_counter() - t0
        self._record_eval(self.evaluate())
        self.wall_s += time.perf_counter() - t0
        self.save()

    def train(
        self,
        iterations: int | None = None,
        minutes: float | None = None,
        report: Callable[[dict], None] | None = None,
    ) -> dict:
        """Run until ``iterations`` in total are done or ``minutes`` of wall time pass; export the brain."""
        total = iterations if iterations is not None else self.cfg.runner.iterations
        deadline = None if minutes is None else time.perf_counter() + 60.0 * minutes
        self.warm_start(report)
        stopped = "iterations"
        while self.iteration < total:
            if deadline is not None and time.perf_counter() >= deadline:
                stopped = "minutes"
                break
            stats = self.iterate(total)
            if report is not None:
                report(stats)
        self.close_run()
        return self.finish(stopped)

    def close_run(self) -> None:
        """The last evaluation (if the last iteration had none) and checkpoint."""
        if not self.history or self.history[-1]["iteration"] != self.iteration:
            self._record_eval(self.evaluate())
        self.save()
        self.writer.flush()

    def iterate(self, total: int) -> dict:
        """One PPO iteration: collect ``num_steps_per_env`` decisions per cell, update, evaluate and save when due."""
        r = self.cfg.runner
        if self._obs is None:
            self._obs = self.env.get_observations()
            self.alg.train_mode()
        obs = self._obs
        t0 = time.perf_counter()
        rewards, lost = [], 0
        with torch.inference_mode():
            for _ in range(r.num_steps_per_env):
                actions = self.alg.act(obs)
                obs, rew, dones, extras = self.env.step(actions)
                self.alg.process_env_step(obs, rew, dones, extras)
                rewards.append(float(rew.mean()))
                lost += int(extras["lost"].sum())
                log = extras["log"]
                if log:
                    self._ep_delivered.append(log["/episode/delivered_per_h"])
            self.alg.compute_returns(obs)
        self._obs = obs
        collect_s = time.perf_counter() - t0
        self.alg.entropy_coef = self.cfg.algorithm.entropy_coef_at(self.iteration)
        losses = self.alg.update()
        self.iteration += 1
        step_s = time.perf_counter() - t0
        ep = self._ep_delivered
        stats = {
            "phase": "ppo",
            "iteration": self.iteration,
            "total": total,
            "sim_hours": self.env.sim_s_total / 3600.0,
            "decisions": self.env.decisions_total,
            "reward_per_decision": float(np.mean(rewards)),
            "lost_in_rollout": lost,
            "glass_in_training": self.env.cells.glass_counts(),
            "episode_delivered_per_h": ep[-1] if ep else None,
            "collect_s": collect_s,
            "learn_s": step_s - collect_s,
            "learning_rate": self.alg.learning_rate,
            "entropy_coef": self.alg.entropy_coef,
            **{f"loss_{k}": v for k, v in losses.items()},
        }
        log_iteration(self.writer, stats, self.iteration)
        sampled = None if not ep else fraction_of_bound(ep[-1], self.bound["bound_per_h"])
        self.curve.append(curve_point(self.iteration, stats["sim_hours"], sampled, losses, lost))
        stats["sampled_fraction"] = sampled
        if self.iteration % r.eval_interval == 0 or self.iteration == total:
            ev = self.evaluate()
            self._record_eval(ev)
            stats["eval"] = ev
        self.wall_s += time.perf_counter() - t0  # collection, update and evaluation
        stats["wall_s"] = self.wall_s
        if self.iteration % r.save_interval == 0:
            self.save()
        stats["best"] = self.best
        return stats

    def trained_on(self) -> dict:
        """What the brain saw in training (:func:`glasstwin.training.run_info.trained_on`)."""
        return trained_on(self.cfg, self.recipe, self.seed, self.teacher)

    @property
    def teacher(self) -> str | None:
        """The scripted rule this run clones: ``imitation.teacher``, with ``best`` resolved once it has cloned."""
        return self.imitation["teacher"] if self.imitation else self.cfg.imitation.teacher

    def engines(self) -> dict:
        """The engine each phase ran on: what the figures of the run come from."""
        return phase_engines(self.cfg)

    def finish(self, stopped: str) -> dict:
        """Export the brain from the best checkpoint and write summary.json."""
        best_path = self.ckpt_dir / "best.pt"
        src = torch.load(best_path, weights_only=False, map_location="cpu") if best_path.exists() else self._state()
        current = self.alg.save()
        self.alg.load(src["alg"], {"actor": True}, strict=True)
        info = {
            "iteration": src["iteration"],
            "selected_by": "best greedy evaluation (fewest stalled cells, then fewest glass lost but to faults, "
            "then highest throughput)",
            "evaluation": src["best"],
            "config": self.cfg.model_dump(),
            "imitation": self.imitation,
            "sim_hours_trained": src["counters"]["sim_s"] / 3600.0,
            "wall_s": src["counters"]["wall_s"],
            "trained_on": self.trained_on(),
        }
        sidecar = export_brain(self.alg.actor, self.scene, self.observation, self.out, info)
        self.alg.load(current, {"actor": True}, strict=True)
        curves = plot_curves(
            self.history, self.curve, self.out / "curves.png", f"{self.recipe.name}: {self.out.name} (seed {self.seed})"
        )
        summary = {
            "recipe": self.recipe.name,
            "out": str(self.out),
            "seed": self.seed,
            "stopped": stopped,
            "engines": self.engines(),
            "iterations": self.iteration,
            "sim_hours_trained": self.env.sim_s_total / 3600.0,
            "decisions": self.env.decisions_total,
            "glass_in_training": training_glass(self.env.cells.glass_counts()),
            "wall_s": self.wall_s,
            "bound_per_h": self.bound["bound_per_h"],
            "best": self.best,
            "imitation": self.imitation,
            "brain": str(self.out / sidecar["files"]["onnx"]),
            "curves": str(curves),
        }
        atomic_write_text(self.out / "summary.json", json.dumps(summary, indent=2))
        self.writer.close()
        return summary
