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
SCRAPPED_EVENTS: tuple[str, ...] = ("overdue", "fault_scrapped")  # the losses that are scrap, not breakage
LOST_EVENTS: tuple[str, ...] = tuple(name for name, e in EXITS.items() if e.lost)
COUNTERS: tuple[str, ...] = ("entered", *(e.counter for e in EXITS.values()), "slipped")
REWARD_TERMS: tuple[str, ...] = (*(e.reward for e in EXITS.values()), "time", "invalid")

# Everything else the log says, for readers of event logs (review, timetable).
MOTION_EVENTS = ("rotate_start", "rotate_end", "get_start", "get_end", "put_start", "put_end")
OTHER_EVENTS = (
    "arrive",
    "process_start",
    "process_end",
    "wait_start",
    "invalid_action",
    "get_missed",
    "slipped",
    "divergence",
    "in_position_timeout",
    "carried",  # a put's glass, with how far it moved on the hand since its get (physics; None on timed)
    "process_hold",  # a fault paused the processing of the glass inside (on_fault: hold)
    "process_resume",  # the repair restarted it, for the time that was left
    "clean_start",
    "clean_end",
    "fault",
    "repair",
)
# The events that change whether a chamber can take glass (timetable, review).
CHAMBER_STATE_EVENTS = ("clean_start", "clean_end", "fault", "repair")


class Counters:
    """Per-cell counters of glass entering and leaving, named as in :data:`COUNTERS`."""

    def __init__(self, n: int) -> None:
        for name in COUNTERS:
            setattr(self, name, np.zeros(n, dtype=np.int64))

    def clear(self, ids: np.ndarray) -> None:
        for name in COUNTERS:
            getattr(self, name)[ids] = 0

    def lost(self) -> np.ndarray:
        """Glass lost per cell (every exit marked ``lost``)."""
        return sum(getattr(self, EXITS[e].counter) for e in LOST_EVENTS)

    def inside(self) -> np.ndarray:
        """Glass that entered and has not left, per cell."""
        return self.entered - sum(getattr(self, e.counter) for e in EXITS.values())


def count_lost(events: list[dict]) -> int:
    """Lost glass in one cell's event log."""
    return sum(1 for e in events if e["event"] in LOST_EVENTS)
