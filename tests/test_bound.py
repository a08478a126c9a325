"""The ceiling holds for every policy: scripted, random and searched schedules never beat it.

The ceiling (``metrics/bound.py: ceiling``, derived in docs/bound.md) counts only work every policy
must do, each motion at the shortest time the physics engine's planner gives it. These tests try to
break it: on every shipped layout and on small generated layouts (1-3 steps, up to 3 parallel
chambers with unequal times, one or two hands, slow and fast robots), every scripted policy, random
policies and a beam search over macro actions run on the timed engine (whose actions take exactly
their planned durations here) and none may exceed the ceiling beyond the estimator's noise.
"""

import numpy as np
import pytest

from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.metrics.bound import compute_bound
from glasstwin.policies import get_policy, scripted_for
from glasstwin.runs.search import beam_search
from glasstwin.runs.simulate import against_realised_bound, run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from tests.conftest import LARGE_GLASS, LAYOUTS, ROOT

NOISE = 0.01  # the steady-throughput estimator's noise over half an hour (first-to-last delivery)
# The beam search's time charge: the ceiling's rate, and 0.3 of it, under which it delivers on the
# robot-bound two-hand layouts too (runs/search.py).
BEAM_TIME_WEIGHTS = (1.0, 0.3)


def _generated(steps: int, parallel: int, hands: int, speed_dps: float, layout: str = "stacked") -> str:
    """A cluster with ``steps`` process steps, ``parallel`` unequal chambers on the middle step."""
    chambers = ["  - {name: LD, role: loader}"]
    middle = (steps + 1) // 2
    for i in range(1, steps + 1):
        n = parallel if i == middle else 1
        for j in range(n):
            p = 40 + 25 * j + 10 * i  # unequal process times, parallel chambers each their own
            chambers.append(f"  - {{name: S{i}C{j}, role: process, step: {i}, process_time_s: {p}}}")
    chambers.append("  - {name: ULD, role: unloader}")
    hand_line = f"  hands: {layout}\n" if hands == 2 else ""
    return (
        f"name: gen_{steps}_{parallel}_{hands}_{int(speed_dps)}\nline: {{input_interval_s: 15}}\n"
        f"robot:\n  arms: {hands}\n{hand_line}  rotation_speed_dps: {speed_dps}\n  rotation_accel_dps2: {2 * speed_dps}\n"
        "chambers:\n" + "\n".join(chambers) + "\n"
    )


GENERATED = [
    _generated(1, 1, 1, 60),
    _generated(1, 3, 1, 240),
    _generated(2, 2, 1, 120),
    _generated(3, 2, 2, 120),  # robot-bound, two hands
    _generated(2, 3, 2, 60, "opposed"),
    _generated(3, 1, 2, 240, "opposed"),
    _generated(1, 2, 2, 60),
]


def _policies(hands: int):
    names = scripted_for(hands)
    return [(n, get_policy(n)) for n in names] + [(f"random{s}", get_policy("random", seed=s)) for s in (1, 2)]


def _run_ceiling(scene, b: dict, events: list[dict], sim_s: float) -> float:
    """The ceiling a run is held to: the recipe's, or where chambers fail, the run's own.

    A chamber that fails is counted by its expected up time (docs/bound.md), and half an hour with a
    two-hour MTBF often holds no fault: fetch-ahead then delivered 2.9 % above the expected-value ceiling
    on ``faults``, as a run may. So each run is held to the ceiling with its own faults' up time in the
    window its throughput counts (``realised_ceiling``), which is tighter than the fault-free ceiling.
    """
    k = against_realised_bound({"throughput_per_h": 0.0}, scene, b, events, sim_s)  # what run and eval report
    return k.get("realised_bound_per_h", b["bound_per_h"])


