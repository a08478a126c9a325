"""Layout compiler: every shipped layout compiles, deterministically, with every element named."""

import json

import mujoco
import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.scene.compiler import compile_recipe, pool_size
from glasstwin.scene.loading import load_recipe


@pytest.mark.parametrize("name", ["basic", "extension", "two_step_cluster", "inline", "gen6"])
def test_shipped_layout_compiles_deterministically(name, tmp_path):
    from tests.conftest import ROOT

    path = ROOT / "layouts" / f"{name}.yaml"
    assert path.read_text().startswith("#"), "each layout has a comment header"
    a = tmp_path / "a.xml"
    b = tmp_path / "b.xml"
    for out in (a, b):
        result = CliRunner().invoke(app, ["build-layout", str(path), "-o", str(out), "--json"])
        assert result.exit_code == 0, result.output
    assert a.read_bytes() == b.read_bytes()
    info = json.loads(result.output)
    recipe = load_recipe(path)
    assert info["glass_pool"] == pool_size(recipe) == len(recipe.chambers) + recipe.robot.arms
    model = mujoco.MjModel.from_xml_path(str(a))
    assert model.ncam >= 2 and model.nlight >= 1
    # every element is named
    for kind, count in (
        ("body", model.nbody),
        ("joint", model.njnt),
        ("actuator", model.nu),
        ("sensor", model.nsensor),
    ):
        for i in range(count):
            el = getattr(model, kind)(i)
            assert el.name or (kind == "body" and i == 0), f"unnamed {kind} {i}"
    for c in recipe.chambers:
        model.sensor(f"{c.name}_presence")
    for h in range(recipe.robot.arms):
        model.sensor(f"hand{h}_presence")
        model.actuator(f"hand{h}_extend")
        model.actuator(f"hand{h}_lift")
    if recipe.placement.value == "inline":
        model.joint("travel")


def test_png_render(tmp_path):
    from tests.conftest import ROOT

    png = tmp_path / "scene.png"
    result = CliRunner().invoke(
        app, ["build-layout", str(ROOT / "layouts/basic.yaml"), "-o", str(tmp_path / "s.xml"), "--png", str(png)]
    )
    assert result.exit_code == 0, result.output
    assert png.stat().st_size > 10_000


def test_schema_is_json_and_documents_fields():
    result = CliRunner().invoke(app, ["schema"])
    schema = json.loads(result.output)
    assert "chambers" in schema["properties"] and "$defs" in schema


def test_recipes_doc_matches_schema():
    """docs/recipes.md is generated from the schema; regenerate with `python -m glasstwin.recipe.docgen`."""
    from glasstwin.recipe.docgen import recipes_markdown
    from tests.conftest import ROOT

    assert (ROOT / "docs" / "recipes.md").read_text() == recipes_markdown()


def test_default_recipe_values_follow_paper():
    r = compile_recipe(load_recipe(__import__("tests.conftest").conftest.ROOT / "layouts/extension.yaml")).recipe
    assert r.line.input_interval_s == 20 and r.glass.size_mm == (1000, 1000)
    assert r.rewards.delivered == 4 and r.rewards.time_penalty_per_s == -0.01 and r.rewards.dropped == -1
