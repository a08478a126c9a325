"""A sweep's results: KPIs over seeds per point, ``results.csv`` and ``results.md``, a plot per swept field,
and the best recipe.

The KPIs are the registry's ``sweep`` view (:mod:`glasstwin.metrics.registry`: which, their headings
and formats). Each is averaged over a point's seeds, counters too (points are compared with each
other at the same number of seeds), with its spread (standard deviation) and the half-width of the
mean's 95 % interval; the CSV keeps all three, the Markdown table the mean and its interval.
``plots/<field>.png`` draws each KPI against each swept field (lost glass against rotation speed is
the paper's figure). ``best.yaml`` is the recipe of the best point that lost no glass.
"""

from __future__ import annotations

import csv
import io
import json
import math
from datetime import date
from pathlib import Path
from typing import Any

import numpy as np

from glasstwin.io import atomic_write_text
from glasstwin.metrics.registry import KPI, kpis_for
from glasstwin.metrics.stats import mean_ci95
from glasstwin.runs.cost import cell_cost
from glasstwin.runs.sweep_grid import SweepPlan
from glasstwin.scene.loading import parse_recipe_text

KPIS: list[KPI] = kpis_for("sweep")
"""The KPIs a sweep aggregates, tabulates and plots: the registry's ``sweep`` view, in its display order."""


def aggregate(plan: SweepPlan, records: list[list[dict]]) -> list[dict]:
    """Mean, spread (standard deviation) and the 95 % interval of the mean over seeds of each point's KPIs.

    ``records`` holds each point's KPIs, one dict per finished seed; a point with none has no row.
    """
    rows = []
    for i, (point, recs) in enumerate(zip(plan.points, records, strict=True)):
        if not recs:
            continue
        row: dict[str, Any] = {"index": i, **point, "seeds_done": len(recs)}
        for k in (kpi.name for kpi in KPIS):
            if all(r.get(k) is None for r in recs) and any(k in r for r in recs):
                row[f"{k}_mean"] = row[f"{k}_std"] = row[f"{k}_ci95"] = None  # a figure this cell has not (bending)
                continue
            vals = np.array([r.get(k, 0.0) if r.get(k, 0.0) is not None else np.inf for r in recs], dtype=float)
            if np.isinf(vals).any():  # a cycle time with nothing delivered is infinite: no spread to give
                row[f"{k}_mean"], row[f"{k}_std"], row[f"{k}_ci95"] = float(np.mean(vals)), 0.0, 0.0
            else:
                row[f"{k}_mean"], row[f"{k}_ci95"] = mean_ci95([float(v) for v in vals])
                row[f"{k}_std"] = float(np.std(vals))
        row["lost_max"] = int(max(r["lost"] for r in recs))
        row["bound_per_h"] = recs[0]["bound_per_h"]
        row["bottleneck"] = recs[0].get("bottleneck")
        row["cost"] = point_cost(plan, i)
        rows.append(row)
    return rows


def point_cost(plan: SweepPlan, index: int) -> float:
    """What point ``index``'s cell costs (:mod:`glasstwin.runs.cost`, in the units of the plan's prices); a search
    aggregates after every batch, so each point's recipe is parsed for it once."""
    if index not in plan.point_costs:
        recipe, _ = parse_recipe_text(plan.texts[index], "point")
        plan.point_costs[index] = cell_cost(recipe, plan.costs)
    return plan.point_costs[index]


def meets_target(row: dict, target_per_h: float) -> bool:
    """A point that lost no glass under any seed and moved at least the target on the mean over seeds."""
    return row["lost_max"] == 0 and row["throughput_per_h_mean"] >= target_per_h - 1e-9


def best_row(rows: list[dict], allow_slips: bool = False, target_per_h: float | None = None) -> dict | None:
    """The best point that lost no glass under any seed.

    Slips are handling defects: among the safe points the fewest slips come first, then the highest
    throughput. With ``allow_slips`` throughput comes first and slips only break ties. With a target, the
    cheapest safe point that meets it, then the fewest slips (or, with ``allow_slips``, the highest throughput).
    """
    safe = [r for r in rows if r["lost_max"] == 0]
    if target_per_h is not None:
        meeting = [r for r in safe if meets_target(r, target_per_h)]
        if not meeting:
            return None
        second = (lambda r: -r["throughput_per_h_mean"]) if allow_slips else (lambda r: r["slipped_mean"])
        return min(meeting, key=lambda r: (r["cost"], second(r), -r["throughput_per_h_mean"]))
    if not safe:
        return None
    thr = lambda r: round(r["throughput_per_h_mean"], 6)  # noqa: E731
    key = (lambda r: (thr(r), -r["slipped_mean"])) if allow_slips else (lambda r: (-r["slipped_mean"], thr(r)))
    return max(safe, key=key)


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _mean_and_interval(kpi: KPI, row: dict) -> str:
    """A table cell: the mean over seeds ± the half-width of its 95 % interval, each as the KPI's column shows it
    (an infinite mean, a cycle time where nothing was delivered, has no interval)."""
    mean = kpi.format(row[kpi.name + "_mean"], column=True)
    if row[kpi.name + "_mean"] is None or not np.isfinite(row[kpi.name + "_mean"]):
        return mean
    return f"{mean} ± {kpi.format(row[kpi.name + '_ci95'], column=True)}"


