"""Cells that need a brain: process-time variation, cleaning, residency limits, faults, scheduled input.

Each rule is pinned down on a small cell (exact times), then the shipped hard layouts are run long on
the timed engine: determinism under a seed, conservation, no scripted deadlock, masks.
"""

import math

import numpy as np
import pytest

from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.metrics.kpis import kpis_from_events, longest_stall_s
from glasstwin.policies import get_policy, scripted_for
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from glasstwin.twin import rules
from glasstwin.twin.observations import observation_layout, observe
from glasstwin.twin.variability import clipped_gamma_mean, draw_process_time_s
from tests.conftest import ROOT

HARD = ["extension_variable", "cleaning", "residency", "faults", "fab_mix"]
_SCENES: dict = {}


def _scene(name: str):
    if name not in _SCENES:
        _SCENES[name] = compile_recipe(load_recipe(ROOT / "layouts" / f"{name}.yaml"))
    return _SCENES[name]


def _timed(name: str, n: int = 1, log_events: bool = True) -> TimedCell:
    """The hard layout on the timed engine with the planner's durations: these tests pin the cell's rules,
    not its timing (the engine agreement test covers the measured calibration)."""
    scene = _scene(name)
    return TimedCell(scene, n, calibration=Calibration.from_planner(scene), log_events=log_events)


def _one_chamber(extra: str, arms: int = 1, line: str = "input_interval_s: 20") -> TimedCell:
    """A one-hand loader -> P1 (30 s) -> unloader cell on the planner's timing, with chamber fields ``extra``."""
    text = (
        f"name: t\nline: {{{line}}}\nrobot: {{arms: {arms}}}\nchambers:\n  - {{name: LD, role: loader}}\n"
        f"  - {{name: P1, role: process, process_time_s: 30{extra}}}\n  - {{name: ULD, role: unloader}}\n"
    )
    scene = compile_recipe(parse_recipe_text(text)[0])
    return TimedCell(scene, 1, calibration=Calibration.from_planner(scene))


def _feed(cell: TimedCell) -> None:
    """Loader glass into P1 (get, turn, put)."""
    A = cell.actions
    while not cell.valid_mask()[0, A.get(0)]:
        cell.step([A.wait])
    cell.step([A.get(0)])
    cell.step([A.rotate(1)])
    cell.step([A.put(0)])


def _events(cell, name: str) -> list[dict]:
    return [e for e in cell.events[0] if e["event"] == name]


def test_process_times_follow_a_clipped_gamma():
    rng = np.random.default_rng(0)
    draws = np.array([draw_process_time_s(rng, 30.0, 0.3, 15.0, 60.0) for _ in range(20000)])
    assert draws.min() >= 15.0 and draws.max() <= 60.0
    assert abs(draws.mean() - clipped_gamma_mean(30.0, 0.3, 15.0, 60.0)) < 0.15
    assert abs(draws.std() / draws.mean() - 0.3) < 0.03
    assert draw_process_time_s(rng, 30.0, 0.0, 0.0, math.inf) == 30.0


def test_a_drawn_process_time_sets_the_process_end():
    cell = _one_chamber(", process_time_cv: 0.3")
    _feed(cell)
    (start,) = _events(cell, "process_start")
    while not _events(cell, "process_end"):
        cell.step([cell.actions.wait])
    (end,) = _events(cell, "process_end")
    assert end["t"] - start["t"] == pytest.approx(start["process_s"], abs=1e-6)
    assert start["process_s"] != 30.0


def test_overdue_glass_is_scrapped_at_its_limit_and_counted_lost():
    cell = _one_chamber(", max_wait_s: 5")
    _feed(cell)
    cell.step([cell.actions.rotate(0)])  # leave it there
    while not _events(cell, "overdue"):
        cell.step([cell.actions.wait])
    (end,) = _events(cell, "process_end")
    (scrap,) = _events(cell, "overdue")
    assert scrap["t"] == pytest.approx(end["t"] + 5.0, abs=1e-6) and scrap["chamber"] == "P1"
    assert cell.counters.overdue[0] == 1 and cell.lost()[0] == 1
    cell.check_conservation()
    k = kpis_from_events(cell.events[0], float(cell.time[0]), cell.chamber_names, cell.H)
    assert k["overdue"] == k["scrapped"] == k["residency_violations"] == 1 and k["lost"] == 1


