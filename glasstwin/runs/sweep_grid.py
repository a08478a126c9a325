"""The points of a sweep: ``--set FIELD=VALUES`` parsed, each field checked against the recipe models, and
every point's recipe built and validated before any point runs (a grid's all at once; a search's first one,
then each as its trials ask for it).

Fields are dotted recipe paths (``robot.rotation_speed_dps``, ``glass.friction``,
``chambers.PC1.process_time_s`` or ``chambers[1].process_time_s``, ``chambers.PC1.count``, ``placement``,
``glass.generation``); values are a comma list or ``start:stop:step`` (inclusive). A bad field, value or point is
a :class:`~glasstwin.errors.GlasstwinError` (a :class:`~glasstwin.errors.RecipeError` for a point's recipe)
naming the assignment, so a sweep never starts with a point that cannot run.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel

from glasstwin.engines import check_engine
from glasstwin.errors import GlasstwinError, RecipeError
from glasstwin.recipe import Chamber, Recipe
from glasstwin.recipe.loading import absolute_robot_model, parse_yaml_mapping
from glasstwin.recipe.paths import parse_path, set_at, submodel
from glasstwin.runs.cost import CellCosts
from glasstwin.runs.warnings import recipe_warnings
from glasstwin.scene.geometry import compute_geometry
from glasstwin.scene.loading import parse_recipe_text

SWEEP_FORMAT = "glasstwin-sweep/1"


@dataclass(frozen=True)
class Axis:
    field: str
    values: tuple


def _parse_scalar(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def parse_values(field: str, text: str) -> tuple:
    """'60,90,120' or '60:120:30' (inclusive) to a tuple of values."""
    text = text.strip()
    if not text:
        raise GlasstwinError(f"--set {field}=: no values given")
    if ":" in text and "," not in text and not text.startswith("["):
        parts = text.split(":")
        if len(parts) != 3:
            raise GlasstwinError(f"--set {field}={text}: a range is start:stop:step")
        try:
            start, stop, step = (float(p) for p in parts)
        except ValueError:
            raise GlasstwinError(f"--set {field}={text}: start, stop and step of a range must be numbers") from None
        if step <= 0 or stop < start:
            raise GlasstwinError(f"--set {field}={text}: a range needs step > 0 and stop >= start")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        vals = [round(start + i * step, 10) for i in range(n)]
        if all(float(p).is_integer() for p in parts):
            vals = [int(v) for v in vals]
        return tuple(vals)
    return tuple(_parse_scalar(v.strip()) for v in _split_top_level(text))


def _split_top_level(text: str) -> list[str]:
    """Split on commas outside brackets, so '[1000,1000],[1500,1850]' gives two sizes."""
    out, depth, cur = [], 0, ""
    for ch in text:
        if ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    return [p for p in out if p.strip()]


def parse_set(spec: str) -> Axis:
    """One ``--set FIELD=V1,V2,...`` (or ``FIELD=start:stop:step``) as an axis of the grid."""
    if "=" not in spec:
        raise GlasstwinError(f"--set {spec}: expected FIELD=V1,V2,... or FIELD=start:stop:step")
    field, values = spec.split("=", 1)
    field = field.strip()
    try:
        named = bool(parse_path(field))
    except ValueError:
        named = True  # a malformed path: the field's own error names it
    if not named:
        raise GlasstwinError(f"--set {spec}: no field before '='; expected FIELD=V1,V2,... (e.g. glass.friction=0.3,0.6)")
    return Axis(field, parse_values(field, values))


def _field_parts(field: str) -> list[str | int]:
    try:
        return parse_path(field)
    except ValueError as exc:
        raise GlasstwinError(f"--set {field}: {exc}") from None


def _resolve(field: str, data: dict) -> list[str | int]:
    """Check a dotted field against the recipe models; chamber names become list indices."""
    parts = _field_parts(field)
    model: type[BaseModel] = Recipe
    out: list[str | int] = []
    i = 0
    while i < len(parts):
        part = parts[i]
        if not isinstance(part, str) or part not in model.model_fields:
            allowed = list(model.model_fields)
            close = difflib.get_close_matches(str(part), allowed, n=1, cutoff=0.5)
            hint = f"; did you mean '{close[0]}'?" if close else f"; fields here: {', '.join(allowed)}"
            where = ".".join(str(p) for p in out) or "the recipe"
            raise GlasstwinError(f"--set {field}: unknown field '{part}' in {where}{hint}")
        out.append(part)
        if part == "chambers":
            if i + 1 >= len(parts):
                raise GlasstwinError(f"--set {field}: name a chamber (chambers.NAME.field or chambers[i].field)")
            sel = parts[i + 1]
            chambers = data.get("chambers") or []
            if isinstance(sel, int):
                if not 0 <= sel < len(chambers):
                    raise GlasstwinError(f"--set {field}: chamber index {sel} out of range (0..{len(chambers) - 1})")
                out.append(sel)
            else:
                names = [c.get("name") for c in chambers if isinstance(c, dict)]
                if sel not in names:
                    close = difflib.get_close_matches(str(sel), [str(n) for n in names], n=1)
                    hint = f"; did you mean '{close[0]}'?" if close else f"; chambers: {', '.join(map(str, names))}"
                    raise GlasstwinError(f"--set {field}: no chamber named '{sel}'{hint}")
                out.append(names.index(sel))
            model = Chamber
            i += 2
            continue
        sub = submodel(model, part)
        if sub is None:
            if i != len(parts) - 1:
                raise GlasstwinError(f"--set {field}: '{part}' is a value, it has no fields")
            break
        model = sub
        i += 1
    if isinstance(out[-1], int) or (len(out) and out[-1] in ("chambers",)):
        raise GlasstwinError(f"--set {field}: name a field of the chamber, e.g. {field}.process_time_s")
    return out


# Fields whose value replaces others of the recipe (unless those are swept too): a generation brings its own size,
# and the mass follows from the size (its thickness and density).
REPLACES = {
    ("glass", "generation"): (("glass", "size_mm"), ("glass", "mass_kg")),
    ("glass", "size_mm"): (("glass", "mass_kg"),),
}
SEARCHES = ("grid", "optuna")


@dataclass
class SweepPlan:
    """What a sweep runs: the base recipe, the axes, and each point with its recipe text.

    A grid's points are all built (and validated) when it is planned. A search (``search: optuna``) starts
    with none: :func:`glasstwin.runs.sweep_search.run_search` builds each trial's point with
    :meth:`build_point` as the sampler asks for it and appends it to ``points`` and ``texts``.
    """

    recipe_text: str
    source: str
    axes: list[Axis]
    policy: str
    hours: float
    seeds: int
    points: list[dict]  # field -> value
    texts: list[str]  # recipe YAML per point
    engine: str = "physics"
    warnings: list[str] = dataclass_field(default_factory=list)  # e.g. a swept speed that no move reaches
    costs: CellCosts = dataclass_field(default_factory=CellCosts)
    target_per_h: float | None = None  # --target-per-h: the cheapest lossless point that moves this many glass/h
    search: str = "grid"
    trials: int = 0  # a search's number of trials
    search_seed: int = 0  # a search's sampler seed
    base_data: dict = dataclass_field(default_factory=dict, repr=False)  # the recipe as a mapping (points start from it)
    paths: list[list[str | int]] = dataclass_field(default_factory=list, repr=False)  # each axis's resolved path
    point_costs: dict[int, float] = dataclass_field(default_factory=dict, repr=False)  # each point's cost, once known

    def spec(self) -> dict:
        spec = {
            "format": SWEEP_FORMAT,
            "recipe": self.source,
            "recipe_sha256": hashlib.sha256(self.recipe_text.encode()).hexdigest(),
            "fields": {a.field: list(a.values) for a in self.axes},
            "policy": self.policy,
            "hours": self.hours,
            "seeds": self.seeds,
            "engine": self.engine,
        }
        if self.search != "grid":  # what a search asks for depends on its objective, so the target is part of it
            spec.update(search=self.search, trials=self.trials, seed=self.search_seed, target_per_h=self.target_per_h)
        return spec

    def build_point(self, combo: tuple) -> tuple[dict, str, Recipe]:
        """The point of one value per axis: its labels, its recipe text and its validated recipe (RecipeError
        naming the point)."""
        d = copy.deepcopy(self.base_data)
        swept = {tuple(p) for p in self.paths}
        for path, v in zip(self.paths, combo, strict=True):
            for replaced in REPLACES.get(tuple(path), ()):
                if replaced not in swept:
                    _drop_at(d, replaced)
            set_at(d, path, v)
        point = {a.field: v for a, v in zip(self.axes, combo, strict=True)}
        text = yaml.safe_dump(d, sort_keys=False)
        label = ", ".join(f"{k}={v}" for k, v in point.items())
        try:
            point_recipe, _ = parse_recipe_text(text, "point")
        except RecipeError as exc:
            raise RecipeError([f"--set {label}: {p}" for p in exc.problems], self.source) from None
        return point, text, point_recipe


def _drop_at(data: dict, path: tuple) -> None:
    node = data
    for part in path[:-1]:
        node = node.get(part) if isinstance(node, dict) else None
        if node is None:
            return
    if isinstance(node, dict):
        node.pop(path[-1], None)


def _replacement_warnings(axes: list[Axis], paths: list[list[str | int]], data: dict) -> list[str]:
    swept = {tuple(p) for p in paths}
    out = []
    for a, path in zip(axes, paths, strict=True):
        dropped = [r for r in REPLACES.get(tuple(path), ()) if r not in swept and _has(data, r)]
        if dropped:
            names = " and ".join(".".join(map(str, r)) for r in dropped)
            verb = "is" if len(dropped) == 1 else "are"
            out.append(f"--set {a.field}: each point takes its value's own sheet; the recipe's {names} {verb} left out")
    return out


def _has(data: dict, path: tuple) -> bool:
    node: Any = data
    for part in path:
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def plan_sweep(
    recipe_path: str | Path,
    sets: list[str],
    policy: str,
    hours: float,
    seeds: int,
    engine: str = "physics",
    costs: CellCosts | None = None,
    target_per_h: float | None = None,
    search: str = "grid",
    trials: int = 0,
    search_seed: int = 0,
) -> SweepPlan:
    """Parse and validate a sweep before any point runs; RecipeError names the field and value.

    A grid builds and validates every point here; a search (``search="optuna"``) checks the axes and the
    first point (each axis's first value) and builds the others as its trials ask for them.
    """
    from glasstwin.recipe.loading import read_text_file

    text = read_text_file(recipe_path, "recipe")
    base_dir = Path(recipe_path).parent
    parse_recipe_text(text, str(recipe_path), base_dir)  # the base recipe itself must be valid
    data, _ = parse_yaml_mapping(text, str(recipe_path), "a recipe")
    absolute_robot_model(data, base_dir)  # the points' recipes are texts without a folder
    if not sets:
        raise GlasstwinError("--set: give at least one FIELD=V1,V2,...")
    if seeds < 1:
        raise GlasstwinError("--seeds: must be at least 1")
    if search not in SEARCHES:
        raise GlasstwinError(f"--search {search}: expected one of {', '.join(SEARCHES)}")
    if search != "grid" and trials < 1:
        raise GlasstwinError(f"--trials: a search needs at least 1 trial (got {trials})")
    if target_per_h is not None and not (target_per_h > 0 and math.isfinite(target_per_h)):
        raise GlasstwinError(f"--target-per-h {target_per_h}: must be a positive number of glass per hour")
    axes = [parse_set(s) for s in sets]
    fields = [a.field for a in axes]
    if len(set(fields)) != len(fields):
        raise GlasstwinError(f"--set: a field is given twice: {', '.join(f for f in fields if fields.count(f) > 1)}")
    paths = [_resolve(a.field, data) for a in axes]
    plan = SweepPlan(
        text, str(recipe_path), axes, policy, hours, seeds, [], [], engine, _replacement_warnings(axes, paths, data),
        costs or CellCosts(), target_per_h, search, trials, search_seed, data, paths,
    )  # fmt: skip
    combos = itertools.product(*(a.values for a in axes)) if search == "grid" else [tuple(a.values[0] for a in axes)]
    problems = []
    warned: dict[str, list[str]] = {}  # warning -> the points it applies to
    for combo in combos:
        try:
            point, point_text, point_recipe = plan.build_point(combo)
        except RecipeError as exc:
            problems += exc.problems
            continue
        label = ", ".join(f"{k}={v}" for k, v in point.items())
        for w in recipe_warnings(point_recipe, compute_geometry(point_recipe)):
            warned.setdefault(w, []).append(label)
        if search == "grid":
            plan.points.append(point)
            plan.texts.append(point_text)
    if problems:
        raise RecipeError(problems, str(recipe_path))
    from glasstwin.runs.simulate import is_brain_spec

    if not is_brain_spec(policy):
        from glasstwin.runs.simulate import named_policy

        named_policy(policy)  # unknown names fail here, before any point runs
    elif not Path(policy).exists():
        raise GlasstwinError(f"--policy: brain not found: {policy}")
    check_engine(engine)
    where = lambda at: at[0] if len(at) == 1 else f"{len(at)} points, e.g. {at[0]}"  # noqa: E731
    plan.warnings += [f"{w} (at {where(at)})" for w, at in warned.items()]
    return plan
