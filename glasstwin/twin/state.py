"""The per-cell state of a cell model, declared once.

Every array whose first dimension is the cell is a :class:`StateArray` here: its shape after the cell
dimension (in the cell's sizes ``K`` stations, ``H`` hands, ``G`` pool glasses), its dtype, the value a
reset gives it, and its role in the schedule search (:mod:`glasstwin.runs.optimum`). The model's
``__init__`` allocates the arrays from these declarations, ``reset`` refills them, ``copy_cells`` copies
them and the search reads or sets aside each one as its role says, so an array added to a behaviour's
declaration is carried everywhere at once. A chamber behaviour (:mod:`glasstwin.twin.chambers`) declares
the arrays it owns, an engine the ones it adds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# How the schedule search treats an array (glasstwin.runs.optimum):
READ = "read"  # the search reads it: the core state_keys, or the owning behaviour's search terms
IGNORED = "ignored"  # does not bear on what a deterministic cell can still do (``why`` says why)


@dataclass(frozen=True)
class StateArray:
    """One per-cell array: ``dims`` after the cell dimension, ``reset`` its value at an episode start.

    ``reset=None`` leaves the reset to the engine (the simulated time of the physics engine lives in
    its MuJoCo batch).
    """

    name: str
    dims: tuple[str, ...]
    dtype: type
    reset: float | int | bool | None
    search: str
    why: str = ""

    def __post_init__(self) -> None:
        if self.search not in (READ, IGNORED):
            raise ValueError(f"state array {self.name}: unknown search role {self.search!r}")
        if self.search != READ and not self.why:
            raise ValueError(f"state array {self.name}: say why the search does not read it")

    def allocate(self, n: int, sizes: dict[str, int]) -> np.ndarray:
        shape = (n, *(sizes[d] for d in self.dims))
        return np.full(shape, 0 if self.reset is None else self.reset, dtype=self.dtype)


def allocate(owner, arrays: tuple[StateArray, ...], n: int, sizes: dict[str, int]) -> None:
    """Set every declared array on ``owner`` (an engine may have set its own already, e.g. ``time``)."""
    for a in arrays:
        if a.reset is not None or not hasattr(owner, a.name):
            setattr(owner, a.name, a.allocate(n, sizes))


def reset(owner, arrays: tuple[StateArray, ...], ids: np.ndarray) -> None:
    for a in arrays:
        if a.reset is not None:
            getattr(owner, a.name)[ids] = a.reset


def copy(owner, arrays: tuple[StateArray, ...], src: np.ndarray, dst: np.ndarray, into=None) -> None:
    """Rows ``dst`` of ``into`` (default: ``owner`` itself) take rows ``src`` of ``owner``, array by array."""
    target = owner if into is None else into
    for a in arrays:
        getattr(target, a.name)[dst] = getattr(owner, a.name)[src]


def check_unique(arrays: tuple[StateArray, ...]) -> None:
    seen: set[str] = set()
    for a in arrays:
        if a.name in seen:
            raise ValueError(f"state array {a.name} is declared twice")
        seen.add(a.name)


inf = float("inf")

# The glass flow's own arrays (the chamber behaviours and the engines add theirs).
CORE: tuple[StateArray, ...] = (
    StateArray("time", (), np.float64, None, READ),
    StateArray("station", (), np.int64, 0, READ),
    StateArray("front", (), np.int64, 0, READ),
    StateArray("turn_to_front", (), np.int64, 0, IGNORED, "set by a step just before its rotate, read within it"),
    StateArray("lift_code", ("H",), np.int64, 0, READ),
    StateArray("hand_glass", ("H",), np.int64, -1, READ),
    StateArray("chamber_glass", ("K",), np.int64, -1, READ),
    StateArray("glass_steps", ("G",), np.int64, 0, READ),
    StateArray("glass_where", ("G",), np.int64, -1, IGNORED, "what the hands and chambers hold, read through them"),
    StateArray("glass_slipped", ("G",), bool, False, IGNORED, "the timed engine never slips a glass"),
    StateArray("glass_id", ("G",), np.int64, -1, IGNORED, "which glass is which: no rule tells glasses apart"),
    StateArray("settling", ("K",), bool, False, READ),
    StateArray("next_arrival", (), np.float64, 0.0, READ),
    StateArray("ready_since", ("K",), np.float64, inf, READ),
    StateArray("picking", ("K",), bool, False, READ),
    StateArray("arrival_index", (), np.int64, 0, IGNORED, "the fixed schedule's slot: it sets next_arrival, which is read"),
    StateArray("fault", (), bool, False, IGNORED, "a diverged cell: the search drops it"),
    # Every process time of a cell is multiplied by its scale: 1 unless training randomises the recipe
    # (BatchedCells' process_time_scale draws it after each reset), so a brain learns a range of process times.
    StateArray("process_scale", (), np.float64, 1.0, IGNORED, "1 outside training, and the search never trains"),
)
