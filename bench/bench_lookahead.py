"""The look-ahead dispatcher beside every scripted rule, over seeds, with the target of issue 38.

For each layout of ``--layouts``, every scripted rule that fits its robot and each look-ahead of ``--lookahead``
(policy specs, docs/lookahead.md) run ``--seeds`` seeds (0..S-1) of ``--hours`` simulated hours on ``--engine``
in a pool of ``--workers`` processes. Prints per layout the ceiling (``glasstwin bound``), each policy's
throughput as the mean over seeds ± the half-width of its 95 % interval (Student's t), its fraction of the
ceiling, the glass lost (summed over seeds), the dispatcher's wall time per decision, and for each look-ahead its
throughput over the best rule's (the best rule that lost the fewest glass, then delivered the most) and whether it
reaches 1.03 x the best rule with no more glass lost. The other half of the issue's target, 0.98 x each seed's
hindsight optimum, is ``bench/bench_hindsight.py``'s (over the minutes the hindsight search covers).

Usage: python bench/bench_lookahead.py [--engine physics] [--hours 2] [--seeds 5] [--workers 2]
       [--layouts faults fab_mix ...] [--lookahead lookahead lookahead:actions=all] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LAYOUTS = ["faults", "fab_mix", "cleaning", "extension_variable", "residency", "two_step_cluster"]
KEYS = ("throughput_per_h", "delivered", "lost", "dispatch_ms_per_decision", "sim_hours")


def _one(args: tuple[str, str, int, float, str]) -> dict:
    layout, policy, seed, hours, engine = args
    from glasstwin.runs.simulate import run_spec
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    scene = compile_recipe(load_recipe(_path(layout)))
    k = run_spec(scene, policy, hours, seed=seed, engine=engine)["kpis"]
    return {"layout": layout, "policy": policy, "seed": seed, **{key: k[key] for key in KEYS}}


def _path(layout: str) -> Path:
    """A shipped layout by name, or a recipe file."""
    p = Path(layout)
    return p if p.suffix in (".yaml", ".yml") else ROOT / "layouts" / f"{layout}.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", nargs="+", default=LAYOUTS, help="shipped layout names or recipe files")
    ap.add_argument("--lookahead", nargs="+", default=["lookahead"], help="look-ahead policy specs")
    ap.add_argument("--engine", default="physics", choices=["physics", "timed"])
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from glasstwin.engines.calibration import load_or_measure
    from glasstwin.metrics.bound import compute_bound
    from glasstwin.metrics.stats import mean_ci95
    from glasstwin.policies import scripted_for
    from glasstwin.runs.simulate import named_policy
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    for spec in args.lookahead:
        named_policy(spec)  # a bad spec fails before any run
    ceilings, policies, jobs = {}, {}, []
    for layout in args.layouts:
        scene = compile_recipe(load_recipe(_path(layout)))
        ceilings[layout] = compute_bound(scene)["bound_per_h"]
        load_or_measure(scene)  # the look-ahead's calibration (and the timed engine's), measured once here
        policies[layout] = [*scripted_for(scene.recipe.robot.arms), *args.lookahead]
        jobs += [(layout, p, s, args.hours, args.engine) for p in policies[layout] for s in range(args.seeds)]
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        runs = list(pool.map(_one, jobs))
    rows = []
    for layout in args.layouts:
        mine = {p: [r for r in runs if r["layout"] == layout and r["policy"] == p] for p in policies[layout]}
        table = []
        for p, rs in mine.items():
            tp, ci = mean_ci95([r["throughput_per_h"] for r in rs])
            ms = sum(r["dispatch_ms_per_decision"] for r in rs) / len(rs)
            lost = sum(r["lost"] for r in rs)
            table.append({"layout": layout, "policy": p, "throughput_per_h": tp, "throughput_per_h_ci95": ci,
                          "fraction_of_ceiling": tp / ceilings[layout], "lost": lost, "ms_per_decision": ms,
                          "ceiling_per_h": ceilings[layout], "seeds": len(rs)})  # fmt: skip
        rules = [r for r in table if r["policy"] not in args.lookahead]
        best = min(rules, key=lambda r: (r["lost"], -r["throughput_per_h"]))
        for r in table:
            r["best_rule"] = best["policy"]
            if r["policy"] in args.lookahead:
                r["vs_best_rule"] = r["throughput_per_h"] / best["throughput_per_h"]
                r["meets_1_03_best_rule"] = r["vs_best_rule"] >= 1.03 and r["lost"] <= best["lost"]
        rows += table
    if args.json:
        print(json.dumps({"engine": args.engine, "hours": args.hours, "seeds": args.seeds, "rows": rows}, indent=2))
        return
    print(f"{args.engine} engine, {args.hours:g} h x {args.seeds} seeds per row (mean ± 95 % interval; lost: sum)")
    print("| layout | policy | glass/h | of the ceiling | lost | ms/decision | over the best rule |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        vs = f"{r['vs_best_rule']:.3f} ({r['best_rule']})" if "vs_best_rule" in r else ""
        print(
            f"| {r['layout']} | {r['policy']} | {r['throughput_per_h']:.2f} ± {r['throughput_per_h_ci95']:.2f} | "
            f"{100 * r['fraction_of_ceiling']:.1f} % | {r['lost']} | {r['ms_per_decision']:.2f} | {vs} |"
        )


if __name__ == "__main__":
    main()
