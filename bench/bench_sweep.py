"""Sweep throughput from 1 to N worker processes, measured in the same run.

The same split test (a rotation-speed grid on the basic layout under the backward sequence) runs
with 1 worker, then with 2 (or --workers), each into a fresh folder; the figure is runs per wall
second and the speed-up ratio. On a 2-core machine the ideal is 2.0.

Usage: python bench/bench_sweep.py [--workers 2] [--points 8] [--hours 0.25] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from glasstwin.runs.sweep import plan_sweep, run_sweep  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--hours", type=float, default=0.25)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    speeds = ",".join(str(60 + 10 * i) for i in range(a.points))
    plan = plan_sweep(os.path.join(ROOT, "layouts/basic.yaml"), [f"robot.rotation_speed_dps={speeds}"], "backward", a.hours, 1)
    res = {}
    for w in (1, a.workers):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            run_sweep(plan, os.path.join(d, "sw"), workers=w)
            res[w] = time.perf_counter() - t0
    out = {
        "points": a.points,
        "hours_per_point": a.hours,
        "wall_s": {str(w): s for w, s in res.items()},
        "runs_per_s": {str(w): a.points / s for w, s in res.items()},
        "speedup": res[1] / res[a.workers],
        "workers": a.workers,
        "cpus": os.cpu_count(),
    }
    if a.json:
        print(json.dumps(out, indent=2))
        return
    print(
        f"sweep of {a.points} points x {a.hours:g} h: 1 worker {res[1]:.1f} s, {a.workers} workers "
        f"{res[a.workers]:.1f} s -> speed-up {out['speedup']:.2f} x on {out['cpus']} CPUs"
    )


if __name__ == "__main__":
    main()
