"""Benchmark of the twin on the extension layout, ratios measured in the same run.

1. Physics throughput: the batched twin (cell rules, chunked rollouts, per-substep detection)
   against raw ``mujoco.batch`` rollouts of the same compiled scene with the same controls, both
   over N cells with glass on every stage and on a moving hand. Target: twin <= 1.25 x raw.
2. Simulated seconds per wall second per core of one cell under the swap policy. Target: >= 500 x.

Usage: python bench/bench_twin.py [--cells N] [--hours H] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import mujoco
import numpy as np

from glasstwin.cell import CellBatch
from glasstwin.compiler import compile_recipe
from glasstwin.loading import load_recipe
from glasstwin.policies import get_policy
from glasstwin.simulate import run_policy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def physics_ratio(scene, n_cells: int, nthread: int) -> dict:
    """Twin steps per second vs raw mujoco.batch steps per second, same scene, same motion."""
    cell = CellBatch(scene, n_cells, nthread=nthread, log_events=False)
    A = cell.actions
    # Same motion in every cell: a get at the loader, then back-and-forth rotations carrying glass.
    cell.step([A.get(0)] * n_cells)
    plan = [A.rotate(1), A.rotate(0)] * 4
    t0 = time.perf_counter()
    steps = 0
    for a in plan:
        before = cell.time.copy()
        cell.step([a] * n_cells)
        steps += int(round(float((cell.time - before).mean()) / cell.dt))
    twin_s = time.perf_counter() - t0
    # Raw: a bare mujoco.batch of the same model, same controls, one rollout per action, no rules.
    raw = mujoco.batch.Batch(scene.model, n_cells, nthread=nthread, persistent=True)
    raw_q = raw.bind("qpos")
    raw_q[:] = cell.qpos  # same state, glass included
    raw.bind("qvel")[:] = cell.qvel
    raw.bind("ctrl")[:] = cell.ctrl
    raw.expand("body_gravcomp")[:] = cell.gravcomp  # the live glass feels gravity, the pool floats
    raw.forward()
    from glasstwin.motion import plan_controls

    ctrl_blocks = []
    # Rebuild the same control trajectories from the twin's plans.
    cell2 = CellBatch(scene, 1, nthread=1, log_events=False)
    cell2.step([A.get(0)])
    for a in plan:
        kind, arg = cell2.actions.decode(a)
        segs = cell2._plan(0, kind, arg)
        ctrl = plan_controls(cell2.target[0], segs, cell2.dt)
        cell2.target[0] = ctrl[-1]
        cell2.station[0] = arg
        ctrl_blocks.append(np.repeat(ctrl[None], n_cells, axis=0))
    t0 = time.perf_counter()
    raw_steps = 0
    for block in ctrl_blocks:
        raw.rollout(block.shape[1], control=block, control_spec=int(mujoco.mjtState.mjSTATE_CTRL), record=("sensordata",))
        raw_steps += block.shape[1]
    raw_s = time.perf_counter() - t0
    twin_rate = steps * n_cells / twin_s
    raw_rate = raw_steps * n_cells / raw_s
    return {
        "cells": n_cells,
        "threads": nthread,
        "twin_steps_per_s": twin_rate,
        "raw_steps_per_s": raw_rate,
        "twin_cost_vs_raw": raw_rate / twin_rate,
        "raw_us_per_step_per_cell": 1e6 * raw_s / (raw_steps * n_cells) * nthread,
    }


def sim_speed(scene, hours: float) -> dict:
    t0 = time.process_time()
    w0 = time.perf_counter()
    res = run_policy(scene, get_policy("swap"), hours=hours)
    cpu = time.process_time() - t0
    wall = time.perf_counter() - w0
    sim_s = res["kpis"]["sim_hours"] * 3600
    return {
        "sim_s": sim_s,
        "wall_s": wall,
        "cpu_s": cpu,
        "sim_per_wall_s": sim_s / wall,
        "sim_per_cpu_s": sim_s / cpu,
        "throughput_per_h": res["kpis"]["throughput_per_h"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=16)
    ap.add_argument("--hours", type=float, default=0.5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    scene = compile_recipe(load_recipe(os.path.join(ROOT, "layouts", "extension.yaml")))
    out = {"physics": physics_ratio(scene, args.cells, nthread=os.cpu_count() or 1), "speed": sim_speed(scene, args.hours)}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    p, s = out["physics"], out["speed"]
    print(
        f"physics ({p['cells']} cells, {p['threads']} threads): twin {p['twin_steps_per_s']:.0f} steps/s, "
        f"raw mujoco.batch {p['raw_steps_per_s']:.0f} steps/s -> twin costs {p['twin_cost_vs_raw']:.2f} x raw "
        f"(target <= 1.25); raw {p['raw_us_per_step_per_cell']:.1f} us per step per cell per core"
    )
    print(
        f"swap policy, one cell: {s['sim_s']:.0f} simulated s in {s['wall_s']:.1f} s wall "
        f"({s['sim_per_wall_s']:.0f} x real time; {s['sim_per_cpu_s']:.0f} x per CPU-second, target >= 500)"
    )


if __name__ == "__main__":
    main()
