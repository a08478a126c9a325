"""A cell's event log as intervals: the one pairing of start and end events that every reader uses.

Each :class:`~glasstwin.twin.events.EventKind` says which interval kind it opens and which it closes
(the glass flow's in :data:`~glasstwin.twin.events.CORE_EVENTS`, each chamber behaviour's in its
module), so the KPIs, the timetable, the recording and the calibration read one table. The kinds:

* the robot's: ``move`` (a rotate), ``get`` and ``put`` (one at a time);
* a hand's: ``holding`` (from a get's end to the next put's start), ``ringing`` (a get or a put holding its
  pose until its sheet's ringing is below ``glass.settle_mm``: the bending model);
* a chamber's: ``waiting`` (a glass ready to take: an arrival at the loader, or processing ended),
  ``process``, and the behaviours' (``failed``, ``held``, ``cleaning``, ``preheat``);
* a glass's: ``settle``, from a put's end to the glass at rest (its pre-heat or processing starts, or it
  is counted at the unloader): the timed engine adds its mean to each put.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from glasstwin.twin.chambers import EVENT_KINDS

ROBOT_KINDS = ("move", "get", "put")  # one at a time: the robot's current action
HAND_KINDS = ("holding", "ringing")
GLASS_KINDS = ("settle",)


@dataclass(frozen=True)
class Interval:
    kind: str
    start_s: float
    end_s: float
    chamber: str | None
    hand: int | None
    glass: int
    closed: bool  # False: still open when the log ends (``end_s`` is then the run's end)

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def _key(kind: str, e: dict) -> tuple:
    if kind in ROBOT_KINDS:
        return ("robot",)
    if kind in HAND_KINDS:
        return (kind, e.get("hand"))
    if kind in GLASS_KINDS:
        return (kind, e.get("glass"))
    return (kind, e.get("chamber"))


def intervals(events: Sequence[dict], end_s: float) -> list[Interval]:
    """Every interval of one cell's log, in the order they close (open ones last, ending at ``end_s``).

    An event that closes a kind with nothing open of it closes nothing; one that opens a kind already
    open (a second arrival on a waiting loader) keeps the first start.
    """
    open_: dict[tuple, tuple[str, dict]] = {}
    out: list[Interval] = []
    for e in sorted(events, key=lambda e: e["t"]):
        kind = EVENT_KINDS.get(e["event"])
        if kind is None:
            continue
        for closes in kind.closes:
            key = _key(closes, e)
            started = open_.get(key)
            if started is not None and started[0] == closes:
                del open_[key]
                s = started[1]
                out.append(Interval(closes, s["t"], e["t"], s.get("chamber"), s.get("hand"), s.get("glass", -1), True))
        if kind.opens is not None:
            key = _key(kind.opens, e)
            if key not in open_ or kind.opens in ROBOT_KINDS:
                open_[key] = (kind.opens, e)
    for kind, s in open_.values():
        out.append(Interval(kind, s["t"], max(end_s, s["t"]), s.get("chamber"), s.get("hand"), s.get("glass", -1), False))
    return out


def total_s(ivs: Sequence[Interval], kind: str, since_s: float = 0.0, closed_only: bool = False) -> dict[str | None, float]:
    """Time per chamber spent in intervals of ``kind`` from ``since_s`` on."""
    out: dict[str | None, float] = {}
    for iv in ivs:
        if iv.kind == kind and (iv.closed or not closed_only):
            out[iv.chamber] = out.get(iv.chamber, 0.0) + max(0.0, iv.end_s - max(iv.start_s, since_s))
    return out
