"""The draws' count (``metrics/seed_bound.py``, ``bound --hindsight`` without ``--search-s``): no schedule on a seed
delivers more by T than that seed's own draws allow.

The tests try to break the claim with every scripted rule and random policies on timed cells with each kind of
draw: process times that vary, faults that hold the glass, faults that scrap it beside cleanings, three steps with
parallel chambers. The motions take the planner's durations (``Calibration.from_planner``), which the count's
motion floor is, so no physics runs. A count far above what the best rule delivers would pass them too, so one
test holds it to fetch-ahead on ``extension_variable``, whose only chamber is its bottleneck.
"""

import json

import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.metrics import seed_bound
from glasstwin.metrics.seed_bound import down_intervals_s, most_by_draws, up_s
from glasstwin.policies import get_policy, scripted_for
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe
from glasstwin.twin.variability import chamber_randomness
from tests.conftest import ROOT

HOURS = 0.5
LAYOUTS = [
    "layouts/extension_variable.yaml",
    "layouts/faults.yaml",
    "layouts/fab_mix.yaml",
    "layouts/examples/three_step_faults.yaml",
]


def _delivered(scene, cal, policy, seed: int) -> tuple[int, float]:
    cell = TimedCell(scene, 1, calibration=cal)
    cell.reset(seed=seed)
    k = run_policy(scene, policy, HOURS, cell=cell)["kpis"]
    return k["delivered"], 3600.0 * k["sim_hours"]


@pytest.mark.parametrize("layout", LAYOUTS, ids=[p.split("/")[-1][:-5] for p in LAYOUTS])
def test_no_policy_delivers_more_than_the_seeds_draws_allow(layout):
    scene = compile_recipe(load_recipe(ROOT / layout))
    cal = Calibration.from_planner(scene)
    rules = [get_policy(n) for n in scripted_for(scene.recipe.robot.arms)]
    for seed in (0, 55):  # seed 55 meets faults within the half hour on faults, fab_mix and three_step_faults
        for policy in [*rules, get_policy("random", seed=seed)]:
            delivered, sim_s = _delivered(scene, cal, policy, seed)
            most = most_by_draws(scene, seed, sim_s)
            assert delivered <= most["most_delivered"], (policy, seed, most["steps"])


def test_the_count_is_near_what_the_best_rule_delivers_where_a_chamber_is_the_bottleneck():
    scene = compile_recipe(load_recipe(ROOT / "layouts/extension_variable.yaml"))
    cal = Calibration.from_planner(scene)
    for seed in (0, 1):
        delivered, sim_s = _delivered(scene, cal, get_policy("fetch-ahead"), seed)
        most = most_by_draws(scene, seed, sim_s)
        assert most["bottleneck"] == "step1"
        assert delivered >= 0.95 * most["most_delivered"]


def test_faults_are_the_cells_own_and_take_up_time(monkeypatch):
    scene = compile_recipe(load_recipe(ROOT / "layouts/faults.yaml"))
    var = chamber_randomness(scene.recipe)
    k = next(i for i, m in enumerate(var.mtbf_s) if m < float("inf"))
    down = down_intervals_s(2, k, var.mtbf_s[k], var.mttr_s[k], 7200.0)
    cell = TimedCell(scene, 1, calibration=Calibration.from_planner(scene))
    cell.reset(seed=2)
    run_policy(scene, get_policy("swap"), 2.0, cell=cell)
    name = scene.recipe.chambers[k].name
    seen = [e["t"] for e in cell.events[0] if e["event"] == "fault" and e["chamber"] == name]
    assert seen and [round(a, 6) for a, _ in down] == [round(t, 6) for t in seen]
    a, b = down[0]
    assert up_s(down, 0.0, b) == pytest.approx(a)
    # The faults cost this seed glasses: without them its count is higher.
    with_faults = most_by_draws(scene, 2, 7200.0)["most_delivered"]
    monkeypatch.setattr(seed_bound, "down_intervals_s", lambda *args: [])
    assert with_faults < most_by_draws(scene, 2, 7200.0)["most_delivered"]


def test_cli_reports_each_seeds_count_and_refuses_its_misuse():
    runner = CliRunner()
    res = runner.invoke(app, ["bound", str(ROOT / "layouts/extension_variable.yaml"), "--hindsight", "--seeds", "2",
                              "--hours", "0.25", "--json"])  # fmt: skip
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)["draws_bound"]
    assert [r["seed"] for r in got["seeds"]] == [0, 1]
    assert got["most_delivered_mean"] == pytest.approx(sum(r["most_delivered"] for r in got["seeds"]) / 2)
    assert 0.9 < got["policies"]["fetch-ahead"]["fraction"] <= 1.0
    # A cell that draws nothing at random has one count, its chambers' own.
    res = runner.invoke(app, ["bound", str(ROOT / "layouts/two_step_cluster.yaml"), "--hindsight", "--hours", "0.25", "--json"])
    assert res.exit_code == 0, res.output
    (row,) = json.loads(res.stdout)["draws_bound"]["seeds"]
    assert row["bottleneck"].startswith("step") and row["policies"]["swap"]["delivered"] <= row["most_delivered"]
    res = runner.invoke(app, ["bound", str(ROOT / "layouts/basic.yaml"), "--hindsight", "--steady"])
    assert res.exit_code == 2 and "--steady" in res.output


def test_run_reports_the_seeds_count_beside_its_deliveries():
    res = CliRunner().invoke(
        app,
        [
            "run",
            str(ROOT / "layouts/faults.yaml"),
            "--policy",
            "swap",
            "--engine",
            "timed",
            "--hours",
            "0.3",
            "--seed",
            "2",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    k = json.loads(res.stdout)
    assert 0 < k["delivered"] <= k["draws_most_delivered"]
    assert k["fraction_of_draws_bound"] == pytest.approx(k["delivered"] / k["draws_most_delivered"])
