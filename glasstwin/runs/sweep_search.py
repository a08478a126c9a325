"""A sweep past the grid: Optuna picks the points (``glasstwin sweep ... --search optuna --trials N``).

A grid grows as the product of its axes (6 fields of 5 values: 15,625 runs); a search runs ``--trials`` points
of the same axes, each chosen from what the earlier ones gave. The runner, the folder, the tables, the plots,
``--best`` and the Ray backend are the grid's: trial ``i`` is point ``i`` of the plan, kept in
``points/p000i_s<seed>.json``.

What it optimises follows from the question:

* ``--target-per-h X``: the cost of the cell (:mod:`glasstwin.runs.cost`), with a point that loses glass or moves
  less than X penalised by its shortfall (TPE, one objective);
* no target, axes that change the cost (a step's ``count``, ``robot.arms``, ``robot.hands``, ``placement``):
  throughput against cost (NSGA-II, two objectives: the Pareto front);
* otherwise the throughput (TPE).

A point that lost glass under any seed scores its losses (negative) as its throughput: no lossless design is
worse than it. Each axis is searched over its listed values (an ordered index for numbers, a category
otherwise), so a search can only pick what a grid over the same ``--set`` would have run; a trial at a point
an earlier trial ran takes its results instead of running again.

**Reproducible and resumable.** Trials are asked :data:`BATCH` at a time; each batch comes from a new study
holding the finished trials and a sampler seeded with ``(seed, batch)``, so the points a batch asks for depend
only on the results before it and the seed. A search killed and started again with the same ``--out`` rebuilds
the same batches from its kept results, runs only what is missing, and ends at the same best point as one that
was never stopped (the runs themselves are deterministic under their seeds).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

from glasstwin.errors import GlasstwinError, RecipeError
from glasstwin.runs.sweep_grid import SweepPlan
from glasstwin.runs.sweep_report import aggregate, meets_target
from glasstwin.runs.sweep_runner import (
    claim_folder,
    point_path,
    ray_start,
    read_points,
    record_result,
    run_todo,
    worker_pool,
)

BATCH = 4  # trials asked at once (and run in parallel); part of what makes a search reproducible
PENALTY = 1e6  # a target's objective: cost + PENALTY x (shortfall as a fraction of the target + glass lost)
COST_FIELDS = ("robot.arms", "robot.hands", "placement")  # with any ".count": the fields that change a cell's cost


def _optuna():
    try:
        import optuna
    except ImportError:
        raise GlasstwinError("--search optuna: Optuna is not installed; pip install 'glasstwin[search]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def objectives(plan: SweepPlan) -> list[str]:
    """What the search optimises: ``["cost"]``, ``["throughput", "cost"]`` or ``["throughput"]``."""
    if plan.target_per_h is not None:
        return ["cost"]
    if any(a.field in COST_FIELDS or a.field.endswith(".count") for a in plan.axes):
        return ["throughput", "cost"]
    return ["throughput"]


def _numeric(values: tuple) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def distributions(plan: SweepPlan) -> dict:
    """Each axis as an Optuna distribution over the indices of its values (ordered where they are numbers)."""
    optuna = _optuna()
    out = {}
    for a in plan.axes:
        n = len(a.values)
        ordered = _numeric(a.values) and list(a.values) == sorted(a.values)
        out[a.field] = (
            optuna.distributions.IntDistribution(0, n - 1)
            if ordered
            else optuna.distributions.CategoricalDistribution(list(range(n)))
        )
    return out


def trial_values(plan: SweepPlan, row: dict | None) -> list[float]:
    """A finished trial's objective values (``row``: its KPIs over seeds; None: its recipe was invalid)."""
    goals = objectives(plan)
    if row is None:
        return [-PENALTY if g == "throughput" else PENALTY * 10 for g in goals]
    lost = row["lost_max"] > 0
    throughput = -float(row["lost_mean"]) if lost else float(row["throughput_per_h_mean"])
    if goals == ["cost"]:
        short = max(0.0, plan.target_per_h - row["throughput_per_h_mean"]) / plan.target_per_h
        feasible = meets_target(row, plan.target_per_h)
        return [row["cost"] + (0.0 if feasible else PENALTY * (short + float(row["lost_mean"]) + (1.0 if lost else 0.0)))]
    return [throughput if g == "throughput" else row["cost"] for g in goals]


