"""The best schedule of a deterministic cell: every schedule searched, on the timed engine.

The ceiling (:mod:`glasstwin.metrics.bound`) holds for every policy but may be loose: on ``inline`` it
leaves out the hand switches and the moves between the two rows, so no dispatcher comes near it. This
module finds what the best dispatcher can reach instead. It is Dijkstra's search over the states of
one :class:`~glasstwin.engines.timed.TimedCell`, from the empty cell, expanding every action the
mask allows (waits included), in order of simulated time, up to a horizon. It finds, for each d, the
earliest time at which any schedule delivers its d-th glass without losing one.

It is exact, not a heuristic, because of one pruning rule: a state is dropped when another state with
the same discrete configuration (robot station, front and lift; what each hand and chamber holds;
settling, cleaning counts, the loss counters) has delivered no fewer glasses, is no later, has every
clock no later (each chamber's process end, cleaning end, the next arrival) and no residency deadline
earlier.
A cell is deterministic and can always wait, so the earlier state can follow the later state's
schedule step by step and reach each delivery no later. That needs a cell with no randomness:
process-time variation, faults and input jitter are refused, except in a hindsight search (``seed``).

A hindsight search makes a random cell deterministic by knowing one seed's draws in advance
(:mod:`glasstwin.runs.draws`): a state then also holds its place in each random stream, and states are
compared only at the same places, so their futures draw the same process times and meet the same faults
at the same calendar times. A held glass's remaining processing is a clock (:class:`Faults`' search
terms), glass lost on the way is allowed (the loss counts leave the configuration: a lost glass bears on
nothing the cell can still do), and one action no dispatcher has is added, a wait until the next fault:
where a fault scraps, an earlier state may have to let it pass before it puts glass into that chamber, as
the later state did. Extra actions only raise the optimum, so it stays a bound for every dispatcher.

Used by ``glasstwin bound --search-s S``: the best schedule's cycle beside the ceiling and the scripted
sequences, so a target above it is known to be out of any dispatcher's reach.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.errors import GlasstwinError
from glasstwin.metrics.kpis import SAME_TIME_S
from glasstwin.runs.cycles import steady_cycle_s
from glasstwin.runs.draws import SeedDraws
from glasstwin.runs.reach import DeliveryBound
from glasstwin.runs.search import FAULT_WAIT, lossless, replay_schedule, step_searched
from glasstwin.runs.states import CellsBySize, Store, grow, time_of
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.chambers import BEHAVIOURS
from glasstwin.twin.events import COUNTERS
from glasstwin.twin.state import READ
from glasstwin.twin.variability import chamber_randomness

# The core state arrays (glasstwin.twin.state.CORE) that state_keys reads itself; a behaviour's arrays are read by
# its own search_keys and search_clocks. A core array declared READ that is not here makes the search refuse to
# run rather than compare states it cannot tell apart.
_CORE_READ = {
    "time", "station", "front", "lift_code", "hand_glass", "chamber_glass", "glass_steps", "settling", "next_arrival",
    "ready_since", "picking",
}  # fmt: skip


def unread_state(cell: TimedCell) -> list[str]:
    """Declared state arrays the search would neither compare nor set aside (it refuses to run then)."""
    owned = {a.name for B in BEHAVIOURS for a in B.state}
    return sorted(a.name for a in cell.state_arrays if a.search == READ and a.name not in _CORE_READ and a.name not in owned)


def deterministic_problems(scene: CompiledScene) -> list[str]:
    """Why the cell is not deterministic (the search needs one): one line per random part."""
    recipe = scene.recipe
    var = chamber_randomness(recipe)
    problems = []
    if var.varies:
        problems.append("process times vary (process_time_cv > 0)")
    problems += [B.search_refuses for B in BEHAVIOURS if B.search_refuses and B.used_by(recipe)]
    if recipe.line.input_jitter_s > 0:
        problems.append("the input has jitter (line.input_jitter_s > 0)")
    return problems


def refuse_randomness(scene: CompiledScene, search: str, hint: str = "") -> None:
    """Stop a search that needs a deterministic cell, naming each random part of the recipe (exit code 2)."""
    problems = deterministic_problems(scene)
    if problems:
        raise GlasstwinError(
            f"{search} needs a deterministic cell, and in this recipe " + "; ".join(problems) + hint, scene.recipe.name
        )


def _held_steps(cell: TimedCell, slots: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """The route step of the glass in each slot (-1: nothing there)."""
    steps = np.take_along_axis(cell.glass_steps[ids], np.maximum(slots, 0), axis=1)
    return np.where(slots >= 0, steps, -1)


def state_keys(cell: TimedCell, ids: np.ndarray, counters: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Each state's discrete configuration (rows of ints) and its clocks (rows of floats, smaller is better).

    The clocks are relative to nothing: absolute simulated times, each taken no earlier than the state's
    own time (a process that has ended is as good as one ending now). Without ``counters`` the configuration
    leaves out the loss and slip counts: what the cell holds and where, as the searched cycle's table reads it
    (a glass that slipped on the physics engine, and stayed on its hand, leaves the schedule as it was).
    """
    n = len(ids)
    t = cell.time[ids]
    c = cell.counters
    # A hindsight search (its cells read their draws by position) seeks deliveries whatever is lost on the way,
    # and a glass lost has no bearing on what the cell can still do: the loss counts are left out of its states.
    positions = getattr(cell, "draw_positions", None)
    counted = [] if positions is not None or not counters else [n for n in COUNTERS if n not in ("entered", "delivered")]
    key = np.concatenate(
        [
            cell.station[ids, None],
            cell.front[ids, None],
            cell.lift_code[ids].reshape(n, -1),
            _held_steps(cell, cell.hand_glass[ids], ids),
            _held_steps(cell, cell.chamber_glass[ids], ids),
            cell.settling[ids].astype(np.int64),
            cell.picking[ids].astype(np.int64),
            *(part for b in cell.behaviours for part in b.search_keys(ids)),
            *(getattr(c, name)[ids, None] for name in counted),
            *([positions[ids]] if positions is not None else []),
        ],
        axis=1,
    )
    arrival = np.maximum(cell.next_arrival[ids], t)
    delivered = -c.delivered[ids, None].astype(float)
    clocks = [part for b in cell.behaviours for part in b.search_clocks(ids)]  # processing's: the process ends
    return key, np.concatenate([t[:, None], *clocks, arrival[:, None], delivered], axis=1)


