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


# One readable line per event, for the recording's event log and any reader of the log.
_PHRASES: dict[str, str] = {
    "arrive": "glass {glass} arrives at {chamber}",
    "get_start": "hand {hand} reaches into {chamber}",
    "get_end": "hand {hand} got glass {glass} from {chamber}",
    "get_missed": "hand {hand} missed glass {glass} in {chamber}",
    "put_start": "hand {hand} moves into {chamber}",
    "put_end": "hand {hand} put glass {glass} in {chamber}",
    "rotate_start": "robot turns hand {hand} to {chamber}",
    "rotate_end": "robot faces {chamber} with hand {hand}",
    "wait_start": "robot waits",
    "carried": "glass {glass} carried on hand {hand}",
    "process_start": "{chamber} starts glass {glass}",
    "process_end": "{chamber} finished glass {glass}",
    "process_hold": "{chamber} holds glass {glass} (fault)",
    "process_resume": "{chamber} resumes glass {glass}",
    "delivered": "glass {glass} delivered at {chamber}",
    "unprocessed": "glass {glass} reached {chamber} unprocessed",
    "broken": "glass {glass} BROKEN",
    "dropped": "glass {glass} DROPPED",
    "slipped": "glass {glass} slipped on hand {hand}",
    "overdue": "glass {glass} SCRAPPED in {chamber}: waited past its limit",
    "fault_scrapped": "glass {glass} SCRAPPED in {chamber}: chamber failed",
    "fault": "{chamber} FAILED",
    "repair": "{chamber} repaired",
    "clean_start": "{chamber} cleaning",
    "clean_end": "{chamber} clean",
    "invalid_action": "invalid action",
    "divergence": "PHYSICS DIVERGED",
    "in_position_timeout": "robot did not reach its position",
}
_UNITS = (("_s", "s"), ("_mm", "mm"), ("_n", "N"), ("_m_s", "m/s"))


def _field_text(key: str, value) -> str:
    if isinstance(value, float):
        for suffix, unit in _UNITS:
            if key.endswith(suffix):
                return f"{key.removesuffix(suffix)} {value:.4g} {unit}"
        return f"{key} {value:.4g}"
    return f"{key} {value}"


def describe_event(e: dict) -> str:
    """``"  612.4 s  hand 0 put glass 7 in PC1"``: the time, a phrase, then the event's other fields.

    Missing parts (no glass, no hand) drop out rather than showing ``-1`` or ``None``.
    """
    fields = {k: e.get(k) for k in ("glass", "chamber", "hand")}
    phrase = _PHRASES.get(e["event"], e["event"].replace("_", " "))
    missing = [k for k, v in fields.items() if v is None or (k == "glass" and v < 0)]
    for k in missing:  # "hand {hand} reaches into {chamber}" with no hand -> "reaches into PC1"
        phrase = phrase.replace(f" {k} {{{k}}}", "").replace(f"{{{k}}} ", "").replace(f"{{{k}}}", "")
    text = phrase.format(**{k: v for k, v in fields.items() if k not in missing}).strip()
    extra = [_field_text(k, v) for k, v in e.items() if k not in ("t", "event", *fields) and v is not None]
    return f"{float(e['t']):9.1f} s  {text}" + (f"  ({', '.join(extra)})" if extra else "")
