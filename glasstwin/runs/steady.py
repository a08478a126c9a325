"""The fastest steady rate of a deterministic cell, bounded from above: no schedule keeps a faster cycle.

The schedule search (:mod:`glasstwin.runs.optimum`) is exact over a horizon, but its states grow with the
horizon, so it says nothing of a 2 h run; the ceiling (:mod:`glasstwin.metrics.bound`) holds for every policy
but leaves out how the robot's moves interlock, and may be far above any schedule. This module bounds every
schedule of an unending run instead.

**The state graph seen from now.** A node is a state of one :class:`~glasstwin.engines.timed.TimedCell`: its
discrete configuration (:func:`~glasstwin.runs.optimum.state_keys`, without the counts) and every clock as a time
from now (:func:`~glasstwin.runs.optimum.clocks_from_now`; smaller is better for each). A deterministic cell's
future depends on nothing else, so a state and the same state one period later are one node. From the empty
cell, every action the mask allows (waits included) is expanded; an edge holds the action, the glasses it
delivers and the simulated seconds it takes. Schedules that lose glass are left out, as in the search.

**Merging makes it finite, and keeps it a bound.** Clocks take ever new values, so the graph of exact states
does not close (on ``robot_bound`` it doubles at every depth). A new state is instead sent to a node already
there with the same configuration and every clock no later, where one is: the search's pruning rule says that
node can follow every schedule of the new state step by step and deliver each glass no later. So every schedule
of the cell is matched by a path of the graph that delivers no fewer glasses in no more time, and:

* the graph's best cycle ratio (glasses over seconds around a cycle), ``rate_per_s``, bounds the steady rate of
  every lossless schedule from above;
* with the potentials ``h`` of that ratio (``h(u) >= glasses - rate * seconds + h(v)`` on every edge u -> v), the
  most any schedule delivers from the empty cell by T is at most ``rate * T + h(empty)``: a bound for a run of
  any length, transient included.

A merged edge lands on a better state than the cell reaches, so the bound may be loose. ``near_s`` is the most
the merged node's clocks may be ahead (a closer node, or a new one, otherwise): a smaller one gives a tighter
bound and a larger graph. Where the best cycle uses exact edges only, the cell can run it, and the bound is met.

Used by ``glasstwin bound --steady`` and by ``bench/bench_dispatchers.py``, which holds each 2 h run of a
deterministic cell to it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from glasstwin.engines.calibration import Calibration, load_or_measure
from glasstwin.engines.timed import TimedCell
from glasstwin.errors import GlasstwinError
from glasstwin.runs.optimum import SAME_CLOCK_S, clocks_from_now, refuse_randomness, state_keys, unread_state
from glasstwin.runs.search import lossless, step_searched
from glasstwin.runs.states import CellsBySize, Store, grow
from glasstwin.scene.compiler import CompiledScene

BATCH = 4096  # states expanded per step of the timed cell
CONVERGED = 1e-9  # a potential that moves less than this (glasses) has converged
START_SHARE = 0.97  # the best cycle ratio's search starts at this share of the best rule's measured rate


@dataclass
class StateGraph:
    """The cell's state graph seen from now (module docstring): edges as arrays, sorted by their source node."""

    nodes: int
    source: np.ndarray  # int64, the edge's node
    target: np.ndarray  # int64, the node it leads to (a dominating one where merged)
    action: np.ndarray  # int64, the cell's action
    glasses: np.ndarray  # float, delivered on the edge
    seconds: np.ndarray  # float, the edge's simulated time
    exact: np.ndarray  # bool, the target is the state the action reaches (not a dominating one)
    first_source: np.ndarray  # per node: the node it was first reached from (-1 at the empty cell)
    first_action: np.ndarray  # per node: the action that first reached it
    closed: bool  # every node expanded (False: stopped at max_states, and nothing is proven)


def _keys(cell: TimedCell, ids: np.ndarray) -> tuple[list[bytes], np.ndarray]:
    key, _ = state_keys(cell, ids, counters=False)
    return [k.tobytes() for k in key], clocks_from_now(cell, ids)