NEVER_S = 1e11  # a clock this far ahead is a behaviour's "not running" (an idle chamber's process end)
SAME_CLOCK_S = SAME_TIME_S  # two clocks this close are the same (the sums of durations carry rounding)


def clocks_from_now(cell: TimedCell, ids: np.ndarray) -> np.ndarray:
    """Each state's clocks from its own time: equal for it one period later, unlike :func:`state_keys`' clocks."""
    t = cell.time[ids]
    wait = np.where(cell.next_arrival[ids] >= NEVER_S, -1.0, np.maximum(cell.next_arrival[ids], t) - t)
    parts = [part for b in cell.behaviours for part in b.search_clocks_from_now(ids)]
    return np.concatenate([*parts, wait[:, None]], axis=1)


def repeated_state(scene: CompiledScene, actions: list[int], calibration: Calibration, horizon_s: float) -> dict | None:
    """The schedule's first true period: the earliest pair of decisions at which the cell is in the same state
    (the same configuration, every clock at the same distance from now) with glass delivered between them.
    From there the schedule can repeat forever, one period after another, so its deliveries per period are a
    steady rate. None where no state repeats within the horizon: the deliveries are then a transient."""
    cell = TimedCell(scene, 1, calibration=calibration, log_events=False)
    cell.reset(seed=0)
    ids = np.array([0])
    seen: dict[bytes, list[tuple[np.ndarray, float, int]]] = {}
    for a in actions:
        if cell.time[0] >= horizon_s:
            break
        key, _ = state_keys(cell, ids)
        t, delivered = float(cell.time[0]), int(cell.counters.delivered[0])
        relative = clocks_from_now(cell, ids)[0]
        for earlier, t0, d0 in seen.get(key[0].tobytes(), []):
            if delivered > d0 and np.abs(earlier - relative).max(initial=0.0) < SAME_CLOCK_S:
                return {"from_s": t0, "length_s": t - t0, "glasses": delivered - d0, "cycle_s": (t - t0) / (delivered - d0)}
        seen.setdefault(key[0].tobytes(), []).append((relative, t, delivered))
        cell.step([a])
    return None


