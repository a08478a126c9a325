"""A study: the paper's split test whole, one parameter at a time from one cell, in one command
(``glasstwin study studies/paper.yaml``).

A study file names a recipe, how each point runs (policy, engine, hours, seeds), the prices of a cell's parts
(:mod:`.cost`) and a list of **splits**: each a sweep of one parameter (or a few that belong together, such as
arms and hands) from the study's recipe, with what the paper said about that parameter. Each split runs as a
sweep in its own folder (``<out>/<split>/``, resumable like any sweep); the study then writes ``study.md`` and
``study.json``: per parameter, the paper's initial and optimal values beside the value glasstwin picks, its
throughput and fraction of the ceiling, and the ceiling's bottleneck there, which says why.

**What a split picks.** Among the points that lost no glass under any seed and slipped least (slips are
handling defects, as for ``sweep --best``), those within ``tolerance`` (1 %) of the best throughput move the
same glass; of those the cheapest, then the one at the split's ``prefer`` end
of its first axis: ``high`` for a value the cell can absorb (the longest input interval or process time, the
heaviest sheet), ``low`` for one that costs effort (the slowest turn that still moves the glass), ``first`` for
the order the values are listed in. With a ``target_per_h`` a split picks the cheapest point that meets it.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator

from glasstwin.errors import RecipeError
from glasstwin.io import atomic_write_text
from glasstwin.recipe.base import PositiveFloat, Strict
from glasstwin.runs.cost import CellCosts

STUDY_FORMAT = "glasstwin-study/1"

WHY = {
    "input_interval": "glass arrives no faster than the input interval",
    "robot": "the robot's gets, puts and moves take the whole cycle",
    "robot_visits": "the robot's gets and puts, and its visits to the stations they need, take the whole cycle",
}


def why(bottleneck: str | None) -> str:
    """The ceiling's bottleneck in words."""
    if bottleneck is None:
        return ""
    m = re.fullmatch(r"step(\d+)_chamber", bottleneck)
    if m:
        return f"step {m.group(1)}'s chambers: process time plus the robot's turn at them"
    return WHY.get(bottleneck, bottleneck)


class Split(Strict):
    """One parameter of the paper's table, swept from the study's recipe."""

    parameter: str = Field(description="The parameter's name in the table (the paper's wording).")
    set: list[str] = Field(min_length=1, description="The sweep's --set assignments (FIELD=V1,V2,...), one or more.")
    paper_initial: str = Field("-", description="The paper's 'initial value range' for it.")
    paper_optimal: str = Field("-", description="The paper's 'optimal target value' for it.")
    prefer: Literal["high", "low", "first"] = Field(
        "first", description="Among points that move the same glass at the same cost: this end of the first axis."
    )
    note: str = Field("", description="What the table should say beside the figures (e.g. where the paper's unit differs).")
    recipe: str | None = Field(None, description="Another cell for this split (relative to the study file).")
    engine: Literal["physics", "timed", "warp"] | None = Field(
        None, description="Another engine for this split: 'physics' where glass can be lost (the timed engine loses none)."
    )
    hours: PositiveFloat | None = Field(None, description="Other simulated hours per point for this split.")

    @field_validator("set", mode="before")
    @classmethod
    def _one_or_more(cls, value):
        return [value] if isinstance(value, str) else value


