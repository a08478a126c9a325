"""Process-parameter split tests: run a recipe over a grid of field values and seeds, in parallel.

The paper's first use of its simulator: change one process parameter at a time (rotation speed,
glass size and mass, chambers, hands, process time, input interval) and find the values that move
the most glass without losing any. A sweep folder holds:

* ``sweep.json``: what was asked (recipe text, fields and values, policy, hours, seeds); a sweep
  started again with the same ``--out`` must ask the same thing, and then continues;
* ``points/p0003_s1.json``: one finished (point, seed), written to a temporary file and renamed,
  so a killed sweep never leaves a half-written result and never runs a finished one twice;
* ``results.csv``, ``results.md``: one row per point, KPIs averaged over seeds with their spread;
* ``plots/<field>.png``: each KPI against each swept field (lost glass against rotation speed is
  the paper's figure); ``best.yaml`` with ``--best``.

Fields are dotted recipe paths (``robot.rotation_speed_dps``, ``glass.friction``,
``chambers.PC1.process_time_s`` or ``chambers[1].process_time_s``, ``placement``); values are a
comma list or ``start:stop:step`` (inclusive).
"""

from __future__ import annotations

import copy
import csv
import difflib
import hashlib
import io
import itertools
import json
import math
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from datetime import date
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel

from glasstwin.errors import GlasstwinError, RecipeError
from glasstwin.io import atomic_write_text
from glasstwin.metrics.stats import mean_ci95
from glasstwin.motion import cruise_warnings
from glasstwin.recipe import Chamber, Recipe
from glasstwin.recipe.loading import absolute_robot_model, parse_recipe_text, parse_yaml_mapping
from glasstwin.recipe.paths import parse_path, set_at, submodel
from glasstwin.scene.geometry import compute_geometry
from glasstwin.twin import check_engine

KPIS = (
    "throughput_per_h",
    "fraction_of_bound",
    "delivered",
    "broken",
    "dropped",
    "scrapped",
    "slipped",
    "lost",
    "cycle_time_s",
)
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
    if "=" not in spec:
        raise GlasstwinError(f"--set {spec}: expected FIELD=V1,V2,... or FIELD=start:stop:step")
    field, values = spec.split("=", 1)
    return Axis(field.strip(), parse_values(field.strip(), values))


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


@dataclass
class SweepPlan:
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

    def spec(self) -> dict:
        return {
            "format": SWEEP_FORMAT,
            "recipe": self.source,
            "recipe_sha256": hashlib.sha256(self.recipe_text.encode()).hexdigest(),
            "fields": {a.field: list(a.values) for a in self.axes},
            "policy": self.policy,
            "hours": self.hours,
            "seeds": self.seeds,
            "engine": self.engine,
        }


def plan_sweep(
    recipe_path: str | Path, sets: list[str], policy: str, hours: float, seeds: int, engine: str = "physics"
) -> SweepPlan:
    """Parse and validate every point before any runs; RecipeError names the field and value."""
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
    axes = [parse_set(s) for s in sets]
    fields = [a.field for a in axes]
    if len(set(fields)) != len(fields):
        raise GlasstwinError(f"--set: a field is given twice: {', '.join(f for f in fields if fields.count(f) > 1)}")
    paths = [_resolve(a.field, data) for a in axes]
    points, texts, problems = [], [], []
    warned: dict[str, list[str]] = {}  # warning -> the points it applies to
    for combo in itertools.product(*(a.values for a in axes)):
        d = copy.deepcopy(data)
        for path, v in zip(paths, combo, strict=True):
            set_at(d, path, v)
        point = {a.field: v for a, v in zip(axes, combo, strict=True)}
        t = yaml.safe_dump(d, sort_keys=False)
        label = ", ".join(f"{k}={v}" for k, v in point.items())
        try:
            point_recipe, _ = parse_recipe_text(t, "point")
        except RecipeError as exc:
            problems += [f"--set {label}: {p}" for p in exc.problems]
            continue
        for w in cruise_warnings(point_recipe.robot, compute_geometry(point_recipe)):
            warned.setdefault(w, []).append(label)
        points.append(point)
        texts.append(t)
    if problems:
        raise RecipeError(problems, str(recipe_path))
    from glasstwin.runs.simulate import is_brain_spec

    if not is_brain_spec(policy):
        from glasstwin.policies import get_policy

        get_policy(policy)  # unknown names fail here, before any point runs
    elif not Path(policy).exists():
        raise GlasstwinError(f"--policy: brain not found: {policy}")
    check_engine(engine)
    warnings = [f"{w} (at {at[0]})" if len(at) == 1 else f"{w} (at {len(at)} points, e.g. {at[0]})" for w, at in warned.items()]
    return SweepPlan(text, str(recipe_path), axes, policy, hours, seeds, points, texts, engine, warnings)


