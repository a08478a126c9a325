"""Every class of bad input gets exit code 2 and one clear line naming the file, field or flag; never a traceback."""

import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from tests.conftest import ROOT

runner = CliRunner()
BASIC = ROOT / "layouts" / "basic.yaml"


def _fails(args: list[str], *needles: str) -> str:
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    assert "Traceback" not in res.output
    for n in needles:
        assert n in res.output, (n, res.output)
    return res.output


@pytest.mark.parametrize("value", [".inf", "-.inf", ".nan"])
def test_non_finite_numbers_are_refused_with_the_field(tmp_path, value):
    f = tmp_path / "r.yaml"
    f.write_text(f"line: {{input_interval_s: {value}}}\n")
    _fails(["validate", f], "line.input_interval_s", "finite")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"algorithm: {{learning_rate: {value}}}\n")
    _fails(["train", BASIC, "--config", cfg, "--out", tmp_path / "run"], "learning_rate")


def test_an_empty_recipe_is_refused(tmp_path):
    f = tmp_path / "empty.yaml"
    f.write_text("# nothing but a comment\n")
    _fails(["validate", f], "empty")
    _fails(["run", f], "empty")


def test_a_recipe_whose_glass_breaks_on_every_lift_is_reported_not_a_traceback(tmp_path):
    """400 kg of glass breaks on the pads at every get: bound times the motion by the planner and says so."""
    import json

    f = tmp_path / "heavy.yaml"
    f.write_text("glass: {mass_kg: 400}\nrobot: {arms: 1}\nchambers: [{name: LD, role: loader}, {name: ULD, role: unloader}]\n")
    res = runner.invoke(app, ["bound", str(f), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["motion"]["source"].startswith("planner")
    res = runner.invoke(app, ["run", str(f), "--hours", "0.02", "--json"])
    assert res.exit_code == 0, res.output
    k = json.loads(res.stdout)
    assert k["lost"] > 0 and k["delivered"] == 0


def test_truncated_checkpoint_on_resume_and_export(tmp_path):
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "last.pt").write_bytes(b"PK\x03\x04 truncated")
    _fails(["train", BASIC, "--out", run, "--resume"], "cannot read the checkpoint", "last.pt")
    _fails(["export-brain", run / "checkpoints" / "last.pt"], "cannot read the checkpoint")


def test_foreign_brain_and_recording_files(tmp_path):
    (tmp_path / "brain.onnx").write_bytes(b"not onnx")
    (tmp_path / "brain.json").write_text("{}")
    _fails(["eval", BASIC, "--policy", tmp_path / "brain.onnx", "--hours", "0.01"], "brain")
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"\x00\x01 not a recording")
    _fails(["review", rrd], "recording")
    _fails(["review", tmp_path / "missing.rrd"], "not found")


def test_export_brain_of_a_run_whose_recipe_sets_an_acceleration(tmp_path):
    """``two_step_cluster`` sets rotation_accel_dps2. A stored recipe that holds the default ramp beside it
    (a full dump, which the recipe refuses) must still export, as must the stored recipe a run writes."""
    import yaml

    from glasstwin.scene.loading import load_recipe

    layout = ROOT / "layouts/two_step_cluster.yaml"
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "env": {"n_cells": 2, "engine": "physics"},
                "imitation": {"teacher": None},
                "runner": {
                    "num_steps_per_env": 4,
                    "eval_interval": 1,
                    "eval_hours": 0.01,
                    "eval_cells": 1,
                    "eval_engine": "physics",  # no calibration of the timed engine for this test
                    "population": 1,
                },
            }
        )
    )
    run = tmp_path / "run"
    res = runner.invoke(app, ["train", str(layout), "--config", str(cfg), "--out", str(run), "--iterations", "1", "--json"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["export-brain", str(run / "checkpoints" / "last.pt"), "--out", str(tmp_path / "b"), "--json"])
    assert res.exit_code == 0, res.output
    old = load_recipe(layout).model_dump(mode="json")  # how runs stored it before: the ramp beside the acceleration
    (run / "recipe.yaml").write_text(yaml.safe_dump(old, sort_keys=False))
    res = runner.invoke(app, ["export-brain", str(run / "checkpoints" / "last.pt"), "--out", str(tmp_path / "c"), "--json"])
    assert res.exit_code == 0, res.output
    (run / "recipe.yaml").write_text("- not a recipe\n")
    _fails(["export-brain", run / "checkpoints" / "last.pt"], "recipe.yaml")
