"""Benchmark of the twin on the extension layout, ratios measured in the same run.

1. Physics throughput: the batched twin (cell rules, chunked rollouts, per-substep detection)
   against raw ``mujoco.batch`` rollouts of the same compiled scene with the same controls, both
   over N cells with glass on every stage and on a moving hand. Target: twin <= 1.25 x raw.
2. Simulated seconds per wall second per core of one cell under the swap policy. Target: >= 500 x.
3. Why that figure is what it is: the cost of one ``mj_step`` of the scene with nothing in contact
   and nothing awake but the robot (the floor no twin can go under), the speed that floor allows,
   and, for each physics substep in ``--timesteps``, the swap-policy speed beside what the substep
   does to the glass on a turning hand (drift towards the guide pins, peak speed relative to the
   hand against the slip threshold, bounce), so speed and fidelity are compared in one run.

Usage: python bench/bench_twin.py [--cells N] [--hours H] [--timesteps 0.005 0.01] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import mujoco
import numpy as np

from glasstwin.engines.physics import SLIP_SPEED_M_S, plan_segments
from glasstwin.engines.physics import PhysicsCell as CellBatch
from glasstwin.policies import get_policy
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import CompiledScene, compile_recipe
from glasstwin.scene.loading import load_recipe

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
        kind, arg = (int(x[0]) for x in cell2.actions.decode_many(np.array([a])))
        segs = plan_segments(cell2, cell2.act, cell2.target[0].copy(), int(cell2.station[0]), int(cell2.front[0]), kind, arg)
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


def step_floor_us(scene: CompiledScene, steps: int = 20000) -> float:
    """Microseconds per ``mj_step`` of the scene at rest: robot still, every glass asleep, no contacts."""
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    mujoco.mj_step(m, d, 2000)  # let the islands fall asleep
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, steps)
        best = min(best, (time.perf_counter() - t0) / steps)
    return 1e6 * best


def hand_probe(scene: CompiledScene) -> dict:
    """Pick the loader glass up and turn to the process chamber; follow the glass in the hand's frame.

    MuJoCo solves contacts at the velocity level without the centripetal term of the contact
    Jacobian, so a glass co-rotating with a hand drifts outward at about omega^2 r / b, where the
    contact damping b is at most about 1 / timestep: the drift grows with the substep. The guide pins
    stop it; this probe reports how far it goes and how hard the glass rattles against them.
    """
    cell = CellBatch(scene, 1, nthread=1, log_events=False)
    cell.step([cell.actions.get(0)])
    g = int(cell.hand_glass[0, 0])
    track: list[np.ndarray] = []
    cell.trace = lambda c, times, qpos: track.append(qpos.copy())
    cell.step([cell.actions.rotate(1)])
    q = np.concatenate(track)
    a = int(cell.glass_qadr[g])
    heading = q[:, cell.q_theta] + scene.geometry.hand_yaw_rad[0]
    radial = q[:, a] * np.cos(heading) + q[:, a + 1] * np.sin(heading)
    tangential = -q[:, a] * np.sin(heading) + q[:, a + 1] * np.cos(heading)
    planar = np.stack([radial - radial[0], tangential - tangential[0]], axis=1)
    rel_speed = np.linalg.norm(np.diff(planar, axis=0), axis=1) / cell.dt
    return {
        "drift_mm": 1e3 * float(np.linalg.norm(planar, axis=1).max()),
        "peak_relative_speed_m_s": float(rel_speed.max()),
        "slip_threshold_m_s": SLIP_SPEED_M_S,
        "bounce_mm": 1e3 * float(q[0, a + 2] - q[:, a + 2].min()),
        "slipped": int(cell.counters.slipped[0]),
        "lost": int(cell.lost()[0]),
    }


def with_timestep(path: str, timestep_s: float) -> CompiledScene:
    recipe = load_recipe(path)
    return compile_recipe(recipe.model_copy(update={"physics": recipe.physics.model_copy(update={"timestep_s": timestep_s})}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=16)
    ap.add_argument("--hours", type=float, default=0.5)
    ap.add_argument("--timesteps", type=float, nargs="*", default=[0.01], help="other physics substeps (s) to compare")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    path = os.path.join(ROOT, "layouts", "extension.yaml")
    scene = compile_recipe(load_recipe(path))
    out = {"physics": physics_ratio(scene, args.cells, nthread=os.cpu_count() or 1), "speed": sim_speed(scene, args.hours)}
    dt = float(scene.model.opt.timestep)
    floor = step_floor_us(scene)
    out["floor"] = {
        "timestep_s": dt,
        "idle_step_us": floor,
        "max_sim_per_wall_s": dt / (floor * 1e-6),
        "step_budget_for_500x_us": 1e6 * dt / 500,
    }
    out["timesteps"] = []
    for ts in [dt, *[t for t in args.timesteps if abs(t - dt) > 1e-12]]:
        sc = scene if ts == dt else with_timestep(path, ts)
        row = {"timestep_s": ts, "idle_step_us": floor if ts == dt else step_floor_us(sc), **hand_probe(sc)}
        row.update({f"swap_{k}": v for k, v in (out["speed"] if ts == dt else sim_speed(sc, args.hours)).items()})
        out["timesteps"].append(row)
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
    f = out["floor"]
    print(
        f"floor: one mj_step of the scene at rest (no contacts, only the robot awake) costs {f['idle_step_us']:.1f} us; "
        f"at {1e3 * f['timestep_s']:g} ms per step that alone caps the twin at {f['max_sim_per_wall_s']:.0f} x real time "
        f"(500 x needs <= {f['step_budget_for_500x_us']:.1f} us per step, contacts included)"
    )
    print("substep | idle step us | swap x per CPU-s | glass/h | drift on hand mm | peak rel. speed m/s (slip at) | bounce mm")
    for r in out["timesteps"]:
        print(
            f"{1e3 * r['timestep_s']:5g} ms | {r['idle_step_us']:12.1f} | {r['swap_sim_per_cpu_s']:16.0f} | "
            f"{r['swap_throughput_per_h']:7.2f} | {r['drift_mm']:16.1f} | "
            f"{r['peak_relative_speed_m_s']:.3f} ({r['slip_threshold_m_s']:.2f}) | {r['bounce_mm']:.2f}"
        )


if __name__ == "__main__":
    main()
