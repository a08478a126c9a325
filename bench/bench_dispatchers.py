"""Every dispatcher of a layout in one table: the rules, the look-ahead and a brain, held to the ceiling and to
each seed's hindsight optimum, with issue 38's targets.

Per layout of ``--layouts``:

* **Runs.** Every scripted rule that fits the robot, each look-ahead of ``--lookahead`` and the layout's brain
  (``--brains``, a path pattern with ``{layout}``; a layout without one gets no brain column) run ``--hours``
  simulated hours on ``--engine`` for ``--seeds`` seeds (0..S-1; one seed where the cell draws nothing at random,
  as every seed is alike there). Throughput is the mean over seeds with its 95 % half-width, lost glass the sum.
* **Hindsight.** On the same seeds, the hindsight optimum over the first ``--window-s`` seconds (every schedule of
  the timed engine searched with the seed's draws known in advance, ``glasstwin bound --hindsight``; docs/bound.md)
  and each policy's deliveries by then on the timed engine, summed over the seeds, with the mean pace (the
  earliest any schedule delivers as many, over the time the policy took). The search cannot cover hours, hence a
  window; where it passes ``--max-states`` it is exact to an earlier time, and every policy is held to that time.
* **Steady bound** (``--steady``). On a cell that draws nothing at random, the most glasses any lossless schedule
  delivers from the empty cell in the run's hours (``glasstwin bound --steady``; docs/bound.md), proven on the timed
  engine: the optimum over the whole run is no higher, so a policy at 0.98 x it is at 0.98 x the optimum. With
  ``--refine``, refined to within 0.1 % of a cycle the cell runs (``glasstwin bound --steady --refine``).
* **Draws' count.** The most any schedule delivers in each seed's run, counted from that seed's own process times
  and faults (``metrics/seed_bound.py``, ``glasstwin bound --hindsight``; on a cell that draws nothing at random,
  from its chambers' fixed times), summed over the seeds: the optimum over the whole run is no higher.
* **Targets** (issue 38). The look-ahead at least min(1.03 x the best rule, 0.98 x the hindsight optimum) with no
  more glass lost than the best rule: met where its throughput is 1.03 x the best rule's (the rule that lost the
  fewest, then delivered the most), its deliveries in the window are 0.98 x the optimum's, or its deliveries over
  the run are 0.98 x the draws' count or (``--steady``) the steady bound's (x >= min(a, b) is
  x >= a or x >= b; each half in its own units; a count above the optimum only makes the check harder). The
  brain at least 0.98 x the look-ahead's throughput, with no more glass lost.

Every run of a seed is one job of a pool of ``--workers`` processes, and so is each seed's hindsight search (up to
``--max-states`` states each); a line on stderr follows each job. List the
layouts whose searches take longest first (a four-step cell with faults, a three-step one): jobs start in order.

Usage: python bench/bench_dispatchers.py [--layouts faults fab_mix ...] [--brains 'out/brains/{layout}/brain.onnx']
       [--lookahead lookahead] [--engine timed] [--hours 2] [--seeds 5] [--window-s 600] [--workers 2]
       [--steady [--refine [--refine-from-s C]]] [--skip-rules R ...] [--results FILE] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

sys.path.insert(0, str(ROOT / "bench"))

from bench_lookahead import LAYOUTS, _path  # noqa: E402 (a layout by name or file, as the look-ahead's bench reads it)
from bench_lookahead import _one as _run  # noqa: E402 (one policy, one seed: the look-ahead bench's job)


def _scene(layout: str):
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    return compile_recipe(load_recipe(_path(layout)))


def _hindsight(job: tuple[str, int, float, tuple[str, ...], int]) -> dict:
    """One seed's hindsight optimum over the window, every rule and each ``also`` policy held to it."""
    layout, seed, window_s, also, max_states = job
    from glasstwin.runs.hindsight import hindsight_table

    started = time.perf_counter()
    table = hindsight_table(_scene(layout), window_s, [seed], also, max_states=max_states)
    row = table["seeds"][0]
    return {"layout": layout, **row, "wall_s": time.perf_counter() - started}


