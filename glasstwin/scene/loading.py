"""Loading a recipe file: the recipe language checked, then whether its cell can be built.

A recipe is only worth running when the scene can be laid out from it (no two stations overlapping, a robot
model with the names the contract asks for). Those checks need the scene's geometry and assets, so the loader
that reports them lives here, above both :mod:`glasstwin.recipe` and the scene's modules, and every command
loads through it: one load reports every problem, each with its field and line.
"""

from __future__ import annotations

from pathlib import Path

from glasstwin.errors import RecipeError
from glasstwin.recipe.loading import parse_recipe_schema, read_text_file
from glasstwin.recipe.model import Recipe
from glasstwin.recipe.paths import PathKey
from glasstwin.scene.assets import robot_model_problems
from glasstwin.scene.geometry import check_geometry


def parse_recipe_text(text: str, source: str = "<recipe>", base_dir: Path | None = None) -> tuple[Recipe, dict[PathKey, int]]:
    """Parse and validate recipe YAML text, its geometry and robot model included; raise RecipeError with every problem.

    ``base_dir`` is the folder a relative ``robot.model`` path is read from (the recipe file's).
    """
    recipe, lines = parse_recipe_schema(text, source, base_dir)
    problems = check_geometry(recipe, lines)
    if not problems:  # the robot model is read only where the geometry it is fitted to holds
        line = lines.get(("robot", "model"))
        where = "robot.model" + (f" (line {line})" if line else "")
        problems = [f"{where}: {p}" for p in robot_model_problems(recipe)]
    if problems:
        raise RecipeError(problems, source)
    return recipe, lines


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe file. Raises RecipeError (never a traceback) on any problem."""
    text = read_text_file(path, "recipe")
    recipe, _ = parse_recipe_text(text, str(path), Path(path).parent)
    return recipe
