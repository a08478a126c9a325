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

import numpy as np

from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin import make_cell
from glasstwin.twin.model import CellModel


def _wait_until_valid(cell: CellModel, action: int, limit: int = 1000) -> None:
    """Wait (next event) until ``action`` is valid, e.g. a new glass has come to rest on the loader."""
    for _ in range(limit):
        if cell.valid_mask()[0, action]:
            return
        cell.step([cell.actions.wait])
    raise RuntimeError(f"measuring the motion: action {action} never became valid")


def measure_motion(scene: CompiledScene, engine: str = "physics") -> dict:
    """Time a get, a put, every station-to-station move and (two hands) a swap, in a fresh twin."""
    cell = make_cell(scene, 1, engine=engine, nthread=1, log_events=False)
    A = cell.actions
    K = cell.K
    ld, uld = cell.loader, cell.unloader
    first_proc = next((k for k in range(K) if cell.step_of[k] == 1), uld)
    dur = lambda a: float(cell.step([a]).duration_s[0])  # noqa: E731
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
        "engine": engine,
    }
    if cell.H == 2 and first_proc != uld:
        swap_cell = make_cell(scene, 1, engine=engine, nthread=1, log_events=False)
        B = swap_cell.actions
        d = lambda a: float(swap_cell.step([a]).duration_s[0])  # noqa: E731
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


def compute_bound(scene: CompiledScene, motion: dict | None = None, engine: str = "physics") -> dict:
    """The cycle-time bound and throughput limit of the recipe's cell, with motion timed on ``engine``."""
    motion = motion or measure_motion(scene, engine)
    r = scene.recipe
    geo = scene.geometry
    n = r.n_steps
    w = motion["w_s"]
    v = np.array(motion["v_matrix_s"])
    t_in = r.line.input_interval_s
    # Route stations by step: 0 loader, 1..n process steps (parallel chambers), n+1 unloader.
    by_step: dict[int, list[int]] = {}
    for k, st in enumerate(geo.stations):
        by_step.setdefault(st.step, []).append(k)
    rep = {i: by_step[i][0] for i in by_step}  # a representative chamber per step

    def mv(i: int, j: int) -> float:
        a, b = rep[max(0, min(i, n + 1))], rep[max(0, min(j, n + 1))]
        return float(v[a, b]) if a != b else 0.0

    terms: dict[str, float] = {"input_interval": t_in}
    if r.robot.arms == 1 or motion.get("s_s") is None:
        method = "backward"
        for i in range(1, n + 1):
            p = geo.stations[rep[i]].process_time_s
            m_i = len(by_step[i])
            terms[f"step{i}_chamber"] = (p + 4 * w + mv(i, i + 1) + mv(i + 1, i - 1) + mv(i - 1, i)) / m_i
        loaded = sum(mv(i, i + 1) for i in range(n + 1))
        empty = sum(mv(i + 1, i - 1) for i in range(1, n + 1)) + mv(1, n) if n >= 1 else mv(1, 0)
        terms["robot"] = (n + 1) * 2 * w + loaded + empty
    else:
        method = "swap"
        s = motion["s_s"]
        for i in range(1, n + 1):
            p = geo.stations[rep[i]].process_time_s
            terms[f"step{i}_chamber"] = (p + 2 * w + s) / len(by_step[i])
        route = sum(mv(i, i + 1) for i in range(n + 1)) + mv(n + 1, 0)
        terms["robot"] = 2 * (n + 1) * w + n * s + route
    cycle = max(terms.values())
    return {
        "recipe": r.name,
        "method": method,
        "cycle_time_s": cycle,
        "bound_per_h": 3600.0 / cycle,
        "bottleneck": max(terms, key=terms.get),
        "engine": motion.get("engine", engine),
        "terms_s": terms,
        "motion": motion,
    }
