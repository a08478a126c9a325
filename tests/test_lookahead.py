"""The look-ahead dispatcher: its futures start from the cell's state, see only what the rules see, and it is no
worse than the rule it follows on a cell with faults."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.errors import GlasstwinError
from glasstwin.policies.scripted import SCRIPTED
from glasstwin.runs.lookahead import LookAhead, parse_spec
from glasstwin.runs.simulate import named_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from tests.conftest import ROOT

_SCENES: dict = {}
# A small cell with frequent faults and varying process times: two parallel chambers that fail every 6 min on
# average, so the rules' choices matter within minutes.
FAULTY = """name: faulty
line: {input_interval_s: 30}
robot: {arms: 2, hands: opposed}
chambers:
  - {name: LD, role: loader, angle_deg: 0}
  - {name: CLN, role: process, step: 1, process_time_s: 20, angle_deg: 72}
  - {name: DEP1, role: process, step: 2, process_time_s: 60, process_time_cv: 0.2, mtbf_h: 0.1, mttr_min: 3, angle_deg: 144}
  - {name: DEP2, role: process, step: 2, process_time_s: 60, process_time_cv: 0.2, mtbf_h: 0.1, mttr_min: 3, angle_deg: 216}
  - {name: ULD, role: unloader, angle_deg: 288}
"""


def _timed(name: str) -> TimedCell:
    """A shipped layout (or FAULTY) on the planner's timing (these tests pin the dispatcher, not the calibration)."""
    if name not in _SCENES:
        path = ROOT / "layouts" / (name if name.endswith(".yaml") else f"{name}.yaml")
        recipe = parse_recipe_text(FAULTY)[0] if name == "faulty" else load_recipe(path)
        _SCENES[name] = compile_recipe(recipe)
    scene = _SCENES[name]
    return TimedCell(scene, 1, calibration=Calibration.from_planner(scene))


def _run(cell: TimedCell, policy, hours: float, seed: int) -> TimedCell:
    cell.reset(seed=seed)
    while cell.time[0] < hours * 3600.0:
        cell.step([policy(cell, 0)])
        cell.check_conservation()
    return cell


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("lookahead:depth=3", "depth=3"),
        ("lookahead:rules=swap+nope", "nope"),
        ("lookahead:samples=0", "samples"),
        ("lookahead:horizon_s=abc", "horizon_s"),
        ("lookahead:actions=some", "actions"),
        ("lookahead:loss_cost=-1", "loss_cost"),
    ],
)
def test_a_bad_spec_names_what_is_wrong(spec, words):
    with pytest.raises(GlasstwinError, match=words):
        parse_spec(spec)


def test_a_spec_sets_its_fields():
    s = parse_spec("lookahead:rules=swap+least-slack,actions=all,samples=2,horizon_s=90,loss_cost=1.5")
    assert (s.rules, s.actions, s.samples, s.horizon_s, s.loss_cost) == ("swap+least-slack", "all", 2, 90.0, 1.5)
    assert parse_spec(s.spec()) == s


def test_a_future_starts_where_the_cell_is():
    """On a cell without draws, a row copied from the cell and run under a rule is the cell's own future."""
    cell = _run(_timed("extension"), named_policy("swap"), 0.05, seed=0)
    la = LookAhead(parse_spec("lookahead:rules=swap"))
    sim = la.prepare(cell)
    assert la.samples == 1  # nothing to draw: one future is exact
    cell.copy_into(0, sim, np.array([0]))
    swap, t0, d0 = named_policy("swap"), float(cell.time[0]), int(cell.counters.delivered[0])
    while cell.time[0] < t0 + 600.0:
        cell.step([swap(cell, 0)])
    while sim.time[0] < t0 + 600.0:
        sim.step([swap(sim, 0)], ids=np.array([0]))
    assert sim.time[0] == cell.time[0] and sim.counters.delivered[0] == cell.counters.delivered[0] > d0


def test_it_does_not_see_or_use_up_the_cells_future():
    """Faults fall in calendar time from the cell's own streams: the same under the look-ahead as under a rule, so
    its futures neither read the cell's draws nor use them up; and a future's next fault is drawn again."""
    la = named_policy("lookahead:horizon_s=120,samples=2", 0)
    ruled = _run(_timed("faulty"), named_policy("swap"), 0.2, seed=4)
    looked = _run(_timed("faulty"), la, 0.2, seed=4)
    faults = [[e["t"] for e in c.events[0] if e["event"] == "fault"] for c in (ruled, looked)]
    n = min(len(f) for f in faults)
    assert n >= 1 and faults[0][:n] == faults[1][:n] and la.cost()["decisions"] > 0
    up = np.isfinite(looked.next_fault[0])
    looked.copy_into(0, la._sim, np.arange(2))
    la._draw_futures(la._sim, np.arange(2), np.arange(2))
    assert not np.allclose(la._sim.next_fault[:2][:, up], looked.next_fault[0][up])


def test_it_is_no_worse_than_the_rules_it_follows_on_a_cell_with_faults():
    """Choosing at each decision between the futures of swap, least-slack and fetch-ahead: over three seeds it
    delivers at least as many as the best of them and loses no more (the cell's draws are the same for all: one
    stream per chamber and seed), and it did look ahead (the rules disagree)."""
    seeds, hours = (0, 1, 2), 0.25
    rules = {
        r: [_run(_timed("faulty"), named_policy(r), hours, s).counters for s in seeds]
        for r in ("swap", "least-slack", "fetch-ahead")
    }
    la = named_policy("lookahead:rules=swap+least-slack+fetch-ahead,horizon_s=180,samples=2", 0)
    looked = [_run(_timed("faulty"), la, hours, s).counters for s in seeds]
    best = max(sum(int(c.delivered[0]) for c in cs) for cs in rules.values())
    assert sum(int(c.delivered[0]) for c in looked) >= best
    assert sum(int(c.lost()[0]) for c in looked) <= min(sum(int(c.lost()[0]) for c in cs) for cs in rules.values())
    assert la.cost()["decisions"] > 0