def shown(rows: list[dict]) -> list[KPI]:
    """The KPIs the Markdown table and the plots show: a count or figure only some cells have (``hide_zero``: a
    chamber behaviour's, the bending model's) only where a point has it."""
    return [k for k in KPIS if not k.hide_zero or any(r.get(f"{k.name}_mean") not in (None, 0, 0.0) for r in rows)]


def write_csv(path: Path, cols: list[str], rows: list[dict]) -> None:
    """Rows as CSV with these columns (a list value, such as a glass size, as JSON), written atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({c: (json.dumps(r.get(c)) if isinstance(r.get(c), list) else r.get(c)) for c in cols})
    atomic_write_text(path, buf.getvalue())


def write_tables(plan: SweepPlan, rows: list[dict], out: Path) -> None:
    """``results.csv`` (mean, spread and interval of every KPI) and ``results.md`` (mean ± interval)."""
    fields = [a.field for a in plan.axes]
    cols = [
        "index",
        *fields,
        "seeds_done",
        *[f"{k.name}_{s}" for k in KPIS for s in ("mean", "std", "ci95")],
        "lost_max",
        "bound_per_h",
        "bottleneck",
        "cost",
    ]
    write_csv(out / "results.csv", cols, rows)
    kpis = shown(rows)
    head = [*fields, "cost", *(k.column_heading for k in kpis)]
    how = f"search {plan.search}, {plan.trials} trials (seed {plan.search_seed}), " if plan.search != "grid" else ""
    lines = [
        f"# Sweep of {plan.source}: {how}policy {plan.policy}, {plan.hours:g} h x {plan.seeds} seed(s)",
        "",
        "Mean over seeds ± the half-width of its 95 % interval (Student's t; 0 with one seed). Cost: the cell's "
        "(`glasstwin/runs/cost.py`; its prices in `--costs`).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in rows:
        cells = [_fmt(r[f]) for f in fields] + [f"{r['cost']:g}"] + [_mean_and_interval(k, r) for k in kpis]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", best_sentence(plan, rows), ""]
    atomic_write_text(out / "results.md", "\n".join(lines))


def best_sentence(plan: SweepPlan, rows: list[dict]) -> str:
    """One line on the point ``--best`` picks (or why there is none)."""
    fields = [a.field for a in plan.axes]
    b = best_row(rows, target_per_h=plan.target_per_h)
    if b is None and plan.target_per_h is not None:
        safe = [r for r in rows if r["lost_max"] == 0]
        top = max((r["throughput_per_h_mean"] for r in safe), default=None)
        reached = f"the best lossless point moves {top:.2f} glass/h" if top is not None else "every point lost glass"
        return f"No point meets {plan.target_per_h:g} glass/h with no glass lost: {reached}."
    if b is None:
        return "Every point lost glass."
    where = ", ".join(f"{f}={_fmt(b[f])}" for f in fields)
    if plan.target_per_h is not None:
        return (
            f"Cheapest point with no glass lost that meets {plan.target_per_h:g} glass/h: {where}, cost {b['cost']:g}, "
            f"{b['throughput_per_h_mean']:.2f} glass/h."
        )
    return f"Best point with no glass lost: {where}, {b['throughput_per_h_mean']:.2f} glass/h."


def pareto_front(rows: list[dict]) -> list[dict]:
    """The lossless points no other lossless point beats on both cost and throughput, cheapest first.

    A point that lost glass under any seed is no design a fab would build, so it is not on the front."""
    safe = sorted((r for r in rows if r["lost_max"] == 0), key=lambda r: (r["cost"], -r["throughput_per_h_mean"]))
    front, best = [], -math.inf
    for r in safe:
        if r["throughput_per_h_mean"] > best + 1e-9:
            front.append(r)
            best = r["throughput_per_h_mean"]
    return front


def write_pareto(plan: SweepPlan, rows: list[dict], out: Path) -> str:
    """``pareto.csv`` (the front) and ``plots/pareto.png`` (every point, the front joined, the target drawn)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fields = [a.field for a in plan.axes]
    front = pareto_front(rows)
    cols = [*fields, "cost", "throughput_per_h_mean", "fraction_of_bound_mean", "slipped_mean", "bottleneck"]
    write_csv(out / "pareto.csv", cols, front)
    (out / "plots").mkdir(exist_ok=True)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    safe = [r for r in rows if r["lost_max"] == 0]
    lossy = [r for r in rows if r["lost_max"] > 0]
    ax.scatter([r["cost"] for r in safe], [r["throughput_per_h_mean"] for r in safe], c="tab:blue", s=18, label="no glass lost")
    if lossy:
        ax.scatter([r["cost"] for r in lossy], [r["throughput_per_h_mean"] for r in lossy], c="tab:red", marker="x", s=22,
                   label="glass lost")  # fmt: skip
    ax.step([r["cost"] for r in front], [r["throughput_per_h_mean"] for r in front], where="post", c="k", lw=1,
            label="Pareto front")  # fmt: skip
    for r in front:
        ax.annotate(", ".join(_fmt(r[f]) for f in fields), (r["cost"], r["throughput_per_h_mean"]), fontsize=6,
                    xytext=(3, -8), textcoords="offset points")  # fmt: skip
    if plan.target_per_h is not None:
        ax.axhline(plan.target_per_h, ls="--", c="tab:green", lw=1, label=f"target {plan.target_per_h:g}/h")
    ax.set_xlabel("cell cost")
    ax.set_ylabel("glass/h")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{Path(plan.source).name}: throughput against cost ({plan.policy})", fontsize=9)
    fig.tight_layout()
    path = out / "plots" / "pareto.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return str(path)


