"""A sagging sheet through a slot valve (glasstwin.bending.valve): the lip's push against the sheet's own solve,
and in a run the scrape, the break by the lip's stress and the edge met head-on."""

import numpy as np
import pytest

from glasstwin.bending.modal import cached_bending_model
from glasstwin.bending.on_supports import grid_for, sheet_of, supports_of
from glasstwin.bending.valve import touch
from glasstwin.runs.warnings import recipe_warnings
from glasstwin.scene.compiler import compile_recipe
from tests.conftest import recipe_text
from tests.test_ringing import BEND, accounted, run

# The Gen 4.5 sheet of tests/test_ringing.py at the default lift: on its fork it sags 25.9 mm in the middle and
# its edges across the hand curl 12 to 15.6 mm up; PC1 has the valve.
VALVE = BEND.replace(", lift_accel_mm_s2: 3000", "")


def valve(slot_mm: float, glass: str = ""):
    return recipe_text(VALVE.format(glass=glass, pc1=f", slot_mm: {slot_mm}", robot=""))


@pytest.fixture(scope="module")
def model():
    return cached_bending_model(valve(400))


def test_the_lips_push_is_the_sheets_own_response_about_its_rest(model):
    """The compliance under the lip is the nonlinear solve's: a 0.05 N push at the lowest node lifts it by
    compliance x 0.05 N within 2 % (the sheet about its sag, stretching included)."""
    r = valve(400)
    sheet, places = sheet_of(r), supports_of(r)["fork"]
    grid = grid_for(sheet, places)
    rest = grid.static(resting=grid.points(places))
    i, j = model.lip.push.node_ij
    push = np.zeros((grid.nx, grid.ny))
    push[i, j] = 0.05
    pushed = grid.static(resting=grid.points(places), load_n=push)
    lift_m = pushed.w_m[i, j] - rest.w_m[i, j]
    assert lift_m == pytest.approx(0.05 * model.lip.push.compliance_m_per_n, rel=0.02)
    assert -rest.w_m[i, j] == pytest.approx(model.fork.sag_m)


def test_the_lip_clears_pushes_or_meets_an_edge_by_the_opening(model):
    fork, lip, still = model.fork, model.lip, np.zeros(6)
    assert touch(fork, lip, still, half_opening_m=0.2, speed_m_s=1.0) is None
    assert touch(fork, lip, still, half_opening_m=lip.edge_high_m * 0.9, speed_m_s=1.0).edge
    wide, narrow = (touch(fork, lip, still, half_opening_m=h, speed_m_s=0.01) for h in (0.022, 0.018))
    assert not wide.edge and 0 < wide.force_n < narrow.force_n and wide.stress_pa < narrow.stress_pa
    static_n = (fork.sag_m - 0.022) / lip.push.compliance_m_per_n  # a 3.9 mm push, quasi-static at 1 cm/s
    assert wide.force_n == pytest.approx(static_n, rel=0.05)
    fast = touch(fork, lip, still, half_opening_m=0.022, speed_m_s=100.0)
    assert fast.force_n == pytest.approx(2 * static_n, rel=0.01)  # a push at once overshoots to twice
    ringing = touch(fork, lip, np.full(6, 1e-4), half_opening_m=0.022, speed_m_s=0.01)
    assert ringing.force_n > wide.force_n


def test_a_sheet_that_sags_past_the_lip_is_warned_about_and_scrapes_it():
    """validate warns where the sag alone passes half the opening; in the run the sheet rides over the lip below
    its strength: slot_touch events with their force and stress, no glass broken."""
    r = valve(40)
    (line,) = recipe_warnings(r, compile_recipe(r).geometry)
    assert "chambers.PC1.slot_mm" in line
    res = run(r, hours=0.02)
    k, events = res["kpis"], res["events"]
    touches = [e for e in events if e["event"] == "slot_touch"]
    assert touches and all(e["chamber"] == "PC1" and e["force_n"] > 0 and 0 < e["stress_mpa"] < 80 for e in touches)
    assert k["slot_touches"] == len(touches) and k["broken"] == 0 and k["delivered"] >= 1 and accounted(k)
    assert recipe_warnings(valve(400), compile_recipe(r).geometry) == []


def test_a_lip_that_pushes_a_weak_sheet_past_its_strength_breaks_it():
    res = run(valve(36, glass=", strength_mpa: 20"), hours=0.02)
    (first, *_) = [e for e in res["events"] if e["event"] == "broken"]
    assert first["cause"] == "slot_valve" and first["stress_mpa"] > 20 and first["force_n"] > 0 and "edge" not in first
    assert first["valve"] == "PC1" and first["sag_mm"] > 18
    assert res["kpis"]["broken_slot_valve"] >= 1 and accounted(res["kpis"])


def test_an_edge_below_or_above_a_lip_meets_it_head_on_and_breaks(model):
    slot_mm = round(2e3 * model.lip.edge_high_m * 0.9, 1)  # the curled edges stand above the upper lip
    res = run(valve(slot_mm), hours=0.01)
    (first, *_) = [e for e in res["events"] if e["event"] == "broken"]
    assert first["cause"] == "slot_valve" and first["edge"] is True and first["valve"] == "PC1"
    assert res["kpis"]["broken_slot_valve"] >= 1 and accounted(res["kpis"])


def test_glasstwin_sag_gives_the_least_opening_that_clears(model):
    """The least slot valve `glasstwin sag` names for the fork: a still sheet clears it, and touches one 0.2 mm
    narrower."""
    from glasstwin.bending.on_supports import sag_report

    (fork_row,) = [row for row in sag_report(valve(400))["supports"] if row["support"] == "fork"]
    least_m = 1e-3 * fork_row["min_slot_mm"]
    still = np.zeros(6)
    assert touch(model.fork, model.lip, still, half_opening_m=least_m / 2 + 1e-4, speed_m_s=1.0) is None
    assert touch(model.fork, model.lip, still, half_opening_m=least_m / 2 - 1e-4, speed_m_s=1.0) is not None