def _check(scene, calibration, hours: float, search: bool) -> dict:
    b = compute_bound(scene)
    seen, ceilings = {}, {}
    for name, policy in _policies(scene.recipe.robot.arms):
        cell = TimedCell(scene, 1, calibration=calibration)
        res = run_policy(scene, policy, hours, cell=cell)
        seen[name] = res["kpis"]["throughput_per_h"]
        ceilings[name] = _run_ceiling(scene, b, res["events"], float(cell.time[0]))
    if search:
        for weight in BEAM_TIME_WEIGHTS:
            beam = beam_search(scene, hours, b["cycle_time_s"], width=8, calibration=calibration, time_weight=weight)
            seen[f"beam {weight}"] = beam["kpis"]["throughput_per_h"]
            ceilings[f"beam {weight}"] = _run_ceiling(scene, b, beam["events"], beam["kpis"]["sim_hours"] * 3600.0)
        # A search that delivers nothing tests nothing (at the full rate alone, none did on two_step_cluster).
        assert max(seen[f"beam {w}"] for w in BEAM_TIME_WEIGHTS) > 0.5 * b["bound_per_h"], (scene.recipe.name, seen)
    over = {n: t / ceilings[n] for n, t in seen.items() if t > ceilings[n] * (1 + NOISE)}
    assert not over, (scene.recipe.name, ceilings, seen)
    # Each sequence's own cycle is reached or beaten by its policy, and is itself under the ceiling.
    for name, seq in b["sequences"].items():
        assert seq["per_h"] <= b["bound_per_h"] * (1 + 1e-9), (name, seq["per_h"], b["bound_per_h"])
    return seen


def test_every_policy_meets_the_same_faults_and_none_beats_the_ceiling_of_its_own():
    """The faults of a seed do not depend on the robot, so one seed's ceiling serves every policy on it.

    On ``faults``, seed 1002 holds fewer faults than the expectation in two hours: swap delivered
    103.9 % of the expected-value ceiling there (the issue's figures read it so); it must stay under
    the ceiling of that seed's own faults. Seed 1003 holds more: the expected-value ceiling is out of
    reach there, and the seed's own is well under it.
    """
    scene = compile_recipe(load_recipe(ROOT / "layouts/faults.yaml"))
    b = compute_bound(scene)
    cal = Calibration.from_planner(scene)
    for seed in (1002, 1003):
        faults, own = {}, {}
        for name in ("swap", "fab-rule"):
            cell = TimedCell(scene, 1, calibration=cal)
            cell.reset(seed=seed)
            res = run_policy(scene, get_policy(name), 2.0, cell=cell)
            end = 7000.0  # both runs are past it
            faults[name] = [
                (e["event"], e["chamber"], round(e["t"], 6))
                for e in res["events"]
                if e["event"] in ("fault", "repair") and e["t"] < end
            ]
            own[name] = _run_ceiling(scene, b, res["events"], float(cell.time[0]))
            assert res["kpis"]["throughput_per_h"] <= own[name] * (1 + NOISE), (
                seed,
                name,
                res["kpis"]["throughput_per_h"],
                own[name],
            )
        assert faults["swap"] == faults["fab-rule"] and faults["swap"], seed
        assert own["swap"] == pytest.approx(own["fab-rule"], rel=0.02)  # the windows start at each first delivery
        if seed == 1002:
            assert own["swap"] > b["bound_per_h"] * 1.03
        else:
            assert own["swap"] < b["bound_per_h"] * 0.93


def test_a_run_with_kind_process_times_beats_the_ceiling_but_not_the_ceiling_of_its_own_draws():
    """The k-th process of a chamber takes the k-th draw of its stream whatever the schedule, so a run is held to the
    ceiling with each chamber's process time at the mean of the draws it used. On ``extension_variable`` (cv 0.25)
    fetch-ahead delivers 102.4 % and 103.9 % of the expected-value ceiling on seeds 1 and 2 over 2 h, and 99.3 % and
    99.9 % of the ceiling of its own draws."""
    scene = compile_recipe(load_recipe(ROOT / "layouts/extension_variable.yaml"))
    b = compute_bound(scene)
    cal = Calibration.from_planner(scene)
    for seed in (1, 2):
        cell = TimedCell(scene, 1, calibration=cal)
        cell.reset(seed=seed)
        res = run_policy(scene, get_policy("fetch-ahead"), 2.0, cell=cell)
        k = against_realised_bound(dict(res["kpis"]), scene, b, res["events"], float(cell.time[0]))
        assert k["throughput_per_h"] > b["bound_per_h"] * 1.01, (seed, k["throughput_per_h"], b["bound_per_h"])
        assert k["throughput_per_h"] <= k["realised_bound_per_h"] * (1 + NOISE), (seed, k["realised_bound_per_h"])
        assert k["realised_bound_per_h"] > b["bound_per_h"]  # kinder draws: a higher ceiling of its own


