"""Running a sweep's points, in local worker processes or as Ray tasks, into a folder that survives a kill.

The folder holds ``sweep.json`` (what was asked: recipe text, fields and values, policy, hours,
seeds, engine; a sweep started again with the same folder must ask the same thing, and then
continues) and ``points/p0003_s1.json``, one per finished (point, seed), written to a temporary
file and renamed, so a killed sweep never leaves a half-written result and never runs a finished one
twice. A point that fails is reported with its reason and the others go on.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from glasstwin.errors import GlasstwinError
from glasstwin.io import atomic_write_text
from glasstwin.runs.sweep_grid import SweepPlan
from glasstwin.scene.loading import parse_recipe_text


def point_path(out: Path, index: int, seed: int) -> Path:
    """Where the result of point ``index`` under ``seed`` is kept in the sweep folder ``out``."""
    return out / "points" / f"p{index:04d}_s{seed}.json"


def run_point(recipe_text: str, policy: str, hours: float, seed: int, engine: str = "physics") -> dict:
    """One (point, seed) in a worker process: the twin with one cell on one thread."""
    from glasstwin.metrics.bound import compute_bound
    from glasstwin.runs.simulate import policy_kpis
    from glasstwin.scene.compiler import compile_recipe

    recipe, _ = parse_recipe_text(recipe_text, "point")
    scene = compile_recipe(recipe)
    bound = compute_bound(scene, engine=engine)
    k = policy_kpis(scene, policy, hours, seed, bound, engine)
    return {**{key: v for key, v in k.items() if not key.startswith("chamber_")}, "bottleneck": bound["bottleneck"]}


PointResult = tuple[int, int, dict | None, str | None]  # (point index, seed, KPIs or None, why it failed or None)


def _failure(exc: BaseException) -> str:
    """The reason a point failed, in one line (a Ray task error carries the worker's exception)."""
    cause = getattr(exc, "cause", None) or exc
    text = str(cause).strip().splitlines()
    return f"{type(cause).__name__}: {text[-1] if text else ''}".rstrip(": ")


def local_results(plan: SweepPlan, todo: list[tuple[int, int]]) -> Iterator[PointResult]:
    """Run the points one after another in this process (one worker: no process to start and import MuJoCo in)."""
    for i, s in todo:
        try:
            yield i, s, run_point(plan.texts[i], plan.policy, plan.hours, s, plan.engine), None
        except Exception as exc:  # a point's failure is reported; the sweep goes on
            yield i, s, None, _failure(exc)


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """Local worker processes for a sweep's points (spawned: each imports MuJoCo afresh, one thread each)."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"))


def pool_results(
    plan: SweepPlan, todo: list[tuple[int, int]], workers: int, pool: ProcessPoolExecutor | None = None
) -> Iterator[PointResult]:
    """Run the points in local worker processes (one MuJoCo thread each), as they finish (in ``pool`` if given,
    else in one started for them)."""
    own = pool is None
    pool = pool or worker_pool(workers)
    try:
        futures = {pool.submit(run_point, plan.texts[i], plan.policy, plan.hours, s, plan.engine): (i, s) for i, s in todo}
        for fut in as_completed(futures):
            i, s = futures[fut]
            try:
                yield i, s, fut.result(), None
            except Exception as exc:  # a point's failure is reported; the sweep goes on
                yield i, s, None, _failure(exc)
    finally:
        if own:
            pool.shutdown()


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Fail at once, naming the address, when nothing listens there (Ray itself retries for minutes)."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise GlasstwinError(f"--ray-address {address}: expected HOST:PORT (e.g. 10.0.0.1:6379) or ray://HOST:10001")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise GlasstwinError(f"--ray-address {address}: no Ray head answers there ({exc.strerror or exc})") from None


def ray_start(address: str | None) -> bool:
    """Join the Ray cluster at ``address``, or start a local instance; True if this call started it (then its
    caller shuts it down), False if Ray was already running in this process."""
    try:
        import ray
    except ImportError:
        raise GlasstwinError("--ray: Ray is not installed; pip install 'glasstwin[ray]'") from None
    if ray.is_initialized():
        return False
    if address and address != "auto":
        _check_reachable(address)
    try:
        ray.init(address=address, log_to_driver=False, include_dashboard=False, configure_logging=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"--ray-address {address}: cannot join the Ray cluster" if address else "--ray: cannot start a local Ray instance"
        raise GlasstwinError(f"{where}: {exc}") from None
    return True


def ray_results(plan: SweepPlan, todo: list[tuple[int, int]], address: str | None) -> Iterator[PointResult]:
    """Run the points as Ray tasks (one CPU each), as they finish: on ``address``, or a local instance.

    With no address (and no ``RAY_ADDRESS``) Ray starts a local instance for this sweep and stops it
    after; with one it joins that cluster, whose workers need glasstwin installed (docs/scale.md).
    """
    started = ray_start(address)  # first: it names a missing Ray in one line
    import ray

    try:
        task = ray.remote(num_cpus=1, max_retries=1)(run_point)
        refs = {task.remote(plan.texts[i], plan.policy, plan.hours, s, plan.engine): (i, s) for i, s in todo}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                i, s = refs.pop(ref)
                try:
                    yield i, s, ray.get(ref), None
                except Exception as exc:  # RayTaskError (the worker's exception) or a lost worker
                    yield i, s, None, _failure(exc)
    finally:
        if started:
            ray.shutdown()


def claim_folder(plan: SweepPlan, out: Path) -> None:
    """Make ``out`` this sweep's folder: write what it asks, or check that the folder asked the same (then the
    sweep continues there)."""
    (out / "points").mkdir(parents=True, exist_ok=True)
    spec = plan.spec()
    spec_file = out / "sweep.json"
    if spec_file.exists():
        old = json.loads(spec_file.read_text())
        if old != spec:
            diff = [k for k in {**old, **spec} if old.get(k) != spec.get(k)]
            raise GlasstwinError(f"--out: {out} holds a different sweep (differs in: {', '.join(diff)}); choose another --out")
    else:
        atomic_write_text(spec_file, json.dumps(spec, indent=2))


def record_result(plan: SweepPlan, out: Path, i: int, s: int, kpis: dict) -> None:
    """Keep one finished (point, seed): written whole or not at all."""
    record = {"point": plan.points[i], "index": i, "seed": s, "kpis": kpis}
    atomic_write_text(point_path(out, i, s), json.dumps(record, indent=2))


def run_points(
    plan: SweepPlan,
    out: Path,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_new: int | None = None,
    use_ray: bool = False,
    ray_address: str | None = None,
) -> tuple[int, list[dict], bool]:
    """Run the (point, seed) pairs that have no result in ``out`` yet; (how many ran, the failures, all done).

    ``max_new`` stops after that many new results (used to test resuming after a kill).
    """
    claim_folder(plan, out)
    tasks = [(i, s) for i in range(len(plan.points)) for s in range(plan.seeds)]
    done = {t for t in tasks if point_path(out, *t).exists()}
    todo = [t for t in tasks if t not in done]
    if max_new is not None:
        todo = todo[:max_new]
    n_done = len(done)
    if progress:
        progress(n_done, len(tasks))
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))

    def one_more() -> None:
        nonlocal n_done
        n_done += 1
        if progress:
            progress(n_done, len(tasks))

    ran, failed = run_todo(plan, out, todo, workers, use_ray, ray_address, on_done=one_more)
    return ran, sorted(failed, key=lambda f: (f["index"], f["seed"])), n_done == len(tasks)


def run_todo(
    plan: SweepPlan,
    out: Path,
    todo: list[tuple[int, int]],
    workers: int,
    use_ray: bool = False,
    ray_address: str | None = None,
    pool: ProcessPoolExecutor | None = None,
    on_done: Callable[[], None] | None = None,
) -> tuple[int, list[dict]]:
    """Run these (point, seed) pairs and keep each result as it finishes; (how many ran, the failures).

    As Ray tasks with ``use_ray``, else in ``pool`` (or a pool started for them), or in this process with one
    worker. ``on_done`` is called after each result is kept (a progress bar)."""
    if not todo:
        return 0, []
    if use_ray:
        results = ray_results(plan, todo, ray_address)
    elif pool is None and workers == 1:
        results = local_results(plan, todo)
    else:
        results = pool_results(plan, todo, workers, pool)
    ran, failed = 0, []
    for i, s, kpis, reason in results:
        if kpis is None:
            failed.append({"point": plan.points[i], "index": i, "seed": s, "reason": reason})
            continue
        record_result(plan, out, i, s, kpis)
        ran += 1
        if on_done:
            on_done()
    return ran, failed


def read_points(plan: SweepPlan, out: Path) -> list[list[dict]]:
    """Each point's finished KPIs in ``out``, one dict per seed that has run (in seed order)."""
    return [
        [json.loads(f.read_text())["kpis"] for s in range(plan.seeds) if (f := point_path(out, i, s)).exists()]
        for i in range(len(plan.points))
    ]
