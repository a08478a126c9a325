"""The scripted dispatchers' schedules: what each rule does that the others do not.

On the timed engine with the planner's durations (the figures in docs/benchmarks.md come from the
measured calibration and physics), so that these pin the rules, not the timing.
"""

import pytest

from glasstwin.metrics.bound import compute_bound
from glasstwin.policies import get_policy, scripted_for
from glasstwin.recipe.loading import load_recipe
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.twin.calibration import Calibration
from glasstwin.twin.engines.timed import TimedCell
from tests.conftest import ROOT


def _run(layout: str, name: str, hours: float = 1.0) -> tuple[dict, TimedCell]:
    scene = compile_recipe(load_recipe(ROOT / "layouts" / f"{layout}.yaml"))
    cell = TimedCell(scene, 1, calibration=Calibration.from_planner(scene))
    k = run_policy(scene, get_policy(name), hours, cell=cell)["kpis"]
    assert k["lost"] == 0 and k["throughput_per_h"] <= compute_bound(scene)["bound_per_h"] * 1.005, (name, k)
    return k, cell


@pytest.mark.parametrize("layout", ["extension", "two_step_cluster"])
def test_fetch_ahead_fetches_the_next_glass_before_unloading_and_beats_swap(layout):
    """After the last process step's swap, fetch-ahead gets at the loader before it puts at the unloader
    (swap the other way round), and so delivers more: on stacked hands (``extension``) the chamber's get
    starts from its own hand's lift level, on opposed hands (``two_step_cluster``) with that hand in front."""
    seen = {}
    for name in ("swap", "fetch-ahead"):
        k, cell = _run(layout, name)
        moves = [(e["event"], e["chamber"]) for e in cell.events[0] if e["event"] in ("get_end", "put_end")]
        # What follows each put at the unloader after the first: was the loader's get just before it?
        before_uld = [moves[i - 1] for i, m in enumerate(moves) if m == ("put_end", "ULD") and i > 0]
        seen[name] = (k["throughput_per_h"], sum(m == ("get_end", "LD") for m in before_uld) / len(before_uld))
    assert seen["fetch-ahead"][1] > 0.9 and seen["swap"][1] < 0.1, seen
    assert seen["fetch-ahead"][0] > 1.02 * seen["swap"][0], seen


def test_fetch_ahead_turns_the_opposed_hands_less_than_swap():
    """On ``two_step_cluster`` (hands 180 degrees apart) a get or put by the hand at the back turns the
    turret half a turn first: swap pays four per glass, fetch-ahead three."""
    per_glass = {}
    for name in ("swap", "fetch-ahead"):
        k, cell = _run("two_step_cluster", name)
        hands = [e["hand"] for e in cell.events[0] if e["event"] in ("get_end", "put_end")]
        per_glass[name] = sum(a != b for a, b in zip(hands, hands[1:], strict=False)) / k["delivered"]
    assert per_glass["fetch-ahead"] < per_glass["swap"] - 0.5, per_glass


def test_the_two_hand_rules_are_left_out_on_one_hand():
    """On one hand swap and fetch-ahead are the backward sequence: reports list them only with two hands."""
    assert "swap" not in scripted_for(1) and "fetch-ahead" not in scripted_for(1) and "backward" in scripted_for(1)
    assert {"swap", "fetch-ahead"} <= set(scripted_for(2))
