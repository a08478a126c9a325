"""The most glasses any schedule can deliver by a time on one seed, counted from that seed's own draws.

The hindsight search (``glasstwin bound --hindsight --search-s``) finds the best schedule of a seed exactly, but
only over minutes: its states grow with the horizon. The ceiling covers hours but is an expected value, which one
seed can beat. This count covers a whole run of one seed and holds for every schedule on it: the hindsight
optimum over the run delivers no more, so a dispatcher at 0.98 x this count is at 0.98 x that optimum or above.

It reads the streams the cell draws from (:mod:`glasstwin.twin.variability`): the k-th process in a chamber takes
the k-th draw of the chamber's process stream, and a chamber's faults and repairs fall in calendar time from its
own fault stream, whatever the robot does (:mod:`glasstwin.runs.draws`). Chamber k, of route step i, can have
finished its n-th glass that gets delivered by T only if both hold:

* **calendar**: ``t0 + D_n + (n - 1) turn + c_n <= T - after``, where ``t0`` is the earliest its first process
  can start (the loader's get, each earlier step's put, shortest process and get, and the put into k), ``D_n``
  the least sum of n of its draws it may have used (below), ``turn`` the least time from one process end to the
  next start there (``metrics/floors.py: chamber_turn_s``), ``c_n`` what the cleanings among them add beyond the
  turn (the ceiling's term: max(0, clean - overlap) each, one per ``clean_every`` glasses), and ``after`` the
  least time from a process end there to a delivery (its get, each later step's put, shortest process and get,
  the unloader's put);
* **up time**: the chamber is up for at least ``D_n + max(0, (n - 1) turn + c_n - sum_f min(turn + clean, |f|))``
  between ``t0`` and ``T - after``. A glass is processed only while its chamber is up (a fault holds it, or
  scraps it), and the processes and the gaps between them are disjoint. A get or a put starts only while the
  chamber is up but may run into a fault, so a gap's up time may be less than its length; yet a fault f meets
  at most one gap (the process between two gaps has up time), and takes from it no more than |f| nor more than
  the gap's least length.

Where a fault scraps the glass inside (``on_fault: scrap``) a scrapped glass has used a draw too, and each
fault scraps at most one: the n delivered glasses used n of the first n + F draws (F the faults before
``T - after``), so ``D_n`` is the sum of the n smallest of those; elsewhere it is the first n draws' sum. The
glasses delivered are at most the sum of the counts over the chambers of any one step, and at most T over the
robot's handling per glass (every delivered glass is got and put once per step, one motion at a time).
Arrivals and the robot's travel are left out: the loader takes a glass only when it is empty, so when glasses
arrive depends on the schedule, and travel shared by two hands is a long-run rate. Leaving a term out only
loosens the count. A cell whose process times are scaled (``process_scale``, 1 outside training) is not covered.
"""

from __future__ import annotations

import numpy as np

from glasstwin.metrics.floors import chamber_turn_s, handling_s, motion_floor, stations_by_step
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.variability import FAULT_STREAM, PROCESS_STREAM, chamber_randomness, draw_process_time_s, stream


def down_intervals_s(seed: int, k: int, mtbf_s: float, mttr_s: float, until_s: float) -> list[tuple[float, float]]:
    """Chamber k's faults on ``seed`` as (fault, repair) times up to ``until_s``, drawn as the cell draws them
    (``twin/chambers/faults.py``: the first fault at reset, then a repair time at each fault and the next fault
    at each repair, all from the chamber's fault stream of cell 0)."""
    if not np.isfinite(mtbf_s):
        return []
    rng, out, t = stream(seed, 0, FAULT_STREAM, k), [], 0.0
    while True:
        fault = t + float(rng.exponential(mtbf_s))
        if fault >= until_s:
            return out
        t = fault + float(rng.exponential(mttr_s))
        out.append((fault, t))


def up_s(down: list[tuple[float, float]], start_s: float, end_s: float) -> float:
    """How long the chamber is up between ``start_s`` and ``end_s``."""
    lost = sum(max(0.0, min(b, end_s) - max(a, start_s)) for a, b in down)
    return max(0.0, end_s - start_s - lost)


