"""A population of independent learners in one run: the brain is the member with the best greedy evaluation.

PPO from random weights on the extension cell finds a schedule at or above the swap sequence on most
seeds within a million decisions, and on some settles for good in a slower one (75 % of the ceiling,
the backward sequence's level; docs/benchmarks.md). Its entropy has collapsed by then, so more training
does not help. ``runner.population: P`` trains P members side by side, each a full :class:`Trainer` on
``env.n_cells / P`` cells with its own seed (member 0 has the run's seed), one iteration each in turn,
and every member evaluated on the same cells (the run's evaluation seed). The run's brain is the best
member's brain. Nothing is shared between members, so a member that settles early costs only its share
of the samples.

With a teacher, ``imitation.warm_members: W`` warm-starts only the first W members from its clone and
starts the others from random weights, so one run holds both: the clone is what a cell whose random
play only scraps glass needs (``residency``), and from random weights a learner can leave the teacher's
schedule for a better one, which a clone's learner did not (``extension_variable``, ``cleaning``;
docs/benchmarks.md).

The run folder holds ``config.yaml`` and ``recipe.yaml`` (what it was started with), ``members/mI/``
(each a complete run folder: checkpoints, TensorBoard logs, history, curves, brain), and, for the
run, the chosen member's brain files (their sidecar names the member), ``curves.png`` of the chosen
member, ``history.json`` (every member's evaluations) and ``summary.json``. ``--resume`` resumes every
member from its last checkpoint.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import yaml

from glasstwin.errors import GlasstwinError
from glasstwin.io import atomic_write_text
from glasstwin.training.config import TrainConfig, load_train_config
from glasstwin.training.run_info import training_glass
from glasstwin.training.selection import better_evaluation, selection_seed
from glasstwin.training.trainer import Trainer

MEMBER_SEED_STRIDE = 7919  # member i trains with seed + i * stride (member 0: the run's seed)
BRAIN_FILES = ("brain.onnx", "brain.pt", "brain.json")


class _Counters:
    """What the command line reads of a trainer's environment, summed over the members."""

    def __init__(self, members: list[Trainer]) -> None:
        self.members = members
        self.obs_size = members[0].env.obs_size
        self.n_choices = members[0].env.n_choices

    @property
    def decisions_total(self) -> int:
        return sum(m.env.decisions_total for m in self.members)

    @property
    def sim_s_total(self) -> float:
        return sum(m.env.sim_s_total for m in self.members)


# How a member is made: (recipe, its run folder, its config file or None to resume, seed, resume, engine, the
# evaluation seed every member is selected on). Plain values, so a Ray actor can be made from them elsewhere.
MemberSpec = tuple[str, str, str | None, int, bool, str | None, int]


def make_member(
    recipe_path: str, out: str, config_path: str | None, seed: int, resume: bool, engine: str | None, eval_seed: int
) -> Trainer:
    """One member's :class:`Trainer`, evaluated on the population's evaluation seed."""
    member = Trainer(recipe_path, Path(out), config_path, seed=seed, resume=resume, engine=engine)
    member.eval_seed = eval_seed
    return member


