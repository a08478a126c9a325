"""What a chamber behaviour is: one rule of the process chambers, with everything the cell needs of it.

A behaviour (processing, residency limits, cleaning, faults, pre-heat) is one class that declares

* the recipe fields it reads (``recipe_fields``, fields of a process chamber entry) and whether a recipe
  uses it at all (:meth:`ChamberBehaviour.used_by`);
* its per-cell state (``state``: :class:`~glasstwin.twin.state.StateArray` declarations);
* its timers: when each cell's next one falls due (:meth:`next_timer_s`) and what happens then
  (:meth:`on_timer`), in the order ``timer_order`` puts it among the others at one instant;
* what it does when a glass has come to rest in a chamber and may start (:meth:`defer_start`), when a
  glass starts processing (:meth:`on_process_start`) and when a chamber is emptied (:meth:`on_emptied`);
* whether a chamber is blocked for new glass (:meth:`blocked`) and until when (:meth:`until_up_s`), the
  process time still ahead of its glass (:meth:`pending_s`) and when a waiting robot should look again
  (:meth:`wake_s`);
* its events (``events``: :class:`~glasstwin.twin.events.EventKind`), which say their phrase, the interval
  they open or close (timetable, KPIs, recording) and its display colour;
* its observation features (:meth:`observation`), its term of the ceiling (:meth:`ceiling_s_per_glass`)
  and its part of the schedule search's state comparison (:meth:`search_keys`, :meth:`search_clocks`).

:class:`~glasstwin.twin.model.CellModel` holds the behaviours the recipe uses and loops over them; the
engines, the rules, the KPIs, the timetable and the search know none of them by name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from glasstwin.twin.events import EventKind
from glasstwin.twin.state import StateArray

NEVER_S = 1e12  # a search clock of something not running (an idle chamber's process end), for the schedule search

if TYPE_CHECKING:
    from glasstwin.recipe import Recipe
    from glasstwin.twin.model import CellModel


class ChamberBehaviour:
    """One rule of the chambers over N cells. Subclasses override what they need; the defaults do nothing."""

    name: ClassVar[str] = ""
    recipe_fields: ClassVar[tuple[str, ...]] = ()
    state: ClassVar[tuple[StateArray, ...]] = ()
    events: ClassVar[tuple[EventKind, ...]] = ()
    timer_order: ClassVar[float] = 100.0  # where its timers run among the others due at one instant
    has_timers: ClassVar[bool] = False
    # KPIs from the log (glasstwin.metrics.kpis): (key, interval kind) per chamber as a fraction of the run,
    # and (key, event) counted over the run; glasstwin.metrics.registry says how each is shown.
    timed_kpis: ClassVar[tuple[tuple[str, str], ...]] = ()
    counted_kpis: ClassVar[tuple[tuple[str, str], ...]] = ()
    # The interval kinds it opens (glasstwin.twin.intervals) as the timetable and the recording show them:
    # kind -> (label, colour).
    shown: ClassVar[dict[str, tuple[str, str]]] = {}
    display: ClassVar[str] = ""  # the chamber's display state while it blocks or holds its glass (timetable colour)
    # Per chamber observation features (name, meaning), of every recipe (``always_observed``: zeros where
    # the recipe does not use the behaviour) or only of recipes that use it (a brain for a recipe without
    # it keeps its observation size).
    observed: ClassVar[tuple[tuple[str, str], ...]] = ()
    always_observed: ClassVar[bool] = False
    # The search cannot compare states of a cell with this behaviour (its state changes at random).
    search_refuses: ClassVar[str] = ""

    def __init__(self, cell: CellModel) -> None:
        self.cell = cell

    @classmethod
    def used_by(cls, recipe: Recipe) -> bool:
        """Whether the recipe uses this behaviour (an unused one is not held by the cell)."""
        return False

    # -- timers ---------------------------------------------------------------------------------
    def next_timer_s(self, ids: np.ndarray) -> np.ndarray | None:
        """(n, K) when each chamber's next timer of this behaviour falls due (inf: none); None: no timers."""
        return None

    def on_timer(self, ids: np.ndarray, t: np.ndarray) -> None:
        """Handle every timer due by ``t`` (per cell), each stamped at the instant it fell due."""

    def timers(self) -> list[tuple[float, Callable[[np.ndarray, np.ndarray], None]]]:
        """(order, handler) of each timer phase: one, :meth:`on_timer` at ``timer_order``, unless overridden."""
        return [(self.timer_order, self.on_timer)] if self.has_timers else []

    def on_reset(self, ids: np.ndarray) -> None:
        """Cells ``ids`` start an episode (their declared state is reset already)."""

    def redraw_hidden(self, ids: np.ndarray) -> None:
        """Draw again, from cells ``ids``' current streams, what the behaviour holds of the future that no rule or
        observation is told (the look-ahead's futures: :mod:`glasstwin.runs.lookahead`). Most hold none."""

    # -- the glass in a chamber -------------------------------------------------------------------
    def defer_start(self, cells: np.ndarray, ks: np.ndarray) -> np.ndarray | None:
        """A glass came to rest in chambers ``ks`` of ``cells`` and may start: True where it must wait."""
        return None

    def on_process_start(self, cells: np.ndarray, ks: np.ndarray, t: np.ndarray) -> None:
        """Processing started at ``t`` (per cell; its ``process_start`` is logged)."""

    def on_emptied(self, c: int, k: int, t: float) -> None:
        """Chamber k of cell c was emptied at ``t`` (a get, or a glass that left from there)."""

    # -- what the rules, policies and observations read -------------------------------------------
    def processing(self) -> np.ndarray | None:
        """(N, K) the chamber is busy with its glass though no process timer runs (held, pre-heating)."""
        return None

    def blocks_gets(self) -> np.ndarray | None:
        """(N, K) the chamber's glass cannot be taken out now (None: never)."""
        return None

    def blocked(self) -> np.ndarray | None:
        """(N, K) the chamber takes no glass now (None: never blocks)."""
        return None

    def until_up_s(self) -> np.ndarray | None:
        """(N, K) the time when the block ends (absolute; inf or nan where not blocked; None: never blocks)."""
        return None

    def pending_s(self) -> np.ndarray | None:
        """(N, K) process time still ahead of a glass that is not processing now (None: none)."""
        return None

    def wake_s(self, ids: np.ndarray) -> np.ndarray | None:
        """(n, K) instants at which a waiting robot should look again (absolute, inf: none)."""
        return None

    def observation(self) -> list[np.ndarray]:
        """(N, K) values of each of the ``observed`` features."""
        return []

    def display_state(self) -> list[tuple[np.ndarray, str]]:
        """(N, K) masks with the display state they show (a recording's chamber label), strongest first."""
        return []

    # -- the ceiling and the search -----------------------------------------------------------------
    @classmethod
    def ceiling_s_per_glass(cls, recipe: Recipe, k: int) -> float:
        """What this behaviour adds to chamber k's least time per glass in the long run (glasstwin.metrics.bound).

        The processing, cleaning and fault terms are the bound's own (they interact: a cleaning may run
        during a fault); a behaviour that adds occupancy of its own returns it here, with its proof in
        docs/bound.md.
        """
        return 0.0

    def search_keys(self, ids: np.ndarray) -> list[np.ndarray]:
        """(n, X) integer columns of the discrete configuration this behaviour adds."""
        return []

    def search_clocks(self, ids: np.ndarray) -> list[np.ndarray]:
        """(n, X) float columns, smaller is better, that a dominating state must not exceed."""
        return []

    def search_clocks_from_now(self, ids: np.ndarray) -> list[np.ndarray]:
        """:meth:`search_clocks` as seen from the state's own time: the same for a state and for that state one
        period later (the search's repeat test, :func:`~glasstwin.runs.optimum.repeated_state`, and the searched
        cycle's table, and the steady bound's state graph, :mod:`glasstwin.runs.steady`, where smaller is better, as
        for :meth:`search_clocks`). This default is for clocks that are times to come (a process end: the clock less
        now; one at or past :data:`NEVER_S`, a clock that is not running, is -1); a behaviour whose clocks are not (a
        negated deadline, a duration) says how its own move with time."""
        t = self.cell.time[ids][:, None]
        return [np.where(c >= NEVER_S, -1.0, c - t) for c in self.search_clocks(ids)]
