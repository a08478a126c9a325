"""The user's commands, through their --json output."""

import json
import subprocess
import sys

import pytest
import yaml
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.review.read import read_recording
from tests.conftest import ROOT


def test_bound_json():
    result = CliRunner().invoke(app, ["bound", str(ROOT / "layouts/extension.yaml"), "--json"])
    assert result.exit_code == 0, result.output
    b = json.loads(result.output)
    assert b["bound_per_h"] > 0 and b["motion"]["w_s"] > 0 and b["motion"]["s_s"] is not None


def test_run_json_fields():
    result = CliRunner().invoke(
        app, ["run", str(ROOT / "layouts/basic.yaml"), "--policy", "backward", "--hours", "0.1", "--json"]
    )
    assert result.exit_code == 0, result.output
    k = json.loads(result.output)
    for key in (
        "throughput_per_h",
        "bound_per_h",
        "delivered",
        "broken",
        "dropped",
        "sim_hours",
        "motion",
        "fraction_of_bound",
    ):
        assert key in k
    assert k["delivered"] > 0
    assert "realised_bound_per_h" not in k  # no chamber fails: the ceiling is the run's own
    assert k["above_bound_why"] is None  # below the ceiling: nothing to explain


@pytest.mark.slow  # two 2 h physics runs; test_bound checks the own-faults ceiling on the timed engine
def test_a_run_with_faults_is_held_to_the_ceiling_of_its_own_faults_too():
    """Seed 1003 of ``faults`` holds more downtime than the expectation: its own ceiling is lower, and the
    table names it (docs/bound.md, "The ceiling of a run's own faults")."""
    args = ["run", str(ROOT / "layouts/faults.yaml"), "--policy", "swap", "--hours", "1", "--seed", "1003", "--engine", "timed"]
    k = json.loads(CliRunner().invoke(app, [*args, "--json"]).output)
    assert k["realised_bound_per_h"] < k["bound_per_h"] and k["chamber_availability"]["DEP1"] < 0.9
    assert k["fraction_of_realised_bound"] == pytest.approx(k["throughput_per_h"] / k["realised_bound_per_h"])
    assert "bound with this run's faults" in CliRunner().invoke(app, args).output


def test_run_unknown_policy_is_exit_2():
    result = CliRunner().invoke(app, ["run", str(ROOT / "layouts/basic.yaml"), "--policy", "smart"])
    assert result.exit_code == 2 and "unknown policy" in result.output


def test_validate_warns_of_a_speed_no_move_reaches(tmp_path):
    fast = tmp_path / "fast.yaml"
    fast.write_text((ROOT / "layouts/basic.yaml").read_text().replace("rotation_speed_dps: 90", "rotation_speed_dps: 2000"))
    r = CliRunner().invoke(app, ["validate", str(fast), "--json"])
    assert r.exit_code == 0, r.output
    (w,) = json.loads(r.output)["warnings"]
    assert w.startswith("robot.rotation_speed_dps = 2000 is never reached"), w
    r = CliRunner().invoke(app, ["validate", str(fast)])
    assert r.exit_code == 0 and "never reached" in r.output
    r = CliRunner().invoke(app, ["validate", str(ROOT / "layouts/basic.yaml"), "--json"])
    assert json.loads(r.output)["warnings"] == []


def test_help_on_every_command():
    commands = (
        "validate",
        "schema",
        "build-layout",
        "bound",
        "run",
        "train",
        "eval",
        "review",
        "timetable",
        "export-brain",
        "sweep",
    )
    for cmd in commands:
        result = CliRunner().invoke(app, [cmd, "--help"])
        assert result.exit_code == 0 and "Usage" in result.output


def _without_wall_time(result: dict) -> dict:
    """An eval result without the dispatchers' wall time per decision and set-up (measurements of the machine, not the
    cell)."""
    rows = [result["brain"], *result["baselines"], *result["also"]]
    for r in rows:
        for key in [k for k in r if k.startswith(("dispatch_ms_per_decision", "dispatch_setup_s"))]:
            r.pop(key)
    return result