class PopulationTrainer:
    """``runner.population`` members of :class:`Trainer` in one run folder; see the module docstring."""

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
        stored = self.out / "config.yaml"
        if resume:
            if not (self.out / "members").is_dir() or not stored.exists():
                raise GlasstwinError(
                    f"--resume: no population run to resume in {self.out} (expected {self.out / 'members'} and {stored})"
                )
            cfg = TrainConfig.model_validate(yaml.safe_load(stored.read_text()))
            if config_path is not None and load_train_config(config_path) != cfg:
                raise GlasstwinError(
                    f"--config: {config_path} differs from the configuration {self.out} was started with; "
                    "resume without --config, or start a new run"
                )
            seed = int(json.loads((self.out / "population.json").read_text())["seed"])
        else:
            if (self.out / "members").exists() or (self.out / "checkpoints" / "last.pt").exists():
                raise GlasstwinError(
                    f"--out: {self.out} already holds a training run; pass --resume to continue it or choose another --out"
                )
            cfg = load_train_config(config_path)
        if n_cells is not None:
            cfg.env.n_cells = n_cells
        self.cfg, self.seed = cfg, seed
        size = cfg.runner.population
        self.out.mkdir(parents=True, exist_ok=True)
        member_files = {
            warm: self.out / "members" / ("member.yaml" if warm else "member_from_scratch.yaml") for warm in (True, False)
        }
        if not resume:
            member_files[True].parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(stored, yaml.safe_dump(cfg.model_dump(), sort_keys=False))
            for warm in {cfg.warm_member(i) for i in range(size)}:
                member_cfg = cfg.member_config(warm)
                atomic_write_text(member_files[warm], yaml.safe_dump(member_cfg.model_dump(), sort_keys=False))
            atomic_write_text(self.out / "population.json", json.dumps({"seed": seed, "members": size}))
        self.members = self._make_members(
            [
                (
                    str(recipe_path),
                    str(self.out / "members" / f"m{i}"),
                    None if resume else str(member_files[cfg.warm_member(i)]),
                    seed + i * MEMBER_SEED_STRIDE,
                    resume,
                    engine,
                    selection_seed(seed),
                )
                for i in range(size)
            ]
        )
        lead = self.members[0]
        self.recipe, self.scene, self.observation, self.bound = lead.recipe, lead.scene, lead.observation, lead.bound
        self.env = _Counters(self.members)
        if not resume:
            shutil.copyfile(lead.out / "recipe.yaml", self.out / "recipe.yaml")

    # -- the members: in this process, one after another (ray_population.py: as Ray actors) ---------
    def _make_members(self, specs: list[MemberSpec]) -> list:
        return [make_member(*spec) for spec in specs]

    def _warm_start(self, report: Callable[[dict], None] | None) -> None:
        for m in self.members:
            m.warm_start(report)

    def _round(self, total: int) -> list[dict]:
        """One iteration of every member still short of ``total``; their statistics."""
        return [m.iterate(total) for m in self.members if m.iteration < total]

    def _close(self) -> None:
        for m in self.members:
            m.close_run()

    def _finish_members(self, stopped: str) -> list[dict]:
        return [m.finish(stopped) for m in self.members]

    # -- what the command line reads -------------------------------------------------------------
    @property
    def iteration(self) -> int:
        return min(m.iteration for m in self.members)

    @property
    def imitation(self) -> dict | None:
        """The first warm member's cloning figures, once every warm member has cloned (None before, or with none)."""
        warm = [m for m in self.members if m.cfg.imitation.teacher is not None]
        return warm[0].imitation if warm and all(m.imitation is not None for m in warm) else None

    @property
    def history(self) -> list[dict]:
        return sorted(
            ({**e, "member": i} for i, m in enumerate(self.members) for e in m.history), key=lambda e: e["sim_hours_trained"]
        )

    @property
    def best_member(self) -> int:
        best = 0
        for i, m in enumerate(self.members):
            if better_evaluation(m.best, self.members[best].best):
                best = i
        return best

    # -- the loop --------------------------------------------------------------------------------
    def train(
        self,
        iterations: int | None = None,
        minutes: float | None = None,
        report: Callable[[dict], None] | None = None,
    ) -> dict:
        """Every member one iteration in turn until ``iterations`` or ``minutes``; export the best member's brain."""
        total = iterations if iterations is not None else self.cfg.runner.iterations
        t0 = time.perf_counter()
        deadline = None if minutes is None else t0 + 60.0 * minutes
        self._warm_start(report)
        stopped = "iterations"
        while self.iteration < total:
            if deadline is not None and time.perf_counter() >= deadline:
                stopped = "minutes"
                break
            round_stats = self._round(total)
            if report is not None:
                report(self._merged(round_stats, total))
        self._close()
        return self.finish(stopped)

    def _merged(self, stats: list[dict], total: int) -> dict:
        evals = [s["eval"] for s in stats if "eval" in s]
        out = {
            "phase": "ppo",
            "iteration": self.iteration,
            "total": total,
            "sim_hours": self.env.sim_s_total / 3600.0,
            "decisions": self.env.decisions_total,
            "reward_per_decision": sum(s["reward_per_decision"] for s in stats) / len(stats),
            "loss_entropy": sum(s["loss_entropy"] for s in stats) / len(stats),
            "loss_value": sum(s["loss_value"] for s in stats) / len(stats),
            "best": self.members[self.best_member].best,
        }
        if evals:
            best_now = evals[0]
            for e in evals[1:]:
                if better_evaluation(e, best_now):
                    best_now = e
            out["eval"] = best_now
        return out

    def finish(self, stopped: str) -> dict:
        """Each member's brain, then the best member's as the run's, with the population in its sidecar."""
        summaries = self._finish_members(stopped)
        chosen = self.best_member
        src = self.members[chosen].out
        for name in BRAIN_FILES:
            if (src / name).exists():
                shutil.copyfile(src / name, self.out / name)
        if (src / "curves.png").exists():
            shutil.copyfile(src / "curves.png", self.out / "curves.png")
        side_path = self.out / "brain.json"
        sidecar = json.loads(side_path.read_text())
        sidecar["trained"]["population"] = {
            "members": len(self.members),
            "chosen": chosen,
            "selected_by": "best greedy evaluation over the members (fewest stalled cells, then fewest glass lost but to faults, "
            "then highest throughput)",
            "member_best": [m.best for m in self.members],
            "member_seeds": [m.seed for m in self.members],
            "member_teachers": [m.teacher for m in self.members],
        }
        atomic_write_text(side_path, json.dumps(sidecar, indent=2))
        atomic_write_text(self.out / "history.json", json.dumps(self.history, indent=2))
        summary = {
            **{k: summaries[chosen][k] for k in ("recipe", "bound_per_h", "imitation", "engines")},
            "out": str(self.out),
            "seed": self.seed,
            "stopped": stopped,
            "iterations": self.iteration,
            "sim_hours_trained": self.env.sim_s_total / 3600.0,
            "decisions": self.env.decisions_total,
            "glass_in_training": training_glass(
                {
                    k: sum(sm["glass_in_training"][k] for sm in summaries)
                    for k in summaries[0]["glass_in_training"]
                    if k != "delivered_per_lost"
                }
            ),
            "wall_s": sum(m.wall_s for m in self.members),
            "best": self.members[chosen].best,
            "population": {
                "members": len(self.members),
                "chosen": chosen,
                "member_best": [m.best for m in self.members],
                "member_teachers": [m.teacher for m in self.members],
            },
            "brain": str(self.out / "brain.onnx"),
            "curves": str(self.out / "curves.png"),
        }
        atomic_write_text(self.out / "summary.json", json.dumps(summary, indent=2))
        return summary


