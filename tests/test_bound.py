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

from glasstwin.metrics.bound import compute_bound
from glasstwin.policies import get_policy, scripted_for
from glasstwin.recipe.loading import load_recipe, parse_recipe_text
from glasstwin.runs.search import beam_search
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.twin.calibration import Calibration
from glasstwin.twin.engines.timed import TimedCell
from tests.conftest import LAYOUTS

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
    _generated(3, 2, 2, 120),  # the robot-bound two-hand cell where backward once beat the old "bound"
    _generated(2, 3, 2, 60, "opposed"),
    _generated(3, 1, 2, 240, "opposed"),
    _generated(1, 2, 2, 60),
]


def _policies(hands: int):
    names = scripted_for(hands)
    return [(n, get_policy(n)) for n in names] + [(f"random{s}", get_policy("random", seed=s)) for s in (1, 2)]


def _run_ceiling(scene) -> float:
    """The ceiling a half-hour run is held to.

    A chamber that fails is counted by its expected up time (docs/bound.md), and half an hour with a
    two-hour MTBF often holds no fault: fetch-ahead then delivered 2.9 % above the expected-value ceiling
    on ``faults``, as a run may. Its faults can only take time away, so the run is held to the ceiling of
    the same cell with no faults (docs/bound.md, "How it is checked").
    """
    if not any(ch.mtbf_h for ch in scene.recipe.chambers):
        return compute_bound(scene)["bound_per_h"]
    no_faults = [ch.model_copy(update={"mtbf_h": None, "mttr_min": None}) for ch in scene.recipe.chambers]
    recipe = scene.recipe.model_copy(update={"chambers": no_faults})
    return compute_bound(compile_recipe(recipe))["bound_per_h"]


def _check(scene, calibration, hours: float, search: bool) -> dict:
    b = compute_bound(scene)
    ceiling = _run_ceiling(scene)
    seen = {}
    for name, policy in _policies(scene.recipe.robot.arms):
        cell = TimedCell(scene, 1, calibration=calibration)
        k = run_policy(scene, policy, hours, cell=cell)["kpis"]
        seen[name] = k["throughput_per_h"]
    if search:
        for weight in BEAM_TIME_WEIGHTS:
            beam = beam_search(scene, hours, b["cycle_time_s"], width=8, calibration=calibration, time_weight=weight)
            seen[f"beam {weight}"] = beam["kpis"]["throughput_per_h"]
        # A search that delivers nothing tests nothing (at the full rate alone, none did on two_step_cluster).
        assert max(seen[f"beam {w}"] for w in BEAM_TIME_WEIGHTS) > 0.5 * ceiling, (scene.recipe.name, seen)
    over = {n: t / ceiling for n, t in seen.items() if t > ceiling * (1 + NOISE)}
    assert not over, (scene.recipe.name, ceiling, seen)
    # Each sequence's own cycle is reached or beaten by its policy, and is itself under the ceiling.
    for name, seq in b["sequences"].items():
        assert seq["per_h"] <= b["bound_per_h"] * (1 + 1e-9), (name, seq["per_h"], b["bound_per_h"])
    return seen


@pytest.mark.parametrize("path", LAYOUTS, ids=[p.stem for p in LAYOUTS])
def test_no_policy_beats_the_ceiling_on_shipped_layouts(path):
    scene = compile_recipe(load_recipe(path))
    _check(scene, Calibration.from_planner(scene), hours=0.5, search=True)


@pytest.mark.parametrize("text", GENERATED, ids=[t.split("\n")[0][6:] for t in GENERATED])
def test_no_policy_beats_the_ceiling_on_generated_layouts(text):
    scene = compile_recipe(parse_recipe_text(text)[0])
    _check(scene, Calibration.from_planner(scene), hours=0.5, search=True)


def test_parallel_chambers_count_each_their_own_time():
    """Slowing one of two parallel chambers lowers the ceiling (it once ignored all but the first)."""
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
