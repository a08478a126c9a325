"""Split tests of a cell's structure: its cost, the Pareto front, the cheapest cell for a target, an Optuna search
that resumes after a kill and gives the same best point under the same seed."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.errors import GlasstwinError, RecipeError
from glasstwin.recipe.chamber import Role
from glasstwin.runs.cost import CellCosts, cell_cost
from glasstwin.runs.sweep import best_row, plan_sweep, run_sweep
from glasstwin.runs.sweep_report import pareto_front
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from tests.conftest import ROOT

BASIC = ROOT / "layouts/basic.yaml"
EXTENSION = ROOT / "layouts/extension.yaml"


def test_a_cells_cost_adds_its_stations_and_robot_and_grows_with_the_sheet():
    costs = CellCosts()
    ext = load_recipe(EXTENSION)
    assert cell_cost(ext, costs) == pytest.approx(
        costs.loader + costs.process_chamber + costs.unloader + costs.robot_two_arms_stacked
    )
    three = ext.model_copy(deep=True)
    three.chambers.insert(2, three.chambers[1].model_copy(update={"name": "PC2"}))
    assert cell_cost(three, costs) - cell_cost(ext, costs) == pytest.approx(costs.process_chamber)
    gen6 = load_recipe(ROOT / "layouts/gen6.yaml")
    area = gen6.glass.size_mm[0] * gen6.glass.size_mm[1] / 1e6
    base = sum({Role.loader: 250.0, Role.unloader: 250.0, Role.process: 1200.0}[c.role] for c in gen6.chambers)
    robot = costs.robot_one_arm if gen6.robot.arms == 1 else costs.robot_two_arms_stacked
    if gen6.robot.arms == 2 and gen6.robot.hands.value == "opposed":
        robot = costs.robot_two_arms_opposed
    assert cell_cost(gen6, costs) == pytest.approx((base + robot) * area**0.6, rel=1e-6)


def _row(i, cost, thr, lost=0, slipped=0.0):
    return {"index": i, "cost": cost, "throughput_per_h_mean": thr, "lost_max": lost, "slipped_mean": slipped}


def test_the_pareto_front_keeps_the_lossless_points_no_other_beats_on_cost_and_throughput():
    rows = [_row(0, 100, 50), _row(1, 100, 60), _row(2, 150, 55), _row(3, 200, 80), _row(4, 120, 90, lost=1), _row(5, 250, 80)]
    assert [r["index"] for r in pareto_front(rows)] == [1, 3]
    for r in rows:  # every lossless point off the front is beaten by one on it
        if r["lost_max"] == 0 and r not in pareto_front(rows):
            assert any(
                f["cost"] <= r["cost"] and f["throughput_per_h_mean"] >= r["throughput_per_h_mean"] for f in pareto_front(rows)
            )


def test_a_target_picks_the_cheapest_lossless_point_that_meets_it():
    rows = [_row(0, 100, 50), _row(1, 300, 95), _row(2, 200, 90, slipped=2.0), _row(3, 150, 99, lost=1), _row(4, 200, 91)]
    assert best_row(rows, target_per_h=90)["index"] == 4  # 2 and 4 cost the same: fewer slips first
    assert best_row(rows, allow_slips=True, target_per_h=90)["index"] == 4  # then the higher throughput
    assert best_row(rows, target_per_h=95)["index"] == 1
    assert best_row(rows, target_per_h=100) is None


@pytest.fixture
def short_calibration(monkeypatch):
    """Each point is a new recipe, calibrated on the physics engine before its timed run: briefly here."""
    monkeypatch.setenv("GLASSTWIN_CALIBRATION_HOURS", "0.03")


def test_a_grid_over_the_arms_writes_its_costs_pareto_front_and_the_cheapest_cell_for_a_target(tmp_path, short_calibration):
    out = tmp_path / "sw"
    args = ["sweep", str(BASIC), "--set", "robot.arms=1,2", "--engine", "timed", "--hours", "0.05", "--out", str(out)]
    r = CliRunner().invoke(app, [*args, "--workers", "1", "--target-per-h", "100", "--best", "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    by_arms = {row["robot.arms"]: row for row in res["rows"]}
    assert by_arms[1]["cost"] < by_arms[2]["cost"]
    assert by_arms[1]["lost_max"] == 0 and by_arms[1]["throughput_per_h_mean"] >= 100
    assert parse_recipe_text((out / "best.yaml").read_text())[0].robot.arms == 1  # the cheaper cell meets the target
    assert (out / "pareto.csv").read_text().splitlines()[0].startswith("robot.arms,cost,throughput_per_h_mean")
    assert (out / "plots/pareto.png").exists()
    assert res["pareto"][0]["robot.arms"] == 1
    (out / "best.yaml").unlink()
    r = CliRunner().invoke(app, [*args, "--target-per-h", "1000", "--best", "--json"])  # a grid's target: no new runs
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    assert res["ran"] == 0 and res["best_yaml"] is None and "No point meets 1000 glass/h" in r.stderr
    assert not (out / "best.yaml").exists()
    assert "No point meets 1000 glass/h" in res["best_sentence"]


def test_a_generation_brings_its_own_sheet_and_a_bad_count_names_the_field(tmp_path):
    plan = plan_sweep(EXTENSION, ["glass.generation=4.5,6"], "swap", 0.01, 1, engine="timed")
    sizes = [parse_recipe_text(t)[0].glass.size_mm for t in plan.texts]
    assert [list(s) for s in sizes] == [[730, 920], [1500, 1850]]
    assert any("glass.size_mm and glass.mass_kg are left out" in w for w in plan.warnings)
    with pytest.raises(RecipeError, match=r"chambers.PC1.count=0.*count"):
        plan_sweep(EXTENSION, ["chambers.PC1.count=1,0"], "swap", 0.01, 1)
    r = CliRunner().invoke(app, ["sweep", str(EXTENSION), "--set", "chambers.PC1.count=two", "--out", str(tmp_path / "b")])
    assert r.exit_code == 2 and "count" in r.output and "Traceback" not in r.output
    with pytest.raises(GlasstwinError, match="--target-per-h"):
        plan_sweep(EXTENSION, ["robot.arms=1,2"], "swap", 0.01, 1, target_per_h=-5)


SEARCH = ["line.input_interval_s=10:40:5", "robot.rotation_speed_dps=60,90,120"]
TRIALS = 6


def _search(out, seed=3, max_new=None):
    plan = plan_sweep(BASIC, SEARCH, "backward", 0.03, 1, engine="timed", search="optuna", trials=TRIALS, search_seed=seed)
    return plan, run_sweep(plan, out, workers=1, max_new=max_new)


def test_an_optuna_search_resumes_after_a_kill_and_ends_at_the_same_best_point_under_the_same_seed(tmp_path, short_calibration):
    pytest.importorskip("optuna")
    plan, first = _search(tmp_path / "killed", max_new=5)  # killed in the second batch
    assert first["ran"] == 5 and not first["complete"]
    plan, resumed = _search(tmp_path / "killed")
    assert resumed["complete"] and resumed["ran"] == TRIALS - 5 and len(resumed["rows"]) == TRIALS
    again, whole = _search(tmp_path / "whole")
    assert whole["complete"] and again.points == plan.points  # the same trials, in the same order
    assert best_row(whole["rows"])["index"] == best_row(resumed["rows"])["index"]
    assert whole["search"]["objectives"] == ["throughput"] and len(whole["search"]["best_so_far"]) == TRIALS
    assert (tmp_path / "whole/plots/search.png").exists()
    grid = {(a, b) for a in (10, 15, 20, 25, 30, 35, 40) for b in (60, 90, 120)}
    assert {(p["line.input_interval_s"], p["robot.rotation_speed_dps"]) for p in plan.points} <= grid
    with pytest.raises(GlasstwinError, match="holds a different sweep"):
        _search(tmp_path / "whole", seed=4)


def test_a_study_runs_each_split_from_its_cell_and_tables_the_pick_beside_the_paper(tmp_path, short_calibration):
    study = tmp_path / "study.yaml"
    study.write_text(
        f"name: tiny\nrecipe: {BASIC}\nengine: timed\nhours: 0.03\npolicy: backward\nsplits:\n"
        "  - {parameter: Glass input interval, set: 'line.input_interval_s=20,30', paper_optimal: 20 s, prefer: high}\n"
        "  - {parameter: Transfer robot type, set: ['robot.arms=1,2'], paper_optimal: two-hands type}\n"
    )
    r = CliRunner().invoke(app, ["study", str(study), "--out", str(tmp_path / "out"), "--workers", "1", "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    interval, robot = res["splits"]
    assert interval["paper_optimal"] == "20 s" and interval["pick"] is not None
    assert robot["pick"] == {"robot.arms": 1}  # the basic cell is input-bound: the second hand moves no more glass
    assert robot["bottleneck"] == "input_interval" and "input interval" in robot["why"]
    md = (tmp_path / "out/study.md").read_text()
    assert "| Transfer robot type | - | two-hands type | 1, 2 | 1 |" in md
    assert (tmp_path / "out/transfer-robot-type/results.csv").exists()
    study.write_text(f"recipe: {BASIC}\nsplits:\n  - {{parameter: x, set: 'line.input_interval_s=20', prefer: sideways}}\n")
    r = CliRunner().invoke(app, ["study", str(study), "--out", str(tmp_path / "bad")])
    assert r.exit_code == 2 and "splits[0].prefer" in r.output and "Traceback" not in r.output


def test_the_shipped_paper_study_plans_every_split_before_anything_runs():
    from glasstwin.runs.study import load_study

    path = ROOT / "studies/paper.yaml"
    study = load_study(path)
    for sp in study.splits:
        recipe = path.parent / (sp.recipe or study.recipe)
        plan = plan_sweep(recipe, sp.set, study.policy, sp.hours or study.hours, 1, sp.engine or study.engine, study.costs)
        assert len(plan.points) >= 2, sp.parameter