def test_a_get_started_in_time_stops_the_residency_clock():
    cell = _one_chamber(", max_wait_s: 1")
    _feed(cell)  # the robot waits in front of P1
    while cell.chamber_state()[0, 1] != rules.PROCESSED:
        cell.step([cell.actions.wait])
    cell.step([cell.actions.get(0)])  # longer than 1 s, but it started in time
    assert cell.hand_glass[0, 0] >= 0 and cell.counters.overdue[0] == 0


def test_cleaning_after_every_n_glasses_blocks_the_chamber():
    cell = _one_chamber(", clean_every: 1, clean_time_s: 100")
    A = cell.actions
    _feed(cell)
    while not cell.valid_mask()[0, A.get(0)]:
        cell.step([A.wait])
    cell.step([A.get(0)])
    (clean,) = _events(cell, "clean_start")
    assert clean["chamber"] == "P1" and cell.behaviour("cleaning").blocked()[0, 1]
    cell.step([A.rotate(2)])
    cell.step([A.put(0)])
    cell.step([A.rotate(0)])
    cell.step([A.get(0)])
    cell.step([A.rotate(1)])
    assert not cell.valid_mask()[0, A.put(0)], "no put into a chamber being cleaned"
    cell.step([A.wait])  # wakes at the cleaning's end
    (end,) = _events(cell, "clean_end")
    assert end["t"] == pytest.approx(clean["t"] + 100.0, abs=1e-6)
    assert cell.time[0] == pytest.approx(end["t"], abs=cell.dt + 1e-9)
    assert cell.valid_mask()[0, A.put(0)]


def test_a_fault_holds_processing_and_the_repair_resumes_it():
    cell = _one_chamber(", mtbf_h: 1, mttr_min: 2")
    A = cell.actions
    _feed(cell)
    cell.next_fault[0, 1] = cell.time[0] + 10.0  # force a fault 10 s into processing
    (start,) = _events(cell, "process_start")
    while not _events(cell, "process_end"):
        cell.step([A.wait])
        if _events(cell, "fault") and not _events(cell, "repair"):
            assert not cell.valid_mask()[0, A.get(0)] and cell.behaviour("faults").blocked()[0, 1]
            assert cell.chamber_state()[0, 1] == rules.PROCESSING
    (fault,), (repair,), (end,) = _events(cell, "fault"), _events(cell, "repair"), _events(cell, "process_end")
    assert repair["t"] == pytest.approx(fault["t"] + fault["repair_s"], abs=1e-6)
    assert end["t"] == pytest.approx(start["t"] + 30.0 + fault["repair_s"], abs=1e-6)
    assert _events(cell, "process_hold") and _events(cell, "process_resume")


def test_on_fault_scrap_scraps_the_glass_inside():
    cell = _one_chamber(", mtbf_h: 1, mttr_min: 2, on_fault: scrap")
    _feed(cell)
    cell.next_fault[0, 1] = cell.time[0] + 5.0
    cell.step([cell.actions.wait])
    while not _events(cell, "fault"):
        cell.step([cell.actions.wait])
    assert cell.counters.fault_scrapped[0] == 1 and cell.chamber_glass[0, 1] < 0
    cell.check_conservation()


def test_a_fixed_arrival_schedule_queues_upstream():
    """arrivals_per_h: glass i is due at i * period whatever the cell does; a late one enters at once."""
    cell = _one_chamber("", line="arrivals_per_h: 180")  # one every 20 s
    A = cell.actions
    cell.step([A.wait])
    while cell.time[0] < 70.0:  # the loader glass sits there: 20, 40, 60 s come and queue
        cell.step([A.wait])
    assert cell.counters.entered[0] == 1
    cell.step([A.get(0)])
    assert cell.counters.entered[0] == 2  # the queued glass enters as the loader frees
    assert cell.next_arrival[0] == pytest.approx(40.0)  # the schedule did not shift
    arrivals = [e["t"] for e in _events(cell, "arrive")]
    assert arrivals[0] == 0.0


