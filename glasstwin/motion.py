"""Acceleration-limited motion profiles, sampled at the physics substep.

Each macro action is a short sequence of segments (rotate, lift, extend, ...). A segment moves some
joints from where they are commanded to new targets, each along its own trapezoidal (or, for short
moves, triangular) velocity profile with the recipe's speed and acceleration limits. The samples
become the position-actuator controls that ``mujoco.batch`` applies before every substep, so Python
never runs inside a substep loop.
"""

from __future__ import annotations

import math

import numpy as np


def trapezoid_duration_s(distance: float, v_max: float, a_max: float) -> float:
    """Time to move ``distance`` from rest to rest under speed and acceleration limits."""
    d = abs(distance)
    if d <= 0.0:
        return 0.0
    t_acc = v_max / a_max
    if a_max * t_acc * t_acc >= d:  # never reaches cruise: triangular profile
        return 2.0 * math.sqrt(d / a_max)
    return 2.0 * t_acc + (d - a_max * t_acc * t_acc) / v_max


def trapezoid_samples(distance: float, v_max: float, a_max: float, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Displacement and velocity of a rest-to-rest trapezoidal move at ``times_s`` (clamped to the end)."""
    d = abs(distance)
    sign = 1.0 if distance >= 0 else -1.0
    if d <= 0.0:
        return np.zeros_like(times_s), np.zeros_like(times_s)
    t_acc = v_max / a_max
    if a_max * t_acc * t_acc >= d:
        t_acc = math.sqrt(d / a_max)
        v_peak, t_cruise = a_max * t_acc, 0.0
    else:
        v_peak, t_cruise = v_max, (d - a_max * t_acc * t_acc) / v_max
    total = 2 * t_acc + t_cruise
    t = np.clip(times_s, 0.0, total)
    s_acc = 0.5 * a_max * t_acc * t_acc
    out = np.where(
        t < t_acc,
        0.5 * a_max * t * t,
        np.where(
            t < t_acc + t_cruise,
            s_acc + v_peak * (t - t_acc),
            d - 0.5 * a_max * np.square(total - t),
        ),
    )
    vel = np.where(t < t_acc, a_max * t, np.where(t < t_acc + t_cruise, v_peak, a_max * (total - t)))
    vel = np.where(times_s >= total, 0.0, vel)
    return sign * out, sign * vel


class Segment:
    """Joints that move together; the segment lasts as long as its slowest joint."""

    __slots__ = ("moves",)

    def __init__(self) -> None:
        self.moves: list[tuple[int, float, float, float]] = []  # (actuator, target, v_max, a_max)

    def move(self, actuator: int, target: float, v_max: float, a_max: float) -> Segment:
        self.moves.append((actuator, float(target), float(v_max), float(a_max)))
        return self


def plan_controls(start: np.ndarray, segments: list[Segment], dt: float) -> np.ndarray:
    """Controls (nstep, nu) that run ``segments`` one after another from the commanded ``start``.

    The controls hold, for each joint j of the ``nu // 2`` driven joints, a position reference in
    column j and a velocity reference (feed-forward for the servo's damping) in column
    ``j + nu // 2``. Every segment is rounded up to whole substeps so that the next starts from rest.
    """
    nj = start.shape[0] // 2
    current = start.astype(np.float64).copy()
    blocks: list[np.ndarray] = []
    for seg in segments:
        durations = [trapezoid_duration_s(tgt - current[a], v, acc) for a, tgt, v, acc in seg.moves]
        if not durations or max(durations) <= 0.0:
            for a, tgt, _, _ in seg.moves:
                current[a] = tgt
            continue
        nstep = max(1, math.ceil(max(durations) / dt - 1e-9))
        times = (np.arange(nstep) + 1) * dt
        block = np.repeat(current[None, :], nstep, axis=0)
        block[:, nj:] = 0.0
        for a, tgt, v, acc in seg.moves:
            pos, vel = trapezoid_samples(tgt - current[a], v, acc, times)
            block[:, a] = current[a] + pos
            block[:, a + nj] = vel
            current[a] = tgt
        current[nj:] = 0.0
        blocks.append(block)
    if not blocks:
        return np.zeros((0, start.shape[0]))
    return np.concatenate(blocks, axis=0)


def shortest_angle(delta: float) -> float:
    """Wrap an angle difference to [-pi, pi) so the turret takes the short way round."""
    return (delta + math.pi) % (2 * math.pi) - math.pi
