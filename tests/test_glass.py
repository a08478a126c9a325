"""The glass of a recipe (generations, material, mass, strength), the supports it rests on, and `glasstwin sag`."""

import json

import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.recipe.glass import GENERATIONS_MM, Glass, glass_warnings
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.geometry import fork_pads_xy_m, fork_tines_y_m, stage_pins_xy_m
from tests.conftest import ROOT, recipe_text


@pytest.mark.parametrize("generation", sorted(GENERATIONS_MM))
def test_a_generation_sets_the_size_and_the_mass_follows_from_the_density(generation):
    """The masses of shared/reference/glass-physics.md at 0.5 mm (Gen 8.5: 6.54 kg)."""
    expected_kg = {4.5: 0.80, 6.0: 3.30, 8.5: 6.54, 10.5: 11.79}[generation]
    g = Glass(generation=generation, thickness_mm=0.5)  # the language only: such a sheet needs a larger robot
    assert g.size_mm == GENERATIONS_MM[generation]
    assert g.mass_kg == pytest.approx(expected_kg, abs=0.01)


def test_a_given_size_or_mass_wins_over_the_generation_and_the_density():
    g = Glass(generation=8.5, size_mm=(2000, 2400), mass_kg=7.0)
    assert g.size_mm == (2000, 2400) and g.mass_kg == 7.0


def test_the_strength_comes_from_the_flaw_unless_given():
    assert recipe_text("name: a\n").glass.strength_mpa == pytest.approx(79, abs=0.5)  # a 20 um flaw
    assert recipe_text("glass: {flaw_depth_um: 100}\n").glass.strength_mpa == pytest.approx(35, abs=0.5)
    assert recipe_text("glass: {strength_mpa: 50}\n").glass.strength_mpa == 50


def test_a_mass_that_disagrees_with_size_thickness_and_density_is_warned_about(tmp_path):
    """A 100 mm thick sheet of 1.2 kg validates (exit 0) with a warning that names the fields."""
    g = recipe_text("glass: {thickness_mm: 100, mass_kg: 1.2}\n").glass
    (line,) = glass_warnings(g)
    assert "glass.mass_kg" in line and "thickness_mm" in line
    assert glass_warnings(recipe_text("glass: {mass_kg: 1.2}\n").glass) == []  # 1.19 kg from the density
    path = tmp_path / "thick.yaml"
    path.write_text("glass: {thickness_mm: 100, mass_kg: 1.2}\n")
    result = CliRunner().invoke(app, ["validate", str(path), "--json"])
    assert result.exit_code == 0 and json.loads(result.output)["warnings"] == [line]


def test_an_unknown_generation_names_the_field(tmp_path):
    path = tmp_path / "g7.yaml"
    path.write_text("glass: {generation: 7}\n")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2 and "glass.generation" in result.output and "8.5" in result.output


def test_the_default_supports_are_the_papers_two_tines_four_pads_and_four_pins():
    r = recipe_text("name: a\n")
    assert fork_tines_y_m(r) == pytest.approx([-0.2, 0.2])
    flat = lambda places: [v for p in places for v in p]  # noqa: E731
    assert flat(fork_pads_xy_m(r)) == pytest.approx([-0.35, -0.2, -0.35, 0.2, 0.35, -0.2, 0.35, 0.2])
    assert flat(stage_pins_xy_m(r, 0)) == pytest.approx([-0.38, -0.4, -0.38, 0.4, 0.38, -0.4, 0.38, 0.4])


def test_more_tines_pads_and_pins_are_built_into_the_scene():
    r = recipe_text(
        "robot: {tines: 4, tine_span_mm: 600, pads_per_tine: 3}\nchambers:\n"
        "  - {name: LD, role: loader, pins: [3, 4], pin_span_mm: [700, 800]}\n  - {name: ULD, role: unloader}\n"
    )
    m = compile_recipe(r).model
    names = {m.geom(i).name for i in range(m.ngeom)}
    assert {f"hand0_tine{k}" for k in range(4)} <= names and "hand0_tine4" not in names
    assert {f"hand1_pad{k}" for k in range(12)} <= names and "hand1_pad12" not in names
    assert {f"LD_pin{k}" for k in range(12)} <= names and "ULD_pin4" not in names
    for k, (x, y) in enumerate(fork_pads_xy_m(r)):
        assert tuple(m.geom(f"hand0_pad{k}").pos[:2]) == pytest.approx((x, y))
    assert fork_tines_y_m(r) == pytest.approx([-0.3, -0.1, 0.1, 0.3])
    assert stage_pins_xy_m(r, 0)[-1] == pytest.approx((0.4, 0.35))


def test_sag_reports_each_support_layout_in_json():
    """The paper's 1 m sheet on its four pads and four pins: it hangs tens of mm (the membrane halves what linear
    theory says) at a stress well under its strength, more than the lift's 20 mm margin: on the fork it would
    drag over the pins on a put, on the pins it would meet the tines of a get."""
    result = CliRunner().invoke(app, ["sag", str(ROOT / "layouts/basic.yaml"), "--json"])
    assert result.exit_code == 0, result.output
    rep = json.loads(result.output)
    rows = {row["support"]: row for row in rep["supports"]}
    assert set(rows) == {"fork", "stage LD, ULD"}
    for row in rows.values():
        assert 10 < row["max_sag_mm"] < row["linear_sag_mm"]
        assert 0 < row["max_stress_mpa"] < row["strength_mpa"]
        assert row["modes_hz"] == sorted(row["modes_hz"]) and row["modes_hz"][0] > 0
        assert row["clearance_mm"] == pytest.approx(20.0 - row["max_sag_mm"], abs=1e-6) if row["support"] == "fork" else True
        assert row["clearance_mm"] < 0
        assert 0 < row["contact_stress_mpa"] < row["strength_mpa"]
    assert rows["fork"]["min_slot_mm"] >= 2 * rows["fork"]["max_sag_mm"] - 1e-9
    assert rows["stage LD, ULD"]["min_cassette_pitch_mm"] > 0
    table = CliRunner().invoke(app, ["sag", str(ROOT / "layouts/basic.yaml")])
    assert table.exit_code == 0 and "slot valve of" in table.output and "cassette's pitch" in table.output


def test_sag_refuses_a_spacing_that_is_not_positive():
    result = CliRunner().invoke(app, ["sag", str(ROOT / "layouts/basic.yaml"), "--spacing-mm", "0"])
    assert result.exit_code == 2 and "--spacing-mm" in result.output
