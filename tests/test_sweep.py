"""Split tests: the rotation-speed threshold, resuming a killed sweep, errors before any point runs."""

from __future__ import annotations

import json

import pytest

from glasstwin.errors import GlasstwinError
from glasstwin.runs.sweep import parse_values, plan_sweep, run_sweep, write_best
from glasstwin.scene.loading import parse_recipe_text
from tests.conftest import ROOT

# Basic layout; the rotation ramps to speed in 0.5 s (so a speed sweep scales the acceleration too) and the
# guide pins stand 300 mm off the glass, so friction alone holds it until it slides into them.
LOOSE = """
name: basic-loose-pins
glass: {friction: 0.6}
robot: {arms: 1, rotation_speed_dps: 90, rotation_ramp_s: 0.5, guide_pin_clearance_mm: 300}
chambers: [{name: LD, role: loader}, {name: ULD, role: unloader}]
"""


@pytest.fixture
def loose(tmp_path):
    p = tmp_path / "loose.yaml"
    p.write_text(LOOSE)
    return p


def _threshold(rows, friction):
    lossy = [r["robot.rotation_speed_dps"] for r in rows if r["glass.friction"] == friction and r["lost_max"] > 0]
    return min(lossy) if lossy else None


def test_rotation_speed_sweep_finds_a_loss_threshold_that_rises_with_friction(loose, tmp_path):
    plan = plan_sweep(loose, ["robot.rotation_speed_dps=60:240:60", "glass.friction=0.3,0.9"], "backward", 0.012, 1)
    res = run_sweep(plan, tmp_path / "sw", workers=2)
    rows = res["rows"]
    assert res["complete"] and len(rows) == 8
    slow = [r for r in rows if r["robot.rotation_speed_dps"] == 60]
    assert all(r["lost_max"] == 0 and r["delivered_mean"] > 0 for r in slow)
    low, high = _threshold(rows, 0.3), _threshold(rows, 0.9)
    assert low is not None and high is not None, rows
    assert high > low
    assert (tmp_path / "sw/results.csv").exists() and (tmp_path / "sw/results.md").exists()
    assert {p.split("/")[-1] for p in res["plots"]} == {"robot.rotation_speed_dps.png", "glass.friction.png", "pareto.png"}
    best = write_best(plan, rows, tmp_path / "sw")
    text = best.read_text()
    assert text.startswith("# Written by `glasstwin sweep`") and "no glass lost" in text
    recipe, _ = parse_recipe_text(text)
    chosen = [r for r in rows if r["lost_max"] == 0]
    assert recipe.robot.rotation_speed_dps in {r["robot.rotation_speed_dps"] for r in chosen}


def test_killed_sweep_resumes_without_losing_or_repeating_points(loose, tmp_path):
    plan = plan_sweep(loose, ["robot.rotation_speed_dps=60,90,120"], "backward", 0.005, 2)
    out = tmp_path / "sw"
    first = run_sweep(plan, out, workers=2, max_new=4)  # "killed" after 4 of 6 runs
    assert first["ran"] == 4 and not first["complete"] and not (out / "results.csv").exists()
    before = {p.name: p.stat().st_mtime_ns for p in (out / "points").glob("*.json")}
    (out / "points" / "p0002_s1.json.tmp").write_text("{half a result")  # a write cut short by the kill
    second = run_sweep(plan, out, workers=2)
    assert second["ran"] == 2 and second["complete"]
    after = {p.name: p.stat().st_mtime_ns for p in (out / "points").glob("*.json")}
    assert len(after) == 6 and all(after[n] == t for n, t in before.items())
    records = [json.loads((out / "points" / n).read_text()) for n in sorted(after)]
    assert sorted((r["index"], r["seed"]) for r in records) == [(i, s) for i in range(3) for s in range(2)]
    third = run_sweep(plan, out, workers=2)
    assert third["ran"] == 0
    other = plan_sweep(loose, ["robot.rotation_speed_dps=60,90"], "backward", 0.005, 2)
    with pytest.raises(GlasstwinError, match="different sweep"):
        run_sweep(other, out)


def test_sweep_errors_name_the_field_before_running(loose, tmp_path):
    with pytest.raises(GlasstwinError, match="unknown field 'rotation_sped_dps' in robot; did you mean 'rotation_speed_dps'"):
        plan_sweep(loose, ["robot.rotation_sped_dps=1,2"], "backward", 0.01, 1)
    with pytest.raises(GlasstwinError) as exc:
        plan_sweep(loose, ["robot.arms=1,3"], "backward", 0.01, 1)
    assert "--set robot.arms=3: robot.arms" in "\n".join(exc.value.lines())
    with pytest.raises(GlasstwinError, match="no chamber named 'PM9'"):
        plan_sweep(loose, ["chambers.PM9.process_time_s=10"], "backward", 0.01, 1)
    with pytest.raises(GlasstwinError, match="unknown policy"):
        plan_sweep(loose, ["glass.friction=0.5"], "smart", 0.01, 1)
    assert not (tmp_path / "sweeps").exists()
    assert parse_values("x", "60:120:30") == (60, 90, 120)
    assert parse_values("x", "0.3,0.6") == (0.3, 0.6)
    assert parse_values("x", "[1000,1000],[1500,1850]") == ([1000, 1000], [1500, 1850])