def plot_sweep(plan: SweepPlan, rows: list[dict], out: Path) -> list[str]:
    """One PNG per swept field: each KPI against the field, one line per setting of the other fields."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fields = [a.field for a in plan.axes]
    (out / "plots").mkdir(exist_ok=True)
    written = []
    for f in fields:
        # Numbers on a numeric axis; anything else (a placement, a size) as categories.
        xs_label = not all(isinstance(r[f], int | float) and not isinstance(r[f], bool) for r in rows)
        others = [g for g in fields if g != f]
        groups: dict[tuple, list[dict]] = {}
        for r in rows:  # a grid: one line per setting of the other fields; a search's scattered trials: points
            groups.setdefault(tuple(_fmt(r[g]) for g in others) if plan.search == "grid" else (), []).append(r)
        kpis = shown(rows)
        fig, axes = plt.subplots(1, len(kpis), figsize=(3.2 * len(kpis), 3.2))
        for ax, kpi in zip(axes, kpis, strict=True):
            k = kpi.name
            for key, rs in groups.items():
                rs = sorted(rs, key=lambda r: plan.axes[fields.index(f)].values.index(r[f]))
                xs = [str(r[f]) if xs_label else r[f] for r in rs]
                label = ", ".join(f"{g}={v}" for g, v in zip(others, key, strict=False)) or None
                nan = lambda v: np.nan if v is None else v  # noqa: E731  a point without the figure (no sheet carried) has no mark
                ax.errorbar(
                    xs, [nan(r[f"{k}_mean"]) for r in rs], yerr=[nan(r[f"{k}_std"]) for r in rs], marker="o", capsize=3,
                    label=label, ls="-" if plan.search == "grid" else "none",
                )  # fmt: skip
            ax.set_title(kpi.heading, fontsize=9)
            ax.set_xlabel(f, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        if others and plan.search == "grid":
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
    b = best_row(rows, allow_slips, plan.target_per_h)
    if b is None:
        return None
    text = plan.texts[b["index"]]
    fields = [a.field for a in plan.axes]
    header = [
        f"# Written by `glasstwin sweep` on {date.today().isoformat()} from {plan.source}.",
        f"# Swept: {'; '.join(f'{a.field} over {list(a.values)}' for a in plan.axes)}.",
        f"# Policy {plan.policy}, {plan.hours:g} simulated h x {plan.seeds} seed(s) per point.",
        f"# Chosen: {', '.join(f'{f}={_fmt(b[f])}' for f in fields)}: no glass lost under any seed, then "
        + (f"at least {plan.target_per_h:g} glass/h at the least cost ({b['cost']:g}), then " if plan.target_per_h else "")
        + ("the highest throughput (slips allowed)" if allow_slips else "the fewest slips, then the highest throughput")
        + ":",
        f"# {b['throughput_per_h_mean']:.2f} glass/h ({100 * b['fraction_of_bound_mean']:.1f} % of the bound "
        f"{b['bound_per_h']:.2f}), slipped {b['slipped_mean']:.1f}.",
    ]
    path = out / "best.yaml"
    atomic_write_text(path, "\n".join(header) + "\n" + text)
    return path
