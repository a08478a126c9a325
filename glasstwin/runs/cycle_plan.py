"""The searched best cycle as a plan the look-ahead can follow (``lookahead:rules=...+cycle``).

On a deterministic cell the schedule search (:func:`~glasstwin.runs.optimum.best_schedule`) finds the best
schedule over a window, and where its state repeats (a true period) that schedule can run forever. No rule needs
to run it: on ``layouts/examples/robot_bound.yaml`` it carries two glasses out of the loader and swaps them through
the three chambers at 23.42 s a glass, where fab-rule, the best rule, takes 24.15 s; on
``layouts/examples/three_step.yaml`` its cycle is 46.4 s a glass (a 92.8 s period of two) against fetch-ahead's 47.7 s
(docs/benchmarks.md). The look-ahead's futures are all "an action, then a rule", so a schedule that no rule runs is
one it cannot find by itself. Given the cycle where it delivers more than every rule, the look-ahead follows it
wherever the cell is on it, and elsewhere tries it as one more rule (:mod:`glasstwin.runs.lookahead`).

A :class:`SearchedCycle` is a ``policy(cell, c)``. It is a table, not a tape: every decision of the schedule, from
the empty cell to the end of its first period, keyed by the cell's discrete configuration (the search's own
:func:`~glasstwin.runs.optimum.state_keys`: where the robot is, what each hand and chamber holds and at which route
step; not the loss and slip counts), with the clocks relative to now and the action. A cell in a configuration of
the table takes that action (where one configuration comes twice, the entry whose clocks are nearest); one in a configuration
the schedule never reaches, or where the table's action is not valid, takes its fallback rule's. Being a table, it
runs in every row of the look-ahead's futures, on the physics cell (whose durations differ slightly from the timed
engine's, so clocks are matched as nearly as they can be, not exactly), and picks the schedule up again where a
cell falls back into it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.errors import GlasstwinError
from glasstwin.metrics.bound import ceiling
from glasstwin.runs.optimum import best_schedule, clocks_from_now, deterministic_problems, state_keys
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.model import CellModel

NAME = "cycle"
# The cycle followed as a policy: the look-ahead with that one plan, at a rule's cost (a candidate of the warm
# start's teacher, glasstwin/runs/best_rule.py).
POLICY = f"lookahead:rules={NAME}"
# The window searched for the cycle, in the ceiling's cycles: long enough for the schedule to fill the cell and
# repeat (robot_bound repeats from 55 s with a 94 s period, 3 cycles of 20.5 s, then 5 more; three_step from 231 s
# with a 93 s period, 6 cycles of 40 s, then 2 more), short enough to search in a minute or two on 2 cores.
SEARCH_GLASS = 15.0
MAX_STATES = 2_000_000

Rule = Callable[[CellModel, int], int]


class SearchedCycle:
    """``policy(cell, c) -> action``: the searched schedule's action in the cell's configuration, else the fallback's."""

    def __init__(self, table: dict[bytes, list[tuple[np.ndarray, int]]], fallback: Rule, figures: dict) -> None:
        self.table = table
        self.fallback = fallback
        self.figures = figures  # the schedule's cycle_s, per_h, repeat and the search's size

    def __call__(self, cell: CellModel, c: int) -> int:
        action = self.lookup(cell, c)
        return self.fallback(cell, c) if action is None else action

    def lookup(self, cell: CellModel, c: int) -> int | None:
        """The schedule's action in cell ``c``'s configuration; None where the schedule never is in it, or where
        its action is not valid there."""
        ids = np.array([c])
        key, _ = state_keys(cell, ids, counters=False)
        entries = self.table.get(key[0].tobytes())
        if entries:
            relative = clocks_from_now(cell, ids)[0]
            _, action = min(entries, key=lambda e: float(np.abs(e[0] - relative).max(initial=0.0)))
            if cell.valid_mask()[c, action]:
                return action
        return None


def searched_cycle(
    scene: CompiledScene, calibration: Calibration, fallback: Rule, search_s: float | None = None
) -> SearchedCycle:
    """The best schedule's decisions up to the end of its first period, as a :class:`SearchedCycle`.

    A clear error where there is none to follow: the cell has random draws (the search needs a deterministic one;
    the error names each), or no state of the best schedule repeats within the window (its deliveries are a
    transient, not a cycle)."""
    problems = deterministic_problems(scene)
    if problems:
        raise GlasstwinError(
            "the look-ahead's rule 'cycle' follows the searched best cycle, which needs a deterministic cell, and in "
            "this recipe " + "; ".join(problems),
            scene.recipe.name,
        )
    search_s = search_s or SEARCH_GLASS * ceiling(scene)["cycle_time_s"]
    best = best_schedule(scene, search_s, calibration, max_states=MAX_STATES)
    repeat = best["repeat"]
    if repeat is None:
        raise GlasstwinError(
            f"the look-ahead's rule 'cycle': no state of the best schedule over {search_s:.0f} s repeats, so it has no "
            "cycle to follow (leave 'cycle' out of rules)",
            scene.recipe.name,
        )
    end_s = repeat["from_s"] + repeat["length_s"]
    cell = TimedCell(scene, 1, calibration=calibration, log_events=False)
    cell.reset(seed=0)
    ids = np.array([0])
    table: dict[bytes, list[tuple[np.ndarray, int]]] = {}
    for action in best["actions"]:
        if cell.time[0] >= end_s:
            break
        key, _ = state_keys(cell, ids, counters=False)
        table.setdefault(key[0].tobytes(), []).append((clocks_from_now(cell, ids)[0], int(action)))
        cell.step([action])
    figures = {k: best[k] for k in ("cycle_s", "per_h", "period_glasses", "repeat", "states")} | {"search_s": search_s}
    return SearchedCycle(table, fallback, figures)
