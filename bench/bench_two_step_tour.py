"""A schedule nobody scripted: on two_step_cluster a hand-alternating tour beats the swap sequence.

Why this exists: on ``two_step_cluster`` every brain so far ran swap's schedule (89.5 % of the ceiling),
and the ceiling there leaves out the hand switch, so it was open whether a faster schedule exists or the
ceiling is loose. This tour answers it: with opposed hands (180 degrees apart) every get or put by the
hand at the back first turns the turret half a turn (about 2 s). Swap pays that twice per process step,
four turns per glass. Visiting the stations in the order loader, unloader, clean, deposition (the
deposition chamber that frees first) with whatever hand is empty leaves the empty hand in front at
every get: three turns per glass, for a longer route (an extra 72 degrees). It is written for this one
layout (station indices below) and is not a dispatcher of the product: it is the measured proof that a
learner has room above swap here.

Prints both schedules on the timed engine (the measured calibration) and the physics engine, over the
same hours from the same seed, and the ratio tour / swap in the same run.

Usage: python bench/bench_two_step_tour.py [--hours 1] [--physics-hours 0.5] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LAYOUT = ROOT / "layouts" / "two_step_cluster.yaml"
LOADER, CLEAN, DEP1, DEP2, UNLOADER = 0, 1, 2, 3, 4  # the layout's station order


def make_tour():
    """The tour as a ``policy(cell, c) -> action``: per visit at most one get (loader, clean, deposition,
    waiting there for the chamber's glass), then one put; at the unloader every finished glass."""
    from glasstwin.twin import rules

    state: dict[int, dict] = {}

    def policy(cell, c: int) -> int:
        s = state.setdefault(c, {"leg": 0, "done": set(), "dep": DEP1})
        A = cell.actions
        station = [LOADER, UNLOADER, CLEAN, s["dep"]][s["leg"]]
        if cell.station[c] != station:
            return A.rotate(station)
        mask = cell.valid_mask()[c]
        hands = [int(cell.front[c]), 1 - int(cell.front[c])]  # the front hand first: no turn
        gets = [h for h in hands if mask[A.get(h)]]
        puts = [h for h in hands if mask[A.put(h)]]
        empty = any(cell.hand_glass[c, h] < 0 for h in range(2))
        done = s["done"]
        if station == UNLOADER:
            finished = [h for h in puts if rules.route_done(cell, c, cell.hand_glass[c, h])]
            if finished:
                return A.put(finished[0])
        else:
            if "get" not in done and gets:
                done.add("get")
                return A.get(gets[0])
            holds_glass = station == LOADER or cell.chamber_glass[c, station] >= 0
            if "get" not in done and "put" not in done and holds_glass and empty:
                return A.wait  # the next glass arrives or the chamber's glass finishes
            if station != LOADER and "put" not in done and puts:
                done.add("put")
                return A.put(puts[0])
        s["done"] = set()
        s["leg"] = (s["leg"] + 1) % 4
        if s["leg"] == 3:  # the deposition chamber that frees first: empty or finished, else the earliest end
            free = (cell.chamber_glass[c] < 0) | rules.processed(cell)[c]
            end = np.where(free, -np.inf, cell.proc_end[c])
            s["dep"] = DEP1 if end[DEP1] <= end[DEP2] else DEP2
        return A.rotate([LOADER, UNLOADER, CLEAN, s["dep"]][s["leg"]])

    return policy


def measure(hours: float, physics_hours: float) -> list[dict]:
    from glasstwin.metrics.bound import compute_bound
    from glasstwin.policies import get_policy
    from glasstwin.recipe.loading import load_recipe
    from glasstwin.runs.simulate import run_policy
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.twin import make_cell

    scene = compile_recipe(load_recipe(LAYOUT))
    ceiling = compute_bound(scene)["bound_per_h"]
    rows = []
    for engine, h in (("timed", hours), ("physics", physics_hours)):
        if h <= 0:
            continue
        per_h = {}
        for name, policy in (("tour", make_tour()), ("swap", get_policy("swap"))):
            cell = make_cell(scene, 1, engine, nthread=1)
            k = run_policy(scene, policy, h, cell=cell)["kpis"]
            per_h[name] = k["throughput_per_h"]
            rows.append(
                {
                    "engine": engine,
                    "hours": h,
                    "schedule": name,
                    "throughput_per_h": k["throughput_per_h"],
                    "fraction_of_bound": k["throughput_per_h"] / ceiling,
                    "lost": k["lost"],
                }
            )
        rows[-2]["ratio_to_swap"] = per_h["tour"] / per_h["swap"]
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="simulated hours on the timed engine")
    ap.add_argument("--physics-hours", type=float, default=0.5, help="simulated hours on the physics engine (0: skip)")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args()
    rows = measure(args.hours, args.physics_hours)
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print("| engine | hours | schedule | glass/h | % of ceiling | tour / swap | lost |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        ratio = f"{r['ratio_to_swap']:.3f}" if "ratio_to_swap" in r else ""
        print(
            f"| {r['engine']} | {r['hours']:g} | {r['schedule']} | {r['throughput_per_h']:.2f} | "
            f"{100 * r['fraction_of_bound']:.1f} | {ratio} | {r['lost']} |"
        )


if __name__ == "__main__":
    main()
