"""The paper's training, measured: its two PPO settings on its two cells, its gamma split test, and its basic
settings on the extension cell, each on the physics engine (where glass can be lost), from random weights.

Each row is one ``glasstwin train`` run with a wall-time budget (``--minutes``), no teacher, with the paper's
hyperparameters (train/ppo_basic.yaml, train/ppo_extension.yaml) and, for the gamma split test,
ppo_extension.yaml with only ``algorithm.gamma`` (per decision) or ``discount_unit_s`` (per simulated second)
changed. A row gives the glass of the whole training run (in, delivered, lost, the delivered:lost ratio: the
paper's 10,409 / 8,326 / 2,165 and 40:1) and the best greedy evaluation's fraction of the ceiling.

    python bench/bench_paper_training.py [--minutes 4] [--only NAME ...] [--out bench_out/paper_training] [--json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]

# (row name, layout, training config, overrides of its algorithm block)
ROWS: list[tuple[str, str, str, dict]] = [
    ("paper basic settings on basic", "basic", "ppo_basic", {}),
    ("paper extension settings on extension (gamma 0.01)", "extension", "ppo_extension", {}),
    *[(f"extension, gamma {g:g} per decision", "extension", "ppo_extension", {"gamma": g}) for g in (0.1, 0.5, 0.9, 0.99)],
    ("extension, gamma 0.99 per simulated second", "extension", "ppo_extension", {"gamma": 0.99, "discount_unit_s": 1.0}),
    ("extension, gamma 0.998 per simulated second", "extension", "ppo_extension", {"gamma": 0.998, "discount_unit_s": 1.0}),
    ("paper basic settings on extension", "extension", "ppo_basic", {}),
]


def config_with(name: str, overrides: dict, folder: Path) -> Path:
    cfg = yaml.safe_load((ROOT / "train" / f"{name}.yaml").read_text())
    cfg["algorithm"].update(overrides)
    path = folder / "config.yaml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def run_row(name: str, layout: str, config: str, overrides: dict, minutes: float, out: Path, seed: int) -> dict:
    folder = out / "".join(c if c.isalnum() else "-" for c in name.lower())
    cfg = config_with(config, overrides, folder / "cfg")
    run = folder / "run"
    cmd = [sys.executable, "-m", "glasstwin", "train", str(ROOT / "layouts" / f"{layout}.yaml"), "--config", str(cfg)]
    cmd += ["--out", str(run), "--minutes", str(minutes), "--seed", str(seed), "--json"]
    if (run / "checkpoints" / "last.pt").exists():
        cmd.append("--resume")
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return {"name": name, "error": done.stderr.strip().splitlines()[-1:] or ["failed"]}
    s = json.loads(done.stdout[done.stdout.index("{") :])
    g, best = s["glass_in_training"], s["best"]
    return {
        "name": name,
        "layout": layout,
        "config": config,
        "overrides": overrides,
        "iterations": s["iterations"],
        "decisions": s["decisions"],
        "sim_hours_trained": s["sim_hours_trained"],
        "wall_min": s["wall_s"] / 60.0,
        "glass": g,
        "best_fraction_of_bound": best["fraction_of_bound"],
        "best_throughput_per_h": best["throughput_per_h"],
        "best_lost": best["lost"],
        "bound_per_h": s["bound_per_h"],
        "run": str(run),
    }


def table(rows: list[dict]) -> str:
    head = "| run | iterations | decisions | glass in | delivered | lost | delivered:lost | best greedy | lost there |"
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['name']} | failed: {r['error']} | | | | | | | |")
            continue
        g = r["glass"]
        ratio = f"{g['delivered_per_lost']:g}:1" if g["delivered_per_lost"] is not None else "none lost"
        lines.append(
            f"| {r['name']} | {r['iterations']} | {r['decisions']:,} | {g['entered']:,} | {g['delivered']:,} | {g['lost']:,} "
            f"| {ratio} | {100 * r['best_fraction_of_bound']:.1f} % | {r['best_lost']} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=4.0, help="Wall-time budget per run.")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--only", nargs="*", help="Rows whose name contains one of these.")
    parser.add_argument("--out", type=Path, default=Path("bench_out/paper_training"))
    parser.add_argument("--json", action="store_true")
    a = parser.parse_args()
    rows = []
    for name, layout, config, overrides in ROWS:
        if a.only and not any(o in name for o in a.only):
            continue
        rows.append(run_row(name, layout, config, overrides, a.minutes, a.out, a.seed))
        print(f"done: {name}", file=sys.stderr, flush=True)
    print(json.dumps(rows, indent=2) if a.json else table(rows))


if __name__ == "__main__":
    main()
