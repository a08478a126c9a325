"""Acceleration-limited motion profiles, sampled at the physics substep.

Each macro action is a short sequence of segments (rotate, lift, extend, ...). A segment moves some
joints from where they are commanded to new targets, each along its own trapezoidal (or, for short
moves, triangular) velocity profile with the recipe's speed and acceleration limits. The samples
become the position-actuator controls that ``mujoco.batch`` applies before every substep, so Python
never runs inside a substep loop.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from glasstwin.recipe.model import AXIS_FIELDS, Robot

if TYPE_CHECKING:
    from glasstwin.scene.geometry import CellGeometry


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

    __slots__ = ("moves", "tag", "end_step")

    def __init__(self, tag: str = "") -> None:
        self.moves: list[tuple[int, float, float, float]] = []  # (actuator, target, v_max, a_max)
        self.tag = tag  # what the segment does, for those who act at its end ("reach": a hand's extension)
        self.end_step = 0  # the substep at which it ends, set by plan_controls

    def move(self, actuator: int, target: float, v_max: float, a_max: float) -> Segment:
        self.moves.append((actuator, float(target), float(v_max), float(a_max)))
        return self


def plan_controls(start: np.ndarray, segments: list[Segment], dt: float) -> np.ndarray:
    """Controls (nstep, nu) that run ``segments`` one after another from the commanded ``start``.

    The controls hold, for each joint j of the ``nu // 2`` driven joints, a position reference in
    column j and a velocity reference (feed-forward for the servo's damping) in column
    ``j + nu // 2``. Every segment is rounded up to whole substeps so that the next starts from rest;
    each segment's ``end_step`` is set to the number of substeps up to its end.
    """
    nj = start.shape[0] // 2
    current = start.astype(np.float64).copy()
    blocks: list[np.ndarray] = []
    steps = 0
    for seg in segments:
        seg.end_step = steps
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
        steps += nstep
        seg.end_step = steps
    if not blocks:
        return np.zeros((0, start.shape[0]))
    return np.concatenate(blocks, axis=0)


def shortest_angle(delta: float) -> float:
    """Wrap an angle difference to [-pi, pi) so the turret takes the short way round."""
    return (delta + math.pi) % (2 * math.pi) - math.pi


def si_limits(robot: Robot, axis: str) -> tuple[float, float]:
    """(cruise speed, acceleration limit) of a robot axis in SI units (rad or m), from the recipe's rule."""
    speed, accel = robot.speed_and_accel(axis)
    scale = math.radians(1.0) if axis == "rotation" else 1e-3
    return speed * scale, accel * scale


def longest_moves(geo: CellGeometry) -> dict[str, float]:
    """The longest move of each axis the layout asks for (rad for rotation, m otherwise); 0 if none."""
    headings = [st.heading_rad - yaw for st in geo.stations for yaw in geo.hand_yaw_rad]
    turn = max((abs(shortest_angle(a - b)) for a in headings for b in headings), default=0.0)
    lift = max((abs(geo.lift_target_m(h, "high") - geo.lift_target_m(h, "low")) for h in range(geo.n_hands)), default=0.0)
    tracks = [st.track_m for st in geo.stations]
    return {
        "rotation": turn,
        "extension": max((st.stroke_m for st in geo.stations), default=0.0),
        "lift": lift,
        "travel": (max(tracks) - min(tracks)) if geo.placement.value == "inline" else 0.0,
    }


def cruise_warnings(robot: Robot, geo: CellGeometry) -> list[str]:
    """One line per axis whose cruise speed no move of the layout reaches (the profile stays triangular).

    A speed sweep on such an axis changes nothing: raise its acceleration, shorten its ramp time,
    or sweep the acceleration with it.
    """
    out = []
    for axis, distance in longest_moves(geo).items():
        if distance <= 0.0:
            continue
        v, a = si_limits(robot, axis)
        if a * (v / a) ** 2 <= distance + 1e-12:
            continue
        speed_field, accel_field = AXIS_FIELDS[axis]
        peak = math.sqrt(a * distance)
        unit, scale = ("deg", math.degrees(1.0)) if axis == "rotation" else ("mm", 1e3)
        source = accel_field if getattr(robot, accel_field) is not None else f"{axis}_ramp_s"
        out.append(
            f"robot.{speed_field} = {getattr(robot, speed_field):g} is never reached: the longest {axis} move "
            f"({distance * scale:.0f} {unit}) peaks at {peak * scale:.0f} {unit}/s with an acceleration of "
            f"{a * scale:.0f} {unit}/s^2 (robot.{source})"
        )
    return out