def _sampler(plan: SweepPlan, batch: int):
    optuna = _optuna()
    seed = (plan.search_seed * 1_000_003 + batch) % 2**32
    if len(objectives(plan)) > 1:
        return optuna.samplers.NSGAIISampler(seed=seed, population_size=max(4, BATCH))
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(10, max(4, plan.trials // 3)))


def _directions(plan: SweepPlan) -> list[str]:
    return ["maximize" if g == "throughput" else "minimize" for g in objectives(plan)]


def _ask_batch(plan: SweepPlan, batch: int, history: list[tuple[dict, list[float]]], n: int) -> list[dict]:
    """The indices (field -> index of its value) of the next ``n`` trials, from a study of the finished ones."""
    optuna = _optuna()
    dists = distributions(plan)
    study = optuna.create_study(directions=_directions(plan), sampler=_sampler(plan, batch))
    for params, values in history:
        study.add_trial(optuna.trial.create_trial(params=params, distributions=dists, values=values))
    return [study.ask(dists).params for _ in range(n)]


def _check_kept(out: Path, index: int, point: dict) -> None:
    """A kept result of trial ``index`` must be of the point the search asks for now (else the folder was written
    by another sampler, e.g. another Optuna release, and its results cannot be reused)."""
    kept = point_path(out, index, 0)
    if kept.exists():
        was = json.loads(kept.read_text())["point"]
        if was != json.loads(json.dumps(point)):
            raise GlasstwinError(
                f"--out: {out} holds trial {index} at {was}, but this search asks for {point} there (another Optuna "
                "release samples differently); choose another --out"
            )


def _reuse_repeats(plan: SweepPlan, out: Path, ids: list[int]) -> None:
    """A trial at a point an earlier trial ran takes that trial's results (the runs are deterministic under their
    seeds): a sampler that asks again costs nothing."""
    first_of = {}
    for i, text in enumerate(plan.texts[: min(ids, default=0)]):
        if text and all(point_path(out, i, s).exists() for s in range(plan.seeds)):
            first_of.setdefault(text, i)
    for i in ids:
        earlier = first_of.get(plan.texts[i])
        if earlier is None:
            continue
        for s in range(plan.seeds):
            if not point_path(out, i, s).exists():
                record_result(plan, out, i, s, json.loads(point_path(out, earlier, s).read_text())["kpis"])


def run_search(
    plan: SweepPlan,
    out: Path,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_new: int | None = None,
    use_ray: bool = False,
    ray_address: str | None = None,
) -> tuple[int, list[dict], bool]:
    """Run the search's trials that have no result in ``out`` yet; (how many runs ran, the failures, all done).

    ``plan.points`` and ``plan.texts`` receive every trial's point, in trial order. ``max_new`` stops after that
    many new runs (used to test resuming after a kill).
    """
    import os

    _optuna()
    claim_folder(plan, out)
    total = plan.trials * plan.seeds
    history: list[tuple[dict, list[float]]] = []
    ran, failed, invalid = 0, [], {}
    workers = max(1, min(workers or os.cpu_count() or 1, BATCH * plan.seeds))
    started = ray_start(ray_address) if use_ray else False
    pool = None if use_ray or workers == 1 else worker_pool(workers)
    try:
        for batch in range(math.ceil(plan.trials / BATCH)):
            first = batch * BATCH
            asked = _ask_batch(plan, batch, history, min(BATCH, plan.trials - first))
            for j, params in enumerate(asked):
                combo = tuple(a.values[params[a.field]] for a in plan.axes)
                try:
                    point, text, _ = plan.build_point(combo)
                except RecipeError as exc:
                    point, text = {a.field: v for a, v in zip(plan.axes, combo, strict=True)}, ""
                    invalid[first + j] = "; ".join(exc.problems)
                _check_kept(out, first + j, point)
                plan.points.append(point)
                plan.texts.append(text)
            ids = [first + j for j in range(len(asked)) if first + j not in invalid]
            _reuse_repeats(plan, out, ids)
            todo = [(i, s) for i in ids for s in range(plan.seeds) if not point_path(out, i, s).exists()]
            done = sum(1 for i in range(first + len(asked)) for s in range(plan.seeds) if point_path(out, i, s).exists())
            if progress:
                progress(done + len(invalid) * plan.seeds, total)
            if max_new is not None:
                todo = todo[: max(0, max_new - ran)]

            def one_more() -> None:
                nonlocal done
                done += 1
                if progress:
                    progress(done + len(invalid) * plan.seeds, total)

            new_runs, new_failed = run_todo(plan, out, todo, workers, use_ray, ray_address, pool, one_more)
            ran += new_runs
            failed += new_failed
            records = read_points(plan, out)
            if failed or any(len(records[i]) < plan.seeds for i in ids):
                break  # stopped (max_new) or a run failed: the next batch needs this one's results
            rows = {r["index"]: r for r in aggregate(plan, records)}
            for j, params in enumerate(asked):
                history.append((params, trial_values(plan, rows.get(first + j))))
    finally:
        if pool is not None:
            pool.shutdown()
        if started:
            import ray

            ray.shutdown()
    plan.warnings += [f"trial {i} is not a valid cell, scored as the worst: {why}" for i, why in sorted(invalid.items())]
    return ran, failed, len(history) == plan.trials


def search_summary(plan: SweepPlan, rows: list[dict]) -> dict:
    """What the search optimised and its best value per trial so far (the history plot's line)."""
    goals = objectives(plan)
    by_index = {r["index"]: r for r in rows}
    best, line = None, []
    for i in range(len(plan.points)):
        r = by_index.get(i)
        if r is not None and goals[0] == "cost":
            v = trial_values(plan, r)[0]
            best = v if best is None or v < best else best
        elif r is not None and r["lost_max"] == 0:
            v = r["throughput_per_h_mean"]
            best = v if best is None or v > best else best
        line.append(best)
    return {"search": plan.search, "objectives": goals, "trials": plan.trials, "seed": plan.search_seed, "best_so_far": line}


def plot_search(plan: SweepPlan, rows: list[dict], out: Path) -> str:
    """``plots/search.png``: each trial's throughput (or, with a target, its cost where it meets it) and the best so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = search_summary(plan, rows)
    by_index = {r["index"]: r for r in rows}
    key, label = ("cost", "cost of a cell that meets the target") if summary["objectives"] == ["cost"] else (
        "throughput_per_h_mean", "glass/h")  # fmt: skip
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    for i, r in by_index.items():
        ok = r["lost_max"] == 0 and (plan.target_per_h is None or meets_target(r, plan.target_per_h))
        ax.plot(i, r[key], "o" if ok else "x", c="tab:blue" if ok else "tab:red", ms=4)
    ax.plot(range(len(summary["best_so_far"])), summary["best_so_far"], c="k", lw=1, label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{Path(plan.source).name}: Optuna search, seed {plan.search_seed} (x: lost glass or short)", fontsize=9)
    fig.tight_layout()
    (out / "plots").mkdir(exist_ok=True)
    path = out / "plots" / "search.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return str(path)
