"""The scripted dispatchers' schedules: what each rule does that the others do not.

On the timed engine with the planner's durations (the figures in docs/benchmarks.md come from the
measured calibration and physics), so that these pin the rules, not the timing.
"""

import numpy as np

from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.metrics.bound import compute_bound
from glasstwin.policies import get_policy, scripted_for
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe
from tests.conftest import ROOT


def _run(layout: str, name: str, hours: float = 1.0) -> tuple[dict, TimedCell]:
    scene = compile_recipe(load_recipe(ROOT / "layouts" / f"{layout}.yaml"))
    cell = TimedCell(scene, 1, calibration=Calibration.from_planner(scene))
    k = run_policy(scene, get_policy(name), hours, cell=cell)["kpis"]
    assert k["lost"] == 0 and k["throughput_per_h"] <= compute_bound(scene)["bound_per_h"] * 1.005, (name, k)
    return k, cell


def test_fetch_ahead_fetches_the_next_glass_before_unloading_and_beats_swap():
    """After the last process step's swap, fetch-ahead gets at the loader before it puts at the unloader
    (swap the other way round), and so delivers more on stacked hands (``extension``): the chamber's get
    starts from its own hand's lift level. (On opposed hands the order once saved a half turn; the rotate's
    approach hand saves it for every policy now, next test.)"""
    seen = {}
    for name in ("swap", "fetch-ahead"):
        k, cell = _run("extension", name)
        moves = [(e["event"], e["chamber"]) for e in cell.events[0] if e["event"] in ("get_end", "put_end")]
        # What follows each put at the unloader after the first: was the loader's get just before it?
        before_uld = [moves[i - 1] for i, m in enumerate(moves) if m == ("put_end", "ULD") and i > 0]
        seen[name] = (k["throughput_per_h"], sum(m == ("get_end", "LD") for m in before_uld) / len(before_uld))
    assert seen["fetch-ahead"][1] > 0.9 and seen["swap"][1] < 0.1, seen
    assert seen["fetch-ahead"][0] > 1.02 * seen["swap"][0], seen


def test_an_opposed_robot_turns_half_a_turn_only_inside_a_swap():
    """On ``two_step_cluster`` (hands 180 degrees apart) a get or put by the hand at the back turns the
    turret half a turn first. A swap at a chamber needs one (the get by one hand, the put by the other);
    every other get and put finds its hand in front, since a rotate brings the hand that acts first
    (``rules.approach_hand``). Before that rule swap paid four half turns per glass and fetch-ahead three,
    and swap delivered 89 % of the ceiling; now both pay the two swaps' and swap is at the ceiling."""
    for name in ("swap", "fetch-ahead"):
        k, cell = _run("two_step_cluster", name)
        front, half_turns = 0, 0
        for e in cell.events[0]:
            if e["event"] == "rotate_start":
                front = e["hand"]  # the hand the rotate brings before the station
            elif e["event"] in ("get_start", "put_start"):
                half_turns += e["hand"] != front
                front = e["hand"]
        assert half_turns / k["delivered"] < 2.1, (name, half_turns, k["delivered"])
        if name == "swap":
            assert k["throughput_per_h"] > 0.98 * compute_bound(cell.scene)["bound_per_h"], k


def test_the_two_hand_rules_are_left_out_on_one_hand():
    """On one hand swap and fetch-ahead are the backward sequence: reports list them only with two hands."""
    assert "swap" not in scripted_for(1) and "fetch-ahead" not in scripted_for(1) and "backward" in scripted_for(1)
    assert {"swap", "fetch-ahead"} <= set(scripted_for(2))


