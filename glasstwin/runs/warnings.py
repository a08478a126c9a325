"""What a recipe allows but probably does not mean: the one list ``validate``, ``run`` and ``sweep`` print."""

from __future__ import annotations

from glasstwin.bending.cassette import cassette_warnings
from glasstwin.bending.modal import slot_warnings
from glasstwin.motion import cruise_warnings
from glasstwin.recipe import Recipe
from glasstwin.recipe.glass import glass_warnings
from glasstwin.scene.geometry import CellGeometry, wall_warnings


def recipe_warnings(recipe: Recipe, geometry: CellGeometry) -> list[str]:
    """A glass mass far from what its sheet weighs, a cruise speed no move reaches, a slot valve or a cassette its
    sag does not fit, guide pins that would let a sheet reach a chamber's walls."""
    warnings = glass_warnings(recipe.glass) + cruise_warnings(recipe.robot, geometry) + wall_warnings(recipe, geometry)
    return warnings + slot_warnings(recipe) + cassette_warnings(recipe)
