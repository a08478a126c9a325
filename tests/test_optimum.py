"""The best-schedule search (``runs/optimum.py``): no policy delivers sooner, and it never beats the ceiling.

The search claims the earliest time at which any lossless schedule delivers each glass. These tests try
to break the claim from both sides: every scripted policy and random policies, run on the same timed
cell, must never deliver their d-th glass before it; and its steady cycle must never be shorter than
the ceiling's, which holds for every policy (``tests/test_bound.py``). The motions take the planner's
durations here (``Calibration.from_planner``), as in the ceiling's own tests, so no physics runs.
"""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.errors import GlasstwinError
from glasstwin.metrics.bound import compute_bound
from glasstwin.policies import get_policy, scripted_for
from glasstwin.runs.most import most_deliveries
from glasstwin.runs.optimum import best_schedule
from glasstwin.runs.reach import DeliveryBound
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from glasstwin.twin.variability import chamber_randomness
from tests.conftest import ROOT
from tests.test_bound import GENERATED

# Deterministic shipped layouts the search covers in seconds over its horizon (s): one hand, two
# stacked hands, one-hand residency limit.
SHIPPED = {"basic": 400.0, "inline": 600.0, "residency": 600.0, "extension": 600.0}


def _delivery_times(scene, calibration, policy, horizon_s: float) -> np.ndarray:
    cell = TimedCell(scene, 1, calibration=calibration)
    res = run_policy(scene, policy, horizon_s / 3600.0, cell=cell)
    return np.array([e["t"] for e in res["events"] if e["event"] == "delivered"])


_SEARCHED: dict[tuple[str, float], tuple] = {}


def _searched_scene(scene, horizon_s: float) -> tuple:
    """The planner calibration of a cell and its full search, once per cell and horizon (several tests read them)."""
    key = (scene.recipe.name, horizon_s)
    if key not in _SEARCHED:
        cal = Calibration.from_planner(scene)
        _SEARCHED[key] = (cal, best_schedule(scene, horizon_s, calibration=cal))
    return _SEARCHED[key]


def _check(scene, horizon_s: float) -> dict:
    cal, best = _searched_scene(scene, horizon_s)
    earliest = np.array(best["delivery_s"])
    assert best["delivered"] == len(earliest) >= 3, scene.recipe.name
    assert (np.diff(earliest) >= 0).all()
    # The schedule it returns is real: replayed with the log on, it delivers that many, losing none.
    assert best["kpis"]["delivered"] == best["delivered"] and best["kpis"]["lost"] == 0
    policies = [(n, get_policy(n)) for n in scripted_for(scene.recipe.robot.arms)]
    policies += [(f"random{s}", get_policy("random", seed=s)) for s in (1, 2, 3)]
    for name, policy in policies:
        times = _delivery_times(scene, cal, policy, horizon_s)
        n = min(len(times), len(earliest))
        sooner = np.flatnonzero(times[:n] < earliest[:n] - 1e-6)
        assert len(sooner) == 0, (scene.recipe.name, name, sooner[:3], times[sooner[:3]], earliest[sooner[:3]])
        assert (times <= horizon_s).sum() <= best["delivered"], (scene.recipe.name, name)
    # The ceiling is a long-run rate. A short horizon on a cell that cleans may end before the next
    # cleaning, and then its second half runs faster than the long run allows (on the cleaned cell
    # below: 32.3 s per glass over 400 s, 35.9 s over 1500 s, against a ceiling of 34.3 s).
    if not chamber_randomness(scene.recipe).cleans:
        ceiling_s = compute_bound(scene)["cycle_time_s"]
        assert best["cycle_s"] >= ceiling_s * (1 - 1e-9), (scene.recipe.name, best["cycle_s"], ceiling_s)
    return best