class GraphBuilder:
    """The state graph as it grows: the states of its nodes (a :class:`Store`), each configuration's nodes with
    their clocks (the archive a new state is merged against) and the edges found so far, in order of their source.

    :meth:`expand` takes nodes breadth first; ``runs/steady_refine.py`` also gives a merged edge its exact state
    as a node of its own (:meth:`add_exact`) and expands that. A node's id is the order it was made in, and each
    node's edges are added when it is expanded, in order of ids, so the edges stay sorted by source."""

    def __init__(self, scene: CompiledScene, calibration: Calibration, near_s: float = np.inf) -> None:
        probe = TimedCell(scene, 1, calibration=calibration, log_events=False)
        unknown = unread_state(probe)
        if unknown:
            raise AssertionError(f"the state graph does not know the cell state {unknown}: see optimum._CORE_READ")
        probe.reset(seed=0)
        self.cells = CellsBySize(scene, calibration)
        self.store = Store.like(probe, 1 << 16)
        keys, clocks = _keys(probe, np.array([0]))
        self.archive: dict[bytes, tuple[np.ndarray, list[int]]] = {keys[0]: (clocks.copy(), [0])}
        self.store.save(probe, np.array([0]), np.array([0]))
        self.near_s = near_s
        self.nodes = 1
        self.first_source, self.first_action = [-1], [-1]
        self.edges: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * 3 + [np.empty(0)] * 2 + [np.empty(0, dtype=bool)]
        self._parts: list[tuple[np.ndarray, ...]] = []

    def _new_node(self, key: bytes, clocks: np.ndarray, source: int, action: int) -> int:
        node = self.nodes
        self.nodes += 1
        _add(self.archive, key, clocks, node)
        self.first_source.append(source)
        self.first_action.append(action)
        return node

    def _save(self, cell: TimedCell, kids: list[int], nodes: list[int]) -> None:
        have = len(self.store.arrays["time"])
        if self.nodes > have:
            self.store = grow(self.store, [], self.nodes - have)
        self.store.save(cell, np.array(kids), np.array(nodes))

    def expand(self, frontier: list[int], max_states: int, progress: Callable[[int, int], None] | None = None) -> bool:
        """Expand ``frontier`` and every node it leads to, breadth first, merging each new state into a node that
        dominates it within ``near_s``; False where it stopped at ``max_states`` nodes. ``progress(nodes, open)``
        after each depth."""
        while frontier and self.nodes <= max_states:
            deeper: list[int] = []
            for start in range(0, len(frontier), BATCH):
                rows = np.array(frontier[start : start + BATCH])
                parents = self.cells.of_size(len(rows))
                self.store.load(rows, parents, np.arange(len(rows)))
                pi, act = np.nonzero(parents.valid_mask()[: len(rows)])
                work = self.cells.of_size(len(pi))
                kids = np.arange(len(pi))
                self.store.load(rows[pi], work, kids)
                t0, d0 = work.time[kids].copy(), work.counters.delivered[kids].copy()
                step_searched(work, act, kids)
                keep = np.flatnonzero(lossless(work, kids) & ~work.fault[kids])
                keys, clocks = _keys(work, kids)
                target = np.empty(len(keep), dtype=np.int64)
                exact = np.empty(len(keep), dtype=bool)
                new_kids, new_nodes = [], []
                for j, i in enumerate(keep):
                    node, same = _merge(self.archive, keys[i], clocks[i], self.near_s)
                    if node < 0:
                        node, same = self._new_node(keys[i], clocks[i], int(rows[pi[i]]), int(act[i])), True
                        new_kids.append(i)
                        new_nodes.append(node)
                        deeper.append(node)
                    target[j], exact[j] = node, same
                delivered = (work.counters.delivered[kids] - d0)[keep].astype(float)
                self._parts.append((rows[pi[keep]], target, act[keep], delivered, (work.time[kids] - t0)[keep], exact))
                if new_nodes:
                    self._save(work, new_kids, new_nodes)
            frontier = deeper
            if progress is not None:
                progress(self.nodes, len(frontier))
        return not frontier

    def add_exact(self, edges: np.ndarray) -> list[int]:
        """Point each of ``edges`` (indices into :attr:`edges`) at the exact state its action reaches, a node of its
        own where no node holds that state yet; returns the new nodes, still to expand."""
        source, target, action, _, _, exact = self.graph_arrays()
        rows = source[edges]
        work = self.cells.of_size(len(rows))
        kids = np.arange(len(rows))
        self.store.load(rows, work, kids)
        step_searched(work, action[edges], kids)
        keys, clocks = _keys(work, kids)
        new_kids, new_nodes = [], []
        for j, e in enumerate(edges):
            node, same = _merge(self.archive, keys[j], clocks[j], SAME_CLOCK_S)
            if node < 0 or not same:
                node = self._new_node(keys[j], clocks[j], int(rows[j]), int(action[e]))
                new_kids.append(j)
                new_nodes.append(node)
            target[e], exact[e] = node, True
        if new_nodes:
            self._save(work, new_kids, new_nodes)
        return new_nodes

    def graph_arrays(self) -> list[np.ndarray]:
        """The edges' columns (source, target, action, glasses, seconds, exact), the ones added since joined on."""
        if self._parts:
            self.edges = [np.concatenate([self.edges[k], *(p[k] for p in self._parts)]) for k in range(6)]
            self._parts = []
        return self.edges

    def graph(self, closed: bool) -> StateGraph:
        source, target, action, glasses, seconds, exact = self.graph_arrays()
        if len(source) and not (np.diff(source) >= 0).all():
            raise AssertionError("the state graph's edges are out of the order of their sources")
        return StateGraph(
            self.nodes, source.astype(np.int64, copy=False), target, action.astype(np.int64, copy=False), glasses,
            seconds, exact, np.array(self.first_source), np.array(self.first_action), closed=closed,
        )  # fmt: skip


