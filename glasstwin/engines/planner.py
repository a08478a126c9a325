"""The motion planner: a macro action as joint segments, the home pose and the robot's actuators.

Pure functions of the cell's geometry and the compiled scene: :class:`~glasstwin.engines.physics.PhysicsCell`
turns the segments into per-substep controls (:func:`glasstwin.motion.plan_controls`), and the
calibration plans with them without a cell in physics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from glasstwin.motion import Segment, shortest_angle, si_limits
from glasstwin.recipe.model import MOTION_AXES
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.actions import GET, PUT, ROTATE
from glasstwin.twin.model import CellModel


@dataclass
class Actuators:
    """Actuator indices of the robot's joints and the recipe's speed limits (SI units)."""

    theta: int
    travel: int | None
    lift: list[int]
    extend: list[int]
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)  # joint kind -> (v_max, a_max)


def plan_segments(
    cell: CellModel, act: Actuators, target: np.ndarray, station: int, front: int, kind: int, arg: int
) -> list[Segment]:
    """The motion of one macro action, planned from the commanded ``target`` (updated in place).

    A rotate turns the turret (and moves the track) to put hand ``front`` (the rotate's approach hand,
    :func:`glasstwin.twin.rules.approach_hand`) before a station; a get
    lowers the lift(s), extends, lifts and retracts; a put the reverse. Each segment is planned from
    where the previous one ends, not from where the hand is now: a get that starts with the hand
    already high (its glass lost on the way) must still lift.
    """
    geo = cell.geo
    segs: list[Segment] = []

    def turn(k: int, hand: int) -> None:
        st = geo.stations[k]
        cur = target[act.theta]
        goal = cur + shortest_angle(st.heading_rad - geo.hand_yaw_rad[hand] - cur)
        seg = Segment()
        if abs(goal - cur) > 1e-9:
            seg.move(act.theta, goal, *act.limits["rotation"])
            target[act.theta] = goal
        if cell.kin.on_track and abs(target[act.travel] - st.track_m) > 1e-9:
            seg.move(act.travel, st.track_m, *act.limits["travel"])
            target[act.travel] = st.track_m
        if seg.moves:
            segs.append(seg)

    def lift(hand: int, level: str) -> None:
        value = geo.lift_target_m(hand, level)
        seg = Segment()
        for h in cell.kin.lifted_with(hand):
            if abs(target[act.lift[h]] - value) > 1e-9:
                seg.move(act.lift[h], value, *act.limits["lift"])
                target[act.lift[h]] = value
        if seg.moves:
            segs.append(seg)

    def extend(hand: int, value: float) -> None:
        tag = "reach" if value > 0.0 else "retract"
        segs.append(Segment(tag).move(act.extend[hand], value, *act.limits["extension"]))
        target[act.extend[hand]] = value

    if kind == ROTATE:
        turn(arg, front)
    elif kind in (GET, PUT):
        h = arg
        if cell.kin.turns_to_use(h, front):
            turn(station, h)
        first, second = ("low", "high") if kind == GET else ("high", "low")
        lift(h, first)
        extend(h, geo.stations[station].stroke_m)
        lift(h, second)
        extend(h, 0.0)
    return segs


def set_base_target(cell: CellModel, act: Actuators, target: np.ndarray, station: int, front: int) -> None:
    """Command the base (turret, and track where the robot rides one) to put hand ``front`` before ``station``."""
    target[act.theta] = float(cell.station_heading_rad(np.array([station]), np.array([front]))[0])
    if cell.kin.on_track:
        target[act.travel] = cell.geo.stations[station].track_m


def home_target(cell: CellModel, act: Actuators, nu: int) -> np.ndarray:
    """The commanded pose at an episode start: facing the loader with hand 0, lifts low, hands retracted."""
    target = np.zeros(nu)
    set_base_target(cell, act, target, cell.loader, 0)
    for h in range(cell.H):
        target[act.lift[h]] = cell.geo.lift_target_m(cell.kin.home_level_hand(h), "low")
    return target


def act_index(m: mujoco.MjModel, name: str) -> int:
    return int(m.actuator(name).id)


def actuators_of(scene: CompiledScene) -> Actuators:
    m, rb, H = scene.model, scene.recipe.robot, scene.recipe.robot.arms
    act = {m.actuator(i).name: i for i in range(m.nu)}
    return Actuators(
        theta=act["theta"],
        travel=act.get("travel"),
        lift=[act[f"hand{h}_lift"] for h in range(H)],
        extend=[act[f"hand{h}_extend"] for h in range(H)],
        limits={axis: si_limits(rb, axis) for axis in MOTION_AXES},
    )