@pytest.mark.parametrize("name", SHIPPED)
def test_no_policy_delivers_sooner_than_the_best_schedule_on_shipped_layouts(name):
    scene = compile_recipe(load_recipe(ROOT / f"layouts/{name}.yaml"))
    best = _check(scene, SHIPPED[name])
    if name == "basic":  # input-bound: one glass per input interval, the ceiling itself
        assert best["cycle_s"] == pytest.approx(20.0, abs=1e-6)
    if name == "inline":
        # The ceiling (34.87 s) leaves out the hand switches and the moves between the rows: the best
        # schedule is fetch-ahead's tour (docs/bound.md), well above the ceiling's cycle.
        times = _delivery_times(scene, Calibration.from_planner(scene), get_policy("fetch-ahead"), SHIPPED[name])
        assert best["cycle_s"] == pytest.approx(np.diff(times)[-4:].mean(), rel=1e-3)
        assert best["cycle_s"] > compute_bound(scene)["cycle_time_s"] * 1.1


# Generated cells of the ceiling's tests (one and two hands, stacked and opposed, parallel chambers),
# each over a horizon the search covers in seconds.
GENERATED_HORIZONS_S = {0: 400.0, 2: 400.0, 5: 400.0, 6: 220.0}


def _one_hand_cleaned(name: str, chambers: list[str]) -> str:
    """A one-hand cell fed every 15 s whose process chambers (one step, 30 s each) are cleaned."""
    lines = [f"  - {{name: P{i + 1}, role: process, step: 1, process_time_s: 30, {c}}}" for i, c in enumerate(chambers)]
    return "\n".join(
        [f"name: {name}", "line: {input_interval_s: 15}", "robot: {arms: 1}", "chambers:", "  - {name: LD, role: loader}"]
        + lines
        + ["  - {name: ULD, role: unloader}", ""]
    )


# Two chambers cleaned after every 2nd and 3rd glass: a chamber whose cleaning has ended must count as
# free (the search once let a chamber still cleaning dominate it, and its best schedule delivered 10
# glasses in 400 s where every scripted rule delivers 12).
CLEANED = _one_hand_cleaned("gen_cleaned", ["clean_every: 2, clean_time_s: 40", "clean_every: 3, clean_time_s: 40"])
CASES = [(GENERATED[i], h) for i, h in GENERATED_HORIZONS_S.items()] + [(CLEANED, 400.0)]
CLEANED_EACH = _one_hand_cleaned("gen_cleaned_each", ["clean_every: 1, clean_time_s: 20"])


def test_the_ceiling_counts_a_cleaning_during_the_robots_trip_once():
    """A one-hand robot takes the glass to the unloader and fetches the next while the chamber is cleaned.

    The ceiling once added the whole cleaning to that trip (72.06 s per glass here); the best schedule
    runs 58.28 s, which is what the ceiling gives now that the trip and the cleaning overlap.
    """
    scene = compile_recipe(parse_recipe_text(CLEANED_EACH)[0])
    best = best_schedule(scene, 1200.0, calibration=Calibration.from_planner(scene))
    gaps = np.diff(best["delivery_s"])[-6:]
    assert np.allclose(gaps, gaps[0], atol=1e-6)  # a steady cycle, not a short window's
    ceiling_s = compute_bound(scene)["cycle_time_s"]
    assert ceiling_s * (1 - 1e-9) <= best["cycle_s"] <= ceiling_s * 1.001


@pytest.mark.parametrize(("text", "horizon_s"), CASES, ids=[t.split("\n")[0][6:] for t, _ in CASES])
def test_no_policy_delivers_sooner_than_the_best_schedule_on_generated_layouts(text, horizon_s):
    _check(compile_recipe(parse_recipe_text(text)[0]), horizon_s)


@pytest.mark.parametrize(
    ("layout", "field"), [("faults", "mtbf_h"), ("fab_mix", "process_time_cv"), ("extension_variable", "process_time_cv")]
)
def test_the_search_refuses_a_cell_with_randomness(layout, field):
    scene = compile_recipe(load_recipe(ROOT / f"layouts/{layout}.yaml"))
    with pytest.raises(GlasstwinError, match=field):
        best_schedule(scene, 100.0, calibration=Calibration.from_planner(scene))


def test_a_horizon_too_short_for_a_cycle_is_a_clear_error():
    scene = compile_recipe(load_recipe(ROOT / "layouts/basic.yaml"))  # the first glass at 11 s, the next at 31 s
    with pytest.raises(GlasstwinError, match="longer horizon"):
        best_schedule(scene, 20.0, calibration=Calibration.from_planner(scene))