def build_graph(
    scene: CompiledScene,
    calibration: Calibration,
    max_states: int = 2_000_000,
    near_s: float = np.inf,
    progress: Callable[[int, int], None] | None = None,
) -> StateGraph:
    """Expand every state reachable from the empty cell, breadth first, merging each new one into a node that
    dominates it within ``near_s`` (module docstring); ``progress(nodes, open)`` after each depth."""
    builder = GraphBuilder(scene, calibration, near_s)
    closed = builder.expand([0], max_states, progress)
    return builder.graph(closed)


def _merge(archive: dict, key: bytes, clocks: np.ndarray, near_s: float) -> tuple[int, bool]:
    """The node a new state goes to: the nearest one of its configuration with every clock no later and none more
    than ``near_s`` earlier (-1: none, the state is a new node); and whether it is the state itself."""
    entry = archive.get(key)
    if entry is None:
        return -1, False
    vecs, owners = entry
    ahead = clocks - vecs  # how much earlier each node's clocks are
    ok = (ahead >= -SAME_CLOCK_S).all(axis=1) & (ahead.max(axis=1, initial=0.0) <= near_s)
    # A clock that is not running (-1; no deadline) goes only to one that is not running either; a residency
    # deadline still to come (negative) to one still to come.
    ok &= ((vecs < 0) == (clocks < 0)).all(axis=1)
    if not ok.any():
        return -1, False
    j = np.flatnonzero(ok)
    gap = ahead[j].max(axis=1, initial=0.0)
    best = j[int(np.argmin(gap))]
    return owners[best], bool(gap.min() < SAME_CLOCK_S)


def _add(archive: dict, key: bytes, clocks: np.ndarray, node: int) -> None:
    entry = archive.get(key)
    if entry is None:
        archive[key] = (clocks[None].copy(), [node])
    else:
        archive[key] = (np.vstack([entry[0], clocks]), [*entry[1], node])


@dataclass
class BestRatio:
    """The graph's best cycle ratio, a cycle that has it, and the potentials that prove no cycle beats it."""

    rate_per_s: float
    potential: np.ndarray  # per node: the most glasses - rate * seconds any path from it gains
    cycle: list[int]  # edge indices around one best cycle
    rounds: int


def best_ratio(graph: StateGraph, start_rate_per_s: float = 0.0, max_sweeps: int = 200_000) -> BestRatio:
    """Raise the rate to each better cycle the potentials show until none is better (Lawler's test, with the
    cycle found taken as the next rate, so each round ends on a cycle's exact ratio). ``start_rate_per_s``, a rate
    some schedule keeps (below the answer), saves the rounds below it; from one above the answer it starts again at 0.

    At a trial rate r, each edge weighs ``glasses - r * seconds``. The potentials start at 0 and each sweep sets
    ``h(u) = max(0, max over u's edges of weight + h(target))``. With no cycle of positive weight (none faster
    than r) they settle, and the settled ``h`` proves it edge by edge. With one, the best edges form a loop; its
    ratio, above r, is the next trial."""
    rate, cycle = start_rate_per_s, []
    for rounds in range(1, 200):
        h, loops = settle(graph, rate, max_sweeps)
        if not loops:
            if not cycle and rate > 0:  # no cycle reaches the start rate: start again from nothing
                return best_ratio(graph, 0.0, max_sweeps)
            return BestRatio(rate, h, cycle, rounds)
        rate, cycle = max(loops, key=lambda loop: loop[0])
    raise GlasstwinError("the best cycle ratio did not settle in 200 rounds")


