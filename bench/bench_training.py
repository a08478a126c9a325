"""Training benchmark: train on a layout within a wall-time budget, then evaluate the brain.

For each layout given: ``glasstwin train`` (through the Trainer) for at most ``--minutes`` of wall
time, then a one-hour (``--eval-hours``) evaluation of the exported brain through onnxruntime,
beside the scripted heuristics, all in the same run. Prints throughput, fraction of the bound,
glass lost and the ratio brain / best scripted heuristic (the targets are ratios, not times).

Training stops at the configuration's iterations (or --iterations) or at --minutes, whichever
comes first; the wall time reported includes the warm start and the periodic evaluations.

Usage:
  python bench/bench_training.py --layout basic --config train/ppo_basic.yaml --minutes 10
  python bench/bench_training.py --layout extension --minutes 30 --config train/ppo_extension.yaml
  python bench/bench_training.py --layout extension --observation full --minutes 30
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time

import torch
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from glasstwin.metrics.bound import compute_bound  # noqa: E402
from glasstwin.recipe.loading import load_recipe  # noqa: E402
from glasstwin.runs.simulate import run_spec  # noqa: E402
from glasstwin.scene.compiler import compile_recipe  # noqa: E402
from glasstwin.training.trainer import Trainer  # noqa: E402


def bench(
    layout: str,
    config: str | None,
    minutes: float,
    eval_hours: float,
    observation: str | None,
    seed: int,
    iterations: int | None = None,
    teacher: str | None = "keep",
) -> dict:
    recipe_path = os.path.join(ROOT, "layouts", f"{layout}.yaml")
    cfg_path = config
    if observation is not None or teacher != "keep":  # a copy of the config with the overrides
        data = yaml.safe_load(open(config)) if config else {}
        if observation is not None:
            data.setdefault("env", {})["observation"] = observation
        if teacher != "keep":
            data.setdefault("imitation", {})["teacher"] = teacher
        fd, cfg_path = tempfile.mkstemp(suffix=".yaml")
        os.write(fd, yaml.safe_dump(data).encode())
        os.close(fd)
    out = os.path.join(tempfile.mkdtemp(prefix="glasstwin-bench-"), layout)
    t0 = time.perf_counter()
    tr = Trainer(recipe_path, out, cfg_path, seed=seed)
    summary = tr.train(iterations=iterations or tr.cfg.runner.iterations, minutes=minutes)
    train_wall_s = time.perf_counter() - t0
    recipe = load_recipe(recipe_path)
    if observation is not None:
        recipe = recipe.model_copy(update={"observation": observation})
    scene = compile_recipe(recipe)
    b = compute_bound(scene)["bound_per_h"]
    rows = {"brain": run_spec(scene, os.path.join(out, "brain.onnx"), eval_hours)["kpis"]}
    for name in ("fab-rule", "backward", "swap") if recipe.robot.arms == 2 else ("fab-rule", "backward"):
        rows[name] = run_spec(scene, name, eval_hours)["kpis"]
    best_scripted = max(v["throughput_per_h"] for k, v in rows.items() if k != "brain" and v["lost"] == 0)
    brain = rows["brain"]
    result = {
        "layout": layout,
        "config": (config or "(defaults)") + (" without warm start" if teacher is None else ""),
        "observation": recipe.observation,
        "minutes_budget": minutes,
        "train_wall_s": train_wall_s,
        "iterations": summary["iterations"],
        "sim_hours_trained": summary["sim_hours_trained"],
        "imitation": summary["imitation"],
        "bound_per_h": b,
        "eval_hours": eval_hours,
        "brain_per_h": brain["throughput_per_h"],
        "brain_fraction_of_bound": brain["throughput_per_h"] / b,
        "brain_lost": brain["lost"],
        "best_scripted_per_h": best_scripted,
        "brain_vs_best_scripted": brain["throughput_per_h"] / best_scripted,
        "scripted": {k: {"per_h": v["throughput_per_h"], "lost": v["lost"]} for k, v in rows.items() if k != "brain"},
        "torch_threads": torch.get_num_threads(),
    }
    shutil.rmtree(os.path.dirname(out), ignore_errors=True)
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", action="append", help="layout name under layouts/ (repeatable)")
    ap.add_argument("--config", default=None, help="training configuration (default: the recommended defaults)")
    ap.add_argument("--minutes", type=float, default=10.0, help="wall-time budget for training")
    ap.add_argument("--eval-hours", type=float, default=1.0)
    ap.add_argument("--observation", choices=["compact", "full"], default=None)
    ap.add_argument("--iterations", type=int, default=None, help="PPO iterations (default: the config's)")
    ap.add_argument("--no-teacher", action="store_true", help="PPO from random weights (no warm start)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    teacher = None if a.no_teacher else "keep"
    results = [
        bench(lay, a.config, a.minutes, a.eval_hours, a.observation, a.seed, a.iterations, teacher)
        for lay in (a.layout or ["basic"])
    ]
    if a.json:
        print(json.dumps(results, indent=2))
        return
    for r in results:
        print(
            f"{r['layout']:>17} [{r['observation']}, {r['config']}]: trained {r['train_wall_s'] / 60:.1f} min "
            f"({r['iterations']} it, {r['sim_hours_trained']:.0f} sim h); brain {r['brain_per_h']:.2f}/h = "
            f"{100 * r['brain_fraction_of_bound']:.1f} % of bound {r['bound_per_h']:.2f}, lost {r['brain_lost']}; "
            f"best scripted {r['best_scripted_per_h']:.2f}/h; brain / best scripted = {r['brain_vs_best_scripted']:.3f}"
        )


if __name__ == "__main__":
    main()
