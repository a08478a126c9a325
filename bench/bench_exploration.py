"""Exploration probe: does one PPO learner from random weights leave the backward schedule?

Trained alone with a small entropy bonus (0.01-0.05), PPO from random weights on ``extension`` settles for
good in the backward sequence's schedule (75 % of the ceiling) on some seeds, its entropy gone within 20
iterations. This benchmark trains single learners (``runner.population: 1`` on 256 cells, the rest of
``train/from_scratch.yaml`` unchanged) with one setting changed at a time, through the user's commands:
``glasstwin train LAYOUT --config PROBE.yaml --minutes M --seed S --json``, then
``glasstwin eval LAYOUT --policy RUN/brain.onnx --hours 1 --engine timed --json`` (the timed engine is
enough to tell the schedules apart; the figures that count, on physics, are bench_training.py's).

Each row: setting, seed, decisions, the brain's fraction of the ceiling (1 h, timed), the first
iteration whose greedy evaluation reached 90 % of the ceiling (``-`` if none did), and the entropy
at the end of training. Rows are appended to ``OUT/results.jsonl``; a row already there is not run again.

Usage:
  python bench/bench_exploration.py --seeds 3 --minutes 2
  python bench/bench_exploration.py --settings shipped "entropy 0.01" --seeds 1 2 3 4
"""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

import yaml
from bench_training import GLASSTWIN, ROOT, append_result, open_results, run_json

BASE_CONFIG = ROOT / "train" / "from_scratch.yaml"

# One change at a time against the shipped configuration (section.field: value).
SETTINGS: dict[str, dict[str, object]] = {
    "shipped": {},
    "entropy 0.01": {"algorithm.entropy_coef": 0.01},
    "entropy 0.03": {"algorithm.entropy_coef": 0.03},
    "entropy 0.05": {"algorithm.entropy_coef": 0.05},
    "entropy 0.01, gamma 0.995": {"algorithm.entropy_coef": 0.01, "algorithm.gamma": 0.995},
    "entropy 0.01, lr 1e-4": {"algorithm.entropy_coef": 0.01, "algorithm.learning_rate": 1e-4},
    "entropy 0.01, adaptive kl 0.01": {"algorithm.entropy_coef": 0.01, "algorithm.schedule": "adaptive"},
    # Explore, then settle: the bonus falls linearly from 0.2 to 0.01 over the first 100 iterations.
    "entropy 0.2 to 0.01 over 100 it": {"algorithm.entropy_coef_final": 0.01, "algorithm.entropy_decay_iterations": 100},
    "gamma 0.995": {"algorithm.gamma": 0.995},
    "gamma 0.998": {"algorithm.gamma": 0.998},
    "actor and critic 256x256": {"actor.hidden_dims": [256, 256], "critic.hidden_dims": [256, 256]},
}


def probe_config(overrides: dict[str, object]) -> dict:
    """from_scratch.yaml as a single learner of 256 cells, with ``overrides`` applied."""
    cfg = copy.deepcopy(yaml.safe_load(BASE_CONFIG.read_text()))
    cfg["env"]["n_cells"] = 256
    cfg["runner"]["population"] = 1
    for key, value in overrides.items():
        section, field = key.split(".")
        cfg[section][field] = value
    return cfg


def _last_entropy(run: Path) -> float:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run / "tb"))
    acc.Reload()
    return float(acc.Scalars("train/loss_entropy")[-1].value)


def probe(layout: str, setting: str, seed: int, minutes: float, out: Path) -> dict:
    recipe = str(ROOT / "layouts" / f"{layout}.yaml")
    slug = setting.replace(" ", "_").replace(",", "")
    run = out / f"{layout}-{slug}-seed{seed}"
    config = out / f"{slug}.yaml"
    config.write_text(yaml.safe_dump(probe_config(SETTINGS[setting]), sort_keys=False))
    train = run_json([*GLASSTWIN, "train", recipe, "--config", str(config), "--out", str(run), "--minutes", str(minutes),
                   "--seed", str(seed), "--json"])  # fmt: skip
    ev = run_json([*GLASSTWIN, "eval", recipe, "--policy", str(run / "brain.onnx"), "--hours", "1", "--engine", "timed",
                "--json"])  # fmt: skip
    history = json.loads((run / "history.json").read_text())
    escaped = [h["iteration"] for h in history if h["fraction_of_bound"] >= 0.9]
    return {
        "layout": layout,
        "setting": setting,
        "seed": seed,
        "minutes": minutes,
        "iterations": train["iterations"],
        "decisions": train["decisions"],
        "brain_fraction": ev["brain"]["fraction_of_bound"],
        "brain_lost": ev["brain"]["lost"],
        "first_iteration_at_90pct": escaped[0] if escaped else None,
        "final_entropy": _last_entropy(run),
    }


def table(rows: list[dict]) -> str:
    lines = [
        "| layout | setting | seed | decisions | brain % of ceiling (timed, 1 h) | first iteration at 90 % | final entropy |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        first = "-" if r["first_iteration_at_90pct"] is None else str(r["first_iteration_at_90pct"])
        lines.append(
            f"| {r['layout']} | {r['setting']} | {r['seed']} | {r['decisions'] / 1e6:.2f} M | {100 * r['brain_fraction']:.1f} | "
            f"{first} | {r['final_entropy']:.3f} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", default="extension", help="layout name under layouts/")
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS), metavar="SETTING",
                    help=f"settings to probe (default: all): {', '.join(SETTINGS)}")  # fmt: skip
    ap.add_argument("--seeds", type=int, nargs="+", default=[3], help="training seeds (3 settles at 75 %% with entropy 0.01)")
    ap.add_argument("--minutes", type=float, default=2.0, help="wall-time budget of each probe")
    ap.add_argument("--out", default="out/bench-exploration", help="folder for the runs and results.jsonl")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    out = (ROOT / a.out).resolve()
    results_file, done = open_results(out)
    rows = []
    for setting in a.settings:
        for seed in a.seeds:
            key = (a.layout, setting, seed, a.minutes)
            old = [r for r in done if (r["layout"], r["setting"], r["seed"], r["minutes"]) == key]
            if old:
                rows.append(old[-1])
                continue
            r = probe(a.layout, setting, seed, a.minutes, out)
            append_result(results_file, r)
            rows.append(r)
            if not a.json:
                print(table([r]).splitlines()[-1], flush=True)
    print(json.dumps(rows, indent=2) if a.json else "\n" + table(rows))


if __name__ == "__main__":
    main()