# -- running ---------------------------------------------------------------------------------------
def run_point(recipe_text: str, policy: str, hours: float, seed: int, engine: str = "physics") -> dict:
    """One (point, seed) in a worker process: the twin with one cell on one thread."""
    from glasstwin.metrics.bound import compute_bound
    from glasstwin.runs.simulate import policy_kpis
    from glasstwin.scene.compiler import compile_recipe

    recipe, _ = parse_recipe_text(recipe_text, "point")
    scene = compile_recipe(recipe)
    k = policy_kpis(scene, policy, hours, seed, compute_bound(scene, engine=engine), engine)
    return {key: v for key, v in k.items() if not key.startswith("chamber_")}


PointResult = tuple[int, int, dict | None, str | None]  # (point index, seed, KPIs or None, why it failed or None)


def _failure(exc: BaseException) -> str:
    """The reason a point failed, in one line (a Ray task error carries the worker's exception)."""
    cause = getattr(exc, "cause", None) or exc
    text = str(cause).strip().splitlines()
    return f"{type(cause).__name__}: {text[-1] if text else ''}".rstrip(": ")


def pool_results(plan: SweepPlan, todo: list[tuple[int, int]], workers: int) -> Iterator[PointResult]:
    """Run the points in local worker processes (one MuJoCo thread each), as they finish."""
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(run_point, plan.texts[i], plan.policy, plan.hours, s, plan.engine): (i, s) for i, s in todo}
        for fut in as_completed(futures):
            i, s = futures[fut]
            try:
                yield i, s, fut.result(), None
            except Exception as exc:  # a point's failure is reported; the sweep goes on
                yield i, s, None, _failure(exc)


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Fail at once, naming the address, when nothing listens there (Ray itself retries for minutes)."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise GlasstwinError(f"--ray-address {address}: expected HOST:PORT (e.g. 10.0.0.1:6379) or ray://HOST:10001")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise GlasstwinError(f"--ray-address {address}: no Ray head answers there ({exc.strerror or exc})") from None


