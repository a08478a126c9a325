"""Bad recipes: one line per problem naming the field, exit code 2, never a traceback."""

import pytest
import yaml
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.scene.loading import load_recipe
from tests.conftest import LAYOUTS

BASE = """name: t
chambers:
  - {name: LD, role: loader}
  - {name: PC1, role: process, step: 1, process_time_s: 30}
  - {name: ULD, role: unloader}
"""


def P(fields: str) -> str:
    """BASE with ``fields`` added to its process chamber."""
    return BASE.replace("process_time_s: 30}", f"process_time_s: 30, {fields}}}")


CASES = [
    ("not_yaml", "name: [unclosed\n", "not valid YAML"),
    ("not_mapping", "- a\n- b\n", "must be a YAML mapping"),
    ("unknown_top", BASE + "robott: {arms: 1}\n", "did you mean 'robot'"),
    ("unknown_nested", BASE + "glass: {mass_kgs: 1}\n", "did you mean 'mass_kg'"),
    ("wrong_type", BASE + "line: {input_interval_s: soon}\n", "line.input_interval_s (line 6)"),
    ("negative_time", BASE + "line: {input_interval_s: -5}\n", "greater than 0"),
    ("zero_mass", BASE + "glass: {mass_kg: 0}\n", "glass.mass_kg"),
    ("negative_size", BASE + "glass: {size_mm: [-1000, 1000]}\n", "glass.size_mm"),
    ("arms_three", BASE + "robot: {arms: 3}\n", "robot.arms"),
    (
        "accel_and_ramp",
        BASE + "robot: {rotation_accel_dps2: 100, rotation_ramp_s: 1}\n",
        "rotation_accel_dps2 and rotation_ramp_s both given",
    ),
    ("no_loader", "chambers:\n  - {name: ULD, role: unloader}\n", "exactly one loader"),
    ("no_unloader", "chambers:\n  - {name: LD, role: loader}\n", "exactly one unloader"),
    (
        "duplicate_names",
        "chambers:\n  - {name: LD, role: loader}\n  - {name: LD, role: unloader}\n",
        "duplicate chamber name 'LD'",
    ),
    (
        "step_gap",
        "chambers:\n  - {name: LD, role: loader}\n  - {name: P, role: process, step: 2}\n  - {name: U, role: unloader}\n",
        "route step(s) [1] have no chamber",
    ),
    (
        "overlap",
        "chambers:\n  - {name: LD, role: loader, angle_deg: 0}\n  - {name: U, role: unloader, angle_deg: 10}\n",
        "overlaps 'LD'",
    ),
    ("out_of_reach", BASE + "robot: {reach_mm: 500}\n", "beyond the robot's reach"),
    ("glass_too_big_for_hand", BASE + "glass: {size_mm: [2500, 2500]}\n", "does not fit the hand"),
    (
        "glass_too_big_for_stage",
        "chambers:\n  - {name: LD, role: loader, stage_size_mm: [800, 800]}\n  - {name: U, role: unloader}\n",
        "larger than the stage of 'LD'",
    ),
    (
        "process_time_on_loader",
        "chambers:\n  - {name: LD, role: loader, process_time_s: 5}\n  - {name: U, role: unloader}\n",
        "only for process chambers",
    ),
    ("bad_role", "chambers:\n  - {name: LD, role: oven}\n  - {name: U, role: unloader}\n", "chambers[0].role"),
    ("radius_inside_sweep", BASE + "chamber_radius_mm: 500\n", "swept circle"),
    (
        "angle_inline",
        "placement: inline\nchambers:\n  - {name: LD, role: loader, angle_deg: 10}\n  - {name: U, role: unloader}\n",
        "cluster placement only",
    ),
    ("bad_placement", BASE + "placement: circle\n", "placement"),
    # The variability fields (issue 12): each bad value names its field. P(...) sets fields of PC1.
    ("cv_negative", P("process_time_cv: -0.1"), "process_time_cv"),
    ("cv_above_one", P("process_time_cv: 1.5"), "process_time_cv"),
    (
        "clip_not_bracketing",
        P("process_time_max_s: 20"),
        "must bracket process_time_s",
    ),
    (
        "clip_inverted",
        P("process_time_min_s: 50, process_time_max_s: 40"),
        "is above process_time_max_s",
    ),
    ("clean_every_zero", P("clean_every: 0, clean_time_s: 5"), "clean_every"),
    ("clean_without_time", P("clean_every: 2"), "clean_time_s go together"),
    ("max_wait_negative", P("max_wait_s: -1"), "max_wait_s"),
    ("mtbf_without_mttr", P("mtbf_h: 2"), "mttr_min go together"),
    ("mttr_zero", P("mtbf_h: 2, mttr_min: 0"), "mttr_min"),
    ("on_fault_bad", P("on_fault: retry"), "on_fault"),
    (
        "fault_on_loader",
        "chambers:\n  - {name: LD, role: loader, mtbf_h: 2, mttr_min: 5}\n  - {name: U, role: unloader}\n",
        "mtbf_h is only for process chambers",
    ),
    ("arrivals_and_interval", BASE + "line: {input_interval_s: 20, arrivals_per_h: 100}\n", "both given: set one"),
    ("arrivals_negative", BASE + "line: {arrivals_per_h: -3}\n", "line.arrivals_per_h"),
    ("arrivals_jitter_too_big", BASE + "line: {arrivals_per_h: 360, input_jitter_s: 12}\n", "3600 / arrivals_per_h"),
    ("bad_observation", BASE + "observation: partial\n", "observation"),
]


@pytest.mark.parametrize(("name", "text", "expected"), CASES, ids=[c[0] for c in CASES])
def test_bad_recipe(tmp_path, name, text, expected):
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert expected in result.output.replace("\n", " "), result.output
    assert str(path.name) in result.output.replace("\n", "")


def test_missing_file(tmp_path):
    result = CliRunner().invoke(app, ["validate", str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2
    assert "recipe file not found" in result.output


def test_build_layout_reports_errors_too(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(BASE + "robot: {arms: 3}\n")
    result = CliRunner().invoke(app, ["build-layout", str(path), "-o", str(tmp_path / "s.xml")])
    assert result.exit_code == 2 and "robot.arms" in result.output


def test_several_problems_one_line_each(tmp_path):
    path = tmp_path / "multi.yaml"
    path.write_text(BASE + "robot: {arms: 3}\nglass: {mass_kg: -1}\n")
    result = CliRunner().invoke(app, ["validate", str(path)])
    lines = [ln for ln in result.output.splitlines() if ln.startswith("error:")]
    assert result.exit_code == 2 and len(lines) == 2, result.output


def test_good_recipe_validates(layouts):
    for path in layouts:
        result = CliRunner().invoke(app, ["validate", str(path), "--json"])
        assert result.exit_code == 0, result.output


@pytest.mark.parametrize("path", LAYOUTS, ids=[p.stem for p in LAYOUTS])
def test_a_stored_recipe_loads_back_as_the_same_recipe(path):
    """A run's recipe.yaml (``Recipe.stored_dump``) loads again: ``export-brain`` reads it. A full dump would hold
    a ramp beside an explicit acceleration, or an input interval beside arrivals per hour, which the recipe
    refuses."""
    from glasstwin.recipe import Recipe
    from glasstwin.recipe.model import drop_overridden_fields

    recipe = load_recipe(path)
    assert Recipe.model_validate(yaml.safe_load(yaml.safe_dump(recipe.stored_dump()))) == recipe
    assert Recipe.model_validate(drop_overridden_fields(recipe.model_dump(mode="json"))) == recipe
