"""The steady bound (``runs/steady.py``, ``bound --steady``): no schedule keeps a faster cycle, or delivers more.

The bound claims that no lossless schedule of a deterministic cell keeps a faster steady cycle than the best cycle
of its merged state graph, and that none delivers more from the empty cell by T than ``rate * T + h(empty)``.
These tests try to break both claims with every scripted rule and random policies on the same timed cell, and
hold the bound to the best schedule the search finds (``runs/optimum.py``), which is a schedule the cell runs.
The motions take the planner's durations (``Calibration.from_planner``), so no physics runs.
"""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.errors import GlasstwinError
from glasstwin.policies import get_policy, scripted_for
from glasstwin.runs.optimum import best_schedule
from glasstwin.runs.simulate import run_policy
from glasstwin.runs.steady import build_graph, schedule_to, steady_bound
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from tests.conftest import ROOT
from tests.test_bound import GENERATED

HORIZON_S = 1800.0


def _run(scene, cal, policy, horizon_s: float) -> dict:
    cell = TimedCell(scene, 1, calibration=cal)
    return run_policy(scene, policy, horizon_s / 3600.0, cell=cell)["kpis"]


def _most_by(found: dict, horizon_s: float) -> int:
    return int(np.floor(found["per_h"] / 3600.0 * horizon_s + found["head_start_glasses"] + 1e-6))


# Cells whose graph closes in seconds: a residency limit, one hand with one chamber, two stacked hands with two
# steps, the basic cell (larger generated cells take minutes: 70,000 to 300,000 states and more).
CASES = [(ROOT / f"layouts/{n}.yaml").read_text() for n in ("residency", "basic")] + [GENERATED[0], GENERATED[6]]


@pytest.mark.parametrize("text", CASES, ids=["residency", "basic", *(t.split("\n")[0][6:] for t in (GENERATED[0], GENERATED[6]))])
def test_no_policy_delivers_more_than_the_steady_bound_nor_keeps_a_faster_cycle(text):
    scene = compile_recipe(parse_recipe_text(text)[0])
    cal = Calibration.from_planner(scene)
    found = steady_bound(scene, calibration=cal, horizon_s=HORIZON_S)
    rules = [get_policy(n) for n in scripted_for(scene.recipe.robot.arms)]
    checked = 0
    for policy in [*rules, *(get_policy("random", seed=s) for s in range(3))]:
        k = _run(scene, cal, policy, HORIZON_S)
        if k["lost"] == 0:  # the bound is over lossless schedules
            assert k["delivered"] <= found["most_delivered"], policy
            checked += 1
    assert checked >= len(rules)
    # The best schedule the search finds is one the cell runs: no more in 600 s than the bound allows from the
    # empty cell, and its steady cycle no faster than the bound's.
    best = best_schedule(scene, 600.0, calibration=cal)
    assert best["delivered"] <= _most_by(found, 600.0)
    assert best["cycle_s"] >= found["cycle_s"] * (1 - 1e-9)


def _replays_at_its_rate(scene, cal, found: dict) -> None:
    """The schedule to the bound's cycle and round it replays on a fresh cell, valid at every step, at the cycle's
    rate and losing nothing."""
    plan = found["schedule"]
    cell = TimedCell(scene, 1, calibration=cal, log_events=False)
    cell.reset(seed=0)
    laps = []
    for a in plan["to_loop"] + plan["loop"] * 6:
        assert not cell.step(np.array([a])).invalid[0]
        laps.append((float(cell.time[0]), int(cell.counters.delivered[0])))
    n = len(plan["loop"])
    (t0, d0), (t1, d1) = laps[-1 - n], laps[-1]
    assert d1 - d0 == found["loop_glasses"] and t1 - t0 == pytest.approx(found["loop_s"], rel=1e-9)
    assert cell.counters.entered[0] == cell.counters.delivered[0] + cell.inside_count()[0]  # nothing lost


def test_on_residency_the_bound_is_met_by_a_cycle_the_cell_runs():
    """Residency's graph closes on its best cycle through exact states, which the cell runs at the bound's rate."""
    scene = compile_recipe(load_recipe(ROOT / "layouts/residency.yaml"))
    cal = Calibration.from_planner(scene)
    found = steady_bound(scene, calibration=cal)
    assert found["exact"], found
    assert found["loop_s"] / found["loop_glasses"] == pytest.approx(found["cycle_s"], rel=1e-9)
    _replays_at_its_rate(scene, cal, found)


