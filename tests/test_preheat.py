"""Chamber pre-heat (twin/chambers/preheat.py) on layouts/preheat.yaml and a small one-chamber cell.

Pinned: when a pre-heat starts and ends and when processing follows it, on both engines; that a chamber
empty for no longer than the limit pays none; the KPIs, the timetable, the observation and the display
show it; the ceiling is never exceeded; and the schedule search stays exact (no dispatcher delivers a
glass before the search says any schedule can).
"""

import numpy as np
import pytest

from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.errors import GlasstwinError
from glasstwin.metrics.bound import compute_bound
from glasstwin.metrics.kpis import kpis_from_events
from glasstwin.policies import SCRIPTED
from glasstwin.review.timetable import timetable_rows
from glasstwin.runs.optimum import best_schedule
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from glasstwin.twin import rules
from glasstwin.twin.intervals import intervals
from glasstwin.twin.observations import observation_layout, observation_size, observe
from tests.conftest import ROOT

ONE_CHAMBER = """
name: one_bake
line: {input_interval_s: 20}
glass: {size_mm: [1000, 1000], thickness_mm: 0.5, mass_kg: 1.2}
robot: {arms: 1, rotation_speed_dps: 120}
chambers:
  - {name: LD, role: loader, angle_deg: 0}
  - {name: BAKE, role: process, step: 1, process_time_s: 30, preheat_after_idle_s: 10, preheat_s: 15, angle_deg: 120}
  - {name: ULD, role: unloader, angle_deg: 240}
"""


@pytest.fixture(scope="module")
def preheat_scene():
    return compile_recipe(load_recipe(ROOT / "layouts/preheat.yaml"))


def _run(scene, policy, horizon_s: float, calibration=None):
    cell = TimedCell(scene, 1, calibration=calibration or Calibration.from_planner(scene))
    cell.reset(seed=0)
    while cell.time[0] < horizon_s:
        cell.step(np.array([policy(cell, 0)]))
        cell.check_conservation()
    return cell


def _empty_since(events: list[dict], chamber: str, t: float) -> float:
    """When ``chamber`` was last emptied before ``t`` (0: never held a glass)."""
    out = 0.0
    for e in events:
        if e["t"] > t:
            break
        if e["chamber"] == chamber and e["event"] in ("get_end", "overdue", "fault_scrapped"):
            out = e["t"]
    return out


def _check_preheat_times(cell, after_s: float, preheat_s: float) -> int:
    """Every glass that comes to rest in a chamber empty for longer than ``after_s`` pre-heats, and only those."""
    events = cell.events[0]
    starts = {(e["glass"], e["chamber"]): e for e in events if e["event"] == "process_start"}
    heats = {(e["glass"], e["chamber"]): e for e in events if e["event"] == "preheat_start"}
    ends = {(e["glass"], e["chamber"]): e for e in events if e["event"] == "preheat_end"}
    settled = [iv for iv in intervals(events, float(cell.time[0])) if iv.kind == "settle" and iv.closed]
    checked = 0
    for iv in settled:
        key = (iv.glass, iv.chamber)
        if key not in starts and key not in heats:
            continue  # at the unloader
        idle = iv.end_s - _empty_since(events, iv.chamber, iv.start_s)
        if idle > after_s + 1e-6:
            assert key in heats, (key, idle)
            assert heats[key]["t"] == pytest.approx(iv.end_s)
            if key in ends:
                assert ends[key]["t"] == pytest.approx(iv.end_s + preheat_s)
                assert starts[key]["t"] == pytest.approx(ends[key]["t"])
            checked += 1
        else:
            assert key not in heats, (key, idle)
            assert starts[key]["t"] == pytest.approx(iv.end_s)
    return checked