def settle(graph: StateGraph, rate: float, max_sweeps: int = 200_000, every: int = 64) -> tuple[np.ndarray, list]:
    """The potentials at ``rate`` (:func:`best_ratio`) from 0: ``(h, [])`` where they settle, which proves that no
    cycle of the graph is faster, or the potentials so far and the loops of best edges faster than ``rate``
    (``(ratio, edges)`` each), looked for every ``every`` sweeps."""
    src, dst, d, t = graph.source, graph.target, graph.glasses, graph.seconds
    if len(src) == 0:
        raise GlasstwinError("the state graph has no edge: no action is valid in the empty cell")
    starts = np.flatnonzero(np.r_[True, src[1:] != src[:-1]])
    heads = src[starts]
    widths = np.diff(np.r_[starts, len(src)])
    h = np.zeros(graph.nodes)
    for sweep in range(max_sweeps):
        value = d - rate * t + h[dst]
        best = np.maximum.reduceat(value, starts)
        new = np.zeros(graph.nodes)
        new[heads] = np.maximum(best, 0.0)
        moved = float(np.abs(new - h).max())
        h = new
        if moved < CONVERGED:
            return h, []
        if sweep % every == every - 1:
            loops = _loops_above(graph, value, best, heads, widths, rate)
            if loops:
                return h, loops
    raise GlasstwinError(f"the potentials did not settle in {max_sweeps} sweeps at {rate:.6g} glasses a second")


def _loops_above(graph, value, best, heads, widths, rate) -> list[tuple[float, list[int]]]:
    """The loops of best edges (one per node) whose ratio is above ``rate``."""
    hit = np.flatnonzero(value >= np.repeat(best, widths))  # the best edge of each node, exactly
    first = np.r_[True, graph.source[hit][1:] != graph.source[hit][:-1]]
    edge_of = np.full(graph.nodes, -1, dtype=np.int64)
    edge_of[graph.source[hit[first]]] = hit[first]
    edge_of[heads[best <= 0.0]] = -1  # a node that gains nothing stops there
    state = np.zeros(graph.nodes, dtype=np.int8)  # 0 unseen, 1 on the walk, 2 done
    found = []
    for s in heads:
        if state[s]:
            continue
        walk, node = [], int(s)
        while node >= 0 and state[node] == 0 and edge_of[node] >= 0:
            state[node] = 1
            walk.append(node)
            node = int(graph.target[edge_of[node]])
        if node >= 0 and state[node] == 1:
            loop = [int(edge_of[n]) for n in walk[walk.index(node) :]]
            ratio = graph.glasses[loop].sum() / graph.seconds[loop].sum()
            if ratio > rate * (1 + 1e-12):
                found.append((float(ratio), loop))
        state[walk] = 2
    return found


def _best_rule_rate_per_s(scene: CompiledScene, cal: Calibration) -> float:
    """The best lossless rule's throughput over an hour of the timed engine, in glasses a second (0: none): a rate
    some schedule keeps, near enough (:data:`START_SHARE` of it, below the transient's lift) to start from."""
    from glasstwin.runs.best_rule import measure

    scores = measure(scene, hours=1.0, seeds=(0,), calibration=cal, with_cycle=False).scores
    return max([s["throughput_per_h"] / 3600.0 for s in scores.values() if s["lost"] == 0], default=0.0)


def schedule_to(graph: StateGraph, node: int) -> list[int]:
    """The actions that take the empty cell to ``node``'s state: each node's state is the one its first edge
    reached from its first source's, so the chain of first edges is a schedule the cell runs."""
    actions = []
    while graph.first_source[node] >= 0:
        actions.append(int(graph.first_action[node]))
        node = int(graph.first_source[node])
    return actions[::-1]


