"""The robot types (glasstwin.scene.kinematics): what each says, and that the geometry, the model and the planner do it."""

import numpy as np
import pytest
from conftest import LAYOUTS, ROOT

from glasstwin.engines.calibration import Calibration
from glasstwin.engines.planner import actuators_of, home_target, plan_segments
from glasstwin.engines.timed import TimedCell
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.kinematics import OneHand, OpposedHands, RobotKinematics, StackedHands, robot_kinematics
from glasstwin.scene.loading import load_recipe
from glasstwin.twin.actions import GET, PUT
from glasstwin.twin.model import CellModel

TYPES = {"basic": OneHand, "extension": StackedHands, "two_step_cluster": OpposedHands, "inline": StackedHands}


def _cell(layout: str) -> CellModel:
    """One cell on the timed engine with the planner's durations (no calibration to measure)."""
    scene = compile_recipe(load_recipe(ROOT / "layouts" / f"{layout}.yaml"))
    return TimedCell(scene, 1, calibration=Calibration.from_planner(scene), log_events=False)


def test_every_robot_type_is_shipped_in_a_layout():
    """A new type needs a shipped layout that runs it, so that the regression and engine tests cover it."""
    shipped = {type(robot_kinematics(load_recipe(p))) for p in LAYOUTS}
    assert set(RobotKinematics.__subclasses__()) <= shipped


@pytest.mark.parametrize("layout", sorted(TYPES))
def test_the_geometry_places_the_hands_the_type_says(layout):
    cell = _cell(layout)
    kin = cell.kin
    assert type(kin) is TYPES[layout]
    assert kin.on_track == (layout == "inline")
    assert cell.geo.hand_yaw_rad == list(kin.hand_yaw_rad)
    assert np.allclose(np.diff(cell.geo.hand_base_z_m), np.diff(kin.hand_z_offset_m))
    assert kin.n_hands == cell.H


@pytest.mark.parametrize("layout", ["extension", "two_step_cluster"])
@pytest.mark.parametrize("kind", [GET, PUT])
def test_a_get_or_put_by_the_back_hand_moves_what_the_type_says(layout, kind):
    """Hand 1 acts at a chamber with hand 0 in front: stacked hands lift both lifts and do not turn; opposed
    hands turn half a turn first and lift only hand 1's. The model then leaves the lift codes and the front
    the planner commanded."""
    cell = _cell(layout)
    act = actuators_of(cell.scene)
    target = home_target(cell, act, cell.scene.model.nu)
    k = 1  # the first process chamber
    segs = plan_segments(cell, act, target, k, 0, kind, 1)
    moved = {j for seg in segs for j, *_ in seg.moves}
    turned = act.theta in moved
    assert turned == isinstance(cell.kin, OpposedHands)
    lifts = {h for h in range(cell.H) if act.lift[h] in moved}
    assert lifts == set(cell.kin.lifted_with(1))
    assert cell.kin.front_after_use(np.array([1]), np.array([0]))[0] == (1 if turned else 0)
    # The model's lift state after the same action: the lifts the type moves stand at hand 1's level.
    cell.reset(seed=0)
    cell.station[0] = k
    before = cell.lift_code[0].copy()
    cell._finish(np.array([0]), np.array([kind]), np.array([1]))
    level = cell.lift_level_code[1, int(kind == GET)]
    for h in range(cell.H):
        assert cell.lift_code[0, h] == (level if h in cell.kin.lifted_with(1) else before[h])
    assert cell.front[0] == (1 if turned else 0)