def test_train_eval_review_timetable_through_the_cli(tmp_path):
    """The user's path: train a few iterations, export, evaluate with a recording, review, timetable."""
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "env": {"n_cells": 8},
                "imitation": {"teacher": None},
                "runner": {
                    "num_steps_per_env": 16,
                    "eval_interval": 1,
                    "eval_hours": 0.05,
                    "eval_cells": 1,
                    "record_evals": True,
                    "eval_engine": "physics",
                    "population": 1,
                },
            }
        )
    )
    basic = str(ROOT / "layouts/basic.yaml")
    run_dir = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", basic, "--config", str(cfg), "--out", str(run_dir), "--iterations", "2", "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    assert summary["iterations"] == 2 and summary["best"]["lost"] == 0
    r = CliRunner().invoke(app, ["train", basic, "--out", str(run_dir), "--resume", "--iterations", "3", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["iterations"] == 3
    r = CliRunner().invoke(app, ["export-brain", str(run_dir / "checkpoints/last.pt"), "--out", str(tmp_path / "b"), "--json"])
    assert r.exit_code == 0 and json.loads(r.output)["iteration"] == 3, r.output
    rrd = tmp_path / "eval.rrd"
    r = CliRunner().invoke(
        app, ["eval", basic, "--policy", str(run_dir / "brain.onnx"), "--hours", "0.05", "--rrd", str(rrd), "--json"]
    )
    assert r.exit_code == 0, r.output
    ev = json.loads(r.output)
    assert ev["brain"]["delivered"] > 0 and {b["policy"] for b in ev["baselines"]} == {"fab-rule", "backward", "least-slack"}
    r = CliRunner().invoke(
        app, ["eval", basic, "--policy", str(run_dir / "brain.onnx"), "--hours", "0.02", "--seeds", "2", "--json"]
    )
    assert r.exit_code == 0, r.output
    two = json.loads(r.output)
    assert two["seeds"] == 2 and len(two["brain"]["throughput_per_h_per_seed"]) == 2
    assert two["brain"]["throughput_per_h"] == sum(two["brain"]["throughput_per_h_per_seed"]) / 2
    assert two["brain"]["throughput_per_h_ci95"] >= 0.0 and "fraction_of_bound_ci95" in two["baselines"][0]
    # The same runs shared by two worker processes: the same figures, and the brain's first seed recorded.
    rrd2 = tmp_path / "pooled.rrd"
    r = CliRunner().invoke(
        app,
        ["eval", basic, "--policy", str(run_dir / "brain.onnx"), "--hours", "0.02", "--seeds", "2", "--workers", "2"]
        + ["--rrd", str(rrd2), "--json"],
    )
    assert r.exit_code == 0, r.output
    pooled = json.loads(r.output)
    assert pooled["brain"].pop("rrd") == str(rrd2) and read_recording(rrd2)["brain_choices"]
    assert _without_wall_time(pooled) == _without_wall_time(two)
    r = CliRunner().invoke(app, ["review", str(rrd), "--json"])
    assert r.exit_code == 0, r.output
    rv = json.loads(r.output)
    assert rv["kpis"]["delivered"] == ev["brain"]["delivered"] and rv["layout"] == "basic"
    # A brain's recording holds what it chose at each decision, and the probabilities over the valid actions.
    choices = read_recording(rrd)["brain_choices"]
    assert len(choices) == rv["brain_decisions"] == ev["brain"]["decisions"] > 0
    assert all(0.0 < c["probability"] <= 1.0 for c in choices)
    from rerun.chunk import RrdReader

    bars = [ch.to_record_batch() for ch in RrdReader(rrd).stream() if ch.entity_path == "/brain/probabilities"]
    values = [v for rb in bars for v in rb.column("BarChart:values").to_pylist()]
    assert len(values) == len(choices)
    png = tmp_path / "tt.png"
    r = CliRunner().invoke(app, ["timetable", str(rrd), "-o", str(png), "--span-s", "120", "--json"])
    assert r.exit_code == 0 and png.exists(), r.output
    assert json.loads(r.output)["rows"] == ["LD", "ULD", "hand 0"]
    # The periodic training evaluations were recorded too.
    recs = sorted((run_dir / "recordings").glob("iter_*.rrd"))
    assert [p.name for p in recs] == ["iter_0001.rrd", "iter_0002.rrd", "iter_0003.rrd"]
    r = CliRunner().invoke(app, ["review", str(recs[-1]), "--json"])
    assert r.exit_code == 0 and json.loads(r.output)["kpis"]["delivered"] > 0, r.output
    # A sweep can drive the brain as well as a heuristic.
    r = CliRunner().invoke(
        app,
        ["sweep", basic, "--set", "line.input_interval_s=20,25", "--policy", str(run_dir / "brain.onnx"), "--hours", "0.02"]
        + ["--out", str(tmp_path / "bsw"), "--workers", "2", "--json"],
    )
    assert r.exit_code == 0, r.output
    assert all(row["delivered_mean"] > 0 for row in json.loads(r.output)["rows"])


def test_eval_runs_without_torch(tmp_path):
    """glasstwin eval drives a brain through onnxruntime: torch is never imported."""
    from glasstwin.training.trainer import Trainer

    tr = Trainer(ROOT / "layouts/basic.yaml", tmp_path / "run", None, n_cells=4)
    tr.finish("test")
    code = (
        "import sys; from glasstwin.cli import app; from typer.testing import CliRunner; "
        f"r = CliRunner().invoke(app, ['eval', {str(ROOT / 'layouts/basic.yaml')!r}, '--policy', "
        f"{str(tmp_path / 'run/brain.onnx')!r}, '--hours', '0.02', '--no-baselines', '--json']); "
        "assert r.exit_code == 0, r.output; assert 'torch' not in sys.modules, 'torch was imported'"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]


def test_training_input_errors_are_exit_2(tmp_path):
    basic = str(ROOT / "layouts/basic.yaml")
    r = CliRunner().invoke(app, ["train", basic, "--out", str(tmp_path / "none"), "--resume"])
    assert r.exit_code == 2 and "no checkpoint to resume" in r.output
    bad = tmp_path / "bad.yaml"
    bad.write_text("runner: {iterations: -1}\n")
    r = CliRunner().invoke(app, ["train", basic, "--config", str(bad), "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "runner.iterations (line 1)" in r.output
    r = CliRunner().invoke(app, ["eval", basic, "--policy", str(tmp_path / "missing.onnx")])
    assert r.exit_code == 2 and "not found" in r.output
    r = CliRunner().invoke(app, ["review", str(tmp_path / "missing.rrd")])
    assert r.exit_code == 2 and "recording not found" in r.output
    r = CliRunner().invoke(app, ["export-brain", str(bad)])
    assert r.exit_code == 2 and "cannot read the checkpoint" in r.output


def test_sweep_through_the_cli(tmp_path):
    basic = str(ROOT / "layouts/basic.yaml")
    out = tmp_path / "sw"
    args = ["sweep", basic, "--set", "robot.rotation_speed_dps=60,90", "--policy", "backward", "--hours", "0.01"]
    r = CliRunner().invoke(app, [*args, "--out", str(out), "--workers", "2", "--best", "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    assert res["complete"] and len(res["rows"]) == 2 and res["best_yaml"].endswith("best.yaml")
    assert (out / "plots/robot.rotation_speed_dps.png").exists()
    r = CliRunner().invoke(app, ["sweep", basic, "--set", "robot.speed=1", "--out", str(tmp_path / "bad")])
    assert r.exit_code == 2 and "unknown field 'speed' in robot" in r.output
    assert not (tmp_path / "bad").exists()


def test_a_fraction_of_the_ceiling_above_one_names_why():
    """The ceiling of a recipe with faults or draws is an expected value, so one run may pass it; the run says so,
    and where no draw could explain it, calls it a bug (issue: honest fractions)."""
    from glasstwin.runs.simulate import above_bound_why
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    faults = compile_recipe(load_recipe(ROOT / "layouts/faults.yaml"))
    basic = compile_recipe(load_recipe(ROOT / "layouts/basic.yaml"))
    assert above_bound_why({"fraction_of_bound": 0.99}, basic) is None
    assert "a bug" in above_bound_why({"fraction_of_bound": 1.01}, basic)
    own = above_bound_why({"fraction_of_bound": 1.02, "fraction_of_realised_bound": 0.984}, faults)
    assert "98.4 % of the ceiling of its own faults and process times" in own