def steady_bound(
    scene: CompiledScene,
    calibration: Calibration | None = None,
    horizon_s: float = 7200.0,
    max_states: int = 2_000_000,
    near_s: float = np.inf,
    progress: Callable[[int, int], None] | None = None,
    refine_tolerance: float | None = None,
    refine_progress: Callable[[int, int, float], None] | None = None,
    refine_from_cycle_s: float | None = None,
) -> dict:
    """The fastest steady cycle any lossless schedule of a deterministic cell can keep (a lower bound on its cycle
    time), and the most glasses any schedule delivers from the empty cell by ``horizon_s`` (module docstring).

    ``exact`` says the graph's best cycle is one the cell runs (every edge exact): ``schedule`` (the actions to its
    first state, then once round it) then delivers at the bound's rate. With ``refine_tolerance`` the merged edges
    of every loop faster than the fastest known cycle are given their exact states until the bound is within that
    share of it (``runs/steady_refine.py``; ``known_cycle_s``, and ``schedule`` where that cycle is one the graph
    found), from the best lossless rule's cycle or ``refine_from_cycle_s`` (a cycle found elsewhere, the search's:
    the bound holds whatever it is, as the trial only proves itself). Refuses a cell with random draws, and a graph
    that passes ``max_states`` (nothing is proven then)."""
    refuse_randomness(scene, "the steady bound")
    if scene.recipe.line.scheduled:
        raise GlasstwinError(
            "the steady bound needs glass that arrives at an interval (line.input_interval_s): with a fixed schedule "
            "(line.arrivals_per_h) a state seen from now does not say how far the cell is behind it",
            scene.recipe.name,
        )
    cal = calibration if calibration is not None else load_or_measure(scene)
    builder = GraphBuilder(scene, cal, near_s)
    if not builder.expand([0], max_states, progress):
        raise GlasstwinError(
            f"the state graph passed {max_states} states before it closed, so nothing is proven: raise --max-states, or "
            "--near-s if it was set (a coarser merge, a smaller graph, a looser bound)",
            scene.recipe.name,
        )
    refined = None
    if refine_tolerance is None:
        graph = builder.graph(closed=True)
        found = best_ratio(graph, START_SHARE * _best_rule_rate_per_s(scene, cal))
        rate, potential, loop = found.rate_per_s, found.potential, found.cycle
        if rate <= 0 or not loop:
            raise GlasstwinError("no schedule of this cell delivers glass without losing one", scene.recipe.name)
        exact = bool(graph.exact[loop].all())
    else:
        from glasstwin.runs.steady_refine import refine

        start = _best_rule_rate_per_s(scene, cal) if refine_from_cycle_s is None else 1.0 / refine_from_cycle_s
        refined = refine(builder, start, refine_tolerance, max_states, refine_progress)
        graph, rate, potential, loop = refined["graph"], refined["rate_per_s"], refined["potential"], refined["cycle"]
        exact = False  # the bound is the trial, a tolerance above the fastest cycle known
    most = rate * horizon_s + float(potential[0])
    out = {
        "cycle_s": 1.0 / rate,
        "per_h": 3600.0 * rate,
        "exact": exact,
        "loop_glasses": int(round(graph.glasses[loop].sum())) if loop else None,
        "loop_s": float(graph.seconds[loop].sum()) if loop else None,
        "horizon_s": horizon_s,
        "most_delivered": int(np.floor(most + 1e-6)),
        "head_start_glasses": float(potential[0]),
        "states": graph.nodes,
        "edges": len(graph.source),
        "merged_edges": int((~graph.exact).sum()),
        "near_s": None if not np.isfinite(near_s) else near_s,
        "schedule": None,
        "refined": None,
    }
    if loop and graph.exact[loop].all():
        first = int(graph.source[loop[0]])
        out["schedule"] = {"to_loop": schedule_to(graph, first), "loop": [int(graph.action[e]) for e in loop]}
    if refined is not None:
        out["refined"] = {
            "tolerance": refine_tolerance,
            "known_cycle_s": 1.0 / refined["known_rate_per_s"],
            "known_from": "a cycle of the graph" if loop else "the best rule" if refine_from_cycle_s is None else "given",
            "rounds": refined["rounds"],
            "split_edges": refined["split"],
        }
    return out