EXACTLY_SEARCHED = ("basic", "inline", "residency", "extension")  # tests/test_optimum.py: SHIPPED


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.slow) if p.stem in LARGE_GLASS else p for p in LAYOUTS],
    ids=[p.stem for p in LAYOUTS],
)
def test_no_policy_beats_the_ceiling_on_shipped_layouts(path):
    """Every rule and random policy, and a beam search where no exact search covers the layout (the layouts
    of tests/test_optimum.py: there every schedule is searched, and none beats the ceiling)."""
    scene = compile_recipe(load_recipe(path))
    _check(scene, Calibration.from_planner(scene), hours=0.5, search=path.stem not in EXACTLY_SEARCHED)


@pytest.mark.parametrize("text", GENERATED, ids=[t.split("\n")[0][6:] for t in GENERATED])
def test_no_policy_beats_the_ceiling_on_generated_layouts(text):
    scene = compile_recipe(parse_recipe_text(text)[0])
    _check(scene, Calibration.from_planner(scene), hours=0.5, search=True)


def test_parallel_chambers_count_each_their_own_time():
    """Slowing one of two parallel chambers lowers the ceiling: each counts its own time, not only the first."""
    base = load_recipe(LAYOUTS[[p.stem for p in LAYOUTS].index("two_step_cluster")])
    slow = base.model_copy(deep=True)
    slow.chambers[3].process_time_s = 240.0
    a = compute_bound(compile_recipe(base))
    b = compute_bound(compile_recipe(slow))
    assert b["terms_s"]["step2_chamber"] > a["terms_s"]["step2_chamber"] + 5.0
    assert b["sequences"]["swap"]["per_h"] < a["sequences"]["swap"]["per_h"]


def test_two_hands_never_lower_the_ceiling():
    one = parse_recipe_text(_generated(3, 2, 1, 120))[0]
    two = parse_recipe_text(_generated(3, 2, 2, 120))[0]
    assert compute_bound(compile_recipe(two))["bound_per_h"] >= compute_bound(compile_recipe(one))["bound_per_h"] - 1e-9


def test_ceiling_is_computed_without_physics_and_is_stable():
    scene = compile_recipe(parse_recipe_text(_generated(2, 2, 2, 120))[0])
    a, b = compute_bound(scene), compute_bound(scene)
    assert a["bound_per_h"] == b["bound_per_h"] and np.isfinite(a["bound_per_h"])
    assert set(a["sequences"]) == {"backward", "swap"}


def _visits_cell(arms: int, hands: str = "stacked") -> str:
    """Three fast chambers on two steps fed every 5 s: the robot's visits to the stations bound the cell."""
    hand_line = f"  hands: {hands}\n" if arms == 2 else ""
    return (
        f"name: visits_{arms}_{hands}\nline: {{input_interval_s: 5}}\n"
        f"robot:\n  arms: {arms}\n{hand_line}  rotation_speed_dps: 120\n"
        "chambers:\n  - {name: LD, role: loader}\n  - {name: P1, role: process, step: 1, process_time_s: 8, count: 2}\n"
        "  - {name: P2, role: process, step: 2, process_time_s: 8}\n  - {name: ULD, role: unloader}\n"
    )


@pytest.mark.parametrize(("arms", "hands"), [(2, "stacked"), (2, "opposed"), (1, "stacked")])
def test_the_robot_visits_term_holds_against_every_schedule_where_it_binds(arms, hands):
    """Term 4 (docs/bound.md) counts what the robot's visits to the stations cost: where it is the bottleneck, the best
    schedule the exact search finds (every schedule of the timed engine, tests/test_optimum.py) is no faster."""
    from glasstwin.runs.optimum import best_schedule

    scene = compile_recipe(parse_recipe_text(_visits_cell(arms, hands))[0])
    b = compute_bound(scene)
    assert b["bottleneck"] == "robot_visits" and b["terms_s"]["robot_visits"] > b["terms_s"]["robot"]
    best = best_schedule(scene, 500.0, calibration=Calibration.from_planner(scene))
    assert best["steady"] and best["cycle_s"] >= b["cycle_time_s"] * (1 - 1e-9), (best["cycle_s"], b["cycle_time_s"])
