"""A process chamber entry with ``count: N`` is N identical parallel chambers, placed like any other and sweepable."""

import math

import pytest

from glasstwin.errors import RecipeError
from glasstwin.runs.sweep_grid import plan_sweep
from glasstwin.scene.geometry import compute_geometry
from glasstwin.scene.loading import parse_recipe_text
from tests.conftest import ROOT, recipe_text

CELL = """name: par
chambers:
  - {{name: LD, role: loader}}
  - {{name: PC1, role: process, process_time_s: 60{pc1}}}
  - {{name: PC2, role: process, step: 2, process_time_s: 20}}
  - {{name: ULD, role: unloader}}
"""


def test_a_count_is_that_many_chambers_named_after_the_entry_on_its_step():
    r = recipe_text(CELL.format(pc1=", count: 3, max_wait_s: 90"))
    assert [c.name for c in r.chambers] == ["LD", "PC1a", "PC1b", "PC1c", "PC2", "ULD"]
    pcs = [c for c in r.chambers if c.name.startswith("PC1")]
    assert all(c.step == 1 and c.process_time_s == 60 and c.max_wait_s == 90 and c.count == 1 for c in pcs)
    assert r.n_steps == 2


def test_the_compiler_places_many_chambers_without_overlap():
    """Eleven evenly spaced stages: the radius grows until neighbours clear each other at their inner edges."""
    r = recipe_text(CELL.format(pc1=", count: 8") + "robot: {reach_mm: 5000}\n")
    geo = compute_geometry(r)
    assert len(geo.stations) == 11
    st = geo.stations
    for a, b in zip(st, st[1:], strict=False):
        d = abs(math.remainder(a.heading_rad - b.heading_rad, 2 * math.pi))
        inner = math.hypot(a.x_m, a.y_m) - a.stage_l_m / 2
        assert 2 * inner * math.sin(d / 2) >= (a.stage_w_m + b.stage_w_m) / 2 - 1e-9


def test_a_count_that_cannot_be_is_one_line_naming_the_field():
    with pytest.raises(RecipeError, match="count 3 and a place"):
        parse_recipe_text(CELL.format(pc1=", count: 3, angle_deg: 10"))
    with pytest.raises(RecipeError, match=r"chambers\[0\] \(line 3\): count is only for process chambers"):
        parse_recipe_text(CELL.format(pc1="").replace("{name: LD, role: loader}", "{name: LD, role: loader, count: 2}"))
    with pytest.raises(RecipeError, match="robot.reach_mm"):  # 23 stages need a longer stroke than the default reach
        parse_recipe_text(CELL.format(pc1=", count: 20"))


def test_a_sweep_over_a_count_and_the_arms_plans_each_cell():
    plan = plan_sweep(
        ROOT / "layouts/extension.yaml", ["chambers.PC1.count=1,2,3", "robot.arms=1,2"], "swap", 0.1, 1, engine="timed"
    )
    assert len(plan.points) == 6
    sizes = sorted({len(parse_recipe_text(t)[0].chambers) for t in plan.texts})
    assert sizes == [3, 4, 5]