@dataclass
class _Searched:
    """What one search kept: its nodes (parent and action rebuild a schedule), the earliest state found at each
    count of deliveries, and how far it is exact."""

    earliest: dict[int, tuple[float, int]]  # deliveries -> (time, node)
    parent: list[int]
    action_of: list[int]
    expanded: int
    exact_until_s: float
    upper_delivered: int | None  # with a bound: the most any schedule delivers by the horizon (proven)
    first_reach: int | None  # with a bound: its value at the empty cell (the ceiling's terms over the horizon)
    calibration: Calibration


def search_states(
    scene: CompiledScene,
    horizon_s: float,
    calibration: Calibration | None,
    batch: int,
    progress: Callable[[float], None] | None,
    max_states: int,
    seed: int | None,
    to_beat: int | None = None,
) -> _Searched:
    """Dijkstra's over the cell's states (module docstring). With ``to_beat`` (deliveries by the horizon that a
    known schedule makes), a state is also dropped where :class:`~glasstwin.runs.reach.DeliveryBound` says no
    schedule from it delivers more by the horizon than the best known, which raises as the search finds more; at
    ``max_states`` it then stops and reports the most any state left open could deliver."""
    hindsight = seed is not None
    probe = TimedCell(scene, 1, calibration=calibration, log_events=False)
    unknown = unread_state(probe)
    if unknown:
        raise AssertionError(f"the best-schedule search does not know the cell state {unknown}: see _CORE_READ")
    draws = SeedDraws(scene, seed) if hindsight else None
    if draws is not None:
        draws.install(probe)
        probe.reset()  # its first draws (the first faults, the first arrival) through the cursors
    else:
        probe.reset(seed=0)
    cal = probe.calibration
    cells = CellsBySize(scene, cal, draws)
    reach = DeliveryBound(scene, probe, horizon_s) if to_beat is not None else None
    best_known = to_beat or 0
    wait = probe.actions.wait
    fault_waits = hindsight and probe.behaviour("faults") is not None
    exact_until_s = horizon_s
    capacity = 1 << 16
    store = Store.like(probe, capacity)
    free = list(range(capacity - 1, -1, -1))
    # Nodes: one per state ever kept; parent and action rebuild the schedule.
    parent: list[int] = [-1]
    action_of: list[int] = [-1]
    alive: list[bool] = [True]
    row_of: list[int] = [free.pop()]
    reach_of: list[int] = [int(reach(probe, np.array([0]))[0]) if reach is not None else 0]
    store.save(probe, np.array([0]), np.array([row_of[0]]))
    heap: list[tuple[float, int]] = [(0.0, 0)]
    archive: dict[bytes, tuple[np.ndarray, list[int]]] = {}
    earliest: dict[int, tuple[float, int]] = {}  # deliveries -> (time, node)
    expanded = 0
    upper = None
    while heap:
        nodes = []
        while heap and len(nodes) < batch:
            _, node = heapq.heappop(heap)
            if alive[node] and (reach is None or reach_of[node] > best_known):
                nodes.append(node)
            else:
                free.append(row_of[node])
        if not nodes:
            break
        rows = np.array([row_of[n] for n in nodes])
        parents = cells.of_size(len(nodes))
        ids = np.arange(len(nodes))
        store.load(rows, parents, ids)
        expanded += len(nodes)
        if progress is not None:
            progress(float(parents.time[ids].min()))
        mask = parents.valid_mask()[ids]
        pi, act = np.nonzero(mask)
        if fault_waits:  # a wait until the next fault, where one falls before the plain wait ends
            t = parents.time[ids]
            early = (parents.next_fault[ids].min(axis=1) < t + parents.wait_s(ids) - SAME_CLOCK_S) & mask[:, wait]
            pi = np.concatenate([pi, np.flatnonzero(early)])
            act = np.concatenate([act, np.full(int(early.sum()), FAULT_WAIT)])
        free.extend(rows.tolist())
        work = cells.of_size(len(pi))
        kids = np.arange(len(pi))
        store.load(rows[pi], work, kids)
        step_searched(work, act, kids)
        keep = (work.time[kids] <= horizon_s) & (hindsight | lossless(work, kids)) & ~work.fault[kids]
        if reach is not None:  # a child delivering more than the best known has a bound above it: it and its schedule stay
            most = reach(work, kids)
            keep &= most > best_known
        key, vec = state_keys(work, kids)
        kept_ids, kept_nodes = [], []
        for i in np.flatnonzero(keep):
            k = key[i].tobytes()
            v = vec[i]
            entry = archive.get(k)
            if entry is not None:
                vecs, owners = entry
                if (vecs <= v).all(axis=1).any():
                    continue
                beaten = (v <= vecs).all(axis=1)
                for o in np.flatnonzero(beaten):
                    alive[owners[o]] = False  # a kept state this one dominates: not expanded
                vecs = vecs[~beaten]
                owners = [o for o, b in zip(owners, beaten, strict=True) if not b]
            else:
                vecs, owners = np.empty((0, len(v))), []
            node = len(parent)
            parent.append(nodes[int(pi[i])])
            action_of.append(int(act[i]))
            alive.append(True)
            reach_of.append(int(most[i]) if reach is not None else 0)
            archive[k] = (np.vstack([vecs, v]), [*owners, node])
            kept_ids.append(int(kids[i]))
            kept_nodes.append(node)
            d = int(work.counters.delivered[kids[i]])
            t = float(work.time[kids[i]])
            if d > 0 and (d not in earliest or t < earliest[d][0]):
                earliest[d] = (t, node)
        best_known = max(best_known, max(earliest, default=0))
        if len(parent) > max_states and not hindsight and reach is None:
            raise GlasstwinError(
                f"the best-schedule search passed {max_states} states before {horizon_s:.0f} s; ask for a shorter horizon, or "
                "for the most deliveries alone (bound --most), which a bound prunes",
                scene.recipe.name,
            )
        if kept_ids:
            if len(free) < len(kept_ids):
                store = grow(store, free, len(kept_ids))
            new_rows = np.array([free.pop() for _ in kept_ids])
            store.save(work, np.array(kept_ids), new_rows)
            row_of.extend([0] * (len(parent) - len(row_of)))
            for node, r in zip(kept_nodes, new_rows, strict=True):
                row_of[node] = int(r)
                heapq.heappush(heap, (time_of(store, r), node))
        if len(parent) > max_states and heap:
            # Every state earlier than the earliest left unexpanded has been expanded (a child is later than its
            # parent), so the deliveries up to then are exact; a dominated entry is no earlier than its dominator.
            exact_until_s = heap[0][0]
            if reach is not None:  # the most any open state could still deliver; a dropped one could not beat the best
                upper = max([best_known] + [reach_of[n] for _, n in heap if alive[n]])
            break
    if reach is not None and upper is None:
        upper = best_known  # every state expanded or shown unable to beat the best known
    first = reach_of[0] if reach is not None else None
    return _Searched(earliest, parent, action_of, expanded, exact_until_s, upper, first, cal)


