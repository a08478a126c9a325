"""Paths into a recipe: ``robot.arms``, ``chambers[2].process_time_s``, as tuples and as text.

One notation for the loader's error messages (``robot.arms (line 12): ...``) and for the paths a
split test sets (``glasstwin sweep --set chambers.PC1.process_time_s=30,60``).
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from glasstwin.recipe.model import Recipe

PathKey = tuple[str | int, ...]


def format_path(loc: PathKey) -> str:
    """``('chambers', 2, 'process_time_s')`` -> ``chambers[2].process_time_s``."""
    text = ""
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + str(part)
    return text or "(recipe)"


def parse_path(text: str) -> list[str | int]:
    """``chambers[2].process_time_s`` -> ``['chambers', 2, 'process_time_s']`` (ValueError on a bad index)."""
    parts: list[str | int] = []
    for piece in text.split("."):
        while "[" in piece and piece.endswith("]"):
            name, idx = piece[: piece.index("[")], piece[piece.index("[") + 1 : piece.index("]")]
            if name:
                parts.append(name)
            try:
                parts.append(int(idx))
            except ValueError:
                raise ValueError(f"index [{idx}] is not a number") from None
            piece = piece[piece.index("]") + 1 :]
        if piece:
            parts.append(piece)
    return parts


def submodel(model: type[BaseModel], field: str) -> type[BaseModel] | None:
    """The model class that validates ``field`` of ``model`` (through lists and optionals), if any."""
    annotation = model.model_fields[field].annotation
    candidates = [annotation, *getattr(annotation, "__args__", ())]
    return next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)


def model_at(loc: PathKey, root: type[BaseModel] = Recipe) -> type[BaseModel] | None:
    """The model class that validates the mapping at ``loc`` (list indices are skipped)."""
    model: Any = root
    for part in loc:
        if isinstance(part, int):
            continue
        if part not in model.model_fields:
            return None
        model = submodel(model, part)
        if model is None:
            return None
    return model


def value_at(data: Any, loc: PathKey) -> Any:
    """The value at ``loc`` in parsed YAML, or None."""
    for part in loc:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def set_at(data: dict, path: list[str | int], value: Any) -> None:
    """Set ``value`` at ``path`` in parsed YAML, creating mappings on the way."""
    node: Any = data
    for p in path[:-1]:
        if isinstance(p, int):
            node = node[p]
        else:
            if not isinstance(node.get(p), dict | list):
                node[p] = {}
            node = node[p]
    node[path[-1]] = value
