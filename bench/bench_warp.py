"""MuJoCo Warp against CPU ``mujoco.batch`` on the same compiled scene: worlds x substeps per second.

For each world count, both simulators start from the same state (a glass on every stage, the turret
turning to the next station, so the robot is awake and the glass is in contact) and advance the same
number of substeps with the same controls:

* ``mujoco.batch`` rollouts on every CPU core (``--nthread``, default all), float64;
* ``mujoco_warp.step`` replayed from a captured graph (a CUDA graph on a GPU, Warp's CPU graph
  otherwise), float32, on ``--device`` (default: ``cuda:0`` where Warp sees a GPU, else ``cpu``).

The figure is worlds x substeps per wall second (the first Warp step compiles the kernels and is not
counted) and the ratio Warp / CPU measured in the same run. ``--engine`` adds the whole physics engine
(PhysicsCell against WarpCell: the cell's rules, detection and event log over the same worlds) for
one swap-policy decision per cell, which is where the Python of the engine shows.

One short command on a GPU machine (about 5 minutes):

    python bench/bench_warp.py --worlds 256,1024,4096,8192 --steps 500 --engine --json

On a CPU-only machine, Warp's CPU device is for agreement tests: ``--worlds 8,32 --steps 100`` shows the
order of magnitude.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import mujoco
import mujoco.batch
import numpy as np

from glasstwin.engines import make_cell
from glasstwin.engines.physics import STATE, PhysicsCell
from glasstwin.engines.warp import WarpBatch, default_device, import_warp
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def start_state(scene, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, nstate) rows with a glass on every stage, (n, nu) controls that turn the turret by 90 degrees, and
    (n, nbody) gravity compensation (the glass not in the cell floats where it is parked)."""
    cell = PhysicsCell(scene, 1, nthread=1, log_events=False)
    cell.reset(seed=0)
    for k in range(cell.K):
        if cell.chamber_glass[0, k] < 0:
            g = int(np.flatnonzero(cell.glass_where[0] < 0)[0])
            cell._place_glass(np.array([0]), np.array([g]), k)
    cell.batch.forward(np.array([0]))
    rows = np.zeros((1, cell.batch.nstate))
    row = cell.batch.rollout(1, record=(STATE,), ids=np.array([0]))[STATE][0, 0]
    rows[0] = row
    ctrl = cell.target[0].copy()
    ctrl[cell.act.theta] += np.pi / 2
    return np.repeat(rows, n, axis=0), np.repeat(ctrl[None], n, axis=0), np.repeat(cell.gravcomp[:1], n, axis=0)


def cpu_rate(scene, rows: np.ndarray, ctrl: np.ndarray, gravcomp: np.ndarray, steps: int, nthread: int) -> float:
    n = len(rows)
    b = mujoco.batch.Batch(scene.model, n, nthread=nthread, persistent=True)
    b.expand("body_gravcomp")[:] = gravcomp
    views = {name: b.bind(name) for name in ("qpos", "qvel", "ctrl")}
    m = scene.model
    nq, nv = m.nq, m.nv
    views["qpos"][:] = rows[:, 1 : 1 + nq]
    views["qvel"][:] = rows[:, 1 + nq : 1 + nq + nv]
    views["ctrl"][:] = ctrl
    b.forward(None)
    control = np.repeat(ctrl[:, None, :], steps, axis=1)
    t = time.perf_counter()
    b.rollout(steps, control=control, control_spec=int(mujoco.mjtState.mjSTATE_CTRL), record=("qpos",))
    return n * steps / (time.perf_counter() - t)


def warp_rate(scene, rows: np.ndarray, ctrl: np.ndarray, gravcomp: np.ndarray, steps: int, device: str) -> tuple[float, float]:
    """(worlds x substeps per second, seconds of the first step: compile or cache load and warm-up)."""
    wp, mjw = import_warp()
    n = len(rows)
    t0 = time.perf_counter()
    b = WarpBatch(scene.model, n, device=device)
    first_s = time.perf_counter() - t0
    m = scene.model
    b.bind("qpos")[:] = rows[:, 1 : 1 + m.nq]
    b.bind("qvel")[:] = rows[:, 1 + m.nq : 1 + m.nq + m.nv]
    b.bind("ctrl")[:] = ctrl
    b.expand("body_gravcomp")[:] = gravcomp
    b._upload()
    with wp.ScopedDevice(b.device):
        wp.synchronize()
        t = time.perf_counter()
        for _ in range(steps):
            b._step()
        wp.synchronize()
        return n * steps / (time.perf_counter() - t), first_s


def engine_rate(scene, n: int, engine: str) -> float:
    """Cells x decisions per second of the whole engine: one swap decision per cell from a fresh start."""
    from glasstwin.policies import get_policy

    cell = make_cell(scene, n, engine, log_events=False)
    cell.reset(seed=0)
    choose = get_policy("swap")
    t = time.perf_counter()
    for _ in range(2):
        cell.step([choose(cell, c) for c in range(n)])
    return 2 * n / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--layout", default=os.path.join(ROOT, "layouts", "extension.yaml"))
    ap.add_argument("--worlds", default="256,1024,4096,8192", help="comma list of world counts")
    ap.add_argument("--steps", type=int, default=500, help="substeps per measurement")
    ap.add_argument("--nthread", type=int, default=os.cpu_count() or 1, help="CPU threads of mujoco.batch")
    ap.add_argument("--device", default=None, help="Warp device (default: cuda:0 if present, else cpu)")
    ap.add_argument("--engine", action="store_true", help="also time the whole engine (PhysicsCell vs WarpCell)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    wp, _ = import_warp()
    device = args.device or default_device()
    scene = compile_recipe(load_recipe(args.layout))
    rows_out = []
    for n in [int(x) for x in args.worlds.split(",")]:
        rows, ctrl, gravcomp = start_state(scene, n)
        cpu = cpu_rate(scene, rows, ctrl, gravcomp, args.steps, args.nthread)
        gpu, first_s = warp_rate(scene, rows, ctrl, gravcomp, args.steps, device)
        row = {"worlds": n, "cpu_steps_per_s": cpu, "warp_steps_per_s": gpu, "warp_over_cpu": gpu / cpu, "warp_first_s": first_s}
        if args.engine:
            row["physics_decisions_per_s"] = engine_rate(scene, n, "physics")
            row["warp_decisions_per_s"] = engine_rate(scene, n, "warp")
        rows_out.append(row)
        if not args.json:
            extra = ""
            if args.engine:
                phys, warp = row["physics_decisions_per_s"], row["warp_decisions_per_s"]
                extra = f"  engine decisions/s: physics {phys:,.0f}, warp {warp:,.0f}"
            print(
                f"{n:6d} worlds: CPU mujoco.batch {cpu:12,.0f} steps/s   Warp ({device}) {gpu:12,.0f} steps/s   "
                f"ratio {gpu / cpu:6.2f}   (first Warp step {first_s:.1f} s){extra}",
                flush=True,
            )
    machine = {
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "warp_device": device,
        "gpu": wp.get_device(device).name if device.startswith("cuda") else None,
        "mujoco": mujoco.__version__,
        "warp": wp.config.version,
    }
    if args.json:
        print(
            json.dumps(
                {"layout": os.path.basename(args.layout), "steps": args.steps, "machine": machine, "rows": rows_out}, indent=2
            )
        )
    else:
        print(f"machine: {machine}")


if __name__ == "__main__":
    main()
