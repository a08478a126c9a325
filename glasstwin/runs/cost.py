"""What a cell costs to build: the second objective of a split test (``sweep --target-per-h``, the Pareto front).

A cell's cost is the sum of its stations' and its robot's, each scaled by the glass it is built for with the
six-tenths rule of equipment estimating (a tool for twice the glass area costs ``2 ** 0.6`` = 1.5 times as much),
plus the linear track of an ``inline`` cell per metre. The defaults are round figures of the right order
for display equipment in k$ (thousand US dollars) at the paper's 1 m^2 sheet, not quotes: a study file's
``costs:`` (or ``sweep --costs FILE``) sets a line's own prices, and every figure a sweep reports is in the
units those prices are in.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from glasstwin.recipe import Recipe
from glasstwin.recipe.base import PositiveFloat, Strict
from glasstwin.recipe.chamber import Role

MM2_PER_M2 = 1e6


class CellCosts(Strict):
    """Prices of a cell's parts at a 1 m^2 sheet (k$ by default), and how they grow with the sheet."""

    process_chamber: PositiveFloat = Field(1200.0, description="One process chamber (each of a step's count).")
    loader: PositiveFloat = Field(250.0, description="The loader station (a load port or cassette stage).")
    unloader: PositiveFloat = Field(250.0, description="The unloader station.")
    robot_one_arm: PositiveFloat = Field(350.0, description="A transfer robot with one hand.")
    robot_two_arms_stacked: PositiveFloat = Field(500.0, description="A transfer robot with two stacked hands.")
    robot_two_arms_opposed: PositiveFloat = Field(550.0, description="A transfer robot with two opposed hands.")
    track_per_m: float = Field(120.0, ge=0, description="The linear track of an inline cell, per metre of travel.")
    size_exponent: float = Field(
        0.6, ge=0, le=1.5, description="Cost grows as (glass area / 1 m^2) to this power (the six-tenths rule)."
    )


def load_costs(path: str | Path | None) -> CellCosts:
    """The prices in a YAML file (any field left out keeps its default); the defaults without one."""
    if path is None:
        return CellCosts()
    from glasstwin.recipe.loading import read_text_file, validate_yaml_model

    text = read_text_file(path, "costs")
    return validate_yaml_model(text, str(path), CellCosts, "a costs file")  # type: ignore[return-value]


def robot_cost(recipe: Recipe, costs: CellCosts) -> float:
    """The robot's price at a 1 m^2 sheet, by its hands."""
    if recipe.robot.arms == 1:
        return costs.robot_one_arm
    return costs.robot_two_arms_stacked if recipe.robot.hands.value == "stacked" else costs.robot_two_arms_opposed


def cell_cost(recipe: Recipe, costs: CellCosts | None = None) -> float:
    """The cell's cost in the units of ``costs``: stations and robot scaled by the sheet's area, plus the track."""
    from glasstwin.scene.geometry import compute_geometry

    costs = costs or CellCosts()
    per_role = {Role.loader: costs.loader, Role.unloader: costs.unloader, Role.process: costs.process_chamber}
    parts = sum(per_role[c.role] for c in recipe.chambers) + robot_cost(recipe, costs)
    width_mm, length_mm = recipe.glass.size_mm
    scale = (width_mm * length_mm / MM2_PER_M2) ** costs.size_exponent
    track_m = compute_geometry(recipe).track_length_m
    return round(parts * scale + costs.track_per_m * track_m, 3)
