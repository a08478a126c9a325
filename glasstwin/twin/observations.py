"""Observations of a cell, built from the cell's state for all N cells at once.

Two sets, chosen by the recipe's ``observation`` field:

* ``compact`` (the paper's extension experiment, reduced): per chamber the glass state (one-hot:
  empty, unprocessed, processing, processed) and the remaining process time (for the loader, the
  time to the next arrival), per hand whether it holds a glass and how far along its route it is,
  the station the robot faces, the front hand, and the robot heading; then per chamber whether it
  is up, the time until it is up again (cleaning or repair), the glasses left until its next
  cleaning and the time its finished glass may still wait (residency limit).
* ``full`` (the paper's basic experiment): positions of the chambers, the robot's joints and every
  glass of the pool, the distances from every glass to every chamber and hand, and each glass's
  route progress.

Both end with the valid-action mask (1 valid, 0 masked), so the policy sees what it may do.
"""

from __future__ import annotations

import numpy as np

from glasstwin.errors import GlasstwinError
from glasstwin.twin.chambers import BEHAVIOURS
from glasstwin.twin.model import CellModel

N_STATES = 4


def observation_size(cell: CellModel, kind: str) -> int:
    K, H, G, A = cell.K, cell.H, cell.G, cell.actions.n
    if kind == "compact":
        return K * (N_STATES + 1) + H * 2 + K + H + 2 + (2 + len(_behaviour_features(cell))) * K + A
    return K * 2 + 4 + 2 * H + G * 5 + G * K + G * H + A


def observe(cell: CellModel, kind: str, mask: np.ndarray | None = None) -> np.ndarray:
    """(N, observation_size) float32 observations of every cell."""
    mask = cell.valid_mask() if mask is None else mask
    n, K, H = cell.n, cell.K, cell.H
    heading = cell.heading_rad()
    parts: list[np.ndarray] = []
    if kind == "compact":
        states = cell.chamber_state()
        parts.append(np.eye(N_STATES)[states].reshape(n, K * N_STATES))
        p = np.where(cell.process_time > 0, cell.process_time, cell.recipe.line.period_s)
        timer = cell.remaining_process_s() / p
        timer[:, cell.loader] = cell.time_to_arrival_s() / cell.recipe.line.period_s
        parts.append(timer)
        holds = (cell.hand_glass >= 0).astype(np.float64)
        progress = np.zeros((n, H))
        for h in range(H):
            g = cell.hand_glass[:, h]
            steps = np.take_along_axis(cell.glass_steps, np.maximum(g, 0)[:, None], axis=1)[:, 0]
            progress[:, h] = np.where(g >= 0, (steps + 1) / (cell.n_steps + 1), 0.0)
        parts += [holds, progress, np.eye(K)[cell.station], np.eye(H)[cell.front]]
        parts.append(np.stack([np.cos(heading), np.sin(heading)], axis=1))
        parts += _availability_parts(cell)
    else:
        if not hasattr(cell, "qpos"):
            raise GlasstwinError(
                f"observation: 'full' reads glass and joint positions, which only the physics engine has "
                f"(this cell runs on '{cell.engine}'); use observation: compact or engine: physics"
            )
        scale = cell.geo.chamber_radius_m
        st = np.array([[s.x_m, s.y_m] for s in cell.geo.stations]) / scale
        parts.append(np.repeat(st.reshape(1, -1), n, axis=0))
        travel = cell.qpos[:, cell.q_travel] / scale if cell.q_travel is not None else np.zeros(n)
        parts.append(np.stack([np.cos(heading), np.sin(heading), travel, cell.time_to_arrival_s() / 100.0], axis=1))
        parts.append(np.stack([cell.qpos[:, a] for a in cell.q_ext] + [cell.qpos[:, a] for a in cell.q_lift], axis=1))
        pos = np.stack([cell.qpos[:, a : a + 3] for a in cell.glass_qadr], axis=1)  # (n, G, 3)
        active = cell.glass_where >= 0
        pos = np.where(active[..., None], pos, 0.0)
        rel_pos = pos[..., :2] / scale
        parts += [rel_pos.reshape(n, -1), (pos[..., 2] - cell.geo.stage_z_m).reshape(n, -1), active.astype(float)]
        parts.append(np.where(active, (cell.glass_steps + 1) / (cell.n_steps + 1), 0.0))
        d_ch = np.linalg.norm(rel_pos[:, :, None, :] - st[None, None, :, :], axis=-1)
        parts.append(np.where(active[..., None], d_ch, 0.0).reshape(n, -1))
        hands = []
        for h in range(H):
            ang = heading + cell.geo.hand_yaw_rad[h]
            r = cell.geo.r_home_m + cell.qpos[:, cell.q_ext[h]]
            hp = np.stack([travel * scale + r * np.cos(ang), r * np.sin(ang)], axis=1) / scale
            hands.append(np.linalg.norm(rel_pos - hp[:, None, :], axis=-1))
        parts.append(np.where(active[..., None], np.stack(hands, axis=-1), 0.0).reshape(n, -1))
    parts.append(mask.astype(np.float64))
    obs = np.concatenate(parts, axis=1).astype(np.float32)
    return obs


