"""The glass-flow rules as predicates over N cells: what a station holds, what may be taken and put.

One source for every consumer: the action mask, the scripted policies, the observations and the
recording all read these, so "processed", "may be taken" and "may be put" cannot disagree.
Each function takes a :class:`~glasstwin.twin.model.CellModel` and returns arrays over all cells.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from glasstwin.motion import shortest_angle

if TYPE_CHECKING:
    from glasstwin.twin.model import CellModel

# Glass state of a station, as seen by observations and the recording.
EMPTY, UNPROCESSED, PROCESSING, PROCESSED = 0, 1, 2, 3

F = TypeVar("F", bound=Callable)


def memoised(fn: F) -> F:
    """``fn(m, *args)`` kept in ``m.memo`` while that is a dict, computed at every call while it is None (the default).

    Why: the look-ahead (:mod:`glasstwin.runs.lookahead`) runs a scripted rule in each of many rows of one
    cell between two steps, and each rule asks these questions of all rows for the one row it decides; the state
    does not change between the rows' decisions, so each answer is worked out once. Whoever sets ``m.memo``
    clears it (None) before the state changes. A call is kept by its arguments, which are ints (a route step);
    a call with an array or a keyword argument is never kept.
    """

    @functools.wraps(fn)
    def wrapper(m, *args, **kwargs):
        memo = m.memo
        if memo is None or kwargs or not all(isinstance(a, int) for a in args):
            return fn(m, *args, **kwargs)
        key = (fn, *args)
        out = memo.get(key)
        if out is None:
            out = memo[key] = fn(m, *args)
        return out

    return wrapper  # type: ignore[return-value]


@memoised
def glass_steps_at(m: CellModel) -> np.ndarray:
    """(N, K) route steps done by the glass on each station; -1 where the station is empty."""
    g = m.chamber_glass
    steps = np.take_along_axis(m.glass_steps, np.maximum(g, 0), axis=1)
    return np.where(g >= 0, steps, -1)


@memoised
def processing(m: CellModel) -> np.ndarray:
    """(N, K) a process chamber is processing its glass (its timer runs, or a behaviour holds it: fault, pre-heat)."""
    return np.isfinite(m.proc_end) | m.busy()


@memoised
def available(m: CellModel) -> np.ndarray:
    """(N, K) the chamber is up: no behaviour blocks it (failed, cleaning)."""
    return ~m.blocked()


@memoised
def processed(m: CellModel) -> np.ndarray:
    """(N, K) a process chamber holds a glass that has finished its step there."""
    return m.is_process[None, :] & (glass_steps_at(m) >= m.step_of[None, :]) & ~processing(m) & (m.chamber_glass >= 0)


def route_done(m: CellModel, cells=slice(None), slots=slice(None)) -> np.ndarray:
    """The glass in each pool slot (default (N, G), or the indexed ones) has been through every process step."""
    return m.glass_steps[cells, slots] >= m.n_steps


@memoised
def chamber_state(m: CellModel) -> np.ndarray:
    """(N, K) EMPTY, UNPROCESSED, PROCESSING or PROCESSED per station."""
    full = m.chamber_glass >= 0
    return np.where(~full, EMPTY, np.where(processing(m), PROCESSING, np.where(processed(m), PROCESSED, UNPROCESSED)))


@memoised
def takeable(m: CellModel) -> np.ndarray:
    """(N, K) a glass rests on the station and may be taken: a new glass at the loader or a processed one."""
    full = (m.chamber_glass >= 0) & ~m.settling & ~m.gets_blocked()
    return full & (m.is_loader[None, :] | processed(m))


@memoised
def accepts(m: CellModel) -> np.ndarray:
    """(N, K) the station is free to receive a glass (empty, nothing settling on it, up)."""
    return (m.chamber_glass < 0) & ~m.settling & available(m)


@memoised
def hand_destination(m: CellModel) -> np.ndarray:
    """(N, H) the route step each held glass goes to next (n + 1 is the unloader); -1 for an empty hand."""
    g = m.hand_glass
    steps = np.take_along_axis(m.glass_steps, np.maximum(g, 0), axis=1)
    return np.where(g >= 0, steps + 1, -1)


@memoised
def may_put(m: CellModel) -> np.ndarray:
    """(N, H, K) hand h may put its glass on station k: the next chamber of its route, or the unloader.

    An unprocessed glass may be put on the unloader (it leaves the cell as ``unprocessed``, with its
    penalty); a swap puts into the chamber the other hand has just emptied.
    """
    dest = hand_destination(m)
    route_ok = m.is_unloader[None, None, :] | (m.is_process[None, None, :] & (m.step_of[None, None, :] == dest[:, :, None]))
    return (dest[:, :, None] >= 0) & route_ok & accepts(m)[:, None, :]


def _has_place(m: CellModel, dest: np.ndarray, empty: np.ndarray) -> np.ndarray:
    """(N, X) a glass bound for route step ``dest`` (N, X; -1: no glass) has a station of that step that holds
    no glass (``empty``: (N, K)), or is bound for the unloader. A station that is down or cleaning counts: it
    takes the glass after its repair or cleaning. Only the robot empties a station that holds a glass."""
    to_unloader = dest > m.n_steps
    free = ((m.step_of[None, None, :] == dest[:, :, None]) & empty[:, None, :]).any(axis=2)
    return (dest >= 0) & (to_unloader | free)


def stranded(m: CellModel) -> np.ndarray:
    """(N,) every hand holds a glass and none of them has anywhere to go: each station of each held glass's
    next route step holds a glass, and only the robot, with no hand free, could take it out. Nothing but
    putting a glass on the unloader unprocessed (or a scrap) moves the cell again."""
    dest = hand_destination(m)
    full = (m.hand_glass >= 0).all(axis=1)
    return full & ~_has_place(m, dest, m.chamber_glass < 0).any(axis=1)


@memoised
def get_strands(m: CellModel, station: np.ndarray | None = None) -> np.ndarray:
    """(N, H) a get with hand h at ``station`` ((N,); the robot's own by default) would leave the robot
    :func:`stranded`: h is the last empty hand, and neither the held glass nor the glass taken (counting the
    station the get empties) has anywhere to go.

    Without it, the swap sequence gets a new glass at the loader while holding one bound for two full
    deposition chambers with the cleaning chamber full too, and a brain that copies it waits for the rest of
    the run on ``faults``. :func:`valid_mask` forbids such a get (the cell's interlock), so no policy, scripted, random
    or learned, strands the robot: a held glass with a place keeps it until the robot puts it there.
    """
    out = np.zeros((m.n, m.H), dtype=bool)
    k = m.station if station is None else np.asarray(station)
    g_here = m.chamber_glass[np.arange(m.n), k]
    # Only cells with one empty hand before a station that holds a glass can strand (the mask asks every step).
    rows = np.flatnonzero(((m.hand_glass < 0).sum(axis=1) == 1) & (g_here >= 0))
    if rows.size == 0:
        return out
    k = k[rows]
    empty = m.chamber_glass[rows] < 0
    empty[np.arange(rows.size), k] = True  # the get empties this station
    taken_dest = glass_steps_at(m)[rows, k] + 1
    held_ok = _has_place(m, hand_destination(m)[rows], empty).any(axis=1)
    taken_ok = _has_place(m, taken_dest[:, None], empty)[:, 0]
    out[rows] = (~held_ok & ~taken_ok)[:, None] & (m.hand_glass[rows] < 0)
    return out


def route_targets(m: CellModel, dest_step: np.ndarray) -> np.ndarray:
    """(N, K) stations of route step ``dest_step`` (one per cell) that can take a glass now."""
    return (m.step_of[None, :] == np.asarray(dest_step)[:, None]) & accepts(m)


@memoised
def step_targets(m: CellModel, step: int) -> np.ndarray:
    """(N, K) stations of route step ``step`` (the same for every cell) that can take a glass now."""
    return route_targets(m, np.full(m.n, step))


def approach_hand(m: CellModel, ids: np.ndarray, stations: np.ndarray) -> np.ndarray:
    """The hand that a rotate of cells ``ids`` to ``stations`` brings before its station: its front from then on.

    A robot controller turns to a station with the hand that will act there first, as a fab robot's
    "get from k with arm h" does. The hand that may act first is an empty one where the station holds a
    glass (or is the loader), else one whose glass goes there; the hand in front keeps its place when it
    may act first (or when neither may), so a policy that works with one hand never pays for the other.
    A rotate that always kept the hand in front would make an opposed robot pay a half turn inside
    every get or put by the other hand that a direct turn does not need: the swap sequence's get
    at each chamber, and its put at the unloader. Stacked hands face the same way: their front never
    changes. Both engines and the calibration's motion keys read this rule (the ceiling's motion floors
    take the least over every front before and after, so they hold whatever it chooses).
    """
    ids = np.asarray(ids, dtype=np.int64)
    stations = np.asarray(stations, dtype=np.int64)
    front = m.front[ids]
    if not m.kin.rotate_picks_hand or len(ids) == 0:
        return front
    empty = m.hand_glass[ids] < 0  # (n, H)
    holds = (m.chamber_glass[ids, stations] >= 0) | (stations == m.loader)
    for_here = hand_destination(m)[ids] == m.step_of[stations][:, None]
    may_act = np.where((holds & empty.any(axis=1))[:, None], empty, for_here)  # an empty hand has no destination
    keep = may_act[np.arange(len(ids)), front] | ~may_act.any(axis=1)
    other = np.argmax(may_act, axis=1)
    # A hand that faces the station already would make the rotate no motion at all, a decision that takes
    # no time, which a dispatcher could repeat in place without end (a beam search did); there the rotate
    # keeps its front and turns (stations exactly opposite one another, only).
    turn = m.station_heading_rad(stations, other) - m.station_heading_rad(m.station[ids], front)
    travel = m.track_m[stations] - m.track_m[m.station[ids]]
    still = (np.abs(shortest_angle(turn)) < 1e-6) & (np.abs(travel) < 1e-9)
    return np.where(keep | still, front, other)


@memoised
def valid_mask(m: CellModel) -> np.ndarray:
    """(N, A) the actions that can be carried out now (the observation's action mask).

    A get that would strand the robot (:func:`get_strands`) is not among them: a robot controller's
    interlock, since the only way on from there is to unload a glass unprocessed."""
    A = m.actions
    n, K, H = m.n, m.K, m.H
    rows = np.arange(n)
    mask = np.zeros((n, A.n), dtype=bool)
    mask[:, :K] = np.arange(K)[None, :] != m.station[:, None]
    here = takeable(m)[rows, m.station]
    puts = may_put(m)[rows, :, m.station]  # (N, H)
    strands = get_strands(m)  # the interlock: no get that would leave the robot stranded
    for h in range(H):
        mask[:, A.get(h)] = here & (m.hand_glass[:, h] < 0) & ~strands[:, h]
        mask[:, A.put(h)] = puts[:, h]
    mask[m.fault, :] = False
    mask[:, A.wait] = True
    return mask