def _through_step_s(steps: list[list[int]], floor: dict, shortest_s: np.ndarray) -> float:
    """The least time a glass spends through each of ``steps``: the put, the shortest process and the get."""
    get_s, put_s = floor["get_s"], floor["put_s"]
    return sum(min(put_s[j] + float(shortest_s[j]) + get_s[j] for j in step) for step in steps)


def chamber_count(scene: CompiledScene, seed: int, k: int, horizon_s: float, floor: dict, shortest_s: np.ndarray) -> dict:
    """The most glasses chamber k can process on ``seed`` that are then delivered by ``horizon_s`` (module doc)."""
    r, var = scene.recipe, chamber_randomness(scene.recipe)
    by_step, n_steps = stations_by_step(scene), scene.recipe.n_steps
    i = scene.geometry.stations[k].step
    get_s, put_s = floor["get_s"], floor["put_s"]
    earlier = [by_step[j] for j in range(1, i)]
    later = [by_step[j] for j in range(i + 1, n_steps + 1)]
    t0 = min(get_s[j] for j in by_step[0]) + _through_step_s(earlier, floor, shortest_s) + put_s[k]
    after = get_s[k] + _through_step_s(later, floor, shortest_s) + min(put_s[j] for j in by_step[n_steps + 1])
    deadline = horizon_s - after
    turn = chamber_turn_s(scene, floor, k)
    every = int(var.clean_every[k])
    clean = max(0.0, float(var.clean_time_s[k]) - (turn - get_s[k] - put_s[k])) if every > 0 else 0.0
    down = down_intervals_s(seed, k, float(var.mtbf_s[k]), float(var.mttr_s[k]), max(deadline, 0.0))
    spare = len(down) if var.scrap_on_fault[k] else 0  # draws a scrapped glass may have used
    up = up_s(down, t0, deadline) if deadline > t0 else 0.0
    most = int(max(0.0, deadline - t0) // max(turn, 1e-9)) + 1  # no more than the turns alone allow
    if var.cv[k] > 0:
        rng = stream(seed, 0, PROCESS_STREAM, k)
        args = (var.mean_s[k], var.cv[k], var.min_s[k], var.max_s[k])
        draws = np.array([draw_process_time_s(rng, *args) for _ in range(most + spare)])
    else:
        draws = np.full(most + spare, float(var.mean_s[k]))
    # A fault meets at most one gap between two processes (a process between them has up time), so it takes at
    # most the longest gap's least length from the gaps' up time.
    longest_turn = turn + clean
    hidden = sum(min(longest_turn, max(0.0, min(b, deadline) - max(a, t0))) for a, b in down)
    n = 0
    while n < most:
        m = n + 1
        used = np.sort(draws[: m + spare])[:m].sum() if spare else draws[:m].sum()
        turns = (m - 1) * turn + ((m - 1) // every if every > 0 else 0) * clean
        if t0 + used + turns > deadline + 1e-9 or used + max(0.0, turns - hidden) > up + 1e-9:
            break
        n = m
    return {"chamber": r.chambers[k].name, "step": i, "glasses": n, "faults": len(down), "first_start_s": t0}


def most_by_draws(scene: CompiledScene, seed: int, horizon_s: float, floor: dict | None = None) -> dict:
    """At most how many glasses any schedule delivers by ``horizon_s`` from the empty cell on ``seed`` (module doc).

    Returns ``most_delivered``, the ``bottleneck`` that gives it (a step, or the robot), each step's count
    (``steps``) and each chamber's (``chambers``).
    """
    floor = floor or motion_floor(scene)
    var = chamber_randomness(scene.recipe)
    by_step, n_steps = stations_by_step(scene), scene.recipe.n_steps
    shortest_s = np.where(var.cv > 0, var.min_s, var.mean_s)  # a varying process may be as short as its clip
    chambers = [chamber_count(scene, seed, k, horizon_s, floor, shortest_s) for i in range(1, n_steps + 1) for k in by_step[i]]
    steps = {f"step{i}": sum(c["glasses"] for c in chambers if c["step"] == i) for i in range(1, n_steps + 1)}
    handling = handling_s(scene, floor)
    steps["robot"] = int(horizon_s // handling) if handling > 0 else np.iinfo(np.int64).max
    bottleneck = min(steps, key=steps.get)
    return {
        "seed": seed,
        "horizon_s": horizon_s,
        "most_delivered": int(steps[bottleneck]),
        "bottleneck": bottleneck,
        "steps": steps,
        "chambers": chambers,
    }