def test_bound_search_reports_the_best_schedule_and_refuses_randomness_with_exit_2():
    runner = CliRunner()
    res = runner.invoke(app, ["bound", str(ROOT / "layouts/basic.yaml"), "--engine", "timed", "--search-s", "200", "--json"])
    assert res.exit_code == 0, res.output
    best = json.loads(res.stdout)["best_schedule"]
    assert best["engine"] == "timed" and best["delivered"] >= 9
    assert best["fraction_of_ceiling"] == pytest.approx(1.0, abs=1e-6)
    assert best["one_cycle"] and all(isinstance(a, str) for a in best["one_cycle"])
    res = runner.invoke(app, ["bound", str(ROOT / "layouts/faults.yaml"), "--engine", "timed", "--search-s", "60"])
    assert res.exit_code == 2
    assert "mtbf_h" in res.output and "Traceback" not in res.output


def test_the_search_accounts_for_every_cell_state_array():
    """A state array the search neither compares nor sets aside would let it merge states that differ: every
    declared array is read (by the search's core or by its behaviour's search terms) or set aside with a reason."""
    import numpy as np

    from glasstwin.runs import optimum
    from glasstwin.twin.state import READ, StateArray

    scene = compile_recipe(load_recipe(ROOT / "layouts/extension.yaml"))
    cell = TimedCell(scene, 1, calibration=Calibration.from_planner(scene), log_events=False)
    assert optimum.unread_state(cell) == []
    assert all(a.search == READ or a.why for a in cell.state_arrays)
    # A core array nobody reads is refused.
    cell.state_arrays = (*cell.state_arrays, StateArray("new_clock", (), np.float64, 0.0, READ))
    assert optimum.unread_state(cell) == ["new_clock"]


def test_a_steady_cycle_is_a_state_that_repeats_and_a_short_window_is_a_transient():
    """The search calls a rate steady only where its schedule comes back to a state it was in (the same
    configuration, every clock as far from now), and then the rate is that period's; two deliveries in 90 s on
    two parallel chambers are a transient, whatever pace they show."""
    ext = compile_recipe(load_recipe(ROOT / "layouts/extension.yaml"))
    best = best_schedule(ext, 300.0, calibration=Calibration.from_planner(ext))
    rep = best["repeat"]
    assert best["steady"] and rep["glasses"] >= 1 and rep["from_s"] + rep["length_s"] <= 300.0
    assert best["cycle_s"] == pytest.approx(rep["length_s"] / rep["glasses"])
    text = (ROOT / "layouts/extension.yaml").read_text().replace("process_time_s: 30}", "process_time_s: 30, count: 2}")
    two = compile_recipe(parse_recipe_text(text)[0])
    short = best_schedule(two, 90.0, calibration=Calibration.from_planner(two))
    assert not short["steady"] and short["repeat"] is None


def test_a_residency_deadline_repeats_with_its_state():
    """A residency deadline is held negated among the search's clocks, which grows as the cell runs on; seen from
    the state's own time (search_clocks_from_now) it is the time past it, so residency's best schedule repeats."""
    res = compile_recipe(load_recipe(ROOT / "layouts/residency.yaml"))
    best = best_schedule(res, 600.0, calibration=Calibration.from_planner(res))
    assert best["steady"] and best["repeat"]["glasses"] >= 1, best["repeat"]


# The most-deliveries search (``most_deliveries``, ``bound --most``): a bound drops every state that cannot beat the
# best count known, so it must find the full search's count, never prune the optimum away, and bracket it when
# stopped early.

# A fixed arrival schedule (a slot every 15 s) that the cell falls behind: a late cell takes glass after glass.
SCHEDULED = GENERATED[6].replace("gen_1_2_2_60", "gen_scheduled").replace("input_interval_s: 15", "arrivals_per_h: 240")
MOST_CASES = [(GENERATED[2], 400.0), (GENERATED[5], 400.0), (GENERATED[6], 220.0), (CLEANED, 400.0), (SCHEDULED, 220.0)]


