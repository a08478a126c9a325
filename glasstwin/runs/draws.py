"""One seed's random draws known in advance: the streams of a run, replayed by position.

A cell draws from fixed streams (:mod:`glasstwin.twin.variability`): one per chamber for process times,
one per chamber for faults and repairs, one for arrival jitter. The k-th process in a chamber takes the
k-th draw of that chamber's stream whatever the schedule, and the faults fall in calendar time whatever
the robot does. So a run of seed s is one deterministic cell once these streams are written out, and the
schedule search (:mod:`glasstwin.runs.optimum`, ``seed=s``) can search it as it searches a deterministic
cell: the hindsight optimum, which no dispatcher can beat on that seed, as none sees the draws ahead.

:class:`SeedDraws` draws each stream of cell 0 under the seed (the cell every ``glasstwin run`` uses)
once, lazily, and puts a :class:`Cursor` in each stream's place in a search's cells. A cursor answers
``gamma``, ``exponential`` and ``uniform`` (what the cell calls) from its stream's log at the position its
row holds in ``cell.draw_positions``; the search saves and compares those positions as part of a state.
"""

from __future__ import annotations

import numpy as np

from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.model import CellModel
from glasstwin.twin.variability import FAULT_STREAM, PROCESS_STREAM, chamber_randomness, stream


class DrawLog:
    """One stream's draws in the order the cell makes them, drawn from the real stream once each."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.calls: list[tuple[str, tuple[float, ...]]] = []
        self.values: list[float] = []

    def value(self, i: int, method: str, args: tuple[float, ...]) -> float:
        while len(self.values) <= i:
            self.values.append(float(getattr(self.rng, method)(*args)))
            self.calls.append((method, args))
        if self.calls[i] != (method, args):  # every schedule makes a stream's draws in one order, with one law each
            raise AssertionError(f"draw {i} of a stream was {self.calls[i]}, and now {(method, args)}")
        return self.values[i]


class Cursor:
    """A stream at the position ``positions[row, col]`` of one search cell, answering from its log."""

    __slots__ = ("log", "positions", "row", "col")

    def __init__(self, log: DrawLog, positions: np.ndarray, row: int, col: int) -> None:
        self.log, self.positions, self.row, self.col = log, positions, row, col

    def _next(self, method: str, args: tuple[float, ...]) -> float:
        i = int(self.positions[self.row, self.col])
        self.positions[self.row, self.col] = i + 1
        return self.log.value(i, method, args)

    def gamma(self, shape: float, scale: float) -> float:
        return self._next("gamma", (float(shape), float(scale)))

    def exponential(self, scale: float) -> float:
        return self._next("exponential", (float(scale),))

    def uniform(self, low: float, high: float) -> float:
        return self._next("uniform", (float(low), float(high)))


class SeedDraws:
    """Every stream of cell 0 under ``seed``, as logs that any number of search cells read by position.

    Columns of ``draw_positions``: 0 the arrival stream, 1 + k chamber k's process stream, 1 + K + k its fault
    stream (a stream the recipe does not use stays at 0).
    """

    def __init__(self, scene: CompiledScene, seed: int) -> None:
        self.seed = seed
        var = chamber_randomness(scene.recipe)
        self.K = len(scene.recipe.chambers)
        self.arrival = DrawLog(stream(seed, 0))
        self.process = [DrawLog(stream(seed, 0, PROCESS_STREAM, k)) for k in range(self.K)] if var.varies else None
        self.fault = [DrawLog(stream(seed, 0, FAULT_STREAM, k)) for k in range(self.K)] if var.fails else None

    @property
    def columns(self) -> int:
        return 1 + 2 * self.K

    def install(self, cell: CellModel) -> None:
        """Give every row of ``cell`` cursors in place of its streams, all at position 0."""
        positions = np.zeros((cell.n, self.columns), dtype=np.int64)
        cell.draw_positions = positions
        for c in range(cell.n):
            cell.rngs[c] = Cursor(self.arrival, positions, c, 0)
            if self.process is not None:
                cell.process_rngs[c] = [Cursor(log, positions, c, 1 + k) for k, log in enumerate(self.process)]
            if self.fault is not None:
                cell.fault_rngs[c] = [Cursor(log, positions, c, 1 + self.K + k) for k, log in enumerate(self.fault)]
