"""How a type of robot works its hands: one object per type, which every module that needs to know asks.

The transfer robots of the twin differ in how a hand is brought to a station, switched and lifted:

- **one hand** (:class:`OneHand`): nothing to switch.
- **two stacked hands** (:class:`StackedHands`), one above the other on one lift column: a get or a put by
  either hand moves the column, so both lifts follow it; both face the same way, so a rotate never changes
  the hand in front.
- **two opposed hands** (:class:`OpposedHands`), 180 degrees apart on the turret, each on its own lift: the
  hand in front is the one that acts; a get or a put by the other turns half a turn first, and a rotate
  chooses which hand it brings before the station (:func:`glasstwin.twin.rules.approach_hand`).
- **any of them on a linear track** (inline placement, ``on_track``): the turret also travels to the station.

The geometry (hand directions and heights), the cell model's lift and front state, the rules' approach hand,
the motion planner, the calibration's motion keys and the ceiling's motion floors read this object; none of
them branches on the hand layout. A new robot type (three hands, a SCARA arm) is a subclass here and a line
in :func:`robot_kinematics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

from glasstwin.recipe import HandLayout, Placement, Recipe

MM = 1e-3


@dataclass(frozen=True)
class RobotKinematics:
    """A robot type: its hands' directions and heights, and how a get, a put or a rotate changes them.

    ``hand_yaw_rad[h]``: hand h's direction on the turret (0 is hand 0's). ``hand_z_offset_m[h]``: hand h's pad
    tops above hand 0's at the same lift value. ``on_track``: the turret rides a linear track.
    """

    hand_yaw_rad: tuple[float, ...]
    hand_z_offset_m: tuple[float, ...]
    on_track: bool
    name: ClassVar[str] = ""
    rotate_picks_hand: ClassVar[bool] = False  # a rotate may bring another hand before the station than the front one

    @property
    def n_hands(self) -> int:
        return len(self.hand_yaw_rad)

    def lifted_with(self, hand: int) -> tuple[int, ...]:
        """The hands whose lifts move when ``hand`` gets or puts (each lift follows its own hand by default)."""
        return (hand,)

    def home_level_hand(self, hand: int) -> int:
        """The hand whose 'low' level hand ``hand``'s lift stands at in the home pose."""
        return hand

    def turns_to_use(self, hand: int, front: int) -> bool:
        """Whether a get or a put by ``hand`` turns the turret first, with hand ``front`` before the station."""
        return False

    def front_after_use(self, hand: np.ndarray, front: np.ndarray) -> np.ndarray:
        """The hand in front after a get or a put by ``hand`` (arrays over cells): it stays by default."""
        return np.asarray(front)

    def fronts_after_use(self, hand: int) -> tuple[int, ...]:
        """Every hand that may be in front after ``hand`` has got or put (any, where it does not change it)."""
        return tuple(range(self.n_hands))

    @cached_property
    def lift_moves(self) -> np.ndarray:
        """(H, H) ``[h, j]``: lift j moves when hand h gets or puts."""
        H = self.n_hands
        return np.array([[j in self.lifted_with(h) for j in range(H)] for h in range(H)])


@dataclass(frozen=True)
class OneHand(RobotKinematics):
    name: ClassVar[str] = "one hand"


@dataclass(frozen=True)
class StackedHands(RobotKinematics):
    name: ClassVar[str] = "stacked hands"

    def lifted_with(self, hand: int) -> tuple[int, ...]:
        return tuple(range(self.n_hands))  # one column carries every hand

    def home_level_hand(self, hand: int) -> int:
        return 0  # the column stands where hand 0 reaches under a glass


@dataclass(frozen=True)
class OpposedHands(RobotKinematics):
    name: ClassVar[str] = "opposed hands"
    rotate_picks_hand: ClassVar[bool] = True

    def turns_to_use(self, hand: int, front: int) -> bool:
        return hand != front

    def front_after_use(self, hand: np.ndarray, front: np.ndarray) -> np.ndarray:
        return np.asarray(hand)

    def fronts_after_use(self, hand: int) -> tuple[int, ...]:
        return (hand,)


def robot_kinematics(recipe: Recipe) -> RobotKinematics:
    """The kinematics of the recipe's robot: by its number and layout of hands, on a track where placed inline."""
    rb = recipe.robot
    on_track = recipe.placement is Placement.inline
    if rb.arms == 1:
        return OneHand((0.0,), (0.0,), on_track)
    if rb.hands is HandLayout.opposed:
        return OpposedHands((0.0, math.pi), (0.0, 0.0), on_track)
    return StackedHands((0.0, 0.0), (0.0, rb.stack_pitch_mm * MM), on_track)