@pytest.mark.parametrize("name", HARD)
def test_same_seed_same_run_with_every_source_of_randomness(name):
    def run(seed: int) -> list[dict]:
        cell = _timed(name)
        cell.reset(seed=seed)
        policy = get_policy("least-slack")
        while cell.time[0] < 1800.0:
            cell.step([policy(cell, 0)])
        return cell.events[0]

    a, b, c = run(5), run(5), run(6)
    assert a == b
    var = _timed(name).var
    if var.varies or var.fails or _scene(name).recipe.line.input_jitter_s > 0:
        assert a != c  # cleaning alone is deterministic: every seed alike


def test_a_copied_cell_draws_what_its_source_would_have_drawn():
    """copy_cells shares snapshots of the random streams (the beam search's copies), so a copy and its
    source, given the same actions, run the same from there, and the copy leaves the source's own run as
    it was: on fab_mix, with process-time variation, faults and arrival jitter."""
    policy = get_policy("least-slack")
    alone = _timed("fab_mix")
    alone.reset(seed=5)
    actions = []
    while alone.time[0] < 4 * 3600.0:
        actions.append(policy(alone, 0))
        alone.step([actions[-1]])
    cell = _timed("fab_mix", 2)
    cell.reset(seed=5)
    first = len(actions) // 4
    for a in actions[:first]:
        cell.step([a], ids=np.array([0]))
    copied_at_s = float(cell.time[0])
    cell.copy_cells(np.array([0]), np.array([1]))
    for a in actions[first:]:
        cell.step([a, a])
    assert cell.events[0] == alone.events[0] and cell.time[0] == alone.time[0]
    assert cell.events[1] == cell.events[0]
    assert any(e["event"] == "fault" and e["t"] > copied_at_s for e in alone.events[0])


@pytest.mark.slow  # long soaks; every rollout and the regression fingerprints check conservation
@pytest.mark.parametrize("name", HARD)
def test_random_policy_conserves_glass_over_long_runs(name):
    cell = _timed(name, 32, log_events=False)
    cell.reset(seed=3)
    rng = np.random.default_rng(0)
    while cell.time.min() < 4 * 3600.0:
        mask = cell.valid_mask()
        obs = observe(cell, "compact", mask)
        assert np.isfinite(obs).all()
        cell.step((rng.random(mask.shape) * mask).argmax(axis=1))
        cell.check_conservation()
        # Never a put into, nor a get from, a chamber that is down; no put into one being cleaned.
        k = cell.station
        rows = np.arange(cell.n)
        down = np.isfinite(cell.down_until)[rows, k]  # failed (the faults behaviour's state, on every cell)
        busy = np.isfinite(cell.clean_end)[rows, k]  # being cleaned
        mask = cell.valid_mask()
        for h in range(cell.H):
            assert not (mask[:, cell.actions.put(h)] & (down | busy)).any()
            assert not (mask[:, cell.actions.get(h)] & down).any()
        # The interlock: no random sequence of valid actions strands the robot (both hands full, no place).
        assert not rules.stranded(cell).any()
    assert cell.counters.entered.sum() > 0


