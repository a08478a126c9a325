"""Generate ``docs/recipes.md`` from the recipe models, so the reference cannot drift from the code.

Run ``python -m glasstwin.recipe.docgen > docs/recipes.md``; a test checks the file is current.
"""

from __future__ import annotations

import re
import sys
from enum import Enum

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from glasstwin.recipe import Chamber, Glass, Line, Physics, Recipe, Rewards, Robot

HEADER = """# Recipe reference

A recipe is a YAML file describing one glass-flow cell. Every field is optional except each
chamber's `name` and `role`; defaults follow the seed paper's process parameters. Units are in the
field names (`_s` seconds, `_mm` millimetres, `_kg`, `_n` newtons, `_dps` degrees per second).
Check a recipe with `glasstwin validate RECIPE`; `glasstwin schema` prints the JSON Schema for
editor completion. This page is generated from the code (`python -m glasstwin.recipe.docgen > docs/recipes.md`).
"""

BLOCKS: list[tuple[str, type[BaseModel]]] = [
    ("(top level)", Recipe),
    ("line", Line),
    ("glass", Glass),
    ("robot", Robot),
    ("chambers[]", Chamber),
    ("rewards", Rewards),
    ("physics", Physics),
]


def _default(field) -> str:
    if field.default_factory is not None:
        return "(block)" if not isinstance(field.default_factory(), list) else "LD, PC1, ULD"
    d = field.default
    if d is PydanticUndefined:
        return "required"
    if d is None:
        return "auto"
    if isinstance(d, Enum):
        return d.value
    if isinstance(d, tuple):
        return "[" + ", ".join(f"{x:g}" for x in d) + "]"
    return str(d)


def _unit(name: str) -> str:
    for suffix, unit in (
        ("_dps2", "deg/s²"),
        ("_dps", "deg/s"),
        ("_mm_s2", "mm/s²"),
        ("_mm_s", "mm/s"),
        ("_per_s", "per s"),
        ("_mm", "mm"),
        ("_kg", "kg"),
        ("_n", "N"),
        ("_s", "s"),
        ("_deg", "deg"),
    ):
        if name.endswith(suffix):
            return unit
    return ""


def recipes_markdown() -> str:
    lines = [HEADER]
    for title, model in BLOCKS:
        lines.append(f"\n## `{title}`\n")
        doc = (model.__doc__ or "").strip().splitlines()[0]
        lines.append(doc + "\n")
        lines.append("| field | unit | default | meaning |")
        lines.append("|---|---|---|---|")
        for name, field in model.model_fields.items():
            desc = re.sub(r"\s+", " ", field.description or "").replace("|", "\\|")
            lines.append(f"| `{name}` | {_unit(name)} | {_default(field)} | {desc} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(recipes_markdown())
