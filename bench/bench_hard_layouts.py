"""The cells that need a brain: every hard layout under every scripted policy, over seeds, with intervals.

For each layout of ``--layouts`` and each scripted policy (swap only with two hands), ``--seeds`` runs
of ``--hours`` simulated hours on ``--engine`` (seeds 0..S-1: arrival jitter, process times and faults
differ), in a pool of ``--workers`` processes. Prints throughput, its fraction of the ceiling and the
losses by kind as the mean over seeds ± the half-width of the 95 % interval (Student's t), and the
ceiling from ``glasstwin bound`` (motion measured on the physics engine).

Usage: python bench/bench_hard_layouts.py [--engine physics] [--hours 1] [--seeds 5] [--workers 2] [--json]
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

HARD = ["extension_variable", "cleaning", "residency", "faults", "fab_mix"]
LOSSES = ("broken", "dropped", "overdue", "fault_scrapped")


def _one(args: tuple[str, str, int, float, str]) -> dict:
    name, policy, seed, hours, engine = args
    from glasstwin.runs.simulate import run_spec
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    scene = compile_recipe(load_recipe(ROOT / "layouts" / f"{name}.yaml"))
    k = run_spec(scene, policy, hours, seed=seed, engine=engine)["kpis"]
    return {"layout": name, "policy": policy, "seed": seed, **{key: k[key] for key in ("throughput_per_h", *LOSSES, "lost")}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", nargs="+", default=HARD)
    ap.add_argument("--engine", default="physics", choices=["physics", "timed"])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from glasstwin.engines.calibration import load_or_measure
    from glasstwin.metrics.bound import compute_bound
    from glasstwin.metrics.stats import mean_ci95
    from glasstwin.policies import SCRIPTED, scripted_for
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    ceilings, jobs = {}, []
    for name in args.layouts:
        scene = compile_recipe(load_recipe(ROOT / "layouts" / f"{name}.yaml"))
        ceilings[name] = compute_bound(scene)["bound_per_h"]
        if args.engine == "timed":
            load_or_measure(scene)  # measured once here, not in every worker
        for policy in scripted_for(scene.recipe.robot.arms):
            jobs += [(name, policy, s, args.hours, args.engine) for s in range(args.seeds)]
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        runs = list(pool.map(_one, jobs))
    rows = []
    for name in args.layouts:
        for policy in SCRIPTED:
            mine = [r for r in runs if r["layout"] == name and r["policy"] == policy]
            if not mine:
                continue
            row = {"layout": name, "policy": policy, "ceiling_per_h": ceilings[name], "seeds": len(mine)}
            for key in ("throughput_per_h", *LOSSES, "lost"):
                row[key], row[f"{key}_ci95"] = mean_ci95([float(r[key]) for r in mine])
            row["fraction_of_ceiling"] = row["throughput_per_h"] / ceilings[name]
            row["fraction_of_ceiling_ci95"] = row["throughput_per_h_ci95"] / ceilings[name]
            rows.append(row)
    if args.json:
        print(json.dumps({"engine": args.engine, "hours": args.hours, "rows": rows}, indent=2))
        return
    print(f"{args.engine} engine, {args.hours:g} h x {args.seeds} seeds per row (mean ± 95 % interval)")
    print("| layout | policy | glass/h | of the ceiling | ceiling/h | broken | dropped | overdue | fault scrap |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        losses = " | ".join(f"{r[k]:.1f} ± {r[k + '_ci95']:.1f}" for k in LOSSES)
        print(
            f"| {r['layout']} | {r['policy']} | {r['throughput_per_h']:.2f} ± {r['throughput_per_h_ci95']:.2f} | "
            f"{100 * r['fraction_of_ceiling']:.1f} % | {r['ceiling_per_h']:.2f} | {losses} |"
        )


if __name__ == "__main__":
    main()
