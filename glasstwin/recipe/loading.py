"""Reading a recipe file: YAML parsing with line numbers, pydantic validation, readable messages.

pydantic's own messages name a location as a tuple; an engineer wants ``robot.arms (line 12): value
3: Input should be 1 or 2``. This module keeps a map from field path to YAML line so each problem
points at the line to fix, and suggests the nearest valid key for typos.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from glasstwin.errors import RecipeError
from glasstwin.recipe.model import Recipe
from glasstwin.recipe.paths import PathKey, format_path, model_at, value_at


def _line_map(node: yaml.Node, path: PathKey = (), out: dict[PathKey, int] | None = None) -> dict[PathKey, int]:
    """Map each field path of a composed YAML document to its 1-based line number."""
    out = {} if out is None else out
    out.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value
            out[path + (key,)] = key_node.start_mark.line + 1
            _line_map(value_node, path + (key,), out)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            out[path + (i,)] = item.start_mark.line + 1
            _line_map(item, path + (i,), out)
    return out


def _clean_loc(loc: tuple[Any, ...]) -> PathKey:
    """Drop pydantic's union-branch and validator tags from a location."""
    return tuple(p for p in loc if isinstance(p, int) or not str(p).startswith(("function-", "tagged-union")))


def validation_problems(
    error: ValidationError, data: Any, lines: dict[PathKey, int], root: type[BaseModel] = Recipe
) -> list[str]:
    """Turn a pydantic ValidationError into one readable line per problem."""
    problems = []
    for err in error.errors():
        loc = _clean_loc(err["loc"])
        # pydantic puts union alternatives ("int", "str") into the location; strip unknown tails.
        while (
            loc
            and not isinstance(loc[-1], int)
            and lines.get(loc) is None
            and value_at(data, loc) is None
            and err["type"] != "missing"
            and err["type"] != "extra_forbidden"
        ):
            loc = loc[:-1]
        line = lines.get(loc) or lines.get(loc[:-1])
        where = format_path(loc) + (f" (line {line})" if line else "")
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            model = model_at(loc[:-1], root)
            hint = ""
            if model is not None:
                close = difflib.get_close_matches(str(loc[-1]), list(model.model_fields), n=1, cutoff=0.5)
                hint = f"; did you mean '{close[0]}'?" if close else f"; allowed: {', '.join(model.model_fields)}"
            problems.append(f"{where}: unknown key '{loc[-1]}'{hint}")
            continue
        if err["type"] == "missing":
            problems.append(f"{where}: required field is missing")
            continue
        value = err.get("input")
        shown = "" if isinstance(value, dict | list) else f": value {value!r}"
        for part in msg.split("; "):
            if part.startswith("chambers:"):
                problems.append(f"chambers (line {lines.get(('chambers',), '?')}): {part.removeprefix('chambers: ')}")
            else:
                problems.append(f"{where}{shown}: {part}")
    return problems


def parse_yaml_mapping(text: str, source: str, what: str) -> tuple[dict, dict[PathKey, int]]:
    """YAML text to a mapping and its line map; RecipeError (one line, with the position) if it is not one."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise RecipeError(f"not valid YAML: {where}{problem}", source) from None
    if data is None:
        raise RecipeError(f"the file is empty (or holds only comments): {what} needs its fields", source)
    if not isinstance(data, dict):
        raise RecipeError(f"{what} must be a YAML mapping of fields, got a {type(data).__name__}", source)
    return data, (_line_map(node) if node is not None else {})


def validate_yaml_model(text: str, source: str, model: type[BaseModel], what: str) -> BaseModel:
    """Parse YAML text into ``model``; raise RecipeError with one line per problem (field, line, rule)."""
    data, lines = parse_yaml_mapping(text, source, what)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise RecipeError(validation_problems(exc, data, lines, model), source) from None


def read_text_file(path: str | Path, what: str) -> str:
    p = Path(path)
    if not p.exists():
        raise RecipeError(f"{what} file not found: {p}")
    if p.is_dir():
        raise RecipeError(f"{what} path is a folder, not a file: {p}")
    try:
        return p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RecipeError(f"cannot read {what}: {exc}", str(p)) from None


def absolute_robot_model(data: Any, base_dir: Path | None) -> None:
    """Make a relative ``robot.model`` file path absolute, from the folder of the recipe that names it.

    A shipped model is named without ``.xml`` and stays as it is; so does anything that is not a
    string (the recipe's validation reports it).
    """
    robot = data.get("robot") if isinstance(data, dict) else None
    model = robot.get("model") if isinstance(robot, dict) else None
    if isinstance(model, str) and model.lower().endswith(".xml") and not Path(model).is_absolute():
        robot["model"] = str(((base_dir or Path.cwd()) / model).resolve())


def parse_recipe_schema(text: str, source: str = "<recipe>", base_dir: Path | None = None) -> tuple[Recipe, dict[PathKey, int]]:
    """Parse recipe YAML text and validate it against the recipe language; raise RecipeError with every problem.

    The language only: whether the cell can be built (stations that overlap, a robot model without the
    contract's names) is the scene's to check, so loading a recipe file is
    :func:`glasstwin.scene.loading.load_recipe`. ``base_dir`` is the folder a relative ``robot.model`` path
    is read from (the recipe file's).
    """
    data, lines = parse_yaml_mapping(text, source, "a recipe")
    absolute_robot_model(data, base_dir)
    try:
        recipe = Recipe.model_validate(data)
    except ValidationError as exc:
        raise RecipeError(validation_problems(exc, data, lines), source) from None
    return recipe, lines
