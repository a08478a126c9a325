"""Training benchmark: the user's commands, timed, in one table.

For each layout and training seed: ``glasstwin train LAYOUT --config CONFIG --minutes M --seed S --json``,
then ``glasstwin eval LAYOUT --policy RUN/brain.onnx --hours H --seeds N --json`` on the physics engine
(the brain through onnxruntime beside every scripted heuristic, the same seeds, 95 % intervals).
One row per (layout, configuration, seed): wall minutes, decisions trained, the brain's fraction of the
ceiling, the best scripted policy's (no glass lost), their ratio, and the glass the brain lost.

Rows are appended to ``OUT/results.jsonl`` as they finish; a row already there is not run again, so a
killed benchmark started again with the same ``--out`` continues.

Usage:
  python bench/bench_training.py --layout extension --config train/from_scratch.yaml --minutes 10 --seeds 1 2 3
  python bench/bench_training.py --layout basic --config train/from_scratch.yaml --minutes 2 --seeds 1 2 3
  python bench/bench_training.py --layout faults --config train/recommended.yaml --minutes 30 --eval-hours 2 --eval-seeds 5
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GLASSTWIN = [sys.executable, "-m", "glasstwin"]


def _json(cmd: list[str]) -> dict:
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(done.stdout)


def bench_one(layout: str, config: str, minutes: float, seed: int, eval_hours: float, eval_seeds: int, out: Path) -> dict:
    recipe = str(ROOT / "layouts" / f"{layout}.yaml")
    run = out / f"{layout}-{Path(config).stem}-seed{seed}"
    t0 = time.perf_counter()
    cmd = [*GLASSTWIN, "train", recipe, "--config", config, "--out", str(run), "--minutes", str(minutes), "--seed", str(seed)]
    if (run / "checkpoints" / "last.pt").exists():  # a run killed with the benchmark: finish its budget
        cmd = [*GLASSTWIN, "train", recipe, "--out", str(run), "--resume", "--minutes", str(minutes)]
    train = _json([*cmd, "--json"])
    wall_s = time.perf_counter() - t0
    ev = _json(
        [*GLASSTWIN, "eval", recipe, "--policy", str(run / "brain.onnx"), "--hours", str(eval_hours), "--seeds", str(eval_seeds)]
        + ["--engine", "physics", "--json"]
    )
    brain = ev["brain"]
    clean = [b for b in ev["baselines"] if b["lost"] == 0] or ev["baselines"]
    best = max(clean, key=lambda b: b["throughput_per_h"])
    return {
        "layout": layout,
        "config": config,
        "seed": seed,
        "minutes_budget": minutes,
        "wall_min": wall_s / 60.0,
        "train_wall_min": train["wall_s"] / 60.0,
        "decisions": train["decisions"],
        "sim_hours_trained": train["sim_hours_trained"],
        "engines": train["engines"],
        "bound_per_h": ev["bound_per_h"],
        "eval_hours": eval_hours,
        "eval_seeds": eval_seeds,
        "brain_per_h": brain["throughput_per_h"],
        "brain_fraction": brain["fraction_of_bound"],
        "brain_fraction_ci95": brain.get("fraction_of_bound_ci95", 0.0),
        "brain_lost": brain["lost"],
        "best_scripted": best["policy"],
        "best_scripted_fraction": best["fraction_of_bound"],
        "ratio": brain["throughput_per_h"] / best["throughput_per_h"] if best["throughput_per_h"] > 0 else float("inf"),
        "run": str(run),
    }


def table(rows: list[dict]) -> str:
    head = "| layout | configuration | seed | wall min | decisions | brain % of ceiling | best scripted | ratio | brain lost |"
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['layout']} | {Path(r['config']).name} | {r['seed']} | {r['wall_min']:.1f} | {r['decisions'] / 1e6:.2f} M | "
            f"{100 * r['brain_fraction']:.1f} ± {100 * r['brain_fraction_ci95']:.1f} | "
            f"{r['best_scripted']} {100 * r['best_scripted_fraction']:.1f} | {r['ratio']:.3f} | {r['brain_lost']} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", action="append", required=True, help="layout name under layouts/ (repeatable)")
    ap.add_argument("--config", default="train/from_scratch.yaml", help="training configuration")
    ap.add_argument("--minutes", type=float, default=10.0, help="wall-time budget of each training run")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="training seeds, one run each")
    ap.add_argument("--eval-hours", type=float, default=1.0, help="simulated hours per evaluation seed (physics)")
    ap.add_argument("--eval-seeds", type=int, default=1, help="evaluation seeds (95 %% intervals when > 1)")
    ap.add_argument("--out", default="out/bench-training", help="folder for the runs and results.jsonl")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    out = (ROOT / a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    results_file = out / "results.jsonl"
    done = [json.loads(line) for line in results_file.read_text().splitlines()] if results_file.exists() else []
    rows = []
    for layout in a.layout:
        for seed in a.seeds:
            key = (layout, a.config, seed, a.minutes, a.eval_hours, a.eval_seeds)
            old = [r for r in done if (r["layout"], r["config"], r["seed"], r["minutes_budget"], r["eval_hours"], r["eval_seeds"]) == key]
            if old:
                rows.append(old[-1])
                continue
            r = bench_one(layout, a.config, a.minutes, seed, a.eval_hours, a.eval_seeds, out)
            with results_file.open("a") as f:
                f.write(json.dumps(r) + "\n")
            rows.append(r)
            if not a.json:
                print(table([r]).splitlines()[-1], flush=True)
    print(json.dumps(rows, indent=2) if a.json else "\n" + table(rows))
    print(f"\ncpu count {os.cpu_count()}", file=sys.stderr)


if __name__ == "__main__":
    main()
