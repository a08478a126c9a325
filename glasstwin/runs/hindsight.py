"""The hindsight optimum per seed, beside what each dispatcher delivers on that seed: ``bound --hindsight``.

On a cell with random draws the ceiling is an expected value: one run can beat it (a seed with few
faults), and nobody knows how much room a run left. With one seed's draws known in advance the cell is
deterministic (:mod:`glasstwin.runs.draws`) and the schedule search finds the most any schedule delivers
within the horizon on that seed. No dispatcher can do better on it, since none sees the draws ahead; each
rule (and any ``also`` policy: the look-ahead, a brain) is run on the timed engine with the same
calibration and seed and held to it, delivery for delivery:

* ``fraction``: its deliveries within the time the search is exact for, over the optimum's;
* ``pace``: the earliest any schedule delivers as many glasses as it did, over the time its last took (1: as
  early as the best schedule; finer than the count over a short horizon; 0 where it delivered none).

Both are ``metrics/kpis.py: against_hindsight``, which ``eval --hindsight-s`` reports too.
"""

from __future__ import annotations

from collections.abc import Callable

from glasstwin.engines.calibration import Calibration, load_or_measure
from glasstwin.engines.timed import TimedCell
from glasstwin.metrics.kpis import against_hindsight
from glasstwin.metrics.stats import mean_ci95
from glasstwin.policies import scripted_for
from glasstwin.runs.optimum import best_schedule
from glasstwin.runs.simulate import resolve_policy, run_policy
from glasstwin.scene.compiler import CompiledScene


def hindsight_table(
    scene: CompiledScene,
    horizon_s: float,
    seeds: list[int],
    also: tuple[str, ...] = (),
    calibration: Calibration | None = None,
    max_states: int = 2_000_000,
    progress: Callable[[int, float], None] | None = None,
) -> dict:
    """Per seed: the hindsight optimum within ``horizon_s`` and each policy held to it; their means over seeds.

    ``progress(seed_index, simulated_s)`` follows the searches. A policy that delivers more than the optimum on
    a seed would be a bug in the search (or in its draws): it raises.
    """
    cal = calibration if calibration is not None else load_or_measure(scene)
    probe = TimedCell(scene, 1, calibration=cal, log_events=False)
    names = [*scripted_for(probe.H), "random", *also]
    rows = []
    for i, seed in enumerate(seeds):
        report = None if progress is None else (lambda t, i=i: progress(i, t))
        opt = best_schedule(scene, horizon_s, calibration=cal, seed=seed, max_states=max_states, progress=report)
        row = {k: opt[k] for k in ("seed", "exact_until_s", "exact", "delivered", "found_delivered", "states")}
        row.update(lost=opt["kpis"]["lost"], faults=opt["kpis"].get("faults", 0), policies={})
        for name in names:
            policy, _ = resolve_policy(scene, name, seed)
            cell = TimedCell(scene, 1, calibration=cal)
            cell.reset(seed=seed)
            res = run_policy(scene, policy, horizon_s / 3600.0, seed=seed, cell=cell)
            k = against_hindsight({}, opt, res["events"])
            if k["hindsight_run_delivered"] > opt["delivered"]:
                raise AssertionError(
                    f"seed {seed}: {name} delivers {k['hindsight_run_delivered']} glasses by {opt['exact_until_s']:.1f} s, "
                    f"more than the hindsight optimum's {opt['delivered']}"
                )
            row["policies"][name] = {
                "delivered": k["hindsight_run_delivered"],
                "fraction": k["fraction_of_hindsight"],
                "pace": k["pace_of_hindsight"],
                "lost": res["kpis"]["lost"],
            }
        rows.append(row)
    mean, ci = mean_ci95([r["delivered"] for r in rows])
    summary = _per_policy(rows, names)
    for name in names:
        summary[name]["pace"] = sum(r["policies"][name]["pace"] for r in rows) / len(rows)
    return {
        "recipe": scene.recipe.name,
        "engine": "timed",
        "horizon_s": horizon_s,
        "seeds": rows,
        "delivered_mean": mean,
        "delivered_ci95": ci,
        "exact": all(r["exact"] for r in rows),
        "policies": summary,
    }


def draws_table(
    scene: CompiledScene,
    horizon_s: float,
    seeds: list[int],
    also: tuple[str, ...] = (),
    calibration: Calibration | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict:
    """Per seed: the most any schedule delivers by ``horizon_s`` on it, counted from its draws
    (``metrics/seed_bound.py``), and what each policy delivers by then on the timed engine; their means.

    The count holds for every schedule, so it is above the hindsight optimum over the whole run, which no search
    reaches in hours. A policy that delivers more than it on a seed would be a bug in the count: it raises.
    ``progress(seeds_done)`` follows the seeds.
    """
    from glasstwin.metrics.seed_bound import most_by_draws

    cal = calibration if calibration is not None else load_or_measure(scene)
    probe = TimedCell(scene, 1, calibration=cal, log_events=False)
    names = [*scripted_for(probe.H), *also]
    rows = []
    for i, seed in enumerate(seeds):
        row = {"seed": seed, "policies": {}}
        for name in names:
            policy, _ = resolve_policy(scene, name, seed)
            cell = TimedCell(scene, 1, calibration=cal)
            cell.reset(seed=seed)
            res = run_policy(scene, policy, horizon_s / 3600.0, seed=seed, cell=cell)
            # A run ends with its last action, a little past the hours: its deliveries are counted up to them.
            by_then = sum(1 for e in res["events"] if e["event"] == "delivered" and e["t"] <= horizon_s)
            row["policies"][name] = {"delivered": by_then, "lost": res["kpis"]["lost"]}
        most = most_by_draws(scene, seed, horizon_s)
        row.update(most_delivered=most["most_delivered"], bottleneck=most["bottleneck"])
        for name, p in row["policies"].items():
            if p["delivered"] > most["most_delivered"]:
                raise AssertionError(f"seed {seed}: {name} delivers {p['delivered']}, more than the draws allow ({most})")
            p["fraction"] = p["delivered"] / most["most_delivered"] if most["most_delivered"] else 0.0
        rows.append(row)
        if progress is not None:
            progress(i + 1)
    mean, ci = mean_ci95([r["most_delivered"] for r in rows])
    summary = _per_policy(rows, names)
    return {
        "recipe": scene.recipe.name,
        "engine": "timed",
        "horizon_s": horizon_s,
        "seeds": rows,
        "most_delivered_mean": mean,
        "most_delivered_ci95": ci,
        "policies": summary,
    }


def _per_policy(rows: list[dict], names: list[str]) -> dict:
    """Each policy over the seeds: its mean fraction with the 95 % half-width, mean deliveries, glass lost in all."""
    summary = {}
    for name in names:
        fraction, fraction_ci95 = mean_ci95([r["policies"][name]["fraction"] for r in rows])
        summary[name] = {
            "fraction": fraction,
            "fraction_ci95": fraction_ci95,
            "delivered": sum(r["policies"][name]["delivered"] for r in rows) / len(rows),
            "lost": sum(r["policies"][name]["lost"] for r in rows),
        }
    return summary