@pytest.mark.parametrize("name", ["extension", "basic"])
def test_refined_the_bound_is_within_its_tolerance_of_a_cycle_the_cell_runs(name):
    """Where a chamber is the bottleneck the merged graph's best cycle gains process time at every lap (extension:
    far below the ceiling's cycle). Refined, the bound is a tolerance from a cycle the graph found, which replays;
    it still holds against every rule, random policies and the best schedule the search finds."""
    from glasstwin.runs.steady_refine import TOLERANCE

    scene = compile_recipe(load_recipe(ROOT / f"layouts/{name}.yaml"))
    cal = Calibration.from_planner(scene)
    loose = steady_bound(scene, calibration=cal, horizon_s=HORIZON_S)
    found = steady_bound(scene, calibration=cal, horizon_s=HORIZON_S, refine_tolerance=TOLERANCE)
    ref = found["refined"]
    assert ref["known_from"] == "a cycle of the graph" and ref["split_edges"] > 0
    assert found["cycle_s"] == pytest.approx(ref["known_cycle_s"] / (1 + TOLERANCE), rel=1e-9)
    assert found["cycle_s"] > loose["cycle_s"] and found["most_delivered"] < loose["most_delivered"]
    _replays_at_its_rate(scene, cal, found)
    for policy in [*(get_policy(n) for n in scripted_for(scene.recipe.robot.arms)), get_policy("random", seed=0)]:
        k = _run(scene, cal, policy, HORIZON_S)
        assert k["lost"] > 0 or k["delivered"] <= found["most_delivered"], policy
    best = best_schedule(scene, 600.0, calibration=cal)
    assert best["cycle_s"] >= found["cycle_s"] and best["delivered"] <= _most_by(found, 600.0)


def test_every_node_of_the_graph_is_a_state_the_cell_reaches():
    """A node's first edges from the empty cell are a schedule: replayed, they reach a state whose every action
    delivers and takes what the node's edges say."""
    scene = compile_recipe(parse_recipe_text(GENERATED[6])[0])
    cal = Calibration.from_planner(scene)
    graph = build_graph(scene, cal)
    assert graph.closed and graph.exact.any() and not graph.exact.all()
    for node in np.linspace(0, graph.nodes - 1, 7).astype(int):
        edges = np.flatnonzero(graph.source == node)
        assert len(edges) > 0
        for e in edges:
            cell = TimedCell(scene, 1, calibration=cal, log_events=False)
            cell.reset(seed=0)
            for a in schedule_to(graph, int(node)):
                assert not cell.step(np.array([a])).invalid[0]
            t0, d0 = float(cell.time[0]), int(cell.counters.delivered[0])
            assert not cell.step(np.array([graph.action[e]])).invalid[0]
            assert cell.counters.delivered[0] - d0 == graph.glasses[e]
            assert cell.time[0] - t0 == pytest.approx(graph.seconds[e], abs=1e-9)


def test_bound_steady_reports_the_bound_and_refuses_what_it_cannot_prove_with_exit_2():
    runner = CliRunner()
    res = runner.invoke(app, ["bound", str(ROOT / "layouts/residency.yaml"), "--engine", "timed", "--steady", "--json"])
    assert res.exit_code == 0, res.output
    steady = json.loads(res.stdout)["steady"]
    assert steady["exact"] and steady["most_delivered"] > 0 and 0 < steady["fraction_of_ceiling"] <= 1.0
    res = runner.invoke(app, ["bound", str(ROOT / "layouts/residency.yaml"), "--engine", "timed", "--steady"])
    assert res.exit_code == 0 and "no lossless schedule keeps a cycle faster" in res.output
    # Refined from a cycle slower than the cell's best, it finds the best and says so.
    args = ["bound", str(ROOT / "layouts/basic.yaml"), "--engine", "timed", "--steady", "--refine", "--refine-from-s", "21"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0 and "the fastest cycle known (a cycle of the graph)" in " ".join(res.output.split()), res.output
    for args, words in [
        (["layouts/faults.yaml", "--steady"], "mtbf_h"),
        (["layouts/residency.yaml", "--steady", "--max-states", "1000"], "before it closed"),
        (["layouts/residency.yaml", "--steady", "--search-s", "60"], "--steady goes alone"),
        (["layouts/residency.yaml", "--near-s", "1"], "--near-s and --refine go with --steady"),
        (["layouts/residency.yaml", "--refine"], "--near-s and --refine go with --steady"),
        (["layouts/residency.yaml", "--steady", "--refine-from-s", "60"], "--refine-from-s goes with --refine"),
    ]:
        res = runner.invoke(app, ["bound", str(ROOT / args[0]), "--engine", "timed", *args[1:]])
        assert res.exit_code == 2, (args, res.output)
        assert words in res.output and "Traceback" not in res.output


def test_a_fixed_arrival_schedule_is_refused():
    text = GENERATED[6].replace("input_interval_s: 15", "arrivals_per_h: 240")
    scene = compile_recipe(parse_recipe_text(text)[0])
    with pytest.raises(GlasstwinError, match="arrivals_per_h"):
        steady_bound(scene, calibration=Calibration.from_planner(scene))
