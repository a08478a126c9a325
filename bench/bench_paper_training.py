"""The paper's training, measured: its two PPO settings on its two cells, its gamma split test, and its basic
settings on the extension cell, each on the physics engine (where glass can be lost), from random weights.

Each row is one ``glasstwin train`` run with a wall-time budget (``--minutes``), no teacher, with the paper's
hyperparameters (train/ppo_basic.yaml, train/ppo_extension.yaml) and, for the gamma split test,
ppo_extension.yaml with only ``algorithm.gamma`` (per decision) or ``discount_unit_s`` (per simulated second)
changed. A row gives the glass of the whole training run (in, delivered, lost, the delivered:lost ratio: the
paper's 10,409 / 8,326 / 2,165 and 40:1) and the exported brain's fraction of the ceiling in ``glasstwin eval`` on
the physics engine (``--eval-hours``, seed 1000: no training or selection run used it). Run again with the same
``--out``, the bench keeps the finished runs and evaluates them again.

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


def _glasstwin(*args: str) -> dict | str:
    """A glasstwin command's --json output, or its last line of error."""
    done = subprocess.run([sys.executable, "-m", "glasstwin", *args, "--json"], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return (done.stderr.strip().splitlines() or ["failed"])[-1]
    return json.loads(done.stdout[done.stdout.index("{") :])


def run_row(
    name: str, layout: str, config: str, overrides: dict, minutes: float, out: Path, seed: int, eval_hours: float
) -> dict:
    """Train the row's run (unless its folder holds a finished one: a bench run again only adds what is missing),
    then evaluate its brain on the physics engine on seeds no training or selection used."""
    folder = out / "".join(c if c.isalnum() else "-" for c in name.lower())
    cfg = config_with(config, overrides, folder / "cfg")
    run = folder / "run"
    recipe = str(ROOT / "layouts" / f"{layout}.yaml")
    if (run / "summary.json").exists():
        s = json.loads((run / "summary.json").read_text())
    else:
        s = _glasstwin("train", recipe, "--config", str(cfg), "--out", str(run), "--minutes", str(minutes), "--seed", str(seed))
        if isinstance(s, str):
            return {"name": name, "error": s}
    ev = _glasstwin(
        "eval", recipe, "--policy", str(run / "brain.onnx"), "--hours", str(eval_hours), "--no-baselines", "--seed", "1000"
    )
    brain = ev.get("brain") if isinstance(ev, dict) else None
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
        "eval_fraction_of_bound": brain["fraction_of_bound"] if brain else None,
        "eval_throughput_per_h": brain["throughput_per_h"] if brain else None,
        "eval_lost": brain["lost"] if brain else None,
        "eval_error": ev if isinstance(ev, str) else None,
        "run": str(run),
    }


def _pct(x: float | None) -> str:
    return f"{100 * x:.1f} %" if x is not None else "-"


def table(rows: list[dict]) -> str:
    head = "| run | iterations | decisions | glass in | delivered | lost | delivered:lost | brain on physics | lost there |"
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['name']} | failed: {r['error']} | | | | | | | |")
            continue
        g = r["glass"]
        ratio = f"{g['delivered_per_lost']:g}:1" if g["delivered_per_lost"] is not None else "none lost"
        lines.append(
            f"| {r['name']} | {r['iterations']} | {r['decisions']:,} | {g['entered']:,} | {g['delivered']:,} | {g['lost']:,} "
            f"| {ratio} | {_pct(r['eval_fraction_of_bound'])} | {r['eval_lost']} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=4.0, help="Wall-time budget per run.")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--eval-hours", type=float, default=1.0, help="Simulated hours of each brain's evaluation.")
    parser.add_argument("--only", nargs="*", help="Rows whose name contains one of these.")
    parser.add_argument("--out", type=Path, default=Path("bench_out/paper_training"))
    parser.add_argument("--json", action="store_true")
    a = parser.parse_args()
    rows = []
    for name, layout, config, overrides in ROWS:
        if a.only and not any(o in name for o in a.only):
            continue
        rows.append(run_row(name, layout, config, overrides, a.minutes, a.out, a.seed, a.eval_hours))
        print(f"done: {name}", file=sys.stderr, flush=True)
    print(json.dumps(rows, indent=2) if a.json else table(rows))


if __name__ == "__main__":
    main()
