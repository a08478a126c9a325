"""The cell rules: reaching the bound, glass conservation, determinism, losses when driven too hard."""

import numpy as np
import pytest

from glasstwin.engines import make_cell
from glasstwin.engines.calibration import Calibration
from glasstwin.engines.physics import PhysicsCell as CellBatch
from glasstwin.engines.timed import TimedCell
from glasstwin.metrics.bound import compute_bound
from glasstwin.policies import get_policy
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from glasstwin.twin import rules
from tests.conftest import LARGE_GLASS, LAYOUTS, ROOT


def _scene(name):
    return compile_recipe(load_recipe(ROOT / "layouts" / f"{name}.yaml"))


# The extension layout's swap sequence is checked so in test_engines, beside its hour of physics replayed on the
# timed engine (one physics hour for both checks).
@pytest.mark.parametrize(("layout", "policy"), [("basic", "backward")])
def test_scripted_policy_reaches_bound(layout, policy):
    scene = _scene(layout)
    b = compute_bound(scene)
    res = run_policy(scene, get_policy(policy), hours=0.5)  # the throughput reads low by one cycle at most: 1 %
    k = res["kpis"]
    assert k["sim_hours"] >= 0.5
    assert k["broken"] == k["dropped"] == 0
    cycle = b["sequences"][policy]["per_h"]  # the sequence's own steady-state cycle
    assert abs(k["throughput_per_h"] / cycle - 1.0) < 0.02, (k["throughput_per_h"], cycle)
    assert k["throughput_per_h"] <= b["bound_per_h"] * 1.005, "no policy beats the ceiling"


def test_overspeed_loses_glass_and_normal_speed_does_not():
    fast = parse_recipe_text(
        "robot: {arms: 1, rotation_speed_dps: 500, rotation_accel_dps2: 2000}\n"
        "chambers: [{name: LD, role: loader}, {name: ULD, role: unloader}]\n"
    )[0]
    res = run_policy(compile_recipe(fast), get_policy("backward"), hours=0.1)
    k = res["kpis"]
    assert k["broken"] + k["dropped"] > 0, k
    # Each loss is stamped at the substep it happened, inside its action, not at the end of a chunk.
    ev, dt = res["events"], res["cell"].dt
    for i, e in enumerate(ev):
        if e["event"] in ("broken", "dropped"):
            start = next(x for x in reversed(ev[:i]) if x["event"].endswith("_start"))
            end = next(x for x in ev[i:] if x["event"].endswith("_end"))
            assert start["t"] < e["t"] < end["t"], (start, e, end)
            steps = (e["t"] - start["t"]) / dt
            assert abs(steps - round(steps)) < 1e-3
    # The normal-speed hour is covered by test_scripted_policy_reaches_bound (no loss over 1 h).


def test_random_policy_half_an_hour_accounts_for_every_glass():
    res = run_policy(_scene("extension"), get_policy("random", seed=3), hours=0.5)
    k = res["kpis"]
    assert k["sim_hours"] >= 0.5 and not k["fault"]
    lost = k["broken"] + k["dropped"] + k["scrapped"]
    assert k["entered"] == k["delivered"] + k["unprocessed_at_unloader"] + lost + k["inside"]


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.slow) if p.stem in LARGE_GLASS else p for p in LAYOUTS],
    ids=[p.stem for p in LAYOUTS],
)
def test_conservation_randomized_batched(path):
    """Four cells, random valid and invalid actions; the invariant is checked after every step."""
    cell = CellBatch(compile_recipe(load_recipe(path)), 4, nthread=2)
    rng = np.random.default_rng(7)
    for _ in range(60):
        mask = cell.valid_mask()
        acts = [int(rng.choice(np.flatnonzero(m))) if rng.random() < 0.9 else int(rng.integers(cell.actions.n)) for m in mask]
        cell.step(acts)
        cell.check_conservation()
        assert (cell.inside_count() <= cell.G).all()
    assert cell.counters.entered.sum() > 0