@pytest.mark.parametrize("assignment", ["=5", " =5", ".=5"])
def test_an_assignment_without_a_field_is_one_error_line_naming_it(loose, assignment):
    with pytest.raises(GlasstwinError) as exc:
        plan_sweep(loose, ["glass.friction=0.5", assignment], "backward", 0.01, 1)
    lines = exc.value.lines()
    assert len(lines) == 1 and lines[0].startswith(f"--set {assignment}:"), lines


def test_chamber_field_by_name(tmp_path):
    p = tmp_path / "ext.yaml"
    p.write_text("chambers: [{name: LD, role: loader}, {name: PC1, role: process}, {name: ULD, role: unloader}]\n")
    plan = plan_sweep(p, ["chambers.PC1.process_time_s=20,40"], "swap", 0.01, 1)
    assert [parse_recipe_text(t)[0].chambers[1].process_time_s for t in plan.texts] == [20, 40]


def test_best_point_prefers_fewer_slips_unless_slips_are_allowed():
    from glasstwin.runs.sweep import best_row

    rows = [
        {"index": 0, "lost_max": 1, "throughput_per_h_mean": 99.0, "slipped_mean": 0.0},  # lost glass: never chosen
        {"index": 1, "lost_max": 0, "throughput_per_h_mean": 90.0, "slipped_mean": 3.0},
        {"index": 2, "lost_max": 0, "throughput_per_h_mean": 85.0, "slipped_mean": 0.0},
    ]
    assert best_row(rows)["index"] == 2
    assert best_row(rows, allow_slips=True)["index"] == 1
    assert best_row(rows[:1]) is None


def test_timetable_marks_handling_incidents(tmp_path):
    from glasstwin.review.timetable import plot_timetable

    events = [
        {"t": 1.0, "event": "get_start", "glass": 0, "chamber": "LD", "hand": 0},
        {"t": 2.0, "event": "slipped", "glass": 0, "chamber": None, "hand": 0},
        {"t": 3.0, "event": "broken", "glass": 0, "chamber": None, "hand": 0},
        {"t": 4.0, "event": "slot_touch", "glass": 1, "chamber": "ULD", "hand": 0},
        {"t": 5.0, "event": "cassette_touch", "glass": 1, "chamber": "LD", "hand": 0},
    ]
    info = plot_timetable(events, ["LD", "ULD"], 1, tmp_path / "t.png", 0.0, 10.0)
    assert info["incidents"] == 4 and (tmp_path / "t.png").exists()


def test_a_sweep_over_a_new_chamber_field_reports_an_interval_over_seeds(tmp_path):
    """The new chamber fields sweep like any other; seeds differ where the cell is random."""
    plan = plan_sweep(ROOT / "layouts" / "extension_variable.yaml", ["chambers.PC1.process_time_cv=0.1,0.3"], "swap", 0.1, 2)
    res = run_sweep(plan, tmp_path / "sw", workers=2)
    rows = {r["chambers.PC1.process_time_cv"]: r for r in res["rows"]}
    assert set(rows) == {0.1, 0.3} and all(r["seeds_done"] == 2 for r in rows.values())
    assert all(r["throughput_per_h_ci95"] > 0.0 for r in rows.values()), "process times differ from seed to seed"
    md = (tmp_path / "sw" / "results.md").read_text()
    assert "95 % interval" in md and "scrapped" in md


def test_timetable_draws_cleanings_faults_and_holds():
    from glasstwin.review.timetable import timetable_rows

    events = [
        {"t": 0.0, "event": "process_start", "glass": 0, "chamber": "P", "hand": None},
        {"t": 5.0, "event": "fault", "glass": -1, "chamber": "P", "hand": None},
        {"t": 5.0, "event": "process_hold", "glass": 0, "chamber": "P", "hand": None},
        {"t": 65.0, "event": "repair", "glass": -1, "chamber": "P", "hand": None},
        {"t": 65.0, "event": "process_resume", "glass": 0, "chamber": "P", "hand": None},
        {"t": 90.0, "event": "process_end", "glass": 0, "chamber": "P", "hand": None},
        {"t": 100.0, "event": "clean_start", "glass": -1, "chamber": "P", "hand": None},
        {"t": 130.0, "event": "clean_end", "glass": -1, "chamber": "P", "hand": None},
    ]
    kinds = {(a, b, k) for a, b, k in timetable_rows(events, ["P"], 1, 200.0)["P"]}
    assert {(5.0, 65.0, "failed"), (5.0, 65.0, "held (fault)"), (100.0, 130.0, "cleaning")} <= kinds
    assert (0.0, 5.0, "processing") in kinds and (65.0, 90.0, "processing") in kinds


def test_a_point_without_a_figure_is_drawn_without_a_mark(tmp_path):
    """A bending figure none of a point's sheets gave (every one broke before its put) is None in its row; the
    plot leaves that point out of its panel rather than failing."""
    from glasstwin.runs.sweep_report import aggregate, plot_sweep

    p = tmp_path / "ext.yaml"
    p.write_text("chambers: [{name: LD, role: loader}, {name: PC1, role: process}, {name: ULD, role: unloader}]\n")
    plan = plan_sweep(p, ["chambers.PC1.process_time_s=20,40"], "swap", 0.01, 1)
    kpis = {"throughput_per_h": 50.0, "lost": 0, "bound_per_h": 60.0, "max_contact_stress_mpa": 20.0}
    records = [[kpis], [{**kpis, "max_contact_stress_mpa": None}]]
    rows = aggregate(plan, records)
    assert rows[1]["max_contact_stress_mpa_mean"] is None
    (path,) = plot_sweep(plan, rows, tmp_path)
    assert (tmp_path / "plots").is_dir() and path.endswith(".png")
