"""The cyclic lower bound on cycle time (``shared/reference/cycle-time-bounds.md``), measured on the twin.

w (one get or put), v (each move between two stations) and s (the hand switch of a swap) are not
assumed: they are the durations of real actions in a fresh twin of the recipe, so the bound moves
with every speed, stroke and angle in the recipe.

One hand, backward sequence::

    L = max{ T_in, max_i (p_i + 4w + v(i->i+1) + v(i+1->i-1) + v(i-1->i)) / m_i, robot cycle }

with the robot cycle the get and put of every transfer plus the moves of the backward route.
Two hands, swap sequence::

    L = max{ T_in, max_i (p_i + 2w + s) / m_i, 2(n+1)w + n*s + sum of the n+2 route moves }
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from glasstwin.engines import make_cell
from glasstwin.errors import GlasstwinError
from glasstwin.metrics.floors import chamber_turn_s, handling_s, motion_floor, stations_by_step, visit_cost_s
from glasstwin.motion import shortest_angle
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.chambers import BEHAVIOURS
from glasstwin.twin.model import CellModel
from glasstwin.twin.variability import chamber_randomness


class _LostWhileMeasuring(Exception):
    """A glass broke, dropped or the physics diverged while the motion was being timed."""


def _timed(cell: CellModel, action: int) -> float:
    """The duration of one action; a clear error if the cell cannot carry it out."""
    res = cell.step([action])
    if res.fault[0] or cell.lost()[0] > 0:
        raise _LostWhileMeasuring
    if res.invalid[0]:
        raise GlasstwinError(
            f"recipe: measuring the motion, '{cell.action_names[action]}' could not be carried out "
            "(a get before it came back without its glass); the robot cannot run this cell as written "
            "(check glass mass and size, strokes and speeds)"
        )
    return float(res.duration_s[0])


def _wait_until_valid(cell: CellModel, action: int, limit: int = 1000) -> None:
    """Wait (next event) until ``action`` is valid, e.g. a new glass has come to rest on the loader."""
    for _ in range(limit):
        if cell.valid_mask()[0, action]:
            return
        _timed(cell, cell.actions.wait)
    raise GlasstwinError(
        f"recipe: measuring the motion, '{cell.action_names[action]}' never became possible after {limit} waits "
        "(a glass the hand cannot take from its stage, or a route the robot cannot serve); run the recipe with "
        "glasstwin run --json to see its events"
    )


def measure_motion(scene: CompiledScene, engine: str = "physics") -> dict:
    """Time a get, a put, every station-to-station move and (two hands) a swap, in a fresh twin.

    A recipe whose glass breaks or drops while it is being timed (an overspeed point of a split test)
    is timed on the physics engine's planner instead, which is what the physics measures today for
    actions that run whole; ``source`` says which.
    """
    # The warp engine runs the same MJCF and the same motion plans as the physics engine; its motion is
    # timed there (on Warp's CPU device a measurement would take minutes).
    timer = "physics" if engine == "warp" else engine
    try:
        out = _measure(lambda: make_cell(scene, 1, engine=timer, nthread=1, log_events=False))
        out["source"] = timer
    except _LostWhileMeasuring:
        from glasstwin.engines.calibration import Calibration
        from glasstwin.engines.timed import TimedCell

        cal = Calibration.from_planner(scene)
        out = _measure(lambda: TimedCell(scene, 1, calibration=cal, log_events=False))
        out["source"] = "planner (glass was lost while timing the motion on the physics engine)"
    out["engine"] = engine
    return out


def _measure(make) -> dict:
    def new_cell() -> CellModel:
        cell = make()
        cell.freeze_variation()  # motion times do not depend on them; a scrap would stop the timing
        return cell

    cell = new_cell()
    A = cell.actions
    K = cell.K
    ld, uld = cell.loader, cell.unloader
    first_proc = next((k for k in range(K) if cell.step_of[k] == 1), uld)
    dur = lambda a: _timed(cell, a)  # noqa: E731
    _wait_until_valid(cell, A.get(0))
    w_get = dur(A.get(0))
    v_first = dur(A.rotate(first_proc))
    w_put = dur(A.put(0))
    moves = np.zeros((K, K))
    for i, j in itertools.permutations(range(K), 2):
        cell.place_robot(0, i)
        moves[i, j] = dur(A.rotate(j))
    out = {
        "w_get_s": w_get,
        "w_put_s": w_put,
        "w_s": (w_get + w_put) / 2,
        "v_matrix_s": moves.tolist(),
        "v_first_move_s": v_first,
        "s_s": None,
    }
    if cell.H == 2 and first_proc != uld:
        swap_cell = new_cell()
        B = swap_cell.actions
        d = lambda a: _timed(swap_cell, a)  # noqa: E731
        _wait_until_valid(swap_cell, B.get(0))
        d(B.get(0))
        d(B.rotate(first_proc))
        d(B.put(0))  # starts processing
        d(B.rotate(ld))
        _wait_until_valid(swap_cell, B.get(0))
        d(B.get(0))
        d(B.rotate(first_proc))
        _wait_until_valid(swap_cell, B.get(1))
        w_swap_get = d(B.get(1))
        w_swap_put = d(B.put(0))
        out["s_s"] = max(w_swap_get + w_swap_put - 2 * out["w_s"], 0.0)
        out["swap_get_s"], out["swap_put_s"] = w_swap_get, w_swap_put
    return out


def _step_time(times: list[float]) -> float:
    """Cycle of one route step whose parallel chambers take ``times`` per glass each (capacities add)."""
    capacity = sum(1.0 / t for t in times)
    return float(1.0 / capacity) if capacity > 0 else math.inf  # every chamber of the step down throughout


def _per_glass_s(
    scene: CompiledScene,
    k: int,
    handling_s: float,
    availability: np.ndarray | None = None,
    *,
    overlap_s: float,
    process_s: np.ndarray | None = None,
) -> float:
    """Chamber k's least expected time per glass, from its occupancy, cleanings and faults.

    The occupancy o = E[process time] + handling happens only while the chamber is up (a fault holds
    processing and blocks gets and puts), a fraction A = MTBF / (MTBF + MTTR) of the time, so N
    glasses need N o <= A T. A cleaning (c s every n glasses) starts when the get empties the chamber
    and the next put waits for its end, so it runs during the part of the handling between the get and
    the put (``overlap_s``: the robot's trip away and back with one hand, the other hand's move to the
    put with two) and adds only what is left of it: max(0, c - overlap) / n per glass. Counting all of c
    on top of the handling would count the robot's trip twice (docs/bound.md, "The terms"). The
    cleanings may overlap a fault, so N (o + max(0, c - overlap) / n) <= T holds beside the first, and
    per glass it is the larger of the two. The shared note's A / (o + c / n) would assume cleanings never
    overlap a fault, which this model allows, so it is not used. With no variation, cleaning or faults
    this is o. ``availability`` replaces A by each station's up fraction in one run, ``process_s`` E[process
    time] by the mean of the run's own draws (:func:`realised_ceiling`).
    Every other chamber behaviour the recipe uses adds its own term (``ceiling_s_per_glass``) to o.
    """
    var = chamber_randomness(scene.recipe)
    extra = sum(B.ceiling_s_per_glass(scene.recipe, k) for B in BEHAVIOURS if B.used_by(scene.recipe))
    mean_s = var.expected_process_s() if process_s is None else process_s
    occupancy = float(mean_s[k]) + handling_s + extra
    every = var.clean_every[k]
    clean = float(max(0.0, var.clean_time_s[k] - overlap_s) / every) if every > 0 else 0.0
    up = float((var.availability() if availability is None else availability)[k])
    return max(occupancy / up if up > 0 else math.inf, occupancy + clean)


def sequence_cycles(scene: CompiledScene, motion: dict) -> dict:
    """Steady-state cycles of the backward sequence (and the swap sequence with two hands)."""
    r, geo = scene.recipe, scene.geometry
    n = r.n_steps
    w = motion["w_s"]
    v = np.array(motion["v_matrix_s"])
    by_step: dict[int, list[int]] = {}
    for k, st in enumerate(geo.stations):
        by_step.setdefault(st.step, []).append(k)
    rep = {i: by_step[i][0] for i in by_step}  # a representative station per step for the moves

    def mv(i: int, j: int) -> float:
        a, b = rep[max(0, min(i, n + 1))], rep[max(0, min(j, n + 1))]
        return float(v[a, b]) if a != b else 0.0

    def summary(terms: dict[str, float]) -> dict:
        cycle = max(terms.values())
        return {"cycle_time_s": cycle, "per_h": 3600.0 / cycle, "bottleneck": max(terms, key=terms.get), "terms_s": terms}

    out = {}
    terms: dict[str, float] = {"input_interval": r.line.period_s}
    for i in range(1, n + 1):
        down, up = rep[i + 1], rep[i - 1]  # each parallel chamber with its own moves to and from them
        over = [4 * w + v[k, down] + v[down, up] + v[up, k] for k in by_step[i]]
        # A cleaning runs while the robot puts the glass away and fetches the next (all but a get and a put).
        terms[f"step{i}_chamber"] = _step_time(
            [_per_glass_s(scene, k, o, overlap_s=o - 2 * w) for k, o in zip(by_step[i], over, strict=True)]
        )
    loaded = sum(mv(i, i + 1) for i in range(n + 1))
    empty = sum(mv(i + 1, i - 1) for i in range(1, n + 1)) + mv(1, n) if n >= 1 else mv(1, 0)
    terms["robot"] = float((n + 1) * 2 * w + loaded + empty)
    out["backward"] = summary(terms)
    if motion.get("s_s") is not None:
        s = motion["s_s"]
        terms = {"input_interval": r.line.period_s}
        for i in range(1, n + 1):
            # The other hand puts straight after the get; its switch is part of that put, which waits for a cleaning.
            terms[f"step{i}_chamber"] = _step_time([_per_glass_s(scene, k, 2 * w + s, overlap_s=0.0) for k in by_step[i]])
        route = sum(mv(i, i + 1) for i in range(n + 1)) + mv(n + 1, 0)
        terms["robot"] = float(2 * (n + 1) * w + n * s + route)
        out["swap"] = summary(terms)
    return out


def ceiling(
    scene: CompiledScene,
    floor: dict | None = None,
    availability: np.ndarray | None = None,
    process_s: np.ndarray | None = None,
) -> dict:
    """An upper bound on throughput that holds for every policy (see docs/bound.md for the proof).

    With ``availability`` (each station's up fraction, in recipe order) the faults' expected up time
    ``MTBF / (MTBF + MTTR)`` is replaced by that one, with ``process_s`` (per station) the expected process
    times by those (:func:`realised_ceiling`).
    """
    floor = floor or motion_floor(scene)
    r, geo = scene.recipe, scene.geometry
    n, H = r.n_steps, r.robot.arms
    get_s, put_s = floor["get_s"], floor["put_s"]
    by_step = stations_by_step(scene)
    terms: dict[str, float] = {"input_interval": r.line.period_s}
    for i in range(1, n + 1):
        per_glass = []
        for j in by_step[i]:
            turn = chamber_turn_s(scene, floor, j)
            # The cleaning runs from the get's end to the put's start: the part of the turn between them. With
            # two hands that counts a swap's hand switch as overlapping too, though the put that holds it waits
            # for the cleaning: looser, still valid.
            overlap = turn - get_s[j] - put_s[j]
            per_glass.append(_per_glass_s(scene, j, turn, availability, overlap_s=overlap, process_s=process_s))
        terms[f"step{i}_chamber"] = _step_time(per_glass)
    # The robot: one get and one put per route step, and the route's turning and travel shared by H hands.
    handling = handling_s(scene, floor)
    turn_rad, travel_m = _route_distance(geo, by_step, n)
    rb = r.robot
    move_floor = max(turn_rad / math.radians(rb.rotation_speed_dps), travel_m / (rb.travel_speed_mm_s * 1e-3)) / H
    terms["robot"] = float(handling + move_floor)
    var = chamber_randomness(r)
    shortest_process_s = np.where(var.cv > 0, var.min_s, var.mean_s)  # a varying process may be as short as its clip
    at_chamber, at_end, _ = visit_cost_s(scene, floor, shortest_process_s)
    terms["robot_visits"] = float(handling + 2 * n * at_chamber + 2 * at_end)
    cycle = max(terms.values())
    return {
        "cycle_time_s": cycle,
        "per_h": 3600.0 / cycle if math.isfinite(cycle) else 0.0,
        "bottleneck": max(terms, key=terms.get),
        "terms_s": terms,
    }


def realised_ceiling(
    scene: CompiledScene,
    chamber_availability: dict[str, float],
    floor: dict | None = None,
    chamber_process_s: dict[str, float] | None = None,
) -> dict:
    """The ceiling of one run: each failing chamber up for the fraction of the run it really was, and each chamber
    whose process times vary at the mean of the times it really drew.

    The ceiling counts a chamber that fails as up ``MTBF / (MTBF + MTTR)`` of the time, an expectation:
    a run with fewer faults than that may pass it (on ``faults`` swap delivered 103.9 % of it on one
    2-hour seed), one with more cannot come near it. The fault times are drawn from each chamber's own
    stream whatever the robot does (``twin/variability.py``), so every policy on a seed meets the
    same faults, and the proof of term 2 holds with the run's up fractions in place of the expectation
    (N glasses need N o <= U, the chamber's up time in the run). ``chamber_availability`` maps each
    chamber's name to its up fraction over the window the run's throughput counts
    (``metrics/kpis.py: steady_availability``). The process times are drawn the same way, the k-th process of
    a chamber taking the k-th draw of its stream, and term 2's proof holds with the mean of the draws a chamber
    used in place of their expectation (its N glasses occupy it for N times that mean plus the handling):
    ``chamber_process_s`` maps a chamber's name to that mean over the same window
    (``metrics/kpis.py: steady_process_s``); a chamber that is not there, or whose times do not vary, keeps
    its mean. Without faults or varying process times in the recipe this is the ceiling.
    """
    var = chamber_randomness(scene.recipe)
    names = [c.name for c in scene.recipe.chambers]
    fails = np.isfinite(var.mtbf_s)
    expected = var.availability()
    up = np.array([float(chamber_availability.get(n, a)) if f else a for n, a, f in zip(names, expected, fails, strict=True)])
    drawn = chamber_process_s or {}
    means = var.expected_process_s()
    process_s = np.array([float(drawn.get(n, m)) if cv > 0 else m for n, m, cv in zip(names, means, var.cv, strict=True)])
    return ceiling(scene, floor, up, process_s)


def _route_distance(geo, by_step: dict[int, list[int]], n: int) -> tuple[float, float]:
    """The least turning (rad) and travel (m) a glass needs from the loader through each step to the unloader."""
    best: dict[int, tuple[float, float]] = {k: (0.0, 0.0) for k in by_step[0]}
    for i in range(1, n + 2):
        nxt = {}
        for b in by_step[i]:
            sb = geo.stations[b]
            options = []
            for a, (ang, trv) in best.items():
                sa = geo.stations[a]
                options.append((ang + abs(shortest_angle(sb.heading_rad - sa.heading_rad)), trv + abs(sb.track_m - sa.track_m)))
            nxt[b] = (min(o[0] for o in options), min(o[1] for o in options))
        best = nxt
    return min(a for a, _ in best.values()), min(t for _, t in best.values())


def compute_bound(scene: CompiledScene, motion: dict | None = None, engine: str = "physics") -> dict:
    """The ceiling (``bound_per_h``) and the scripted sequences' cycles, with motion timed on ``engine``."""
    motion = motion or measure_motion(scene, engine)
    floor = motion_floor(scene)
    top = ceiling(scene, floor)
    return {
        "recipe": scene.recipe.name,
        "method": "ceiling",
        "cycle_time_s": top["cycle_time_s"],
        "bound_per_h": top["per_h"],
        "bottleneck": top["bottleneck"],
        "terms_s": top["terms_s"],
        "sequences": sequence_cycles(scene, motion),
        "engine": motion.get("engine", engine),
        "motion": motion,
        "motion_floor": floor,
    }
