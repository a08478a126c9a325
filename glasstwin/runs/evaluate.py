"""Evaluating learned policies: a chooser over N cells, and a brain beside the scripted heuristics over seeds.

:func:`run_chooser` runs any ``choose(obs, mask) -> actions`` greedily in N cells: the greedy
evaluations during training (torch). Cells act in lock step until each has run its simulated
hours; the glass count is checked after every step. :func:`evaluate` is ``glasstwin eval``: a brain
(onnxruntime) and the scripted dispatchers, one cell per (policy, seed), aggregated over seeds by
the KPI registry (:func:`over_seeds`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from glasstwin.engines import make_cell
from glasstwin.metrics.bound import compute_bound
from glasstwin.metrics.kpis import kpis_from_events
from glasstwin.metrics.registry import KPIS
from glasstwin.metrics.stats import mean_ci95
from glasstwin.policies import scripted_for
from glasstwin.runs.pool import run_in_processes
from glasstwin.runs.rollout import Chooser, from_chooser, rollout
from glasstwin.runs.simulate import policy_kpis, policy_kpis_in_worker
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.model import CellModel


def mean_kpis(per_cell: list[dict]) -> dict:
    """The per-cell KPIs of one evaluation as one row, aggregated as the KPI registry says (losses summed,
    throughput averaged, the longest stall the worst cell's): :func:`over_seeds` with a cell for a seed."""
    row = over_seeds([{**p, "seed": c} for c, p in enumerate(per_cell)])
    row.pop("seeds", None)
    row.pop("seed", None)
    row["cells"] = len(per_cell)
    return row


def run_chooser(
    scene: CompiledScene,
    choose: Chooser,
    hours: float,
    n_cells: int = 1,
    seed: int = 0,
    nthread: int = 0,
    observation: str | None = None,
    on_step: Callable[[CellModel], None] | None = None,
    progress: Callable[[float], None] | None = None,
    recorder=None,
    engine: str = "physics",
) -> dict:
    """Run ``choose`` greedily in ``n_cells`` cells; ``recorder`` (a RerunRecorder) records cell 0."""
    cell = make_cell(scene, n_cells, engine=engine, nthread=nthread)
    cell.reset(seed=seed)
    if recorder is not None:
        recorder.attach(cell)
    kind = observation or scene.recipe.observation

    def hook(cell: CellModel, res) -> None:
        if recorder is not None:
            recorder.on_step(cell, float(res.reward[recorder.c]))
        if on_step is not None:
            on_step(cell)

    decisions = rollout(cell, from_chooser(choose, kind), hours, on_step=hook, progress=progress)
    names = [c.name for c in scene.recipe.chambers]
    per_cell = []
    for c in range(n_cells):
        k = kpis_from_events(cell.events[c], float(cell.time[c]), names, cell.H)
        k["fault"] = bool(cell.fault[c])
        per_cell.append(k)
    return {"per_cell": per_cell, "mean": mean_kpis(per_cell), "decisions": decisions, "cell": cell}


Job = tuple[str, int]  # (policy, seed)
# (policy, seed, rrd, the seed's hindsight optimum or None) -> the run's KPIs (simulate.policy_kpis)
RunOne = Callable[[str, int, Path | None, dict | None], dict]


def over_seeds(runs: list[dict]) -> dict:
    """One policy's runs on several seeds as one row, as the KPI registry says: sums, means, the worst seed's.

    A registered KPI aggregates as :data:`~glasstwin.metrics.registry.KPIS` declares (a mean only where every
    seed has a number: a lead time is None on a seed that delivered nothing, and then the first seed's
    stands), with ``name + "_ci95"`` where it asks for an interval and ``name + "_per_seed"`` where it asks
    for each seed's value. A float the registry does not name is averaged; anything else (the policy, the
    per-chamber figures, the warnings) is the first seed's. ``fault`` is any seed's; ``seeds`` lists them.
    """
    if len(runs) == 1:
        return runs[0]
    k = dict(runs[0])
    for key, value in runs[0].items():
        kpi = KPIS.get(key)
        aggregate = kpi.aggregate if kpi is not None else "mean" if isinstance(value, float) else None
        if aggregate == "sum":  # None where no seed has the figure (the bending model's counts on a rigid sheet)
            counted = [r[key] for r in runs if r[key] is not None]
            k[key] = sum(counted) if counted else None
        elif aggregate == "max":
            k[key] = max((r[key] for r in runs if r[key] is not None), default=None)
        elif aggregate == "mean" and all(isinstance(r.get(key), float) for r in runs):
            k[key], half = mean_ci95([r[key] for r in runs])
            if kpi is not None and kpi.interval:
                k[f"{key}_ci95"] = half
    k["fault"] = any(r["fault"] for r in runs)
    k["seeds"] = [r["seed"] for r in runs]
    for kpi in KPIS.values():
        if kpi.per_seed and kpi.name in k:
            k[f"{kpi.name}_per_seed"] = [r[kpi.name] for r in runs]
    return k


def eval_policies(scene: CompiledScene, brain: str, baselines: bool = True, also: tuple[str, ...] = ()) -> list[str]:
    """What ``glasstwin eval`` runs: the brain, then (with ``baselines``) the scripted dispatchers that fit the robot,
    then the named policies ``also`` (for example the look-ahead)."""
    return [brain, *(scripted_for(scene.recipe.robot.arms) if baselines else []), *also]


def evaluate(
    scene: CompiledScene,
    brain: str,
    hours: float,
    *,
    seed: int = 0,
    seeds: int = 1,
    baselines: bool = True,
    engine: str = "physics",
    bound: dict | None = None,
    rrd: Path | None = None,
    workers: int = 1,
    recipe_path: Path | str | None = None,
    run_one: RunOne | None = None,
    on_run: Callable[[dict], None] | None = None,
    also: tuple[str, ...] = (),
    optima: dict[int, dict] | None = None,
) -> dict:
    """What ``glasstwin eval --json`` prints: a brain beside the scripted heuristics and the bound, over seeds.

    The seeds are ``seed .. seed + seeds - 1``.

    Every (policy, seed) run is measured against the same bound (computed on ``engine`` if not given);
    the first run (the brain's first seed) is recorded to ``rrd`` if given. With ``workers > 1`` the runs
    are shared among that many processes (:func:`glasstwin.runs.pool.run_in_processes`), each compiling
    ``recipe_path`` again; the figures are the same as in one process. Otherwise each runs here through
    ``run_one`` (default :func:`~glasstwin.runs.simulate.policy_kpis`; a caller passes its own to show
    progress). ``on_run(kpis)`` is called as each run ends.

    The result: ``recipe``, ``hours``, ``seeds``, ``engine``, ``bound_per_h``, ``realised_bound_per_h`` (where
    chambers fail: the mean of the seeds' own ceilings, the same faults under every policy; else None),
    ``brain`` and ``baselines`` (rows of :func:`over_seeds`; the brain's policy reads ``brain (PATH)``),
    ``best_scripted_per_h`` (the best baseline that lost no glass), ``brain_vs_best_scripted``, and ``also``: the
    rows of the other named policies (``also``, for example ``lookahead``), which the best rule does not count.

    With ``optima`` (the timed engine only: each seed's hindsight optimum, :func:`seed_optima`) every run is held
    to its seed's (``fraction_of_hindsight``, ``pace_of_hindsight``) and the optima's figures are in ``hindsight``.
    """
    if bound is None:
        bound = compute_bound(scene, engine=engine)
    optima = optima or {}
    policies = eval_policies(scene, brain, baselines, also)
    jobs: list[Job] = [(p, seed + i) for p in policies for i in range(seeds)]
    if workers > 1 and len(jobs) > 1:
        if recipe_path is None:
            raise ValueError("evaluate with workers > 1 needs recipe_path: each worker compiles the recipe again")
        calls = [
            (str(recipe_path), p, hours, s, bound, engine, rrd if i == 0 else None, optima.get(s))
            for i, (p, s) in enumerate(jobs)
        ]
        done = run_in_processes(
            policy_kpis_in_worker, calls, workers, on_result=None if on_run is None else lambda i, k: on_run(k)
        )
    else:
        if run_one is None:
            run_one = lambda p, s, r, h: policy_kpis(scene, p, hours, s, bound, engine, rrd=r, hindsight=h)  # noqa: E731
        done = []
        for i, (p, s) in enumerate(jobs):
            done.append(run_one(p, s, rrd if i == 0 else None, optima.get(s)))
            if on_run is not None:
                on_run(done[-1])
    runs = dict(zip(jobs, done, strict=True))
    rows = [over_seeds([runs[p, seed + i] for i in range(seeds)]) for p in policies]
    rows[0]["policy"] = f"brain ({brain})"
    others = rows[len(rows) - len(also) :] if also else []
    rows = rows[: len(rows) - len(also)]
    best_scripted = max((r["throughput_per_h"] for r in rows[1:] if r["lost"] == 0), default=None)
    return {
        "recipe": scene.recipe.name,
        "hours": hours,
        "seeds": seeds,
        "engine": engine,
        "bound_per_h": bound["bound_per_h"],
        "realised_bound_per_h": rows[0].get("realised_bound_per_h"),
        "brain": rows[0],
        "baselines": rows[1:],
        "also": others,
        "best_scripted_per_h": best_scripted,
        "brain_vs_best_scripted": rows[0]["throughput_per_h"] / best_scripted if best_scripted else None,
        "hindsight": list(optima.values()) if optima else None,
    }


def seed_optima(
    scene: CompiledScene, seeds: list[int], horizon_s: float, on_seed: Callable[[int], None] | None = None
) -> dict[int, dict]:
    """Each seed's hindsight optimum over ``horizon_s`` (the timed engine's default calibration, which eval's timed
    runs use), as much of it as holding a run to it needs; ``on_seed(seed)`` as each is found."""
    from glasstwin.runs.optimum import best_schedule

    keep = ("seed", "horizon_s", "exact_until_s", "exact", "delivered", "delivery_s", "states")
    optima = {}
    for s in seeds:
        optima[s] = {k: v for k, v in best_schedule(scene, horizon_s, seed=s).items() if k in keep}
        if on_seed is not None:
            on_seed(s)
    return optima
