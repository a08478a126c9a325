"""Every rule and the look-ahead held to each seed's hindsight optimum, with issue 38's target.

For each layout of ``--layouts`` and each seed (``--seeds`` from ``--seed``, or the list ``--seed-list``), the
hindsight optimum over ``--horizon-s`` simulated seconds (every schedule searched on the timed engine with the
seed's draws known in advance, ``glasstwin bound --hindsight``; docs/bound.md) and every scripted rule, ``random``
and each look-ahead of ``--lookahead`` on the same seed and calibration. Prints per seed the optimum, the time it
is exact to and each policy's deliveries by then (with its pace: the earliest any schedule delivers as many, over
the time it took); per layout the deliveries summed over the seeds, and for each look-ahead whether it reaches the
target, min(1.03 x the best rule, 0.98 x the optimum) in deliveries with no more glass lost than the best rule
(the rule that delivered the most over the seeds, then lost the fewest).

Usage: python bench/bench_hindsight.py [--layouts faults extension_variable] [--horizon-s 600] [--seeds 5]
       [--seed 0 | --seed-list 5 15 97] [--lookahead lookahead] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LAYOUTS = ["faults", "extension_variable"]


def _path(layout: str) -> Path:
    """A shipped layout by name, or a recipe file."""
    p = Path(layout)
    return p if p.suffix in (".yaml", ".yml") else ROOT / "layouts" / f"{layout}.yaml"


def layout_report(layout: str, horizon_s: float, seeds: list[int], lookahead: list[str]) -> dict:
    """One layout's hindsight table, its sums over the seeds and the target check of each look-ahead."""
    from glasstwin.policies import SCRIPTED
    from glasstwin.runs.hindsight import hindsight_table
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    scene = compile_recipe(load_recipe(_path(layout)))
    table = hindsight_table(scene, horizon_s, seeds, tuple(lookahead))
    rows = table["seeds"]
    optimum = sum(r["delivered"] for r in rows)
    total = {name: sum(r["policies"][name]["delivered"] for r in rows) for name in table["policies"]}
    lost = {name: sum(r["policies"][name]["lost"] for r in rows) for name in table["policies"]}
    rules = [name for name in table["policies"] if name in SCRIPTED]
    best = max(rules, key=lambda n: (total[n], -lost[n]))
    target = min(1.03 * total[best], 0.98 * optimum)
    checks = {
        spec: {
            "delivered": total[spec],
            "over_best_rule": total[spec] / total[best] if total[best] else float("nan"),
            "of_optimum": total[spec] / optimum if optimum else float("nan"),
            "target": target,
            "met": total[spec] >= target - 1e-9 and lost[spec] <= lost[best],
        }
        for spec in lookahead
    }
    return {
        "layout": layout,
        "horizon_s": horizon_s,
        "seeds": rows,
        "optimum": optimum,
        "delivered": total,
        "lost": lost,
        "best_rule": best,
        "targets": checks,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", nargs="+", default=LAYOUTS, help="shipped layout names or recipe files")
    ap.add_argument("--horizon-s", type=float, default=600.0)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seed-list", type=int, nargs="+", default=None, help="these seeds instead of --seeds from --seed")
    ap.add_argument("--lookahead", nargs="+", default=["lookahead"], help="look-ahead policy specs")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    seeds = args.seed_list or list(range(args.seed, args.seed + args.seeds))

    reports = []
    for layout in args.layouts:
        rep = layout_report(layout, args.horizon_s, seeds, args.lookahead)
        reports.append(rep)
        if args.json:
            continue
        names = list(rep["delivered"])
        print(f"\n{layout}: hindsight optimum per seed over {args.horizon_s:.0f} s (timed engine), seeds {seeds}")
        print(f"  {'seed':>5} {'optimum':>8} {'exact to':>9} " + " ".join(f"{n:>16}" for n in names))
        for r in rep["seeds"]:
            cells = " ".join(f"{p['delivered']:>6} ({100 * p['pace']:5.1f} %)" for p in r["policies"].values())
            print(f"  {r['seed']:>5} {r['delivered']:>8} {r['exact_until_s']:>8.0f}s {cells}")
        sums = " ".join(f"{rep['delivered'][n]:>6} lost {rep['lost'][n]:<5}" for n in names)
        print(f"  {'sum':>5} {rep['optimum']:>8} {'':>9} {sums}")
        for spec, c in rep["targets"].items():
            print(
                f"  {spec}: {c['delivered']} against the best rule's {rep['delivered'][rep['best_rule']]} "
                f"({rep['best_rule']}; {c['over_best_rule']:.3f} x) and the optimum's {rep['optimum']} "
                f"({100 * c['of_optimum']:.1f} %); target {c['target']:.2f}: {'met' if c['met'] else 'not met'}"
            )
    if args.json:
        print(json.dumps(reports, indent=2))


if __name__ == "__main__":
    main()
