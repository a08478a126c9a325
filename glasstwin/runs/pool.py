"""One process pool for independent runs: each call in a spawned process, the results in the order of the calls.

Spawned (not forked) processes, so that a worker never inherits MuJoCo, torch or Rerun state from the
parent; each runs one MuJoCo thread. A worker starts a fresh interpreter and compiles its scene
again (a second or two), so a pool pays on runs of minutes. A call that fails fails the whole map:
the calls not yet started are cancelled and its exception is raised in the parent.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any


def run_in_processes(
    fn: Callable[..., Any],
    calls: Sequence[tuple],
    workers: int,
    on_result: Callable[[int, Any], None] | None = None,
) -> list:
    """``[fn(*args) for args in calls]`` on ``min(workers, len(calls))`` spawned processes.

    ``fn`` must be importable by name (a module-level function) and its arguments picklable.
    ``on_result(i, result)`` is called in the parent as each call finishes, in the order they finish.
    """
    if not calls:
        return []
    results: list = [None] * len(calls)
    with ProcessPoolExecutor(min(workers, len(calls)), mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(fn, *args): i for i, args in enumerate(calls)}
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                results[i] = fut.result()
                if on_result is not None:
                    on_result(i, results[i])
        except BaseException:  # one failed call fails the map: do not start the others
            for f in futures:
                f.cancel()
            raise
    return results