def test_a_chamber_empty_past_its_limit_preheats_before_its_next_glass():
    scene = compile_recipe(parse_recipe_text(ONE_CHAMBER)[0])
    cell = _run(scene, SCRIPTED["backward"], 900.0)
    # One hand: the chamber is empty while the robot takes its glass to the unloader and fetches the next
    # (more than 10 s), so every glass pre-heats: 15 s, then 30 s of processing.
    assert _check_preheat_times(cell, 10.0, 15.0) >= 10
    k = kpis_from_events(cell.events[0], float(cell.time[0]), cell.chamber_names, cell.H)
    assert k["preheats"] >= 10 and k["chamber_preheat"]["BAKE"] > 0.2
    assert k["lost"] == 0


@pytest.mark.parametrize("policy", sorted(SCRIPTED))
def test_preheat_times_under_every_rule(preheat_scene, policy):
    cell = _run(preheat_scene, SCRIPTED[policy], 1800.0)
    assert _check_preheat_times(cell, 20.0, 25.0) >= 1  # at least the second bake's first glass


def test_preheat_shows_in_the_timetable_observation_and_display(preheat_scene):
    scene = compile_recipe(parse_recipe_text(ONE_CHAMBER)[0])
    cell = _run(scene, SCRIPTED["backward"], 300.0)
    rows = timetable_rows(cell.events[0], cell.chamber_names, cell.H, float(cell.time[0]))
    assert any(label == "pre-heating" for _, _, label in rows["BAKE"])
    names = [seg["name"] for seg in observation_layout(cell, "compact")]
    assert "chamber_preheat_left" in names and "chamber_idle" in names
    assert observe(cell, "compact").shape[1] == observation_size(cell, "compact")
    # A layout without pre-heat keeps its observation: no pre-heat features.
    plain = compile_recipe(load_recipe(ROOT / "layouts/extension.yaml"))
    plain_cell = TimedCell(plain, 1, calibration=Calibration.from_planner(plain))
    assert "chamber_preheat_left" not in [seg["name"] for seg in observation_layout(plain_cell, "compact")]
    # Mid pre-heat the chamber shows it, and its glass is neither processed nor takeable.
    cell = TimedCell(scene, 1, calibration=Calibration.from_planner(scene))
    cell.reset(seed=0)
    while not np.isfinite(cell.preheat_end[0]).any():
        cell.step(np.array([SCRIPTED["backward"](cell, 0)]))
    k = int(np.flatnonzero(np.isfinite(cell.preheat_end[0]))[0])
    assert cell.display_state()[0][k] == "pre-heating"
    assert cell.remaining_process_s()[0, k] > cell.process_time[k]
    assert not rules.processed(cell)[0, k] and not rules.takeable(cell)[0, k]
    assert rules.chamber_state(cell)[0, k] == rules.PROCESSING


def test_the_ceiling_holds_with_preheat(preheat_scene):
    ceiling = compute_bound(preheat_scene, engine="timed")["bound_per_h"]
    for name, policy in SCRIPTED.items():
        cell = _run(preheat_scene, policy, 3600.0)
        k = kpis_from_events(cell.events[0], float(cell.time[0]), cell.chamber_names, cell.H)
        assert k["throughput_per_h"] <= ceiling + 1e-9, (name, k["throughput_per_h"], ceiling)


def test_the_search_is_exact_with_preheat():
    """On the one-chamber cell every glass may pre-heat: no rule delivers its d-th glass before the search."""
    scene = compile_recipe(parse_recipe_text(ONE_CHAMBER)[0])
    cal = Calibration.from_planner(scene)
    best = best_schedule(scene, 400.0, calibration=cal)
    earliest = np.array(best["delivery_s"])
    assert best["delivered"] >= 5 and best["kpis"]["lost"] == 0
    for name, policy in SCRIPTED.items():
        times = np.array([e["t"] for e in _run(scene, policy, 400.0, cal).events[0] if e["event"] == "delivered"])
        n = min(len(times), len(earliest))
        assert (times[:n] >= earliest[:n] - 1e-6).all(), name


def test_preheat_fields_go_together():
    text = ONE_CHAMBER.replace(", preheat_s: 15", "")
    with pytest.raises(GlasstwinError, match="preheat_after_idle_s and preheat_s go together"):
        parse_recipe_text(text)