def check_single_process() -> None:
    """Refuse a launch under torchrun: multi-GPU training (rsl-rl's distributed PPO) is planned, not wired.

    Without this, N ranks would each train on their own and write the same --out (docs/scale.md has the plan).
    """
    world = os.environ.get("WORLD_SIZE", "1")
    if world.strip() not in ("", "1"):
        raise GlasstwinError(
            f"train: started as one of {world} processes (WORLD_SIZE={world}, e.g. under torchrun); multi-GPU training "
            "is not wired yet, so each process would train alone into the same --out. Run one process; the plan for "
            "rsl-rl's distributed PPO over Warp engines is in docs/scale.md"
        )


def make_trainer(
    recipe_path: str | Path,
    out_dir: str | Path,
    config_path: str | Path | None = None,
    seed: int = 0,
    resume: bool = False,
    n_cells: int | None = None,
    engine: str | None = None,
    use_ray: bool = False,
    ray_address: str | None = None,
) -> Trainer | PopulationTrainer:
    """A :class:`Trainer`, or a :class:`PopulationTrainer` when the configuration has ``runner.population`` > 1;
    with ``use_ray``, the population's members as Ray actors (:mod:`glasstwin.training.ray_population`)."""
    check_single_process()
    out = Path(out_dir)
    if resume and (out / "members").is_dir():
        population = True
    elif resume:
        population = False
    else:
        population = load_train_config(config_path).runner.population > 1
    if use_ray:
        if not population:
            raise GlasstwinError(
                "--ray runs a population's members as Ray actors, and this run has one learner (runner.population: 1); "
                "set runner.population in the config, or train without --ray"
            )
        from glasstwin.training.ray_population import RayPopulationTrainer

        return RayPopulationTrainer(
            recipe_path, out, config_path, seed=seed, resume=resume, n_cells=n_cells, engine=engine, address=ray_address
        )
    cls = PopulationTrainer if population else Trainer
    return cls(recipe_path, out, config_path, seed=seed, resume=resume, n_cells=n_cells, engine=engine)
