"""Regression of the scene's physics across a change of how it is built (the move to MJCF assets).

For every shipped layout: the motion times the physics engine measures (``glasstwin bound``'s get,
put, station-to-station moves, swap) and the throughput of every scripted policy over ``--hours``
simulated hours on the physics engine. ``--out`` keeps the figures; ``--baseline FILE`` prints each
figure beside the baseline's and their relative difference, and exits 1 where one differs by more
than ``--tolerance`` (0.5 %). The lxml compiler's figures (commit a6cc0a4, half an hour) are kept
in tests/data/assets_before_move.json, which tests/test_assets.py checks against.

The baseline is measured by the baseline commit's code, in a worktree of it:

    git worktree add /tmp/base <commit>
    PYTHONPATH=/tmp/base .venv/bin/python bench/bench_assets.py --out /tmp/before.json
    .venv/bin/python bench/bench_assets.py --baseline /tmp/before.json

Usage: python bench/bench_assets.py [--layouts basic,extension] [--hours 0.5] [--out F] [--baseline F] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from glasstwin.metrics.bound import measure_motion
from glasstwin.policies import SCRIPTED, get_policy
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe

ROOT = Path(__file__).resolve().parents[1]


def layout_figures(path: Path, hours: float, policies: tuple[str, ...] = tuple(SCRIPTED)) -> dict:
    """Motion times (s) and scripted throughputs (glass/h) of one layout on the physics engine."""
    scene = compile_recipe(load_recipe(path))
    motion = measure_motion(scene)
    moves = np.array(motion["v_matrix_s"])
    out = {
        "get_s": motion["w_get_s"],
        "put_s": motion["w_put_s"],
        "mean_move_s": float(moves[moves > 0].mean()),
        "longest_move_s": float(moves.max()),
    }
    if motion.get("s_s") is not None:
        out["swap_get_s"], out["swap_put_s"] = motion["swap_get_s"], motion["swap_put_s"]
    for name in policies:
        k = run_policy(scene, get_policy(name, 0), hours)["kpis"]
        out[f"{name}_per_h"] = k["throughput_per_h"]
        out[f"{name}_lost"] = k["broken"] + k["dropped"] + k["scrapped"]
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--layouts", default="", help="comma-separated layout names (default: every shipped layout)")
    p.add_argument("--hours", type=float, default=0.5)
    p.add_argument("--out", type=Path)
    p.add_argument("--baseline", type=Path)
    p.add_argument("--tolerance", type=float, default=0.005)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    names = a.layouts.split(",") if a.layouts else sorted(f.stem for f in (ROOT / "layouts").glob("*.yaml"))
    figures = {}
    for name in names:
        figures[name] = layout_figures(ROOT / "layouts" / f"{name}.yaml", a.hours)
        print(f"measured {name}", file=sys.stderr, flush=True)
    if a.out:
        a.out.write_text(json.dumps({"hours": a.hours, "layouts": figures}, indent=1))
    if a.json:
        print(json.dumps(figures, indent=1))
    if not a.baseline:
        return 0
    base = json.loads(a.baseline.read_text())["layouts"]
    worst, rows = 0.0, []
    for name, figs in figures.items():
        for key, value in figs.items():
            before = base.get(name, {}).get(key)
            if before is None:
                continue
            rel = abs(value - before) / abs(before) if before else abs(value)
            worst = max(worst, rel)
            rows.append((name, key, before, value, rel))
    print(f"{'layout':18s} {'figure':24s} {'before':>10s} {'after':>10s} {'diff':>8s}")
    for name, key, before, value, rel in rows:
        print(f"{name:18s} {key:24s} {before:10.3f} {value:10.3f} {100 * rel:7.3f}%")
    print(f"largest difference: {100 * worst:.3f} % (tolerance {100 * a.tolerance:.1f} %)")
    return 0 if worst <= a.tolerance else 1


if __name__ == "__main__":
    raise SystemExit(main())
