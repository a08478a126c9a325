"""What a discount per simulated second makes of each rule's schedule: which one PPO's return prefers.

A learner maximises the discounted return, not the throughput. Each rule runs ``--hours`` on the timed engine
(the recipe's calibration) from the empty cell; for each discount ``gamma`` (per second, as ``discount_unit_s:
1`` trains) the script prints the discounted sum of its rewards (``rewards.delivered`` at each delivery, the time
penalty each second), its throughput, and which rule that return ranks first. Where the return ranks a rule
with the shorter cycle below one with the longer, no learner of that discount is pushed towards the shorter.

Usage: python bench/bench_discount.py [--layout extension] [--hours 2] [--gammas 0.99 0.995 0.998 0.999]
       [--rules swap fetch-ahead] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--layout", default="extension", help="shipped layout name or recipe file")
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--gammas", type=float, nargs="+", default=[0.99, 0.995, 0.998, 0.999])
    ap.add_argument("--rules", nargs="+", default=["swap", "fetch-ahead"])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from glasstwin.policies import get_policy
    from glasstwin.runs.simulate import run_policy
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    path = Path(args.layout)
    path = path if path.suffix in (".yaml", ".yml") else ROOT / "layouts" / f"{args.layout}.yaml"
    scene = compile_recipe(load_recipe(path))
    rw = scene.recipe.rewards
    horizon_s = args.hours * 3600.0
    runs = {}
    for name in args.rules:
        events = run_policy(scene, get_policy(name), args.hours, engine="timed")["events"]
        runs[name] = np.array([e["t"] for e in events if e["event"] == "delivered"])
    out = {"layout": scene.recipe.name, "hours": args.hours, "rules": {}, "preferred": {}}
    for name, t in runs.items():
        out["rules"][name] = {"delivered": len(t), "steady_cycle_s": float(np.diff(t)[len(t) // 2 :].mean())}
    for g in args.gammas:
        # The time penalty's discounted sum over the horizon is the same for every rule; it is kept for the figure.
        penalty = rw.time_penalty_per_s * (1 - g**horizon_s) / -np.log(g)
        values = {name: float(rw.delivered * (g**t).sum() + penalty) for name, t in runs.items()}
        out["preferred"][str(g)] = {"returns": values, "first": max(values, key=values.get)}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for name, r in out["rules"].items():
        print(f"{name}: {r['delivered']} delivered in {args.hours:g} h, steady cycle {r['steady_cycle_s']:.2f} s")
    for g, p in out["preferred"].items():
        vals = ", ".join(f"{n} {v:.3f}" for n, v in p["returns"].items())
        print(f"gamma {g} per s: return {vals}; ranked first: {p['first']}")


if __name__ == "__main__":
    main()