def _steady(job: tuple[str, float, bool, float | None]) -> dict:
    """The steady bound of a deterministic cell over ``hours``, refined where asked (module docstring)."""
    layout, hours, refine, refine_from_s = job
    from glasstwin.runs.steady import steady_bound
    from glasstwin.runs.steady_refine import TOLERANCE

    started = time.perf_counter()
    found = steady_bound(
        _scene(layout),
        horizon_s=3600.0 * hours,
        refine_tolerance=TOLERANCE if refine else None,
        refine_from_cycle_s=refine_from_s,
    )
    keep = ("most_delivered", "cycle_s", "per_h", "exact", "states", "edges", "refined")
    return {"layout": layout, **{k: found[k] for k in keep}, "wall_s": time.perf_counter() - started}


def _follow(pool, fn, jobs: list[tuple], what: str, started: float, results: Path | None) -> list:
    """Every job's result, in the order of ``jobs``, a line on stderr as each comes (a search can take minutes).

    With ``results`` (a JSON-lines file), each result is appended and flushed as its job ends, and a job found
    there already is not run again: a bench stopped part way resumes where it stopped. A line cut short by the
    stop is read as not done."""
    done: dict[str, dict] = {}
    if results is not None and results.exists():
        text = results.read_text()
        if text and not text.endswith("\n"):  # cut short by the stop: dropped, so the next line starts clean
            text = text[: text.rfind("\n") + 1]
            results.write_text(text)
        for line in text.splitlines():
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            done[entry["job"]] = entry["result"]
    keys = [json.dumps([what, *job]) for job in jobs]
    todo = [(k, job) for k, job in zip(keys, jobs, strict=True) if k not in done]
    if len(todo) < len(jobs):
        print(f"{what}: {len(jobs) - len(todo)} of {len(jobs)} read from {results}", file=sys.stderr, flush=True)
    futures = {pool.submit(fn, job): k for k, job in todo}
    for n, future in enumerate(as_completed(futures), start=1):
        done[futures[future]] = result = future.result()
        if results is not None:
            with results.open("a") as f:
                f.write(json.dumps({"job": futures[future], "result": result}) + "\n")
                f.flush()
                os.fsync(f.fileno())
        print(f"{what}: {n}/{len(todo)} ({time.perf_counter() - started:.0f} s)", file=sys.stderr, flush=True)
    return [done[k] for k in keys]


def _draws_bound(layout: str, runs: list[dict], hours: float) -> dict:
    """Each seed's draws' count over the hours, summed over the seeds (``most_delivered``), and per policy the sum
    of the counts over each of its runs, which ends a little past the hours with its last action (``by_policy``:
    what its deliveries, counted to the end, are held to)."""
    from glasstwin.metrics.seed_bound import most_by_draws

    scene = _scene(layout)
    per_seed = {s: most_by_draws(scene, s, 3600.0 * hours)["most_delivered"] for s in sorted({r["seed"] for r in runs})}
    by_policy: dict[str, int] = {}
    for r in runs:
        end_s = 3600.0 * max(hours, r.get("sim_hours", hours))
        by_policy[r["policy"]] = by_policy.get(r["policy"], 0) + most_by_draws(scene, r["seed"], end_s)["most_delivered"]
    return {"per_seed": per_seed, "most_delivered": sum(per_seed.values()), "by_policy": by_policy}


def _random_cell(scene) -> bool:
    from glasstwin.twin.variability import chamber_randomness, has_random_draws

    return has_random_draws(chamber_randomness(scene.recipe), scene.recipe.line)


def layout_rows(layout: str, policies: list[str], runs: list[dict], hindsight: list[dict], ceiling: float) -> dict:
    """One layout's table: per policy its throughput, losses and window figures; the best rule; the targets."""
    from glasstwin.metrics.stats import mean_ci95

    optimum = sum(h["delivered"] for h in hindsight)
    table = {}
    for p in policies:
        mine = [r for r in runs if r["policy"] == p]
        tp, ci = mean_ci95([r["throughput_per_h"] for r in mine])
        window = [h["policies"][p] for h in hindsight]
        table[p] = {
            "throughput_per_h": tp,
            "throughput_per_h_ci95": ci,
            "fraction_of_ceiling": tp / ceiling,
            "lost": sum(r["lost"] for r in mine),
            "ms_per_decision": sum(r["dispatch_ms_per_decision"] for r in mine) / len(mine),
            "window_delivered": sum(w["delivered"] for w in window),
            "window_of_optimum": sum(w["delivered"] for w in window) / optimum if optimum else float("nan"),
            "window_pace": sum(w["pace"] for w in window) / len(window),
            "window_lost": sum(w["lost"] for w in window),
            "delivered": sum(r.get("delivered", 0) for r in mine),
        }
    return {"optimum_delivered": optimum, "policies": table}