def _behaviour_features(cell: CellModel) -> list[tuple[str, str]]:
    """The chamber behaviours' features in this cell's observation (name, meaning), in registry order."""
    used = {b.name for b in cell.behaviours}
    return [f for B in BEHAVIOURS if B.always_observed or B.name in used for f in B.observed]


def _availability_parts(cell: CellModel) -> list[np.ndarray]:
    """Per chamber: up (1/0), time until up / scale, then each chamber behaviour's features."""
    from glasstwin.twin import rules

    var = cell.var
    scale = np.maximum.reduce([cell.process_time, var.clean_time_s, var.mttr_s, np.full(cell.K, cell.recipe.line.period_s)])
    parts = [rules.available(cell).astype(np.float64), cell.unavailable_s() / scale]
    used = {b.name: b for b in cell.behaviours}
    for B in BEHAVIOURS:
        if B.name in used:
            parts += used[B.name].observation()
        elif B.always_observed:
            parts += [np.zeros((cell.n, cell.K)) for _ in B.observed]
    return parts


def observation_layout(cell: CellModel, kind: str) -> list[dict]:
    """Named segments of the observation vector, in order (for the brain's JSON sidecar)."""
    K, H, G, A = cell.K, cell.H, cell.G, cell.actions.n
    names = [c.name for c in cell.recipe.chambers]
    if kind == "compact":
        seg = [
            (
                "chamber_state_onehot",
                K * N_STATES,
                f"per chamber ({', '.join(names)}): empty, unprocessed, processing, processed",
            ),
            ("chamber_timer", K, "remaining process time / process time; loader: time to next arrival / input interval"),
            ("hand_holds", H, "1 if the hand holds a glass"),
            ("hand_route_progress", H, "(route steps done + 1) / (steps + 1) of the held glass, 0 if empty"),
            ("facing_station_onehot", K, "station the robot faces"),
            ("front_hand_onehot", H, "hand in front of the station the robot faces"),
            ("heading_cos_sin", 2, "robot heading"),
            ("chamber_up", K, "1 if the chamber is neither failed nor being cleaned"),
            ("chamber_until_up", K, "time until it is up again / max(process, cleaning, repair time, input interval)"),
            *((name, K, meaning) for name, meaning in _behaviour_features(cell)),
        ]
    else:
        seg = [
            ("station_xy", K * 2, "station positions / chamber radius"),
            ("robot", 4, "cos heading, sin heading, travel / chamber radius, time to arrival / 100 s"),
            ("hand_joints", 2 * H, "extension (m) per hand, then lift (m) per hand"),
            ("glass_xy", G * 2, "pool glass positions / chamber radius (0 if not in the cell)"),
            ("glass_z", G, "glass height above the stages (m)"),
            ("glass_active", G, "1 if the pool glass is in the cell"),
            ("glass_route_progress", G, "(route steps done + 1) / (steps + 1)"),
            ("glass_chamber_distance", G * K, "distance of each glass to each station / chamber radius"),
            ("glass_hand_distance", G * H, "distance of each glass to each hand / chamber radius"),
        ]
    seg.append(("action_mask", A, "1 if the action is valid now"))
    out, start = [], 0
    for name, size, meaning in seg:
        out.append({"name": name, "start": start, "size": size, "meaning": meaning})
        start += size
    return out
