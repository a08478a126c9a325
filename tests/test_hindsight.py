"""The hindsight optimum (``best_schedule(seed=s)``, ``bound --hindsight``): no dispatcher beats it on its seed.

With one seed's draws known in advance a cell with process-time variation, faults and input jitter is
deterministic, and the search claims the earliest time at which any schedule delivers each glass on that
seed. These tests try to break the claim: the scripted rules, random policies, the look-ahead and a brain's
decision path (a network over the observation, random weights) each run the same seed on the same timed
cell and must never deliver their d-th glass sooner. The motions take the planner's durations
(``Calibration.from_planner``), so no physics runs.
"""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.engines.calibration import Calibration
from glasstwin.engines.timed import TimedCell
from glasstwin.policies import get_policy, scripted_for
from glasstwin.runs.draws import SeedDraws
from glasstwin.runs.optimum import best_schedule
from glasstwin.runs.simulate import named_policy, run_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import parse_recipe_text
from glasstwin.twin.observations import observe
from tests.conftest import ROOT
from tests.test_lookahead import FAULTY

# FAULTY's first deposition chamber scraps the glass inside when it fails, and the input has jitter.
SCRAPPING = (
    FAULTY.replace("name: faulty", "name: faulty_scrap")
    .replace("input_interval_s: 30}", "input_interval_s: 30, input_jitter_s: 5}")
    .replace("mttr_min: 3, angle_deg: 144", "mttr_min: 3, on_fault: scrap, angle_deg: 144")
)


def _scene(text: str):
    return compile_recipe(parse_recipe_text(text)[0])


def _brain_like(scene, seed: int):
    """A brain's decision path with random weights: a two-layer network over the observation, the mask applied."""
    probe = TimedCell(scene, 1, calibration=Calibration.from_planner(scene), log_events=False)
    kind = scene.recipe.observation
    n = observe(probe, kind, probe.valid_mask()).shape[1]
    rng = np.random.default_rng(seed)
    w1, w2 = rng.normal(size=(n, 32)) / math.sqrt(n), rng.normal(size=(32, probe.actions.n))

    def policy(cell, c: int) -> int:
        mask = cell.valid_mask()
        logits = np.tanh(observe(cell, kind, mask)[c] @ w1) @ w2
        return int(np.argmax(np.where(mask[c], logits, -np.inf)))

    return policy


def _delivery_times(scene, cal, policy, horizon_s: float, seed: int) -> np.ndarray:
    cell = TimedCell(scene, 1, calibration=cal)
    cell.reset(seed=seed)
    res = run_policy(scene, policy, horizon_s / 3600.0, seed=seed, cell=cell)
    return np.array([e["t"] for e in res["events"] if e["event"] == "delivered"])


def _policies(scene, seed: int) -> list:
    out = [(n, get_policy(n)) for n in scripted_for(scene.recipe.robot.arms)]
    out += [(f"random{s}", get_policy("random", seed=s)) for s in (1, 2)]
    out += [("lookahead", named_policy("lookahead:horizon_s=120,samples=2", seed)), ("brain-like", _brain_like(scene, seed))]
    return out


def _check(scene, horizon_s: float, seed: int, max_states: int = 2_000_000) -> dict:
    cal = Calibration.from_planner(scene)
    best = best_schedule(scene, horizon_s, calibration=cal, seed=seed, max_states=max_states)
    earliest = np.array(best["delivery_s"])
    exact = earliest[earliest <= best["exact_until_s"] + 1e-6]
    assert best["delivered"] == len(exact) >= 1 and (np.diff(earliest) >= 0).all()
    for name, policy in _policies(scene, seed):
        times = _delivery_times(scene, cal, policy, horizon_s, seed)
        times = times[times <= best["exact_until_s"] + 1e-6]
        assert len(times) <= best["delivered"], (seed, name, len(times), best["delivered"])
        sooner = np.flatnonzero(times < exact[: len(times)] - 1e-6)
        assert len(sooner) == 0, (seed, name, times[sooner[:3]], exact[sooner[:3]])
    return best


@pytest.mark.parametrize("seed", [2, 3])  # a chamber fails at 83 s, at 65 s
def test_no_dispatcher_beats_the_hindsight_optimum_on_a_cell_that_fails_and_varies(seed):
    best = _check(_scene(FAULTY), 240.0, seed)
    assert best["exact"] and best["kpis"]["faults"] >= 1  # the seed's faults fall within the horizon


def test_no_dispatcher_beats_it_where_a_fault_scraps_and_the_input_jitters():
    """Losses allowed, and the wait for a fault that only hindsight has; a state limit that stops the search short
    makes it exact only up to where it stopped, and it says so."""
    best = _check(_scene(SCRAPPING), 200.0, seed=3, max_states=40_000)  # DEP1 fails at 65 s
    assert not best["exact"] and 0 < best["exact_until_s"] < 200.0