def best_schedule(
    scene: CompiledScene,
    horizon_s: float,
    calibration: Calibration | None = None,
    batch: int = 512,
    progress: Callable[[float], None] | None = None,
    max_states: int = 5_000_000,
    seed: int | None = None,
) -> dict:
    """The earliest time of each delivery over every lossless schedule up to ``horizon_s``, and one schedule.

    With ``seed``, the hindsight optimum of a cell with random draws: that seed's draws known in advance
    (:mod:`glasstwin.runs.draws`), every schedule searched, losses allowed (a dispatcher may lose glass too),
    and a wait until the next fault added to the actions, which only a dispatcher that sees it coming could
    take (it keeps the pruning exact where a fault scraps: an earlier state can wait for a fault to pass
    before it puts glass into that chamber, as the later state did). ``exact_until_s`` is the simulated time
    up to which the result is exact: the horizon, or where the search stopped at ``max_states`` (no
    dispatcher delivers more by then than ``delivery_s`` says; ``found_delivered``, what a schedule found
    delivers by the horizon, is only what can be reached).

    Returns ``delivery_s`` (the d-th entry: the earliest any schedule delivers d + 1 glasses), the
    ``cycle_s`` of those times and the period it repeats in (:func:`steady_cycle_s`), ``actions``
    (a schedule reaching the last delivery earliest) with its KPIs, and the search's size. ``steady`` says
    whether that schedule reaches a state it was in before (``repeat``: when, how long a period, how many
    glasses: :func:`repeated_state`); where it does not, ``cycle_s`` is the pace of a transient within the
    horizon, not a rate the cell can keep.
    """
    hindsight = seed is not None
    if not hindsight:
        refuse_randomness(
            scene, "the best-schedule search", " (bound --hindsight searches each seed with its draws known in advance)"
        )
    found = search_states(scene, horizon_s, calibration, batch, progress, max_states, seed)
    earliest, parent, action_of, expanded, cal = found.earliest, found.parent, found.action_of, found.expanded, found.calibration
    if hindsight:
        return _hindsight_result(scene, cal, seed, horizon_s, found.exact_until_s, earliest, parent, action_of, expanded)
    last = max(earliest, default=0)
    if last < 2:  # a cycle needs two deliveries
        raise GlasstwinError(
            f"no schedule delivers more than {last} glass within {horizon_s:.0f} s: search a longer horizon for a cycle",
            scene.recipe.name,
        )
    delivery_s, actions = earliest_deliveries(earliest, parent, action_of)
    return {
        "horizon_s": horizon_s,
        "delivery_s": delivery_s,
        "delivered": last,
        **schedule_figures(scene, actions, cal, horizon_s, delivery_s),
        "states": len(parent),
        "expanded": expanded,
    }