def ray_results(plan: SweepPlan, todo: list[tuple[int, int]], address: str | None) -> Iterator[PointResult]:
    """Run the points as Ray tasks (one CPU each), as they finish: on ``address``, or a local instance.

    With no address (and no ``RAY_ADDRESS``) Ray starts a local instance for this sweep and stops it
    after; with one it joins that cluster, whose workers need glasstwin installed (docs/scale.md).
    """
    try:
        import ray
    except ImportError:
        raise GlasstwinError("--ray: Ray is not installed; pip install 'glasstwin[ray]'") from None
    started = not ray.is_initialized()
    if started:
        if address and address != "auto":
            _check_reachable(address)
        try:
            ray.init(address=address, log_to_driver=False, include_dashboard=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = (
                f"--ray-address {address}: cannot join the Ray cluster" if address else "--ray: cannot start a local Ray instance"
            )
            raise GlasstwinError(f"{where}: {exc}") from None
    try:
        task = ray.remote(num_cpus=1, max_retries=1)(run_point)
        refs = {task.remote(plan.texts[i], plan.policy, plan.hours, s, plan.engine): (i, s) for i, s in todo}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                i, s = refs.pop(ref)
                try:
                    yield i, s, ray.get(ref), None
                except Exception as exc:  # RayTaskError (the worker's exception) or a lost worker
                    yield i, s, None, _failure(exc)
    finally:
        if started:
            ray.shutdown()


def run_sweep(
    plan: SweepPlan,
    out: str | Path,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_new: int | None = None,
    use_ray: bool = False,
    ray_address: str | None = None,
) -> dict:
    """Run the missing (point, seed) pairs; keep finished ones; write the tables and plots.

    The points run in local worker processes, or as Ray tasks with ``use_ray`` (``ray_address``: a
    cluster's, else a local instance); both give the same rows for the same seeds. A point that
    fails is reported in ``failed`` with its reason and the others go on; the tables are written for
    the finished points, and running the sweep again retries the failed ones.
    ``max_new`` stops after that many new results (used to test resuming after a kill).
    """
    out = Path(out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    spec = plan.spec()
    spec_file = out / "sweep.json"
    if spec_file.exists():
        old = json.loads(spec_file.read_text())
        if old != spec:
            diff = [k for k in spec if old.get(k) != spec[k]]
            raise GlasstwinError(f"--out: {out} holds a different sweep (differs in: {', '.join(diff)}); choose another --out")
    else:
        atomic_write_text(spec_file, json.dumps(spec, indent=2))
    tasks = [(i, s) for i in range(len(plan.points)) for s in range(plan.seeds)]
    done = {t for t in tasks if (out / "points" / f"p{t[0]:04d}_s{t[1]}.json").exists()}
    todo = [t for t in tasks if t not in done]
    if max_new is not None:
        todo = todo[:max_new]
    n_done = len(done)
    if progress:
        progress(n_done, len(tasks))
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    ran, failed = 0, []
    if todo:
        results = ray_results(plan, todo, ray_address) if use_ray else pool_results(plan, todo, workers)
        for i, s, kpis, reason in results:
            if kpis is None:
                failed.append({"point": plan.points[i], "index": i, "seed": s, "reason": reason})
                continue
            record = {"point": plan.points[i], "index": i, "seed": s, "kpis": kpis}
            atomic_write_text(out / "points" / f"p{i:04d}_s{s}.json", json.dumps(record, indent=2))
            n_done += 1
            ran += 1
            if progress:
                progress(n_done, len(tasks))
    complete = n_done == len(tasks)
    rows = aggregate(plan, out)
    result = {
        "out": str(out),
        "points": len(plan.points),
        "seeds": plan.seeds,
        "ran": ran,
        "complete": complete,
        "runner": "ray" if use_ray else "processes",
        "failed": sorted(failed, key=lambda f: (f["index"], f["seed"])),
        "warnings": plan.warnings,
        "rows": rows,
    }
    if complete or (failed and rows):
        write_tables(plan, rows, out)
        result["plots"] = plot_sweep(plan, rows, out)
    return result


def aggregate(plan: SweepPlan, out: Path) -> list[dict]:
    """Mean, spread (standard deviation) and the 95 % interval of the mean over seeds of each point's KPIs."""
    rows = []
    for i, point in enumerate(plan.points):
        recs = []
        for s in range(plan.seeds):
            f = out / "points" / f"p{i:04d}_s{s}.json"
            if f.exists():
                recs.append(json.loads(f.read_text())["kpis"])
        if not recs:
            continue
        row: dict[str, Any] = {"index": i, **point, "seeds_done": len(recs)}
        for k in KPIS:
            vals = np.array([r.get(k, 0.0) if r.get(k, 0.0) is not None else np.inf for r in recs], dtype=float)
            if np.isinf(vals).any():  # a cycle time with nothing delivered is infinite: no spread to give
                row[f"{k}_mean"], row[f"{k}_std"], row[f"{k}_ci95"] = float(np.mean(vals)), 0.0, 0.0
            else:
                row[f"{k}_mean"], row[f"{k}_ci95"] = mean_ci95([float(v) for v in vals])
                row[f"{k}_std"] = float(np.std(vals))
        row["lost_max"] = int(max(r["lost"] for r in recs))
        row["bound_per_h"] = recs[0]["bound_per_h"]
        rows.append(row)
    return rows


def best_row(rows: list[dict], allow_slips: bool = False) -> dict | None:
    """The best point that lost no glass under any seed.

    Slips are handling defects: among the safe points the fewest slips come first, then the highest
    throughput. With ``allow_slips`` throughput comes first and slips only break ties.
    """
    safe = [r for r in rows if r["lost_max"] == 0]
    if not safe:
        return None
    thr = lambda r: round(r["throughput_per_h_mean"], 6)  # noqa: E731
    key = (lambda r: (thr(r), -r["slipped_mean"])) if allow_slips else (lambda r: (-r["slipped_mean"], thr(r)))
    return max(safe, key=key)


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def write_tables(plan: SweepPlan, rows: list[dict], out: Path) -> None:
    fields = [a.field for a in plan.axes]
    cols = [
        "index",
        *fields,
        "seeds_done",
        *[f"{k}_{s}" for k in KPIS for s in ("mean", "std", "ci95")],
        "lost_max",
        "bound_per_h",
    ]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({c: (json.dumps(r[c]) if isinstance(r[c], list) else r[c]) for c in cols})
    atomic_write_text(out / "results.csv", buf.getvalue())
    head = [*fields, "glass/h", "of bound", "delivered", "broken", "dropped", "scrapped", "slipped", "cycle s"]
    lines = [
        f"# Sweep of {plan.source}: policy {plan.policy}, {plan.hours:g} h x {plan.seeds} seed(s)",
        "",
        "Mean over seeds ± the half-width of its 95 % interval (Student's t; 0 with one seed).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    pm = lambda r, k, f="{:.2f}": f"{f.format(r[k + '_mean'])} ± {f.format(r[k + '_ci95'])}"  # noqa: E731
    for r in rows:
        cells = [_fmt(r[f]) for f in fields] + [
            pm(r, "throughput_per_h"),
            f"{100 * r['fraction_of_bound_mean']:.1f} %",
            pm(r, "delivered", "{:.1f}"),
            pm(r, "broken", "{:.1f}"),
            pm(r, "dropped", "{:.1f}"),
            pm(r, "scrapped", "{:.1f}"),
            pm(r, "slipped", "{:.1f}"),
            f"{r['cycle_time_s_mean']:.2f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    b = best_row(rows)
    lines += [
        "",
        f"Best point with no glass lost: {', '.join(f'{f}={_fmt(b[f])}' for f in fields)}, "
        f"{b['throughput_per_h_mean']:.2f} glass/h."
        if b
        else "",
        "",
    ]
    atomic_write_text(out / "results.md", "\n".join(lines))


def plot_sweep(plan: SweepPlan, rows: list[dict], out: Path) -> list[str]:
    """One PNG per swept field: each KPI against the field, one line per setting of the other fields."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fields = [a.field for a in plan.axes]
    shown = ["throughput_per_h", "fraction_of_bound", "lost", "broken", "dropped", "scrapped", "slipped", "cycle_time_s"]
    (out / "plots").mkdir(exist_ok=True)
    written = []
    for f in fields:
        # Numbers on a numeric axis; anything else (a placement, a size) as categories.
        xs_label = not all(isinstance(r[f], int | float) and not isinstance(r[f], bool) for r in rows)
        others = [g for g in fields if g != f]
        groups: dict[tuple, list[dict]] = {}
        for r in rows:
            groups.setdefault(tuple(_fmt(r[g]) for g in others), []).append(r)
        fig, axes = plt.subplots(1, len(shown), figsize=(3.2 * len(shown), 3.2))
        for ax, k in zip(axes, shown, strict=True):
            for key, rs in groups.items():
                rs = sorted(rs, key=lambda r: plan.axes[fields.index(f)].values.index(r[f]))
                xs = [str(r[f]) if xs_label else r[f] for r in rs]
                label = ", ".join(f"{g}={v}" for g, v in zip(others, key, strict=True)) or None
                ax.errorbar(
                    xs, [r[f"{k}_mean"] for r in rs], yerr=[r[f"{k}_std"] for r in rs], marker="o", capsize=3, label=label
                )
            ax.set_title(k.replace("_", " "), fontsize=9)
            ax.set_xlabel(f, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        if others:
            axes[0].legend(fontsize=7)
        fig.suptitle(
            f"{Path(plan.source).name}: sweep of {f} ({plan.policy}, {plan.hours:g} h x {plan.seeds} seeds)", fontsize=10
        )
        fig.tight_layout()
        path = out / "plots" / f"{f.replace('/', '_')}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(str(path))
    return written


def write_best(plan: SweepPlan, rows: list[dict], out: Path, allow_slips: bool = False) -> Path | None:
    """The best point's recipe as YAML, with a comment saying how it was found."""
    b = best_row(rows, allow_slips)
    if b is None:
        return None
    text = plan.texts[b["index"]]
    fields = [a.field for a in plan.axes]
    header = [
        f"# Written by `glasstwin sweep` on {date.today().isoformat()} from {plan.source}.",
        f"# Swept: {'; '.join(f'{a.field} over {list(a.values)}' for a in plan.axes)}.",
        f"# Policy {plan.policy}, {plan.hours:g} simulated h x {plan.seeds} seed(s) per point.",
        f"# Chosen: {', '.join(f'{f}={_fmt(b[f])}' for f in fields)}: no glass lost under any seed, then "
        + ("the highest throughput (slips allowed)" if allow_slips else "the fewest slips, then the highest throughput")
        + ":",
        f"# {b['throughput_per_h_mean']:.2f} glass/h ({100 * b['fraction_of_bound_mean']:.1f} % of the bound "
        f"{b['bound_per_h']:.2f}), slipped {b['slipped_mean']:.1f}.",
    ]
    path = out / "best.yaml"
    atomic_write_text(path, "\n".join(header) + "\n" + text)
    return path
