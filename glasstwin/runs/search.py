"""Searching schedules on the timed engine: a beam search over macro actions.

Used to check the ceiling (no searched schedule may beat it) and to see how far a scripted
sequence is from the best schedule a search finds. Each beam is a cell of one
:class:`~glasstwin.engines.timed.TimedCell`; every step expands each beam by every valid action
(copying the cell), steps all children at once and keeps the ``width`` best by a score that
credits deliveries and route progress and charges elapsed time at ``time_weight`` times the ceiling's rate.

The search is myopic: at the full rate a 4 s get on ``two_step_cluster`` costs more than the quarter step
it earns, so every beam turned back and forth and none delivered; at 0.3 of it the beams deliver there
(87 % of the ceiling) but are slower on ``extension`` (80 % against 87 %). Callers that test the ceiling
try both weights.
"""

from __future__ import annotations

import numpy as np

from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.metrics.kpis import kpis_from_events
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin import rules


def _score(cell: TimedCell, rows: np.ndarray, cycle_s: float) -> np.ndarray:
    """Route progress (a delivered glass counts n + 1; processing counts as it runs; a glass on a hand a quarter
    step) minus elapsed time at the rate a schedule at the ceiling would make progress."""
    n1 = cell.n_steps + 1
    where = cell.glass_where[rows]
    on_hand = where >= cell.K
    value = np.where(where >= 0, cell.glass_steps[rows] + 0.25 * on_hand, 0.0)
    p = np.where(cell.process_time > 0, cell.process_time, 1.0)
    # Processing counts from its start, a glass a behaviour holds (a fault, a pre-heat) included: the time
    # left is the cell's own (remaining_process_s), so a put into a pre-heating chamber is progress too.
    running = rules.processing(cell)[rows]
    left = cell.remaining_process_s()[rows]
    done_frac = np.where(running, 0.5 + 0.5 * (1.0 - np.clip(left / p, 0.0, 1.0)), 0.0)
    score = n1 * cell.counters.delivered[rows] + value.sum(axis=1) + done_frac.sum(axis=1) - n1 * cell.time[rows] / cycle_s
    # Every hand full and no held glass with a free next station: only dumping a glass can go on.
    dest = rules.hand_destination(cell)
    free_next = np.zeros(len(rows), dtype=bool)
    for h in range(cell.H):
        free_next |= rules.route_targets(cell, dest[:, h])[rows].any(axis=1)
    stuck = (cell.hand_glass[rows] >= 0).all(axis=1) & ~free_next
    return score - 10.0 * n1 * stuck


def beam_search(
    scene: CompiledScene,
    hours: float,
    cycle_s: float,
    width: int = 16,
    calibration: Calibration | None = None,
    seed: int = 0,
    window_s: float = 2.0,
    time_weight: float = 1.0,
) -> dict:
    """The best schedule a beam search finds over ``hours``; its actions and KPIs (replayed with the log on)."""
    cal = calibration or Calibration.from_planner(scene)
    A = TimedCell(scene, 1, calibration=cal, log_events=False).actions.n
    # Two regions of R rows each: a step's candidates (at most width x A children and width carried
    # beams) are written into the region the beams are not in, and the kept ones stay where they are.
    R = width + width * A
    cell = TimedCell(scene, 2 * R, calibration=cal, log_events=False)
    cell.reset(seed=seed)
    horizon = hours * 3600.0
    beams: list[list[int]] = [[]]  # the action sequence of each beam; beam b lives in cell row rows[b]
    rows, region = np.array([0]), 0
    while not (cell.time[rows] >= horizon).all():
        t = cell.time[rows]
        # Expand the beams that lag in simulated time (the rest wait their turn), so that candidates
        # compared with each other are at nearly the same time.
        lagging = (t < horizon) & (t <= t[t < horizon].min() + window_s)
        mask = cell.valid_mask()[rows] & lagging[:, None]
        parent, action = np.nonzero(mask)
        carried = np.flatnonzero(~lagging)  # beams that wait their turn, copied along unchanged
        region = 1 - region
        children = region * R + np.arange(len(parent) + len(carried))
        cell.copy_cells(np.concatenate([rows[parent], rows[carried]]), children)
        cell.step(action, ids=children[: len(parent)])
        best = np.argsort(-_score(cell, children, cycle_s / time_weight), kind="stable")[:width]
        history = [*(beams[p] + [int(a)] for p, a in zip(parent, action, strict=True)), *(beams[c] for c in carried)]
        beams = [history[i] for i in best]
        rows = children[best]
    best = int(np.argmax(cell.counters.delivered[rows]))
    run = replay_schedule(scene, beams[best], cal, horizon, seed=seed)
    return {"actions": beams[best], "kpis": run["kpis"], "events": run["events"], "width": width, "time_weight": time_weight}


FAULT_WAIT = -2  # the hindsight search's wait until the next fault (glasstwin.runs.optimum), which no dispatcher has


def lossless(cell: TimedCell, ids: np.ndarray) -> np.ndarray:
    """Which cells ``ids`` have lost no glass: every glass that entered is delivered or still inside (the schedule
    search and the steady bound keep only these schedules)."""
    c = cell.counters
    return c.entered[ids] - c.delivered[ids] - cell.inside_count()[ids] == 0


def step_searched(cell: TimedCell, actions: np.ndarray, ids: np.ndarray):
    """Step cells ``ids`` by a search's actions, each an action of the cell's or :data:`FAULT_WAIT` (a wait that also
    ends at the next fault: the Faults behaviour's ``wake_at_fault``); the cell's step result."""
    marked = np.asarray(actions) == FAULT_WAIT
    if not marked.any():
        return cell.step(actions, ids=ids)
    cell.wake_at_fault[ids] = marked
    result = cell.step(np.where(marked, cell.actions.wait, actions), ids=ids)
    cell.wake_at_fault[ids] = False
    return result


def replay_schedule(scene: CompiledScene, actions: list[int], calibration: Calibration, horizon_s: float, seed: int = 0) -> dict:
    """A searched schedule run again in one cell with the event log on, the glass counted at every step.

    The actions run until the cell passes ``horizon_s``, then the cell waits to it, so the KPIs are those of
    a run of ``horizon_s`` as ``glasstwin run`` measures one. Returns them, the event log and each action's
    end time and name. A searched action the cell refuses is a bug in the search: it raises.
    """
    cell = TimedCell(scene, 1, calibration=calibration, log_events=True)
    cell.reset(seed=seed)
    steps = []
    for a in actions:
        if cell.time[0] >= horizon_s:
            break
        result = step_searched(cell, np.array([a]), np.array([0]))
        name = "wait for the fault" if a == FAULT_WAIT else cell.action_names[a]
        if result.invalid[0]:
            raise AssertionError(f"the searched schedule is not valid at {cell.time[0]:.2f} s: {name}")
        cell.check_conservation()
        steps.append((float(cell.time[0]), name))
    while cell.time[0] < horizon_s:
        cell.step([cell.actions.wait])
    k = kpis_from_events(cell.events[0], float(cell.time[0]), cell.chamber_names, cell.H)
    return {"kpis": k, "events": cell.events[0], "steps": steps}