def test_invalid_action_is_penalised_noop_and_out_of_range_is_error():
    cell = CellBatch(_scene("extension"), 1, nthread=1)
    put = cell.actions.put(0)
    assert not cell.valid_mask()[0, put]
    res = cell.step([put])
    assert res.invalid[0] and res.terms["invalid"][0] == cell.recipe.rewards.invalid_action
    assert res.duration_s[0] == pytest.approx(cell.dt)  # a no-op: one substep
    assert cell.hand_glass[0, 0] < 0
    with pytest.raises(ValueError, match="out of range"):
        cell.step([cell.actions.n])


def test_wait_advances_to_next_event():
    cell = CellBatch(_scene("extension"), 1, nthread=1)
    A = cell.actions
    for a in (A.get(0), A.rotate(1), A.put(0), A.rotate(0)):
        cell.step([a])
    t = float(cell.time[0])
    cell.step([A.wait])
    assert abs(float(cell.time[0]) - cell.recipe.line.input_interval_s) < 2 * cell.dt, (t, cell.time[0])


def test_skipping_idle_physics_gives_the_same_result():
    logs = []
    for skip in (True, False):
        scene = _scene("extension")
        res = run_policy(scene, get_policy("swap"), hours=0.1, skip_idle=skip)
        logs.append([(e["event"], e["glass"], e["chamber"], round(e["t"], 3)) for e in res["events"]])
    assert logs[0] == logs[1]


def test_divergence_is_reported_not_reset():
    cell = CellBatch(_scene("basic"), 1, nthread=1)
    cell.qvel[0, cell.glass_vadr[0]] = 1e12  # a glass flung at an absurd speed: the state blows up
    cell.step([cell.actions.wait])
    assert cell.fault[0]
    assert any(e["event"] == "divergence" for e in cell.events[0])


def test_bound_matches_formula_symbols():
    b = compute_bound(_scene("extension"))
    m = b["motion"]
    p = 30.0
    swap = b["sequences"]["swap"]
    assert abs(swap["terms_s"]["step1_chamber"] - (p + 2 * m["w_s"] + m["s_s"])) < 1e-9
    assert b["bound_per_h"] == pytest.approx(3600 / b["cycle_time_s"])
    # The ceiling counts only what every policy must do, so it is never below a sequence's throughput.
    assert b["method"] == "ceiling" and b["bound_per_h"] >= swap["per_h"] >= b["sequences"]["backward"]["per_h"]


def test_input_jitter_follows_the_seed():
    from glasstwin.errors import RecipeError

    jit = parse_recipe_text(
        "line: {input_interval_s: 20, input_jitter_s: 5}\n"
        "robot: {arms: 1}\nchambers: [{name: LD, role: loader}, {name: ULD, role: unloader}]\n"
    )[0]
    scene = compile_recipe(jit)

    def arrivals(seed):
        res = run_policy(scene, get_policy("backward"), hours=0.05, seed=seed)
        return [e["t"] for e in res["events"] if e["event"] == "arrive"]

    a, b, c = arrivals(1), arrivals(1), arrivals(2)
    assert a == b and a != c
    gaps = np.diff(a)
    assert gaps.min() >= 15.0 - 1e-6 and gaps.max() <= 25.0 + 1e-6 and gaps.std() > 0.5
    with pytest.raises(RecipeError, match="input_jitter_s"):
        parse_recipe_text("line: {input_interval_s: 10, input_jitter_s: 10}\n")


def test_every_glass_is_lifted_after_one_was_lost_on_the_hand():
    """A get that starts with the hand still high (its last glass broke on the way) must lift the next one.

    A get planned from where the hand stands would skip the second lift: the glass would stay on the loader
    and the twin would book a delivery that never happened.
    """
    fast = parse_recipe_text(
        "robot: {arms: 1, rotation_speed_dps: 480, rotation_ramp_s: 0.5}\nglass: {friction: 0.3}\n"
        "chambers: [{name: LD, role: loader}, {name: ULD, role: unloader}]\n"
    )[0]
    res = run_policy(compile_recipe(fast), get_policy("backward"), hours=0.02)
    k = res["kpis"]
    assert k["entered"] >= 3 and k["broken"] >= 3
    assert k["delivered"] == 0, "a glass that never left the loader was counted as delivered"
    assert not any(e["event"] == "get_missed" for e in res["events"])


