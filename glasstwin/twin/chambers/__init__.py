"""The chamber behaviours, one module each, and the one list that registers them.

A new rule of the chambers is a module here with a :class:`~.base.ChamberBehaviour` subclass, its recipe
fields in :class:`glasstwin.recipe.model.Chamber`, and a line in :data:`BEHAVIOURS`. The order of the
list is the order of their observation features and of their display states (the first that applies
shows); their timers run in ``timer_order`` at one instant.
"""

from __future__ import annotations

from glasstwin.twin.chambers.base import ChamberBehaviour
from glasstwin.twin.chambers.cleaning import Cleaning
from glasstwin.twin.chambers.faults import Faults
from glasstwin.twin.chambers.preheat import Preheat
from glasstwin.twin.chambers.processing import Processing
from glasstwin.twin.chambers.residency import Residency
from glasstwin.twin.events import CORE_EVENTS, EventKind

BEHAVIOURS: tuple[type[ChamberBehaviour], ...] = (Processing, Faults, Preheat, Cleaning, Residency)

# The intervals during which a chamber takes no glass, with the display state each shows.
BLOCKING_INTERVALS: dict[str, str] = {"failed": "failed", "cleaning": "cleaning"}


def _event_kinds() -> dict[str, EventKind]:
    """Every event kind a log may hold: the glass flow's and every chamber behaviour's."""
    kinds = {e.name: e for e in CORE_EVENTS}
    for b in BEHAVIOURS:
        for e in b.events:
            if e.name in kinds:
                raise ValueError(f"event {e.name} is declared twice ({b.name})")
            kinds[e.name] = e
    return kinds


EVENT_KINDS: dict[str, EventKind] = _event_kinds()
# The events that open or close a chamber's block (failed, cleaning): the review lists them.
CHAMBER_STATE_EVENTS: tuple[str, ...] = tuple(
    name for name, e in EVENT_KINDS.items() if e.opens in BLOCKING_INTERVALS or set(e.closes) & set(BLOCKING_INTERVALS)
)

__all__ = ["BEHAVIOURS", "BLOCKING_INTERVALS", "CHAMBER_STATE_EVENTS", "EVENT_KINDS", "ChamberBehaviour"]
