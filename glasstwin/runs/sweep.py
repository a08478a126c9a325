"""Process-parameter split tests: run a recipe over a grid of field values and seeds, in parallel.

The paper's first use of its simulator: change one process parameter at a time (rotation speed,
glass size and mass, chambers, hands, process time, input interval) and find the values that move
the most glass without losing any. A sweep is planned (:mod:`.sweep_grid`: ``--set`` parsed, every
point's recipe validated before any runs), run (:mod:`.sweep_runner`: local processes or Ray tasks,
resumable) and reported (:mod:`.sweep_report`). A sweep folder holds:

* ``sweep.json``: what was asked (recipe text, fields and values, policy, hours, seeds); a sweep
  started again with the same ``--out`` must ask the same thing, and then continues;
* ``points/p0003_s1.json``: one finished (point, seed), written to a temporary file and renamed,
  so a killed sweep never leaves a half-written result and never runs a finished one twice;
* ``results.csv``, ``results.md``: one row per point, KPIs averaged over seeds with their spread;
* ``plots/<field>.png``: each KPI against each swept field (lost glass against rotation speed is
  the paper's figure); ``best.yaml`` with ``--best`` (with ``--target-per-h``: the cheapest point that meets it
  with no glass lost);
* ``pareto.csv``, ``plots/pareto.png``: the lossless points no other beats on both cost and throughput
  (:mod:`.cost`); with ``--search optuna``, ``plots/search.png`` (:mod:`.sweep_search`).

Fields are dotted recipe paths (``robot.rotation_speed_dps``, ``glass.friction``,
``chambers.PC1.process_time_s`` or ``chambers[1].process_time_s``, ``placement``); values are a
comma list or ``start:stop:step`` (inclusive).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from glasstwin.runs.sweep_grid import Axis, SweepPlan, parse_set, parse_values, plan_sweep
from glasstwin.runs.sweep_report import (
    aggregate,
    best_row,
    best_sentence,
    pareto_front,
    plot_sweep,
    write_best,
    write_pareto,
    write_tables,
)
from glasstwin.runs.sweep_runner import read_points, run_point, run_points

# The sweep's library entry points, importable from here (the command line, the tests, the benchmarks).
__all__ = ["Axis", "SweepPlan", "best_row", "parse_set", "parse_values", "plan_sweep", "run_point", "run_sweep", "write_best"]


def run_sweep(
    plan: SweepPlan,
    out: str | Path,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_new: int | None = None,
    use_ray: bool = False,
    ray_address: str | None = None,
) -> dict:
    """Run the missing (point, seed) pairs; keep finished ones; write the tables and plots.

    The points run in local worker processes, or as Ray tasks with ``use_ray`` (``ray_address``: a
    cluster's, else a local instance); both give the same rows for the same seeds. A point that
    fails is reported in ``failed`` with its reason and the others go on; the tables are written for
    the finished points, and running the sweep again retries the failed ones.
    ``max_new`` stops after that many new results (used to test resuming after a kill).
    """
    out = Path(out)
    if plan.search == "grid":
        ran, failed, complete = run_points(plan, out, workers, progress, max_new, use_ray, ray_address)
    else:
        from glasstwin.runs.sweep_search import run_search

        ran, failed, complete = run_search(plan, out, workers, progress, max_new, use_ray, ray_address)
    rows = aggregate(plan, read_points(plan, out))
    result = {
        "out": str(out),
        "points": len(plan.points),
        "seeds": plan.seeds,
        "ran": ran,
        "complete": complete,
        "runner": "ray" if use_ray else "processes",
        "failed": failed,
        "warnings": plan.warnings,
        "rows": rows,
    }
    if complete or (failed and rows):
        write_tables(plan, rows, out)
        result["plots"] = [*plot_sweep(plan, rows, out), write_pareto(plan, rows, out)]
        result["pareto"] = [
            {f: r[f] for f in ("index", *(a.field for a in plan.axes), "cost", "throughput_per_h_mean")}
            for r in pareto_front(rows)
        ]
        if plan.search != "grid":
            from glasstwin.runs.sweep_search import plot_search, search_summary

            result["search"] = search_summary(plan, rows)
            result["plots"].append(plot_search(plan, rows, out))
        result["best_sentence"] = best_sentence(plan, rows)
    return result