@pytest.mark.parametrize("engine", ["timed", "physics"])
def test_a_rotate_turns_the_hand_that_acts_first_to_the_station(engine):
    """On an opposed robot a rotate brings before the station the hand that will act there: the empty hand
    where the station holds a glass (a swap's get), else the hand whose glass goes there. The turn is the
    direct one, so no half turn follows inside the get or put. Stacked hands keep their front."""
    scene = _scene("two_step_cluster")  # LD 0, CLN 72, DEP1 144, DEP2 216, ULD 288 degrees; hands 180 apart
    if engine == "timed":
        cell = TimedCell(scene, 1, calibration=Calibration.from_planner(scene))
    else:
        cell = make_cell(scene, 1, engine="physics", nthread=1)
    cell.reset(seed=0)
    A = cell.actions
    ld, cln = cell.loader, cell.chamber_names.index("CLN")

    def rotate(to: int) -> float:
        return float(cell.step([A.rotate(to)]).duration_s[0])

    while not cell.valid_mask()[0, A.get(0)]:
        cell.step([A.wait])
    cell.step([A.get(0)])  # hand 0 holds a new glass for CLN; CLN is empty
    rotate(cln)
    assert cell.front[0] == 0  # the hand whose glass goes there
    put_s = float(cell.step([A.put(0)]).duration_s[0])
    rotate(ld)
    while not cell.valid_mask()[0, A.get(0)]:
        cell.step([A.wait])
    get_s = float(cell.step([A.get(0)]).duration_s[0])
    assert put_s == pytest.approx(get_s, abs=0.05)  # no half turn inside that put
    # CLN holds a glass now: a swap there starts with the empty hand 1, which the direct turn brings
    # (108 degrees from hand 0 at LD, against 72 + 180 with hand 0 kept in front).
    direct_s = rotate(cln)
    assert cell.front[0] == 1
    assert direct_s < 1.8  # a 108-degree turn (1.4 s), not the 72-degree one plus a half turn (3.1 s)
    while not cell.valid_mask()[0, A.get(1)]:
        cell.step([A.wait])
    assert float(cell.step([A.get(1)]).duration_s[0]) == pytest.approx(get_s, abs=0.05)
    assert cell.lost()[0] == 0

    ext = _scene("extension")
    stacked = TimedCell(ext, 1, calibration=Calibration.from_planner(ext))
    stacked.reset(seed=0)
    assert (rules.approach_hand(stacked, np.array([0]), np.array([1])) == stacked.front[:1]).all()


def test_a_rotate_to_a_station_the_other_hand_already_faces_still_turns():
    """Stations exactly opposite one another: the empty hand 1 already faces the chamber while hand 0 faces
    the loader. A rotate that brought hand 1 would be no motion, a decision that takes no time and that a
    dispatcher could repeat in place without end (a beam search did); so it keeps hand 0 and turns."""
    text = (
        "name: opposite\nplacement: cluster\nrobot: {arms: 2, hands: opposed}\nchambers:\n"
        "  - {name: LD, role: loader, angle_deg: 0}\n"
        "  - {name: P, role: process, step: 1, process_time_s: 10, angle_deg: 180}\n"
        "  - {name: ULD, role: unloader, angle_deg: 90}\n"
    )
    scene = compile_recipe(parse_recipe_text(text)[0])
    cell = TimedCell(scene, 1, calibration=Calibration.from_planner(scene))
    cell.reset(seed=0)
    p = cell.chamber_names.index("P")
    cell.hand_glass[0] = [0, -1]  # hand 0 holds a new glass, hand 1 is empty
    cell.chamber_glass[0, p] = 1  # P holds a processed glass
    cell.glass_steps[0, 1] = 1
    assert rules.approach_hand(cell, np.array([0]), np.array([p]))[0] == 0
    res = cell.step([cell.actions.rotate(p)])
    assert cell.front[0] == 0 and res.duration_s[0] > 1.5  # a half turn of the turret, not one substep
