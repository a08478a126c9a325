"""What the bending model costs a physics run, and what its flex reference costs, measured in one run.

The same recipe and dispatcher on the physics engine with ``glass.model: rigid`` and ``bending`` (the bending
model built and cached first; its build time is reported apart), each timed in CPU seconds per simulated
second, and their ratio; then the stretching MuJoCo flex reference (``glasstwin/bending/reference.py``) of the
same sheet on the fork, on an even grid of about the model's size, in simulated seconds per CPU second.

With ``--repeats N`` the two runs alternate N times (rigid, bending, rigid, ...), each pair gives a ratio, and the
median pair is reported beside the range of the ratios: a 2-core machine's speed drifts by more than the model costs.

    python bench/bench_bending_cost.py layouts/gen85.yaml [--hours 0.25] [--policy swap] [--repeats 1] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from glasstwin.bending.modal import cached_bending_model
from glasstwin.bending.on_supports import grid_for, sheet_of, supports_of
from glasstwin.bending.plate import PlateGrid
from glasstwin.bending.reference import run_flex
from glasstwin.policies import get_policy
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe

FLEX_SECONDS = 1.0


def timed_run(recipe, policy: str, hours: float) -> dict:
    scene = compile_recipe(recipe)
    start = time.process_time()
    res = run_policy(scene, get_policy(policy), hours)
    cpu = time.process_time() - start
    k = res["kpis"]
    sim_s = 3600.0 * k["sim_hours"]
    return {
        "model": recipe.glass.model,
        "cpu_s": cpu,
        "sim_s": sim_s,
        "sim_s_per_cpu_s": sim_s / cpu,
        "decisions_per_cpu_s": k["decisions"] / cpu,
        "throughput_per_h": k["throughput_per_h"],
        "settle_s_get": k["settle_s_get"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recipe")
    parser.add_argument("--hours", type=float, default=0.25)
    parser.add_argument("--policy", default="swap")
    parser.add_argument("--repeats", type=int, default=1, help="alternating rigid and bending runs; the median ratio")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    recipe = load_recipe(args.recipe)
    bending = recipe.model_copy(update={"glass": recipe.glass.model_copy(update={"model": "bending"})})
    rigid = recipe.model_copy(update={"glass": recipe.glass.model_copy(update={"model": "rigid"})})
    start = time.process_time()
    cached_bending_model(bending)
    build_s = time.process_time() - start
    pairs = [
        (timed_run(rigid, args.policy, args.hours), timed_run(bending, args.policy, args.hours)) for _ in range(args.repeats)
    ]
    ratios = [b["sim_s_per_cpu_s"] / r["sim_s_per_cpu_s"] for r, b in pairs]
    median = statistics.median_low(ratios)  # one pair's own ratio
    rows = list(pairs[ratios.index(median)])
    sheet = sheet_of(recipe)
    fork = supports_of(recipe)["fork"]
    own = grid_for(sheet, fork)
    even = PlateGrid(sheet, own.nx, own.ny)
    flex = run_flex(sheet, even.x_m, even.y_m, resting=even.points(fork), seconds=FLEX_SECONDS, damping=0.02, stretch=True)
    out = {
        "recipe": recipe.name,
        "policy": args.policy,
        "model_build_cpu_s": build_s,
        "runs": rows,
        "bending_over_rigid_speed": median,
        "bending_over_rigid_speed_each": ratios,
        "flex_grid": [even.nx, even.ny],
        "flex_sim_s_per_cpu_s": FLEX_SECONDS / flex.cpu_s,
    }
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{recipe.name}, {args.policy}, {args.hours:g} h each; the bending model built in {build_s:.1f} CPU s (cached)")
    for r in rows:  # the median pair
        print(
            f"  {r['model']:7s}: {r['sim_s_per_cpu_s']:7.1f} simulated s per CPU s, {r['decisions_per_cpu_s']:.1f} decisions "
            f"per CPU s, {r['throughput_per_h']:.2f} glass/h"
        )
    spread = f" (median of {len(ratios)} pairs, {min(ratios):.3f} to {max(ratios):.3f})" if len(ratios) > 1 else ""
    print(f"  bending / rigid speed: {out['bending_over_rigid_speed']:.3f}{spread}")
    print(
        f"  stretching flex reference, the sheet alone on the fork ({even.nx} x {even.ny} vertices): "
        f"{out['flex_sim_s_per_cpu_s']:.3f} simulated s per CPU s"
    )


if __name__ == "__main__":
    main()