def test_the_draws_the_search_reads_are_the_runs():
    """A cell whose streams are the search's cursors (runs/draws.py) runs a seed exactly as the seed's own cell."""
    scene = _scene(SCRAPPING)
    cal = Calibration.from_planner(scene)
    real = TimedCell(scene, 1, calibration=cal)
    real.reset(seed=3)
    replayed = TimedCell(scene, 1, calibration=cal)
    SeedDraws(scene, 3).install(replayed)
    replayed.reset()
    for cell in (real, replayed):
        run_policy(scene, get_policy("swap"), 0.2, seed=3, cell=cell)
    assert real.events[0] == replayed.events[0] and any(e["event"] == "fault" for e in real.events[0])


def test_bound_hindsight_reports_each_seed_and_refuses_what_it_cannot_do():
    runner = CliRunner()
    faults = str(ROOT / "layouts/faults.yaml")
    args = ["bound", faults, "--engine", "timed", "--search-s", "120", "--hindsight", "--seeds", "2", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    h = json.loads(res.stdout)["hindsight"]
    assert [r["seed"] for r in h["seeds"]] == [0, 1] and h["exact"]
    for r in h["seeds"]:
        assert all(p["delivered"] <= r["delivered"] and 0 <= p["pace"] <= 1 + 1e-9 for p in r["policies"].values())
    assert set(h["policies"]) >= {"swap", "fetch-ahead", "random"}
    for bad, words in [
        (["--hindsight", "--steady"], "--steady"),
        (["--search-s", "60", "--seeds", "2"], "--hindsight"),
        (["--search-s", "60", "--hindsight", "--also", "nope"], "--also"),
    ]:
        res = runner.invoke(app, ["bound", faults, "--engine", "timed", *bad])
        assert res.exit_code == 2 and words in res.output and "Traceback" not in res.output, res.output


def test_eval_holds_every_policy_to_each_seeds_hindsight_optimum():
    runner = CliRunner()
    faults = str(ROOT / "layouts/faults.yaml")
    args = ["eval", faults, "--policy", "swap", "--engine", "timed", "--hours", "0.03", "--seeds", "2", "--json"]
    res = runner.invoke(app, [*args, "--hindsight-s", "100"])
    assert res.exit_code == 0, res.output
    result = json.loads(res.stdout)
    assert [o["seed"] for o in result["hindsight"]] == [0, 1]
    for row in [result["brain"], *result["baselines"]]:
        assert len(row["fraction_of_hindsight_per_seed"]) == 2
        assert all(0 <= f <= 1 for f in row["fraction_of_hindsight_per_seed"]) and 0 <= row["pace_of_hindsight"] <= 1
    assert max(row["fraction_of_hindsight"] for row in result["baselines"]) > 0
    for bad, words in [(["--engine", "physics"], "--engine timed"), (["--hours", "0.01"], "--hours")]:
        res = runner.invoke(app, [*args, "--hindsight-s", "100", *bad])
        assert res.exit_code == 2 and words in res.output and "Traceback" not in res.output, res.output


@pytest.mark.slow  # about 40 s: a training run and a search of 300 s on the measured durations
def test_a_learned_brain_does_not_beat_it_either(tmp_path):
    """A brain trained by the project's trainer (cloned from swap, then a PPO iteration), run through
    onnxruntime as eval runs it, on a seed of ``faults`` whose first fault falls at 193 s."""
    import yaml

    from glasstwin.runs.simulate import resolve_policy
    from glasstwin.scene.loading import load_recipe
    from glasstwin.training.population import make_trainer
    from tests.test_training import SMALL

    cfg = dict(SMALL, env={"n_cells": 8, "episode_hours": 0.1, "engine": "timed"})
    cfg["imitation"] = {"teacher": "swap", "decisions": 512, "epochs": 30, "dagger_rounds": 0}
    cfg["runner"] = dict(SMALL["runner"], population=1, eval_hours=0.05, eval_interval=1)
    (tmp_path / "cfg.yaml").write_text(yaml.safe_dump(cfg))
    recipe = ROOT / "layouts/faults.yaml"
    summary = make_trainer(recipe, tmp_path / "run", tmp_path / "cfg.yaml", seed=1).train(iterations=1)
    scene = compile_recipe(load_recipe(recipe))
    seed, horizon_s = 5, 300.0
    best = best_schedule(scene, horizon_s, seed=seed)  # the timed engine's calibration, as the brain's runs below
    assert best["exact"] and best["kpis"]["faults"] >= 1
    policy, _ = resolve_policy(scene, summary["brain"])
    cell = TimedCell(scene, 1)
    cell.reset(seed=seed)
    res = run_policy(scene, policy, horizon_s / 3600.0, seed=seed, cell=cell)
    times = np.array([e["t"] for e in res["events"] if e["event"] == "delivered" and e["t"] <= horizon_s + 1e-6])
    assert 0 < len(times) <= best["delivered"]
    assert (times >= np.array(best["delivery_s"][: len(times)]) - 1e-6).all(), (times, best["delivery_s"])
