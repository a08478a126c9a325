"""The schedule search's storage: frozen states, one row each, and timed cells of a few sizes to expand them in.

Kept apart from :mod:`glasstwin.runs.optimum` (the search itself): a state is every declared array of a
:class:`~glasstwin.engines.timed.TimedCell` row and its counters (and, in a hindsight search, its place in each
random stream), saved to and loaded from numbered rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.runs.draws import SeedDraws
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.events import COUNTERS


@dataclass
class Store:
    """Frozen states, one row each: the arrays of a cell's :data:`CELL_STATE` and its counters."""

    arrays: dict[str, np.ndarray]

    @classmethod
    def like(cls, cell: TimedCell, rows: int) -> Store:
        arrays = {}
        for a in cell.state_arrays:
            value = getattr(cell, a.name)
            arrays[a.name] = np.empty((rows, *value.shape[1:]), value.dtype)
        for name in COUNTERS:
            arrays["counters." + name] = np.empty(rows, dtype=np.int64)
        positions = getattr(cell, "draw_positions", None)  # a hindsight search's place in each stream
        if positions is not None:
            arrays["draw_positions"] = np.empty((rows, positions.shape[1]), dtype=np.int64)
        return cls(arrays)

    def save(self, cell: TimedCell, ids: np.ndarray, rows: np.ndarray) -> None:
        for name, a in self.arrays.items():
            a[rows] = _source(cell, name)[ids]

    def load(self, rows: np.ndarray, cell: TimedCell, ids: np.ndarray) -> None:
        for name, a in self.arrays.items():
            _source(cell, name)[ids] = a[rows]


def _source(cell: TimedCell, name: str) -> np.ndarray:
    return getattr(cell.counters, name[9:]) if name.startswith("counters.") else getattr(cell, name)


class CellsBySize:
    """Timed cells of 16, 128, 1024 ... rows: a step and a mask cost as many rows as the cell has."""

    def __init__(self, scene: CompiledScene, calibration: Calibration, draws: SeedDraws | None = None) -> None:
        self.scene, self.calibration, self.draws = scene, calibration, draws
        self.cells: dict[int, TimedCell] = {}

    def of_size(self, n: int) -> TimedCell:
        size = 16
        while size < n:
            size *= 8
        if size not in self.cells:
            cell = TimedCell(self.scene, size, calibration=self.calibration, log_events=False)
            if self.draws is not None:
                self.draws.install(cell)
            self.cells[size] = cell
        return self.cells[size]


def time_of(store: Store, row: int) -> float:
    return float(store.arrays["time"][row])


def grow(store: Store, free: list[int], need: int) -> Store:
    old = len(store.arrays["time"])
    new = max(2 * old, old + need)
    arrays = {}
    for name, a in store.arrays.items():
        b = np.empty((new, *a.shape[1:]), a.dtype)
        b[:old] = a
        arrays[name] = b
    free.extend(range(new - 1, old - 1, -1))
    return Store(arrays)