def _searched(text: str, horizon_s: float) -> tuple:
    scene = compile_recipe(parse_recipe_text(text)[0])
    return scene, *_searched_scene(scene, horizon_s)


@pytest.mark.parametrize(("text", "horizon_s"), MOST_CASES, ids=[t.split("\n")[0][6:] for t, _ in MOST_CASES])
def test_the_most_deliveries_search_finds_the_full_searchs_count(text, horizon_s):
    scene, cal, best = _searched(text, horizon_s)
    most = most_deliveries(scene, horizon_s, calibration=cal)
    assert most["exact"] and most["delivered"] == most["upper_delivered"] == best["delivered"], (most, best["delivered"])
    assert most["states"] <= best["states"]
    assert max(most["rules_delivered"].values()) <= most["delivered"] <= most["ceiling_delivered"]
    assert most["kpis"]["delivered"] >= most["delivered"] and most["kpis"]["lost"] == 0
    # Stopped early, it brackets the optimum.
    if most["states"] > 2000:
        short = most_deliveries(scene, horizon_s, calibration=cal, max_states=1000)
        assert short["delivered"] <= best["delivered"] <= short["upper_delivered"]
        assert short["gap"] == short["upper_delivered"] - short["delivered"] and short["exact"] == (short["gap"] == 0)


def _bounds_along(scene, cal, policy_actions, horizon_s: float) -> tuple[list[int], int]:
    """The delivery bound at every decision of a run (a policy, or a list of actions), and what it delivered by
    the horizon."""
    cell = TimedCell(scene, 1, calibration=cal, log_events=False)
    cell.reset(seed=0)
    bound = DeliveryBound(scene, cell, horizon_s)
    seen, delivered, i = [], 0, 0
    while cell.time[0] < horizon_s:
        if isinstance(policy_actions, list):
            if i == len(policy_actions):
                break
            a = policy_actions[i]
        else:
            a = policy_actions(cell, 0)
        seen.append(int(bound(cell, np.array([0]))[0]))
        cell.step([a])
        i += 1
        if cell.time[0] <= horizon_s + 1e-6:
            delivered = int(cell.counters.delivered[0])
    return seen, delivered


@pytest.mark.parametrize("case", [0, 1, 2, 4], ids=["one-hand", "opposed", "two-hand-parallel", "scheduled"])
def test_the_delivery_bound_holds_at_every_state_of_every_schedule(case):
    """From each state a run passes through, the bound is no less than what that run goes on to deliver; along the
    best schedule, no less than the optimum."""
    text, horizon_s = MOST_CASES[case]
    scene, cal, best = _searched(text, horizon_s)
    seen, delivered = _bounds_along(scene, cal, best["actions"], horizon_s)
    assert delivered == best["delivered"] and min(seen) >= best["delivered"], (min(seen), best["delivered"])
    policies = [get_policy(n) for n in scripted_for(scene.recipe.robot.arms)] + [get_policy("random", seed=s) for s in (1, 2)]
    for policy in policies:
        seen, delivered = _bounds_along(scene, cal, policy, horizon_s)
        assert min(seen) >= delivered


def test_bound_most_reports_a_proven_count_and_refuses_what_it_cannot_do_with_exit_2():
    runner = CliRunner()
    args = ["bound", str(ROOT / "layouts/extension.yaml"), "--engine", "timed", "--search-s", "600", "--most", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    most = json.loads(res.stdout)["most_deliveries"]
    assert most["exact"] and most["gap"] == 0 and most["schedule_from"] == "fetch-ahead"  # the best schedule there
    assert most["delivered"] == most["rules_delivered"]["fetch-ahead"] and most["states"] < 1000
    for bad, field in ((["--most"], "--search-s"), (["--search-s", "60", "--most"], "process_time_cv")):
        layout = "extension.yaml" if field == "--search-s" else "extension_variable.yaml"
        res = runner.invoke(app, ["bound", str(ROOT / "layouts" / layout), "--engine", "timed", *bad])
        assert res.exit_code == 2 and field in res.output and "Traceback" not in res.output, res.output
