"""The shortest time each kind of robot motion takes, and what those floors make of the robot's work at a chamber.

Every duration in the ceiling (:mod:`glasstwin.metrics.bound`) and in the best-schedule search's bound
(:mod:`glasstwin.runs.reach`) is a floor from here: no real action is shorter, so a figure built from them holds for
every policy. ``motion_floor`` reads the physics engine's motion planner, or a timed cell's own table;
``chamber_turn_s`` is the least time between two glasses' processes in one chamber; ``visit_cost_s`` what the
robot's stays at stations add to each get and put (docs/bound.md, terms 2 and 4).
"""

from __future__ import annotations

import itertools

import numpy as np

from glasstwin.engines.calibration import motion_key_space, planned_durations
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.model import CellModel


def motion_floor(scene: CompiledScene, durations_s: np.ndarray | None = None, put_extra_s: np.ndarray | None = None) -> dict:
    """The shortest time each kind of motion can take, from the physics engine's planner (no physics).

    Per station: the shortest get and put (over hands, the hand in front and where the lifts stand);
    with two hands the shortest put by one hand right after a get by the other at the same station
    (the swap, lift move or turn included); per pair of stations the shortest move. ``durations_s`` (one
    per motion key) replaces the planner's by a timed cell's own, and ``put_extra_s`` (per station) adds what
    that cell adds to each put (its settling), so the floor holds for that cell's every action.
    """
    cell = CellModel(scene, 1, log_events=False)
    space = motion_key_space(cell)
    planned = planned_durations(scene) if durations_s is None else np.asarray(durations_s, dtype=float).copy()
    if put_extra_s is not None:
        for k in range(cell.K):
            for h, f, lc in itertools.product(range(cell.H), range(cell.H), range(space.n_lift)):
                planned[space.hand(True, k, h, f, lc)] += float(put_extra_s[k])
    K, H, L = cell.K, cell.H, space.L
    fronts, hands, lifts = range(H), range(H), range(space.n_lift)

    def hand_min(is_put: bool, k: int, hs=hands, fs=fronts, ls=lifts) -> float:
        return min(float(planned[space.hand(is_put, k, h, f, lc)]) for h in hs for f in fs for lc in ls)

    get_s = [hand_min(False, k) for k in range(K)]
    put_s = [hand_min(True, k) for k in range(K)]
    # turn_s[i, j, f, g]: a rotate from i with hand f in front to j with hand g in front (inf: never one).
    turn_s = np.full((K, K, H, H), np.inf)
    for i, j in itertools.permutations(range(K), 2):
        for f, g, ld in itertools.product(fronts, fronts, (0, 1)):
            d = float(planned[space.rotate(i, j, f, g, ld)])
            if d > 0:
                turn_s[i, j, f, g] = min(turn_s[i, j, f, g], d)
    move_s = turn_s.min(axis=(2, 3))
    np.fill_diagonal(move_s, 0.0)
    # put_front_s[k, h, f]: a put by hand h at k with hand f in front (a half turn first where f != h, opposed).
    put_front_s = np.array([[[hand_min(True, k, [h], [f]) for f in fronts] for h in hands] for k in range(K)])
    swap_put_s = None
    if H == 2:
        swap_put_s = []
        for k in range(K):
            best = np.inf
            for a in hands:
                b = 1 - a
                high = cell.lift_level_code[a, 1]
                # The state a get by hand a leaves: the fronts it may leave, the lifts it moved high.
                fs = list(cell.kin.fronts_after_use(a))
                codes = [lc for lc in lifts if all((lc // L**j) % L == high for j in cell.kin.lifted_with(a))]
                best = min(best, hand_min(True, k, [b], fs, codes))
            swap_put_s.append(best)
    return {
        "get_s": get_s,
        "put_s": put_s,
        "move_s": move_s.tolist(),
        "turn_s": turn_s.tolist(),
        "put_front_s": put_front_s.tolist(),
        "swap_put_s": swap_put_s,
        "fronts_after_use": [list(cell.kin.fronts_after_use(h)) for h in hands],
    }


def stations_by_step(scene: CompiledScene) -> dict[int, list[int]]:
    """The stations of each route step, in recipe order (0: the loader, n + 1: the unloader)."""
    by_step: dict[int, list[int]] = {}
    for k, st in enumerate(scene.geometry.stations):
        by_step.setdefault(st.step, []).append(k)
    return by_step


def handling_s(scene: CompiledScene, floor: dict) -> float:
    """The robot's least handling per delivered glass: one get from each step before the unloader and one put into
    each step after the loader, at the quickest station of the step (the motions are one at a time)."""
    by_step, n = stations_by_step(scene), scene.recipe.n_steps
    get_s, put_s = floor["get_s"], floor["put_s"]
    got = sum(min(get_s[k] for k in by_step[i]) for i in range(n + 1))
    return float(got + sum(min(put_s[k] for k in by_step[i]) for i in range(1, n + 2)))


def chamber_turn_s(scene: CompiledScene, floor: dict, j: int) -> float:
    """The least time between a glass's process end in chamber j and the next glass's process start there.

    The finished glass must be got and the next one put. With one hand the robot takes the finished glass
    to a station of the next step (or the unloader), puts it, fetches the next glass from the step before
    and comes back; with two hands the other hand puts straight after the get (a swap), or the robot leaves
    and returns (:func:`_leave_and_return_s`).
    """
    get_s, put_s = floor["get_s"], floor["put_s"]
    if scene.recipe.robot.arms == 1:
        by_step, v = stations_by_step(scene), np.array(floor["move_s"])
        i = scene.geometry.stations[j].step
        downs = sorted(set(by_step[i + 1]) | {scene.recipe.unloader_index})
        away = min(v[j, d] + put_s[d] + v[d, u] + get_s[u] + v[u, j] for d in downs for u in by_step[i - 1])
        return float(get_s[j] + away + put_s[j])
    return float(get_s[j] + min(floor["swap_put_s"][j], _leave_and_return_s(floor, j)))


def visit_cost_s(scene: CompiledScene, floor: dict, process_s: np.ndarray) -> tuple[float, float, float]:
    """What the robot's visits to stations add to each get or put: at a process chamber, at the loader or unloader,
    and the least cost of one visit (c below).

    A visit is the robot's stay at one station between two moves. A process chamber holds one glass, so its gets
    and puts alternate, and a get after a put waits for the process: a visit does at most one get and one put
    there (by the other hand, right after the get: a switch of ``swap_put - put`` at the least) unless it waits at
    least the shortest process. With two hands a visit does at most two gets at the loader (gets only) and two
    puts at the unloader; with one hand one get or put anywhere (the hand is full after a get, empty after a
    put). Each visit after the first costs a move, or a wait no shorter than c = min(shortest move, shortest
    process). So with two hands a get or put at a chamber costs at least (c + min(switch, c)) / 2 more, one at
    the loader or unloader c / 2; with one hand every get or put costs c more. ``process_s`` per station.
    """
    moves = np.array(floor["move_s"], dtype=float)
    off = ~np.eye(len(moves), dtype=bool)
    chambers = [k for k, st in enumerate(scene.geometry.stations) if 1 <= st.step <= scene.recipe.n_steps]
    c = float(min(moves[off].min(initial=np.inf), min((float(process_s[k]) for k in chambers), default=np.inf)))
    if not np.isfinite(c):
        c = 0.0
    if scene.recipe.robot.arms == 1:
        return c, c, c
    switch = min((floor["swap_put_s"][k] - floor["put_s"][k] for k in chambers), default=0.0)
    return (c + min(max(float(switch), 0.0), c)) / 2, c / 2, c


def _leave_and_return_s(floor: dict, j: int) -> float:
    """Two hands: the shortest way to put the next glass into chamber j after a get there, leaving j between.

    Hand a got the finished glass, so hand b puts the next: the robot turns from j to some station x
    and back, then b puts, each leg with the hands in front it may have (after a get by a, an opposed
    robot has a in front), the put with a half turn first where b is not in front.
    """
    turn_s, put_front_s = np.array(floor["turn_s"]), np.array(floor["put_front_s"])
    K, H = turn_s.shape[0], turn_s.shape[2]
    best = np.inf
    for a in range(H):
        b = 1 - a
        for f0 in floor["fronts_after_use"][a]:
            for x in range(K):
                if x == j:
                    continue
                back = turn_s[j, x, f0, :, None] + turn_s[x, j, :, :]  # (mid front, end front)
                best = min(best, float((back.min(axis=0) + put_front_s[j, b]).min()))
    return best