class Study(Strict):
    """A study file: the cell, how its points run, the prices and the splits."""

    name: str = Field("study", min_length=1, description="The study's name (its default folder is sweeps/study-NAME).")
    recipe: str = Field(description="The recipe every split starts from, relative to the study file.")
    policy: str = Field("fetch-ahead", description="The dispatcher (or brain) every point runs.")
    engine: Literal["physics", "timed", "warp"] = Field("timed", description="The engine every point runs on.")
    hours: PositiveFloat = Field(1.0, description="Simulated hours per point and seed.")
    seeds: int = Field(1, ge=1, description="Seeds per point.")
    tolerance: float = Field(0.01, ge=0, lt=1, description="Points within this fraction of the best throughput tie.")
    target_per_h: PositiveFloat | None = Field(None, description="Pick the cheapest lossless point meeting this throughput.")
    costs: CellCosts = Field(default_factory=CellCosts, description="Prices of a cell's parts (glasstwin/runs/cost.py).")
    splits: list[Split] = Field(min_length=1, description="The parameters, each a sweep from the recipe.")

    @field_validator("splits")
    @classmethod
    def _distinct_folders(cls, splits: list[Split]) -> list[Split]:
        folders = [slug(sp.parameter) for sp in splits]
        twice = sorted({f for f in folders if folders.count(f) > 1})
        if twice:
            raise ValueError(f"two splits would share the folder {', '.join(twice)}: give each parameter its own name")
        return splits


def load_study(path: str | Path) -> Study:
    from glasstwin.recipe.loading import read_text_file, validate_yaml_model

    study: Study = validate_yaml_model(read_text_file(path, "study"), str(path), Study, "a study")  # type: ignore[assignment]
    wanted = [("recipe", study.recipe)] + [(f"splits[{i}].recipe", sp.recipe) for i, sp in enumerate(study.splits) if sp.recipe]
    for where, name in wanted:
        if not (Path(path).parent / name).exists():
            raise RecipeError(f"{where}: {name} not found (looked for {Path(path).parent / name})", str(path))
    return study


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "split"


def pick_row(rows: list[dict], split: Split, study: Study, fields: list[str]) -> dict | None:
    """The point a split picks (module docstring), or None where every point lost glass or none meets the target."""
    from glasstwin.runs.sweep_report import best_row

    if study.target_per_h is not None:
        return best_row(rows, target_per_h=study.target_per_h)
    safe = [r for r in rows if r["lost_max"] == 0]
    if not safe:
        return None
    fewest = min(r["slipped_mean"] for r in safe)  # slips are handling defects, as for --best: the fewest first
    safe = [r for r in safe if r["slipped_mean"] <= fewest]
    top = max(r["throughput_per_h_mean"] for r in safe)
    tied = [r for r in safe if r["throughput_per_h_mean"] >= (1 - study.tolerance) * top - 1e-9]
    first = fields[0]
    numeric = all(isinstance(r[first], int | float) and not isinstance(r[first], bool) for r in tied)
    if split.prefer == "first" or not numeric:  # a placement or a size has no high or low end: the listed order
        end = lambda r: r["index"]  # noqa: E731
    else:
        end = (lambda r: -r[first]) if split.prefer == "high" else (lambda r: r[first])  # noqa: E731
    return min(tied, key=lambda r: (r["cost"], end(r)))


def _fmt(v) -> str:
    if isinstance(v, list):
        return " x ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v)
    return f"{v:g}" if isinstance(v, float) else str(v)