def targets(rows: dict, rules: list[str], lookahead: list[str], brain: str | None) -> dict:
    """Issue 38's checks on one layout's rows (see the module's docstring)."""
    table = rows["policies"]
    most = (rows.get("steady") or {}).get("most_delivered")
    draws_bound = rows.get("draws_bound") or {}
    best = min(rules, key=lambda p: (table[p]["lost"], -table[p]["throughput_per_h"]))
    out = {"best_rule": best}
    for spec in lookahead:
        me, rule = table[spec], table[best]
        over_rule = me["throughput_per_h"] / rule["throughput_per_h"]
        window = me["window_of_optimum"]
        of_most = me["delivered"] / most if most else float("nan")
        draws = draws_bound.get("by_policy", {}).get(spec, draws_bound.get("most_delivered"))
        of_draws = me["delivered"] / draws if draws else float("nan")
        out[spec] = {
            "over_best_rule": over_rule,
            "window_of_optimum": window,
            "of_steady_bound": of_most,
            "of_draws_bound": of_draws,
            "met": (over_rule >= 1.03 or window >= 0.98 or of_most >= 0.98 or of_draws >= 0.98) and me["lost"] <= rule["lost"],
        }
    if brain is not None and lookahead:
        me, teacher = table[brain], table[lookahead[0]]
        over = me["throughput_per_h"] / teacher["throughput_per_h"]
        out["brain"] = {"over_lookahead": over, "met": over >= 0.98 and me["lost"] <= teacher["lost"]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", nargs="+", default=LAYOUTS, help="shipped layout names or recipe files")
    ap.add_argument("--brains", default="out/brains/{layout}/brain.onnx", help="each layout's brain ({layout}: its name)")
    ap.add_argument("--lookahead", nargs="+", default=["lookahead"], help="look-ahead policy specs")
    ap.add_argument("--engine", default="timed", choices=["physics", "timed"])
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..S-1 where the cell draws at random, else seed 0")
    ap.add_argument("--window-s", type=float, default=600.0, help="the hindsight search's horizon")
    ap.add_argument("--max-states", type=int, default=2_000_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--steady", action="store_true", help="the steady bound over the run on each cell with no random draws")
    ap.add_argument("--refine", action="store_true", help="with --steady: the bound refined to 0.1 %% of a cycle the cell runs")
    ap.add_argument("--refine-from-s", type=float, help="with --refine: the cycle (s a glass) to start from, as bound's")
    ap.add_argument("--skip-rules", nargs="+", default=[], help="rules not to run (far behind on these cells), to save the time")
    ap.add_argument("--results", type=Path, help="a JSON-lines file that keeps each job's result: a rerun resumes from it")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from glasstwin.engines.calibration import load_or_measure
    from glasstwin.metrics.bound import compute_bound
    from glasstwin.policies import scripted_for
    from glasstwin.runs.simulate import named_policy

    for spec in args.lookahead:
        named_policy(spec)  # a bad spec fails before any run
    plan = {}
    for layout in args.layouts:
        scene = _scene(layout)
        name = Path(layout).stem
        brain = Path(args.brains.format(layout=name))
        rules = [r for r in scripted_for(scene.recipe.robot.arms) if r not in args.skip_rules]
        random = _random_cell(scene)
        plan[layout] = {
            "ceiling": compute_bound(scene)["bound_per_h"],
            "rules": rules,
            "brain": str(brain) if brain.exists() else None,
            "seeds": list(range(args.seeds)) if random else [0],
            "random": random,
        }
        plan[layout]["policies"] = [*rules, *args.lookahead, *([plan[layout]["brain"]] if plan[layout]["brain"] else [])]
        load_or_measure(scene)  # the calibration, measured once here rather than in every worker
    runs = [(lay, p, s, args.hours, args.engine) for lay, pl in plan.items() for p in pl["policies"] for s in pl["seeds"]]
    searches = [
        (lay, s, args.window_s, tuple(p for p in pl["policies"] if p not in pl["rules"]), args.max_states)
        for lay, pl in plan.items()
        for s in pl["seeds"]
    ]
    started = time.perf_counter()
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        windows = _follow(pool, _hindsight, searches, "hindsight searches", started, args.results)
        bounds = [
            (lay, args.hours, args.refine, args.refine_from_s) for lay, pl in plan.items() if args.steady and not pl["random"]
        ]
        steady = _follow(pool, _steady, bounds, "steady bounds", started, args.results)
        results = _follow(pool, _run, runs, "runs", started, args.results)
    reports = []
    for layout, pl in plan.items():
        rows = layout_rows(
            layout,
            pl["policies"],
            [r for r in results if r["layout"] == layout],
            [h for h in windows if h["layout"] == layout],
            pl["ceiling"],
        )
        rows.update(layout=layout, ceiling_per_h=pl["ceiling"], seeds=pl["seeds"], brain=pl["brain"])
        rows["steady"] = next((b for b in steady if b["layout"] == layout), None)
        rows["draws_bound"] = _draws_bound(layout, [r for r in results if r["layout"] == layout], args.hours)
        rows["hindsight"] = [
            {k: h[k] for k in ("seed", "delivered", "exact", "exact_until_s", "states", "faults", "wall_s")}
            for h in windows
            if h["layout"] == layout
        ]
        rows["targets"] = targets(rows, pl["rules"], args.lookahead, pl["brain"])
        reports.append(rows)
    meta = {"engine": args.engine, "hours": args.hours, "window_s": args.window_s, "wall_s": time.perf_counter() - started}
    if args.json:
        print(json.dumps({**meta, "layouts": reports}, indent=2))
        return
    print(
        f"{args.engine} engine, {args.hours:g} h per run (mean ± 95 % interval over the seeds; lost: summed); "
        f"hindsight over the first {args.window_s:.0f} s on the timed engine; {meta['wall_s']:.0f} s in all"
    )
    print(
        "| layout | seeds | policy | glass/h | of the ceiling | lost | ms/decision | "
        + "in the window: delivered, of the optimum, pace |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for rep in reports:
        exact = min(h["exact_until_s"] for h in rep["hindsight"])
        head = f"| {Path(rep['layout']).stem} (ceiling {rep['ceiling_per_h']:.2f}) | {len(rep['seeds'])} "
        print(f"{head}| hindsight optimum | | | | | {rep['optimum_delivered']} (exact to {exact:.0f} s) |")
        if rep["steady"]:
            b = rep["steady"]
            print(
                f"| | | steady bound | {b['per_h']:.2f} (at most {b['most_delivered']} in the run) | "
                f"{100 * b['per_h'] / rep['ceiling_per_h']:.1f} % | | | |"
            )
        if rep["draws_bound"]:
            d = rep["draws_bound"]
            print(f"| | | draws' count | at most {d['most_delivered']} in the runs ({d['per_seed']}) | | | | |")
        for p, r in rep["policies"].items():
            label = "brain" if p == rep["brain"] else p
            spread = f" ± {r['throughput_per_h_ci95']:.2f}" if len(rep["seeds"]) > 1 else ""
            print(
                f"| | | {label} | {r['throughput_per_h']:.2f}{spread} | "
                f"{100 * r['fraction_of_ceiling']:.1f} % | {r['lost']} | {r['ms_per_decision']:.2f} | "
                f"{r['window_delivered']}, {100 * r['window_of_optimum']:.1f} %, {100 * r['window_pace']:.1f} % |"
            )
    print()
    for rep in reports:
        t = rep["targets"]
        line = f"{Path(rep['layout']).stem}: best rule {t['best_rule']}"
        for spec in args.lookahead:
            c = t[spec]
            bound = f", {100 * c['of_steady_bound']:.1f} % of the steady bound" if rep["steady"] else ""
            if rep["draws_bound"]:
                bound += f", {100 * c['of_draws_bound']:.1f} % of the draws' count"
            line += (
                f"; {spec} {c['over_best_rule']:.3f} x the best rule, {100 * c['window_of_optimum']:.1f} % of the "
                f"optimum in the window{bound}: {'met' if c['met'] else 'not met'}"
            )
        if "brain" in t:
            line += f"; brain {t['brain']['over_lookahead']:.3f} x the look-ahead: {'met' if t['brain']['met'] else 'not met'}"
        print(line)


if __name__ == "__main__":
    main()
