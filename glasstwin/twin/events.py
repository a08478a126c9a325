"""The event vocabulary of a cell, and in one table what each way out of the cell counts as.

Every consumer (the model's counters and rewards, KPIs, the batched environment, the recording, the
review, the trainer) reads losses and deliveries from :data:`EXITS`, never from a restatement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Exit:
    """A way a glass leaves the cell: the counter it increments, its reward term, whether it is lost."""

    counter: str
    reward: str
    lost: bool


EXITS: dict[str, Exit] = {
    "delivered": Exit("delivered", "delivered", lost=False),
    "unprocessed": Exit("unprocessed", "unprocessed", lost=False),
    "broken": Exit("broken", "broken", lost=True),
    "dropped": Exit("dropped", "dropped", lost=True),
    "overdue": Exit("overdue", "overdue", lost=True),  # a processed glass past its chamber's max_wait_s
    "fault_scrapped": Exit("fault_scrapped", "fault_scrapped", lost=True),  # in a chamber that failed (on_fault: scrap)
}
# A broken glass's cause: a contact force above glass.break_force_n, its bending stress above glass.strength_mpa
# (the bending model, with where on the sheet), or its sag meeting a station's slot valve (the bending model).
BREAK_CAUSES: tuple[str, ...] = ("contact", "bending", "support", "slot_valve", "cassette")
SCRAPPED_EVENTS: tuple[str, ...] = ("overdue", "fault_scrapped")  # the losses that are scrap, not breakage
LOST_EVENTS: tuple[str, ...] = tuple(name for name, e in EXITS.items() if e.lost)
COUNTERS: tuple[str, ...] = ("entered", *(e.counter for e in EXITS.values()), "slipped")
REWARD_TERMS: tuple[str, ...] = (*(e.reward for e in EXITS.values()), "time", "invalid")


@dataclass(frozen=True)
class EventKind:
    """One kind of event in a cell's log: its name, its phrase, its fields and the interval it opens or closes.

    ``phrase`` names the core fields ``{glass}``, ``{chamber}`` and ``{hand}`` (missing ones drop out);
    ``fields`` are the others it carries. ``opens`` is the interval kind that starts with it,
    ``closes`` the kinds it ends (:mod:`glasstwin.twin.intervals` pairs them, for every reader).
    """

    name: str
    phrase: str
    fields: tuple[str, ...] = ()
    opens: str | None = None
    closes: tuple[str, ...] = ()


# The glass flow's own events; each chamber behaviour declares its own (glasstwin.twin.chambers).
CORE_EVENTS: tuple[EventKind, ...] = (
    EventKind("arrive", "glass {glass} arrives at {chamber}", opens="waiting"),
    EventKind("get_start", "hand {hand} reaches into {chamber}", opens="get", closes=("waiting",)),
    EventKind("get_end", "hand {hand} got glass {glass} from {chamber}", closes=("get",), opens="holding"),
    EventKind("get_missed", "hand {hand} missed glass {glass} in {chamber}", closes=("get",)),
    EventKind("put_start", "hand {hand} moves into {chamber}", opens="put", closes=("holding",)),
    EventKind("put_end", "hand {hand} put glass {glass} in {chamber}", closes=("put",), opens="settle"),
    EventKind("rotate_start", "robot turns hand {hand} to {chamber}", opens="move"),
    EventKind("rotate_end", "robot faces {chamber} with hand {hand}", closes=("move",)),
    EventKind("wait_start", "robot waits", ("duration_s",)),
    # A put's glass, with how far it moved on the hand since its get (physics; None on timed) and, with the bending
    # model, its largest sag on the fork and on the stage it was put on and its largest stress (docs/physics.md).
    EventKind(
        "carried",
        "glass {glass} carried on hand {hand}",
        ("max_offset_mm", "max_sag_mm", "stage_sag_mm", "max_stress_mpa", "contact_stress_mpa"),
    ),
    # A get or a put holds its pose until the sheet's ringing is below glass.settle_mm (the bending model).
    EventKind("ringing", "glass {glass} rings on hand {hand}", ("motion", "amplitude_mm"), opens="ringing"),
    EventKind("ring_settled", "glass {glass} settled on hand {hand}", ("timeout",), closes=("ringing",)),
    EventKind("process_start", "{chamber} starts glass {glass}", ("process_s",), opens="process", closes=("settle",)),
    EventKind("process_end", "{chamber} finished glass {glass}", closes=("process",), opens="waiting"),
    EventKind("delivered", "glass {glass} delivered at {chamber}", closes=("settle",)),
    EventKind("unprocessed", "glass {glass} reached {chamber} unprocessed", closes=("settle",)),
    # cause: one of BREAK_CAUSES.
    EventKind(
        "broken",
        "glass {glass} BROKEN",
        (
            "cause",
            "force_n",
            "stress_mpa",
            "where_mm",
            "sag_mm",
            "valve",
            "edge",
            "cassette",
            "side",
            "gap_mm",
            "neighbour_stress_mpa",
        ),
    ),
    # A sagging sheet riding over a slot valve's lip below its strength (glasstwin.bending.valve): it goes on.
    EventKind("slot_touch", "glass {glass} scrapes the slot valve of {chamber}", ("force_n", "stress_mpa", "sag_mm")),
    # A carried sheet whose ringing reaches the sheet above or below in a cassette (glasstwin.bending.cassette).
    EventKind(
        "cassette_touch",
        "glass {glass} touches the sheet {side} it in {chamber}",
        ("side", "gap_mm", "ringing_mm", "force_n", "stress_mpa", "neighbour_stress_mpa"),
    ),
    EventKind("dropped", "glass {glass} DROPPED"),
    EventKind("slipped", "glass {glass} slipped on hand {hand}", ("cause", "speed_m_s")),
    EventKind("invalid_action", "invalid action", ("action",)),
    EventKind("divergence", "PHYSICS DIVERGED", ("message",)),
    EventKind("in_position_timeout", "robot did not reach its position", ("error",)),
)


class Counters:
    """Per-cell counters of glass entering and leaving, named as in :data:`COUNTERS`."""

    def __init__(self, n: int) -> None:
        for name in COUNTERS:
            setattr(self, name, np.zeros(n, dtype=np.int64))

    def clear(self, ids: np.ndarray) -> None:
        for name in COUNTERS:
            getattr(self, name)[ids] = 0

    def copy(self, src: np.ndarray, dst: np.ndarray, into: Counters | None = None) -> None:
        """Rows ``dst`` of ``into`` (default: these counters) take rows ``src`` of these."""
        target = self if into is None else into
        for name in COUNTERS:
            getattr(target, name)[dst] = getattr(self, name)[src]

    def lost(self) -> np.ndarray:
        """Glass lost per cell (every exit marked ``lost``)."""
        return sum(getattr(self, EXITS[e].counter) for e in LOST_EVENTS)

    def inside(self) -> np.ndarray:
        """Glass that entered and has not left, per cell."""
        return self.entered - sum(getattr(self, e.counter) for e in EXITS.values())


def count_lost(events: list[dict]) -> int:
    """Lost glass in one cell's event log."""
    return sum(1 for e in events if e["event"] in LOST_EVENTS)
