"""Scripted dispatchers, through the same action interface as a learned policy.

Every policy is a callable ``policy(cell, c) -> action`` over a :class:`~glasstwin.twin.model.CellModel`
and a cell index; it reads the same state the observation is made of and returns one of the
paper's actions. They serve as baselines and as the proof that the twin reaches the analytic bound.

* ``fab-rule``: the fab's rule: serve the earliest ready-chamber signal that the route allows, one
  glass at a time.
* ``backward``: one hand, the pull sequence: the downstream-most ready glass whose next station is
  free goes first.
* ``swap``: two hands: wait at a process chamber holding the next glass, take the processed one
  with the free hand and put the new one in with the other.
* ``fetch-ahead``: swap, except that the next glass comes from the loader before a finished one goes to
  the unloader. On stacked hands the order decides where the lift stands for the next get at a chamber:
  measured on the timed engine it takes ``extension`` from 94.4 to 98.9 % of the ceiling
  (docs/benchmarks.md, "A rule that fetches ahead").
* ``least-slack``: the residency-aware rule a fab engineer writes for queue-time limits: a processed
  glass in a chamber with ``max_wait_s`` is taken out first, the least slack first, even when its
  next chamber is busy (a hand holds it safely) but not when that get would strand the robot (the mask
  forbids it); otherwise the swap sequence (backward on one hand).
  Every rule above skips chambers that are failed or being cleaned (:func:`glasstwin.twin.rules.accepts`).
* ``random``: uniform among the valid actions (a mask-respecting random agent).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from glasstwin.recipe import Role
from glasstwin.twin import rules
from glasstwin.twin.model import CellModel

Policy = Callable[[CellModel, int], int]


def _free_targets(cell: CellModel, c: int, dest_step: int) -> list[int]:
    """Stations of route step ``dest_step`` that can take a glass now (:func:`glasstwin.twin.rules.step_targets`)."""
    return np.flatnonzero(rules.step_targets(cell, dest_step)[c]).tolist()


def _stations_of(cell: CellModel, step: int) -> list[int]:
    return [k for k in range(cell.K) if cell.step_of[k] == step]


def _go(cell: CellModel, c: int, k: int) -> int:
    """Rotate to k, or wait if already there."""
    return cell.actions.rotate(k) if cell.station[c] != k else cell.actions.wait


def _soonest(cell: CellModel, c: int, candidates: list[int]) -> int:
    """The candidate station whose glass will be ready first (remaining process time; arrivals last)."""
    rem = cell.remaining_process_s()[c]
    down = cell.unavailable_s()[c]
    busy = rules.processing(cell)[c]

    def key(k: int) -> tuple[float, int]:
        if cell.chamber_glass[c, k] >= 0 and busy[k]:
            return (float(rem[k]), k)
        if k == cell.loader:
            return (float(cell.time_to_arrival_s()[c]), k)
        if cell.chamber_glass[c, k] >= 0:
            return (float(down[k]), k)  # done; a failed chamber gives it back after its repair
        return (1e9 + float(down[k]), k)

    return min(candidates, key=key)


def _ready_to_take(cell: CellModel, c: int) -> list[int]:
    """Stations holding a glass that may be taken now and whose next station has room."""
    takeable = rules.takeable(cell)[c]
    return [k for k in np.flatnonzero(takeable) if _free_targets(cell, c, cell.destination_step(c, cell.chamber_glass[c, k]))]


def _getting_hand(cell: CellModel, c: int, empty: list[int]) -> int:
    """The empty hand a get uses: the one in front if it is empty (on an opposed robot the other would turn
    half a turn first), else the first empty hand. A rotate brings an empty hand before a station that holds
    a glass (:func:`glasstwin.twin.rules.approach_hand`), so this is the hand that faces it."""
    front = int(cell.front[c])
    return front if front in empty else empty[0]


def _deliver(cell: CellModel, c: int, h: int, mask: np.ndarray) -> int:
    """Hand h holds a glass: put it where the route sends it, going there first, waiting if it is busy."""
    A = cell.actions
    dest = cell.destination_step(c, cell.hand_glass[c, h])
    if mask[A.put(h)] and cell.step_of[cell.station[c]] == dest:  # never an unprocessed glass on the unloader
        return A.put(h)
    free = _free_targets(cell, c, dest)
    if free:
        return _go(cell, c, min(free, key=lambda k: (k != cell.station[c], k)))
    return _go(cell, c, _soonest(cell, c, _stations_of(cell, dest)))


def backward(cell: CellModel, c: int) -> int:
    """One-hand pull sequence (uses hand 0)."""
    A = cell.actions
    mask = cell.valid_mask()[c]
    if cell.hand_glass[c, 0] >= 0:
        return _deliver(cell, c, 0, mask)
    ready = _ready_to_take(cell, c)
    if ready:
        k = max(ready, key=lambda k: (cell.step_of[k], k == cell.station[c]))  # downstream-most first
        return A.get(0) if cell.station[c] == k and mask[A.get(0)] else _go(cell, c, k)
    # Nothing to move yet: wait where the next glass will be ready.
    upstream = [k for k in range(cell.K) if cell.geo.stations[k].role is not Role.unloader]
    waiting = [k for k in upstream if cell.chamber_glass[c, k] >= 0 or k == cell.loader]
    blocked_ok = [k for k in waiting if k == cell.loader and _free_targets(cell, c, 1)] or waiting
    return _go(cell, c, _soonest(cell, c, blocked_ok))


def fab_rule(cell: CellModel, c: int) -> int:
    """Earliest ready signal first, one glass at a time, with whichever hand is free."""
    A = cell.actions
    mask = cell.valid_mask()[c]
    for h in range(cell.H):
        if cell.hand_glass[c, h] >= 0:
            return _deliver(cell, c, h, mask)
    ready = _ready_to_take(cell, c)
    if ready:
        k = min(ready, key=lambda k: (cell.ready_since[c, k], k))
        if cell.station[c] == k:
            return A.get(0) if mask[A.get(0)] else A.wait
        return _go(cell, c, k)
    return A.wait


def swap(cell: CellModel, c: int) -> int:
    """Two-hand swap sequence; falls back to the backward sequence on one hand. (The cell's interlock keeps
    it from a get that would strand the robot: :func:`~glasstwin.twin.rules.get_strands`.)"""
    if cell.H < 2:
        return backward(cell, c)
    A = cell.actions
    mask = cell.valid_mask()[c]
    k = int(cell.station[c])
    st = cell.geo.stations[k]
    full = [h for h in range(cell.H) if cell.hand_glass[c, h] >= 0]
    empty = [h for h in range(cell.H) if cell.hand_glass[c, h] < 0]
    dests = {h: cell.destination_step(c, cell.hand_glass[c, h]) for h in full}
    # 1. Put where a held glass belongs (the mask also allows an unprocessed glass onto the unloader).
    for h in full:
        if mask[A.put(h)] and st.step == dests[h]:
            return A.put(h)
    # 2. Take a ready glass here: a swap (a held glass is waiting for this chamber) or a clear path on.
    g_here = cell.chamber_glass[c, k]
    if empty and g_here >= 0:
        h = _getting_hand(cell, c, empty)
        if mask[A.get(h)]:
            swapping = any(dests[f] == st.step for f in full)
            onward = bool(_free_targets(cell, c, cell.destination_step(c, g_here)))
            if st.role is Role.loader:
                if not any(dests[f] == 1 for f in full):
                    return A.get(h)
            elif swapping or onward or not full:
                return A.get(h)
    # 3. Go where a held glass belongs: the unloader first, then the chamber that frees soonest.
    for h in sorted(full, key=lambda h: -dests[h]):
        dest = dests[h]
        free = _free_targets(cell, c, dest)
        if free:
            return _go(cell, c, min(free, key=lambda j: (j != k, j)))
        if empty:  # a swap is possible there
            return _go(cell, c, _soonest(cell, c, _stations_of(cell, dest)))
    # 4. Hands free: collect the next glass.
    if empty:
        ready = _ready_to_take(cell, c)
        if full:
            ready = [j for j in ready if j != cell.loader]
        if ready:
            j = max(ready, key=lambda j: (cell.step_of[j], j == k))
            h = _getting_hand(cell, c, empty)
            return A.get(h) if j == k and mask[A.get(h)] else _go(cell, c, j)
        if not full:
            return _go(cell, c, cell.loader)
    return A.wait


def fetch_ahead(cell: CellModel, c: int) -> int:
    """Swap, but with a finished glass for the unloader on one hand and the other hand empty, fetch the
    next glass from the loader first.

    Why the order matters: after a swap at the last process step the next motion that waits on the
    process is the get at that chamber, one cycle later. Swap fetches the next glass last, so that get
    always starts from the state the loader's get by the *other* hand left: on stacked hands (one lift)
    the lift stands at the other hand's level and must travel first (5.58 or 6.11 s against 4.26 s on
    ``extension``). Here the last motion before the chamber is the unloader's put by the hand that gets
    next, which leaves the lift where that get starts fastest. On opposed hands a rotate brings the hand
    that acts first (:func:`glasstwin.twin.rules.approach_hand`), so swap pays no extra half turn there and
    fetch-ahead is only another visit order.
    """
    if cell.H < 2:
        return backward(cell, c)
    full = [h for h in range(cell.H) if cell.hand_glass[c, h] >= 0]
    if len(full) == 1 and cell.chamber_glass[c, cell.loader] >= 0:
        h = full[0]
        empty = 1 - h
        if rules.route_done(cell, c, cell.hand_glass[c, h]):  # a finished glass, for the unloader
            A = cell.actions
            if cell.station[c] != cell.loader:
                return A.rotate(cell.loader)
            if cell.valid_mask()[c, A.get(empty)]:
                return A.get(empty)
    return swap(cell, c)


def least_slack(cell: CellModel, c: int) -> int:
    """Rescue the glass closest to its residency limit first; otherwise swap (backward on one hand).

    It fills its last free hand whenever the interlock allows (:func:`glasstwin.twin.rules.get_strands`),
    also while no held glass can be put down at once: with both bakes of ``fab_mix`` cleaning, refusing
    that get makes the coated glass pass its limit while the robot waits (39 scrapped over 5 seeds x 2 h
    against 5), and a cleaning ends by itself, so the robot is not stranded there.
    """
    A = cell.actions
    mask = cell.valid_mask()[c]
    empty = [h for h in range(cell.H) if cell.hand_glass[c, h] < 0]
    slack = cell.slack_s()[c]
    # Never a glass whose get would strand the robot (the mask forbids that get: the robot would wait there).
    waiting = [
        k
        for k in np.flatnonzero(rules.takeable(cell)[c] & np.isfinite(slack))
        if not rules.get_strands(cell, np.full(cell.n, k))[c].any()
    ]
    if empty and waiting:
        k = min(waiting, key=lambda j: (slack[j], j != cell.station[c]))
        if cell.station[c] == k:
            h = _getting_hand(cell, c, empty)
            return A.get(h) if mask[A.get(h)] else A.wait
        return _go(cell, c, int(k))
    return swap(cell, c)


def make_random(seed: int | None = None) -> Policy:
    rng = np.random.default_rng(seed)

    def random_policy(cell: CellModel, c: int) -> int:
        valid = np.flatnonzero(cell.valid_mask()[c])
        return int(rng.choice(valid))

    return random_policy


SCRIPTED: dict[str, Policy] = {
    "fab-rule": fab_rule,
    "backward": backward,
    "swap": swap,
    "fetch-ahead": fetch_ahead,
    "least-slack": least_slack,
}
POLICY_NAMES: tuple[str, ...] = (*SCRIPTED, "random")  # named here; runs/lookahead.py adds its own; brains are files
TWO_HAND_ONLY = frozenset({"swap", "fetch-ahead"})  # on one hand each is the backward sequence


def same_rule_as(name: str, cell: CellModel) -> str | None:
    """The other rule that ``name`` runs step for step on this cell, if one does (None otherwise).

    Least-slack rescues glass with a residency limit and is swap on a cell with none (on one hand: backward);
    swap and fetch-ahead are the backward sequence on one hand. A caller running several rules (the look-ahead)
    runs one of each pair.
    """
    if name == "least-slack" and not np.isfinite(cell.var.max_wait_s).any():
        return "swap" if cell.H >= 2 else "backward"
    if name in TWO_HAND_ONLY and cell.H < 2:
        return "backward"
    return None


def scripted_for(arms: int) -> list[str]:
    """The scripted dispatchers that differ on a robot with ``arms`` hands, in :data:`SCRIPTED`'s order.

    On one hand swap and fetch-ahead run the backward sequence, so comparing them there would repeat it.
    """
    return [name for name in SCRIPTED if arms >= 2 or name not in TWO_HAND_ONLY]


def get_policy(name: str, seed: int | None = None, field: str = "--policy") -> Policy:
    """A scripted rule or ``random`` by name (the look-ahead sits above the engines: ``runs/simulate.py:
    named_policy`` resolves every name)."""
    if name == "random":
        return make_random(seed)
    if name not in SCRIPTED:
        from glasstwin.errors import GlasstwinError

        raise GlasstwinError(
            f"{field}: unknown policy '{name}'; choose one of: {', '.join(POLICY_NAMES)}, "
            "lookahead:rules=R1+R2,actions=rules|all,samples=N,horizon_s=S, or a brain file (brain.onnx)"
        )
    return SCRIPTED[name]
