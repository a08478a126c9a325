"""The benchmarks' own logic: which earlier scripted figures a training row may reuse, and the target a brain is held to."""

from __future__ import annotations

import importlib.util
import json

from tests.conftest import ROOT


def _bench(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _row(tmp_path, name, recipe, hours, seeds, sha):
    run = tmp_path / name
    run.mkdir()
    baselines = [{"policy": p, "throughput_per_h": 80.0, "lost": 0} for p in ("swap", "backward")]
    ev = {"hours": hours, "seeds": seeds, "recipe_sha256": sha, "baselines": baselines}
    (run / "eval.json").write_text(json.dumps(ev))
    return {"layout": "extension", "eval_hours": hours, "eval_seeds": seeds, "run": str(run)}


def test_scripted_figures_are_reused_only_for_the_same_recipe_hours_and_seeds(tmp_path):
    bench = _bench("bench_training")
    recipe = tmp_path / "extension.yaml"
    recipe.write_text("name: extension\n")
    sha = bench.recipe_sha256(str(recipe))
    same = _row(tmp_path, "same", recipe, 2.0, 5, sha)
    done = [same, _row(tmp_path, "other_hours", recipe, 1.0, 5, sha), _row(tmp_path, "other_seeds", recipe, 2.0, 3, sha)]
    ran = {"swap", "backward"}
    reused = bench.earlier_baselines(done, "extension", str(recipe), 2.0, 5, ran)
    assert reused is not None and reused[1] == str(tmp_path / "same" / "eval.json")
    assert reused[0][0]["policy"] == "swap"
    assert bench.earlier_baselines(done, "extension", str(recipe), 2.0, 4, ran) is None
    assert bench.earlier_baselines(done, "basic", str(recipe), 2.0, 5, ran) is None
    # A scripted dispatcher added since (fetch-ahead) was not among them: every heuristic runs again.
    assert bench.earlier_baselines(done, "extension", str(recipe), 2.0, 5, ran | {"fetch-ahead"}) is None
    recipe.write_text("name: extension\n# edited\n")  # the recipe changed since: its heuristics run again
    assert bench.earlier_baselines(done, "extension", str(recipe), 2.0, 5, ran) is None


def test_a_row_counts_as_done_only_for_the_configuration_its_run_was_trained_with(tmp_path):
    import yaml

    from glasstwin.training.config import load_train_config

    bench = _bench("bench_training")
    run = tmp_path / "run"
    run.mkdir()
    stored = load_train_config(ROOT / "train/from_scratch.yaml").model_dump()
    (run / "config.yaml").write_text(yaml.safe_dump(stored, sort_keys=False))
    row = {"run": str(run)}
    assert bench.trained_with(row, bench.config_digest(ROOT / "train/from_scratch.yaml"))
    assert not bench.trained_with(row, bench.config_digest(ROOT / "train/recommended.yaml"))
    stored["imitation"].pop("warm_members")  # stored before the field existed: older code trained it
    (run / "config.yaml").write_text(yaml.safe_dump(stored, sort_keys=False))
    assert not bench.trained_with(row, bench.config_digest(ROOT / "train/from_scratch.yaml"))
    assert not bench.trained_with({"run": str(tmp_path / "missing")}, bench.config_digest(ROOT / "train/from_scratch.yaml"))


def test_the_brain_is_picked_on_cells_that_no_benchmark_evaluates_on():
    """The benchmarks evaluate brains on seeds 1000, 1001, ... (cell 0 each); selection cells must not be those."""
    from glasstwin.training.trainer import selection_seed

    eval_seed = _bench("bench_training").EVAL_SEED
    for training_seed in range(10):
        assert selection_seed(training_seed) not in range(eval_seed, eval_seed + 100)
        assert selection_seed(training_seed) not in range(0, 100)  # glasstwin eval's default seeds


def test_the_target_is_held_to_the_ceiling_of_the_evaluation_seeds_own_faults():
    """min(1.05 x best scripted, 0.98 x ceiling), the ceiling the seeds' own where chambers fail."""
    bench = _bench("bench_training")
    row = {"best_scripted_fraction": 0.9, "bound_per_h": 100.0, "brain_per_h": 93.0, "brain_lost": 0}
    assert bench.target_per_h(row) == 94.5  # 1.05 x 90 under 98
    assert not bench.target_met(row)
    row |= {"best_scripted_fraction": 0.97}
    assert bench.target_per_h(row) == 98.0
    row |= {"realised_bound_per_h": 94.0}  # the seeds held more faults than expected
    assert bench.target_per_h(row) == 0.98 * 94.0
    assert not bench.target_met(row | {"brain_per_h": 92.0})
    assert bench.target_met(row | {"brain_per_h": 92.2})
    assert not bench.target_met(row | {"brain_per_h": 92.2, "brain_lost": 1})


def test_the_dispatcher_bench_resumes_from_its_results_file_and_holds_a_run_to_the_steady_bound(tmp_path):
    """Each finished job is kept as it ends; a rerun reads it back (a line cut by a stop is run again), and on a
    deterministic cell the look-ahead meets its target at 0.98 x the most any schedule delivers in the run."""
    from concurrent.futures import ThreadPoolExecutor

    bench = _bench("bench_dispatchers")
    results = tmp_path / "results.jsonl"
    ran = []

    def job(x):
        ran.append(x[0])
        return {"x": x[0]}

    with ThreadPoolExecutor(2) as pool:
        assert bench._follow(pool, job, [(1,), (2,)], "runs", 0.0, results) == [{"x": 1}, {"x": 2}]
        assert sorted(ran) == [1, 2]
        results.write_text(results.read_text() + '{"job": "cut sh')
        ran.clear()
        out = bench._follow(pool, job, [(1,), (2,), (3,)], "runs", 0.0, results)
    assert ran == [3] and out == [{"x": 1}, {"x": 2}, {"x": 3}]
    assert len(results.read_text().splitlines()) == 3  # the cut line is gone
    row = {"throughput_per_h": 50.0, "lost": 0, "window_of_optimum": 0.9, "delivered": 99}
    rows = {"policies": {"swap": dict(row, delivered=98), "lookahead": row}, "steady": {"most_delivered": 100}}
    assert bench.targets(rows, ["swap"], ["lookahead"], None)["lookahead"]["met"]
    rows["steady"]["most_delivered"] = 102
    assert not bench.targets(rows, ["swap"], ["lookahead"], None)["lookahead"]["met"]


def test_the_dispatcher_bench_holds_a_random_cell_to_each_seeds_draws():
    """On a cell that draws at random the look-ahead meets its target at 0.98 x the count its seeds' draws allow,
    which the bench reads over each seed's longest run."""
    bench = _bench("bench_dispatchers")
    row = {"throughput_per_h": 50.0, "lost": 0, "window_of_optimum": 0.9, "delivered": 99}
    rows = {"policies": {"swap": dict(row, delivered=98), "lookahead": row}, "draws_bound": {"most_delivered": 100}}
    assert bench.targets(rows, ["swap"], ["lookahead"], None)["lookahead"]["met"]
    rows["draws_bound"]["most_delivered"] = 102
    assert not bench.targets(rows, ["swap"], ["lookahead"], None)["lookahead"]["met"]
    rows["draws_bound"]["by_policy"] = {"lookahead": 100}  # the count over its own runs' time
    assert bench.targets(rows, ["swap"], ["lookahead"], None)["lookahead"]["met"]
    runs = [
        {"seed": 0, "policy": "a", "sim_hours": 0.25},
        {"seed": 0, "policy": "b", "sim_hours": 0.3},
        {"seed": 1, "policy": "a"},
    ]
    got = bench._draws_bound("extension_variable", runs, 0.25)
    assert set(got["per_seed"]) == {0, 1} and got["most_delivered"] == sum(got["per_seed"].values()) > 0
    assert got["by_policy"]["a"] == got["most_delivered"] and got["by_policy"]["b"] > got["per_seed"][0]