def run_study(
    path: str | Path, out: str | Path, workers: int | None = None, progress: Callable[[int, int], None] | None = None
) -> dict:
    """Plan every split (all are checked before any runs), run each as a sweep, write ``study.md`` and ``study.json``."""
    from glasstwin.runs.sweep import plan_sweep, run_sweep

    study = load_study(path)
    recipe = Path(path).parent / study.recipe
    out = Path(out)
    plans = [
        plan_sweep(
            Path(path).parent / (sp.recipe or study.recipe),
            sp.set,
            study.policy,
            sp.hours or study.hours,
            study.seeds,
            sp.engine or study.engine,
            study.costs,
            study.target_per_h,
        )  # fmt: skip
        for sp in study.splits
    ]
    total = sum(len(p.points) * p.seeds for p in plans)
    done_before = 0
    table, failed, warnings = [], [], []
    for sp, plan in zip(study.splits, plans, strict=True):
        offset = done_before
        res = run_sweep(
            plan,
            out / slug(sp.parameter),
            workers,
            progress=(lambda n, _t, o=offset: progress(o + n, total)) if progress else None,
        )
        done_before += len(plan.points) * plan.seeds
        failed += [{**f, "split": sp.parameter} for f in res["failed"]]
        warnings += [f"{sp.parameter}: {w}" for w in plan.warnings]
        fields = [a.field for a in plan.axes]
        rows = res["rows"]
        pick = pick_row(rows, sp, study, fields) if res["complete"] else None
        top = max((r["throughput_per_h_mean"] for r in rows if r["lost_max"] == 0), default=None)
        table.append(
            {
                "parameter": sp.parameter,
                "recipe": plan.source,
                "engine": plan.engine,
                "hours": plan.hours,
                "fields": fields,
                "values": {a.field: list(a.values) for a in plan.axes},
                "paper_initial": sp.paper_initial,
                "paper_optimal": sp.paper_optimal,
                "pick": {f: pick[f] for f in fields} if pick else None,
                "throughput_per_h": pick["throughput_per_h_mean"] if pick else None,
                "fraction_of_bound": pick["fraction_of_bound_mean"] if pick else None,
                "cost": pick["cost"] if pick else None,
                "bottleneck": pick.get("bottleneck") if pick else None,
                "why": why(pick.get("bottleneck")) if pick else "",
                "best_lossless_per_h": top,
                "lossy_points": sum(1 for r in rows if r["lost_max"] > 0),
                "note": sp.note,
                "folder": str(out / slug(sp.parameter)),
            }
        )
    result = {
        "format": STUDY_FORMAT,
        "study": study.name,
        "recipe": str(recipe),
        "policy": study.policy,
        "engine": study.engine,
        "hours": study.hours,
        "seeds": study.seeds,
        "target_per_h": study.target_per_h,
        "splits": table,
        "failed": failed,
        "warnings": warnings,
        "complete": not failed,
    }
    atomic_write_text(out / "study.json", json.dumps(result, indent=2))
    atomic_write_text(out / "study.md", study_markdown(result))
    return result


def study_markdown(result: dict) -> str:
    """The paper's table with glasstwin's pick beside each parameter."""
    lines = [
        f"# Study {result['study']}: {Path(result['recipe']).name}, {result['policy']} on the {result['engine']} engine, "
        f"{result['hours']:g} h x {result['seeds']} seed(s) per point",
        "",
        "A split on another cell or engine says so beside its parameter. Lossy points: points that lost glass "
        "(only the physics engine can lose glass).",
        "",
        "| parameter | paper: initial | paper: optimal | values tried | glasstwin picks | glass/h | of ceiling | cost "
        "| bottleneck there | lossy points |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in result["splits"]:
        tried = "; ".join(", ".join(_fmt(v) for v in vals) for vals in s["values"].values())
        pick = ", ".join(_fmt(v) for v in s["pick"].values()) if s["pick"] else "none (every point lost glass)"
        thr = f"{s['throughput_per_h']:.1f}" if s["throughput_per_h"] is not None else "-"
        frac = f"{100 * s['fraction_of_bound']:.1f} %" if s["fraction_of_bound"] is not None else "-"
        cost = f"{s['cost']:g}" if s["cost"] is not None else "-"
        where = [Path(s["recipe"]).name] if Path(s["recipe"]).name != Path(result["recipe"]).name else []
        where += [f"{s['engine']}, {s['hours']:g} h"] if (s["engine"], s["hours"]) != (result["engine"], result["hours"]) else []
        name = s["parameter"] + (f" ({'; '.join(where)})" if where else "")
        lines.append(
            f"| {name} | {s['paper_initial']} | {s['paper_optimal']} | {tried} | {pick} | {thr} | {frac} | {cost} "
            f"| {s['why'] or '-'} | {s['lossy_points']} |"
        )
    notes = [f"- {s['parameter']}: {s['note']}" for s in result["splits"] if s["note"]]
    if notes:
        lines += ["", *notes]
    return "\n".join(lines) + "\n"