def _no_deadlock(name: str, hours: int) -> None:
    """Every scripted policy runs ``hours`` on the hard layout and delivers glass in every hour.

    The policies run side by side, one cell each, so that each step call advances all of them."""
    scene = _scene(name)
    names = scripted_for(scene.recipe.robot.arms)
    policies = [get_policy(p) for p in names]
    cell = _timed(name, n=len(names), log_events=False)
    cell.reset(seed=1)
    horizon_s = hours * 3600.0
    delivered_by_hour: list[list[int]] = [[] for _ in names]
    for _ in range(200_000):
        ids = np.flatnonzero(cell.time < horizon_s)
        if len(ids) == 0:
            break
        cell.step([policies[c](cell, int(c)) for c in ids], ids=ids)
        for c in ids:
            while len(delivered_by_hour[c]) <= int(cell.time[c] // 3600):
                delivered_by_hour[c].append(int(cell.counters.delivered[c]))
    for c, policy_name in enumerate(names):
        assert cell.time[c] >= horizon_s, (name, policy_name, "stuck at", float(cell.time[c]))
        per_hour = np.diff(delivered_by_hour[c])
        assert (per_hour > 0).all(), (name, policy_name, per_hour.tolist())
    cell.check_conservation()


@pytest.mark.slow  # 4 h soaks per layout
@pytest.mark.parametrize("name", HARD)
def test_no_scripted_deadlock_in_four_hours(name):
    _no_deadlock(name, 4)


@pytest.mark.slow
@pytest.mark.parametrize("name", HARD)
def test_no_scripted_deadlock_in_ten_hours(name):
    _no_deadlock(name, 10)


def test_a_stall_counts_the_time_without_a_transfer_while_every_chamber_is_up_or_the_robot_keeps_turning():
    ev = lambda t, name, ch="P1": {"t": t, "event": name, "chamber": ch}  # noqa: E731
    events = [ev(0, "get_end"), ev(100, "put_end"), ev(150, "fault"), ev(650, "repair"), ev(700, "get_end")]
    assert longest_stall_s(events, 800.0) == pytest.approx(100.0)  # 100-150 and 650-700; the repair is not a stall
    assert longest_stall_s(events, 2000.0) == pytest.approx(1300.0)  # a stall that runs to the end counts
    # Events may be logged after later ones (a fault is booked at its own time): the order is the clock's.
    assert longest_stall_s([events[2], *events[:2], *events[3:]], 800.0) == pytest.approx(100.0)
    assert longest_stall_s([], 60.0) == pytest.approx(60.0)
    # A robot that keeps turning while a chamber is down is in a loop, not waiting for the repair.
    turning = [*events[:3], *(ev(200 + 10 * i, "rotate_start") for i in range(3)), *events[3:]]
    assert longest_stall_s(turning, 800.0) == pytest.approx(600.0)  # 100-700, the fault's time too
    twice = [*events[:3], *(ev(200 + 10 * i, "rotate_start") for i in range(2)), *events[3:]]
    assert longest_stall_s(twice, 800.0) == pytest.approx(100.0)  # to the chamber and back: waiting


def test_a_dispatcher_that_turns_in_a_loop_stalls_and_fetch_ahead_does_not():
    """The livelock a brain fell into on ``faults`` (turning between chambers with no get or put) shows as a
    stall of nearly the whole run; the scripted rule, faults and all, never stops that long."""
    from glasstwin.training.config import RunnerConfig

    stall_after_s = RunnerConfig().stall_after_s
    fetch_ahead = get_policy("fetch-ahead")
    cell = _timed("faults", n=2)
    cell.reset(seed=3)
    k_cln, k_dep = cell.chamber_names.index("CLN"), cell.chamber_names.index("DEP1")
    horizon_s = 2 * 3600.0
    while (cell.time < horizon_s).any():
        ids = np.flatnonzero(cell.time < horizon_s)
        looping = cell.time[1] > 600.0
        loop = cell.actions.rotate(k_dep if cell.station[1] == k_cln else k_cln)
        cell.step([loop if c == 1 and looping else fetch_ahead(cell, int(c)) for c in ids], ids=ids)
    stall = [longest_stall_s(cell.events[c], float(cell.time[c])) for c in range(2)]
    assert stall[0] < stall_after_s, stall
    assert stall[1] > horizon_s - 600.0 - 3600.0, stall  # nearly all of the run after 10 min, less faults' time
    cell.check_conservation()


def test_compact_observation_names_the_new_features():
    cell = _timed("fab_mix")
    names = [seg["name"] for seg in observation_layout(cell, "compact")]
    for name in ("chamber_up", "chamber_until_up", "chamber_until_cleaning", "chamber_wait_left"):
        assert name in names
    assert observe(cell, "compact").shape[1] == sum(seg["size"] for seg in observation_layout(cell, "compact"))


def test_least_slack_saves_what_the_swap_scraps():
    """The stronger baseline: on fab_mix the swap sequence scraps glass at the residency limit, least-slack
    (take the glass closest to its limit out first) at most half as many."""
    scrapped = {}
    for name in ("swap", "least-slack"):
        cell = _timed("fab_mix", log_events=False)
        cell.reset(seed=2)
        policy = get_policy(name)
        while cell.time[0] < 2 * 3600.0:
            cell.step([policy(cell, 0)])
        scrapped[name] = int(cell.counters.overdue[0])
    assert scrapped["least-slack"] * 2 < scrapped["swap"], scrapped
