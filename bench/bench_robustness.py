"""A brain that holds up: trained brains, unchanged, on their recipe with every process time at 0.8x and 1.2x.

For each ``--run`` folder (a ``glasstwin train`` run: its ``brain.onnx`` and the ``recipe.yaml`` it trained
on), the brain runs on the physics engine beside every scripted heuristic on the recipe as trained and
on the two variants, on evaluation seeds from 1000 that no training run used, each variant against its
own ceiling and heuristics (``bench_training.robustness_rows``); the recipe as trained reuses the run's
``eval.json`` where ``bench_training.py`` left one with the same hours and seeds. One row per run and variant: the
brain's fraction of the ceiling, the best heuristic's, their ratio, and the drop from the recipe as
trained, in points of the ceiling. This is ``bench_training.py --robustness`` for brains trained
earlier, whatever configuration they came from, without training them again.

Usage:
  python bench/bench_robustness.py --run out/bench-s17/cleaning-recommended-33d3d5a6-seed1 --eval-hours 2
  python bench/bench_robustness.py --run out/bench-s17/faults-recommended-33d3d5a6-seed1 --eval-hours 2 --eval-seeds 5
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import yaml

from glasstwin.recipe.model import drop_overridden_fields

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_training import ROOT, _eval, robustness_rows, variant_row  # noqa: E402


def bench_run(run: Path, eval_hours: float, eval_seeds: int) -> dict:
    stored, brain = run / "recipe.yaml", run / "brain.onnx"
    for f in (stored, brain):
        if not f.exists():
            raise SystemExit(f"--run {run}: no {f.name} there (a glasstwin train run folder holds both)")
    with tempfile.TemporaryDirectory() as tmp:
        # A stored recipe.yaml may hold fields beside the alternative that overrides them, which does not load.
        data = drop_overridden_fields(yaml.safe_load(stored.read_text()))
        recipe = Path(tmp) / f"{data['name']}.yaml"
        recipe.write_text(yaml.safe_dump(data, sort_keys=False))
        earlier = run / "eval.json"  # bench_training.py's evaluation of this brain, if it had these hours and seeds
        nominal = json.loads(earlier.read_text()) if earlier.exists() else None
        if nominal is None or (nominal.get("hours"), nominal.get("seeds")) != (eval_hours, eval_seeds):
            nominal = _eval(str(recipe), str(brain), eval_hours, eval_seeds)
        rows = {"x1 (trained)": variant_row(nominal)}
        rows |= robustness_rows(str(recipe), str(brain), eval_hours, eval_seeds)
    return {"run": str(run), "layout": nominal["recipe"], "eval_hours": eval_hours, "eval_seeds": eval_seeds, "variants": rows}


def table(results: list[dict]) -> str:
    lines = [
        "| layout | process times | brain % of ceiling | drop (points) | best scripted | ratio | brain lost |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        base = r["variants"]["x1 (trained)"]["brain_fraction"]
        for name, v in r["variants"].items():
            drop = "" if name.startswith("x1 ") else f"{100 * (base - v['brain_fraction']):+.1f}"
            lines.append(
                f"| {r['layout']} | {name} | {100 * v['brain_fraction']:.1f} | {drop} | "
                f"{v['best_scripted']} {100 * v['best_scripted_fraction']:.1f} | {v['ratio']:.3f} | {v['brain_lost']} |"
            )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="append", required=True, type=Path, help="a training run folder (repeatable)")
    ap.add_argument("--eval-hours", type=float, default=2.0, help="simulated hours per evaluation seed (physics)")
    ap.add_argument("--eval-seeds", type=int, default=1, help="evaluation seeds (95 %% intervals when > 1)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    results = []
    for run in a.run:
        r = bench_run((ROOT / run).resolve(), a.eval_hours, a.eval_seeds)
        results.append(r)
        if not a.json:
            print(table([r]), flush=True)
    print(json.dumps(results, indent=2) if a.json else "\n" + table(results))


if __name__ == "__main__":
    main()