def schedule_figures(
    scene: CompiledScene, actions: list[int], cal: Calibration, horizon_s: float, delivery_s: list[float] | None = None
) -> dict:
    """A schedule's cycle (a true period where a state repeats, else the pace of ``delivery_s``, by default its own
    deliveries), one period of it as action names, and its KPIs on the timed engine."""
    run = replay_schedule(scene, actions, cal, horizon_s)
    steps = run["steps"]
    delivered_at = [e["t"] for e in run["events"] if e["event"] == "delivered"]
    cycle_s, period = steady_cycle_s(delivered_at if delivery_s is None else delivery_s)
    repeat = repeated_state(scene, actions, cal, horizon_s)
    if repeat is not None:  # a true period: its rate is the steady one
        cycle_s, period = repeat["cycle_s"], repeat["glasses"]
    # One period of the schedule from its middle (its last ones may empty the cell, as no glass follows).
    mid = len(delivered_at) // 2
    gap = (delivered_at[mid - period], delivered_at[mid]) if mid >= period >= 1 else (0.0, delivered_at[mid])
    return {
        "cycle_s": cycle_s,
        "period_glasses": period,
        "per_h": 3600.0 / cycle_s,
        "steady": repeat is not None,
        "repeat": repeat,
        "actions": actions,
        "one_cycle": [name for end, name in steps if gap[0] + 1e-9 < end <= gap[1] + 1e-9],
        "kpis": run["kpis"],
    }


def earliest_deliveries(
    earliest: dict[int, tuple[float, int]], parent: list[int], action_of: list[int]
) -> tuple[list[float], list[int]]:
    """The earliest time of each delivery (the d-th entry: of d + 1 glasses) and the actions of a schedule that
    reaches the last one earliest (none where nothing was delivered)."""
    last = max(earliest, default=0)
    # Delivering d' >= d glasses by t delivers d by t: the earliest time of the d-th is the least over d' >= d.
    delivery_s = np.minimum.accumulate([earliest.get(d, (np.inf, -1))[0] for d in range(last, 0, -1)])[::-1].tolist()
    actions = []
    node = earliest[last][1] if last else 0
    while parent[node] >= 0:
        actions.append(action_of[node])
        node = parent[node]
    return delivery_s, actions[::-1]


def _hindsight_result(
    scene: CompiledScene,
    cal: Calibration,
    seed: int,
    horizon_s: float,
    exact_until_s: float,
    earliest: dict[int, tuple[float, int]],
    parent: list[int],
    action_of: list[int],
    expanded: int,
) -> dict:
    """The hindsight search's figures; its best schedule replayed on the seed's own streams as a check that the
    draws the search read are the run's."""
    last = max(earliest, default=0)
    delivery_s, actions = earliest_deliveries(earliest, parent, action_of)
    run = replay_schedule(scene, actions, cal, horizon_s, seed=seed)
    delivered_at = [e["t"] for e in run["events"] if e["event"] == "delivered"]
    if last and (len(delivered_at) < last or abs(delivered_at[last - 1] - earliest[last][0]) > SAME_CLOCK_S):
        raise AssertionError(f"seed {seed}: the hindsight schedule replayed on the seed's streams does not deliver as searched")
    return {
        "seed": seed,
        "horizon_s": horizon_s,
        "exact_until_s": exact_until_s,
        "exact": exact_until_s >= horizon_s,
        "delivered": sum(t <= exact_until_s + SAME_CLOCK_S for t in delivery_s),
        "found_delivered": last,
        "delivery_s": delivery_s,
        "actions": actions,
        "kpis": run["kpis"],
        "states": len(parent),
        "expanded": expanded,
    }