def _cell_holding(
    hands: list[int], chambers: list[int], steps: dict[int, int], layout: str = "faults", station: int | None = None
) -> TimedCell:
    """A cell of ``layout`` (``faults``: LD, CLN, DEP1, DEP2, ULD) with the robot at the loader (or
    ``station``), the given glass on the hands and stations (-1: none), and each glass's route steps done."""
    scene = compile_recipe(load_recipe(ROOT / "layouts" / f"{layout}.yaml"))
    cell = TimedCell(scene, 1, calibration=Calibration.from_planner(scene))
    cell.reset(seed=0)
    cell.station[0] = cell.loader if station is None else station
    cell.hand_glass[0] = hands
    cell.chamber_glass[0] = chambers
    cell.proc_end[0] = np.inf  # every glass on a chamber has finished there
    for g, s in steps.items():
        cell.glass_steps[0, g] = s
    return cell


def test_the_interlock_forbids_a_get_that_would_strand_the_robot():
    """The state a brain reached on ``faults`` by copying swap: hand 1 holds a glass for the deposition step,
    both deposition chambers and the cleaner are full, a new glass waits at the loader. Taking it left both
    hands full with nowhere to put either glass; the cell then stood still to the end of the run. The mask
    now forbids that get, for every policy."""
    from glasstwin.twin import rules

    steps = {0: 2, 1: 1, 2: 0, 4: 2, 5: 1}  # DEP1: 0, DEP2: 4 done; CLN: 1 cleaned; LD: 2 new; hand 1: 5 cleaned
    cell = _cell_holding([-1, 5], [2, 1, 0, 4, -1], steps)
    A = cell.actions
    assert rules.get_strands(cell)[0, 0] and not rules.stranded(cell)[0]
    assert not cell.valid_mask()[0, A.get(0)] and cell.valid_mask()[0, A.wait]
    for name in ("swap", "fetch-ahead", "least-slack"):
        assert get_policy(name)(cell, 0) != A.get(0), name
    # With DEP2 empty the same get is allowed: hand 1's glass has a place.
    safe = _cell_holding([-1, 5], [2, 1, 0, -1, -1], steps)
    assert not rules.get_strands(safe)[0, 0] and safe.valid_mask()[0, A.get(0)]
    # What stranded means: both hands full, every station they need full.
    stuck = _cell_holding([2, 5], [3, 1, 0, 4, -1], {**steps, 3: 0})
    assert rules.stranded(stuck)[0]


def test_least_slack_takes_a_coated_glass_with_its_last_hand_while_the_bakes_are_cleaning():
    """On ``fab_mix`` (LD, COAT with a 10 s limit, BAKE1, BAKE2, ULD): hand 1 holds a coated glass, both bakes
    are empty but cleaning, and COAT has finished the next glass. Taking it fills the last hand, yet the
    robot is not stranded: the cleanings end by themselves and each glass then has a bake. A least-slack that
    fills its last hand only where a held glass can be put down at once waits for the cleaning and lets the
    coated glass pass its limit (39 glasses over 5 seeds x 2 h, against 5)."""
    cell = _cell_holding([-1, 5], [-1, 3, -1, -1, -1], {3: 1, 5: 1}, layout="fab_mix", station=1)
    cell.ready_since[0, 1] = cell.time[0]
    cell.clean_end[0, 2:4] = cell.time[0] + 30.0
    A = cell.actions
    assert np.isfinite(cell.slack_s()[0, 1]) and cell.valid_mask()[0, A.get(0)]
    assert get_policy("least-slack")(cell, 0) == A.get(0)


def test_least_slack_does_not_rescue_a_glass_whose_get_would_strand_the_robot():
    """On ``residency`` (one hand; LD, COAT with a residency limit, BAKE, ULD): a coated glass waits at its
    limit in COAT while BAKE holds a baked glass. Taking the coated glass would leave the one hand full with
    BAKE full, so the mask forbids that get; least-slack must not wait before COAT for it, but empty BAKE."""
    cell = _cell_holding([-1], [-1, 0, 1, -1], {0: 1, 1: 2}, layout="residency", station=1)
    cell.ready_since[0, 1] = cell.ready_since[0, 2] = 0.0
    A = cell.actions
    assert np.isfinite(cell.slack_s()[0, 1]) and not cell.valid_mask()[0, A.get(0)]
    assert get_policy("least-slack")(cell, 0) == A.rotate(2)
