"""The recipe language: the model (:mod:`.model`), loading with line-numbered errors (:mod:`.loading`),
and the generated reference page (:mod:`.docgen`)."""

from glasstwin.recipe.model import Chamber, Glass, HandLayout, Line, Physics, Placement, Recipe, Rewards, Robot, Role

__all__ = ["Chamber", "Glass", "HandLayout", "Line", "Physics", "Placement", "Recipe", "Rewards", "Robot", "Role"]
