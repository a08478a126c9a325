"""Benchmark of the two engines on one layout, ratios measured in the same run.

1. Decisions per second per core: the timed engine over N cells (numpy, one thread) against the
   physics engine (``mujoco.batch`` on one native thread) over the same loop: the valid-action
   mask, the compact observation, a uniformly random valid action per cell, one step. Targets: the
   timed engine >= 50,000 decisions/s per core and >= 300 x the physics engine's.
2. Agreement (``--agreement``): every shipped layout under every scripted policy for ``--hours``
   simulated hours: the physics engine chooses, the timed engine replays the same actions; the
   event sequences must be identical and the throughputs agree within 0.5 %.
3. Replay (``--replay SPEC``, repeatable): the same on ``--layout`` for a named policy or a brain
   (``RUN/brain.onnx``). A brain visits motions no scripted calibration run met; the line says how many
   of its actions the timed engine had to estimate, and whether the estimate held.

Usage: python bench/bench_engines.py [--layout extension] [--cells 1024] [--seconds 5] [--agreement]
                                     [--replay RUN/brain.onnx] [--hours 1] [--json]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # "per core": numpy on one thread
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from glasstwin.engines import make_cell  # noqa: E402
from glasstwin.engines.calibration import load_or_measure  # noqa: E402
from glasstwin.metrics.kpis import kpis_from_events  # noqa: E402
from glasstwin.policies import SCRIPTED  # noqa: E402
from glasstwin.runs.simulate import resolve_policy  # noqa: E402
from glasstwin.scene.compiler import compile_recipe  # noqa: E402
from glasstwin.scene.loading import load_recipe  # noqa: E402
from glasstwin.twin.observations import observe  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def decisions_per_s(scene, engine: str, n_cells: int, seconds: float) -> dict:
    """Mask + observation + random valid action + step, over N cells, for about ``seconds`` of wall time."""
    cell = make_cell(scene, n_cells, engine=engine, nthread=1, log_events=False)
    cell.reset(seed=0)
    rng = np.random.default_rng(0)
    decisions, steps = 0, 0
    t0 = time.process_time()
    while time.process_time() - t0 < seconds or steps < 3:
        mask = cell.valid_mask()
        observe(cell, "compact", mask)
        cell.step((rng.random(mask.shape) * mask).argmax(axis=1))
        decisions += n_cells
        steps += 1
    cpu_s = time.process_time() - t0
    return {"engine": engine, "cells": n_cells, "decisions": decisions, "cpu_s": cpu_s, "decisions_per_cpu_s": decisions / cpu_s}


def agreement(name: str, policy: str, hours: float) -> dict:
    scene = compile_recipe(load_recipe(ROOT / "layouts" / f"{name}.yaml"))
    phys = make_cell(scene, 1, "physics", nthread=1)
    phys.reset(seed=0)
    choose, _ = resolve_policy(scene, policy)
    actions = []
    t0 = time.perf_counter()
    while phys.time[0] < hours * 3600.0:
        actions.append(choose(phys, 0))
        phys.step([actions[-1]])
    phys_s = time.perf_counter() - t0
    timed = make_cell(scene, 1, "timed")
    timed.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        timed.step([a])
    timed_s = time.perf_counter() - t0
    key = lambda e: (e["event"], e["glass"], e["chamber"], e["hand"])  # noqa: E731
    same = [key(e) for e in phys.events[0]] == [key(e) for e in timed.events[0]]
    kp = kpis_from_events(phys.events[0], float(phys.time[0]), phys.chamber_names, phys.H)
    kt = kpis_from_events(timed.events[0], float(timed.time[0]), timed.chamber_names, timed.H)
    dt = max((abs(a["t"] - b["t"]) for a, b in zip(phys.events[0], timed.events[0], strict=False)), default=0.0)
    return {
        "layout": name,
        "policy": policy,
        "decisions": len(actions),
        "same_events": same,
        "events": len(phys.events[0]),
        "max_event_time_diff_s": dt,
        "physics_per_h": kp["throughput_per_h"],
        "timed_per_h": kt["throughput_per_h"],
        "throughput_ratio": kt["throughput_per_h"] / kp["throughput_per_h"] if kp["throughput_per_h"] else float("nan"),
        "physics_wall_s": phys_s,
        "timed_wall_s": timed_s,
        "uncalibrated_actions": int(timed.uncalibrated[0]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", default="extension")
    ap.add_argument("--cells", type=int, default=1024, help="cells of the timed engine")
    ap.add_argument("--physics-cells", type=int, default=16, help="cells of the physics engine")
    ap.add_argument("--seconds", type=float, default=5.0, help="CPU seconds per speed measurement")
    ap.add_argument("--agreement", action="store_true", help="also replay every layout x scripted policy")
    ap.add_argument("--replay", action="append", default=[], metavar="SPEC",
                    help="a policy name or brain path to replay on --layout (repeatable)")  # fmt: skip
    ap.add_argument("--hours", type=float, default=1.0, help="simulated hours per agreement run")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    scene = compile_recipe(load_recipe(ROOT / "layouts" / f"{args.layout}.yaml"))
    t0 = time.perf_counter()
    cal = load_or_measure(scene)
    calib_s = time.perf_counter() - t0
    timed = decisions_per_s(scene, "timed", args.cells, args.seconds)
    timed_one = decisions_per_s(scene, "timed", 1, min(args.seconds, 2.0))
    phys = decisions_per_s(scene, "physics", args.physics_cells, args.seconds)
    out = {
        "layout": args.layout,
        "calibration": {**cal.coverage(), "physics_hours": cal.physics_hours, "wall_s_this_run": calib_s},
        "timed": timed,
        "timed_one_cell": timed_one,
        "physics": phys,
        "timed_vs_physics": timed["decisions_per_cpu_s"] / phys["decisions_per_cpu_s"],
    }
    if args.agreement:
        out["agreement"] = [
            agreement(p.stem, pol, args.hours) for p in sorted((ROOT / "layouts").glob("*.yaml")) for pol in SCRIPTED
        ]
    if args.replay:
        out.setdefault("agreement", []).extend(agreement(args.layout, spec, args.hours) for spec in args.replay)
    if args.json:
        print(json.dumps(out, indent=2))
        return
    c = out["calibration"]
    print(
        f"{args.layout}: calibration {c['measured']} of {c['keys']} motion keys measured on {c['physics_hours']:.2f} "
        f"simulated h of physics ({calib_s:.1f} s this run{', cached' if calib_s < 1 else ''})"
    )
    for r in (timed, timed_one, phys):
        print(f"  {r['engine']:>7}, {r['cells']:>5} cells: {r['decisions_per_cpu_s']:>12,.0f} decisions per CPU second")
    print(f"  timed / physics: {out['timed_vs_physics']:,.0f} x (targets: timed >= 50,000 /s per core, ratio >= 300 x)")
    for r in out.get("agreement", []):
        label = r["policy"] if r["policy"] in SCRIPTED else f"{Path(r['policy']).parent.name}/{Path(r['policy']).name}"
        print(
            f"  {r['layout']:>16} {label:>8}: events {'identical' if r['same_events'] else 'DIFFER'} "
            f"({r['events']}), max time diff {r['max_event_time_diff_s']:.2e} s, "
            f"{r['physics_per_h']:.2f} vs {r['timed_per_h']:.2f} glass/h (ratio {r['throughput_ratio']:.5f}), "
            f"{r['uncalibrated_actions']} of {r['decisions']} actions estimated, "
            f"physics {r['physics_wall_s']:.1f} s, timed {r['timed_wall_s']:.2f} s wall"
        )


if __name__ == "__main__":
    main()