def test_the_default_rules_take_in_the_rule_that_does_best_on_the_recipe():
    """``best`` leaves fab-rule out (it is the best rule of no shipped layout), but on robot_bound it is 7 % ahead of
    every other: the look-ahead measures the recipe's best rule (as the warm start's teacher is picked) and follows
    it too. Where the best rule is in the set already, the set is as it was."""
    bound = LookAhead(parse_spec("lookahead"))
    bound.prepare(_timed("examples/robot_bound.yaml"))
    assert bound.rule_names == ["cycle", "fetch-ahead", "swap", "fab-rule"]  # least-slack runs swap's steps without limits
    extension = LookAhead(parse_spec("lookahead"))
    extension.prepare(_timed("extension"))
    # fetch-ahead, its best rule, is in the set; it runs the best schedule there, so the searched cycle is left out
    assert extension.rule_names == ["fetch-ahead", "swap"]


def test_on_a_deterministic_cell_it_follows_the_searched_best_cycle():
    """On robot_bound the best schedule carries two glasses out of the loader and swaps them through the chambers, a
    cycle no rule runs: the look-ahead follows it and delivers more than every rule. A cell with random draws has no
    such cycle: ``best`` leaves it out, and asking for it names the random parts."""
    delivered = {}
    for name in ("fab-rule", "fetch-ahead", "swap"):
        delivered[name] = int(_run(_timed("examples/robot_bound.yaml"), SCRIPTED[name], 0.5, 0).counters.delivered[0])
    la = LookAhead(parse_spec("lookahead"))
    cell = _run(_timed("examples/robot_bound.yaml"), la, 0.5, 0)
    assert la.on_cycle > 0 and la.cycle.figures["cycle_s"] < 3600.0 / 148.0
    assert int(cell.counters.delivered[0]) > max(delivered.values()), delivered
    # The table reads what the cell holds and where, not its counts: a glass that slipped on the physics engine (and
    # stayed on its hand) leaves the cell on the schedule.
    cell.counters.slipped[0] += 1
    assert la.cycle.lookup(cell, 0) is not None
    random_cell = _timed("faulty")
    best = LookAhead(parse_spec("lookahead"))
    best.prepare(random_cell)
    assert best.cycle is None and "cycle" not in best.rule_names
    with pytest.raises(GlasstwinError, match="deterministic cell.*process times vary"):
        LookAhead(parse_spec("lookahead:rules=swap+cycle")).prepare(random_cell)


def test_run_names_the_lookahead_and_reports_its_cost(tmp_path):
    runner = CliRunner()
    args = ["run", str(ROOT / "layouts" / "basic.yaml"), "--engine", "timed", "--hours", "0.05", "--json"]
    r = runner.invoke(app, [*args, "--policy", "lookahead:horizon_s=60"])
    assert r.exit_code == 0, r.output
    k = json.loads(r.output)
    assert k["delivered"] > 0 and k["dispatch_ms_per_decision"] > 0
    bad = runner.invoke(app, [*args, "--policy", "lookahead:samples=x"])
    assert bad.exit_code == 2 and "samples" in bad.output
    also = ["eval", str(ROOT / "layouts" / "basic.yaml"), "--policy", str(tmp_path / "brain.onnx"), "--also"]
    bad = runner.invoke(app, [*also, "lookahead:depth=2"])
    assert bad.exit_code == 2 and "--also" in bad.output and "depth" in bad.output


def test_sweep_and_timetable_take_the_lookahead(tmp_path):
    runner = CliRunner()
    basic, spec = str(ROOT / "layouts" / "basic.yaml"), "lookahead:horizon_s=60"
    sweep = ["sweep", basic, "--set", "line.input_interval_s=20,25", "--policy", spec, "--hours", "0.01"]
    r = runner.invoke(app, [*sweep, "--engine", "timed", "--workers", "1", "--out", str(tmp_path / "sw"), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["complete"]
    png = tmp_path / "tt.png"
    r = runner.invoke(app, ["timetable", basic, "--policy", spec, "--span-s", "120", "-o", str(png), "--json"])
    assert r.exit_code == 0, r.output
    assert png.stat().st_size > 10_000


def test_loss_cost_takes_each_lost_glass_from_its_futures_value():
    """On the same futures (a plan's samples are drawn from the look-ahead's seed and decision), each glass a future
    loses lowers the plan's value by ``loss_cost`` delivery rewards and nothing else changes."""
    cell = _run(_timed("fab_mix"), named_policy("fab-rule"), 0.1, seed=0)
    first = np.array([SCRIPTED["fab-rule"](cell, 0), SCRIPTED["least-slack"](cell, 0)])
    values, lost = {}, {}
    for cost in (0.0, 2.0):
        la = LookAhead(parse_spec(f"lookahead:rules=fab-rule+least-slack,horizon_s=900,samples=2,loss_cost={cost:g}"))
        sim = la.prepare(cell)
        values[cost] = la.values(cell, 0, first, np.arange(2))
        lost[cost] = (sim.counters.lost()[:4] - cell.counters.lost()[0]).reshape(2, 2).mean(axis=1)
    assert (lost[0.0] == lost[2.0]).all() and lost[0.0].max() > 0  # fab-rule strands glass past its residency limit
    assert values[0.0] - values[2.0] == pytest.approx(2.0 * cell.rw.delivered * lost[0.0])
