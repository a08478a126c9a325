"""What a recording says about its run at the end: the summary (``meta/summary``, JSON) and the report a
reviewer reads (``meta/report``, Markdown).

The summary holds enough to review the run without the recipe or the twin (the layout, the policy,
the stations, the KPIs against the ceiling, every lost glass); ``glasstwin review`` reads it back
(:mod:`glasstwin.review.read`).
"""

from __future__ import annotations

from glasstwin.metrics.registry import KPIS, kpis_for, pair_heading
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.events import LOST_EVENTS
from glasstwin.twin.model import CellModel

FORMAT = "glasstwin-recording/2"


def report_markdown(summary: dict) -> str:
    """The summary as a page a reviewer reads: the run, its KPIs against the ceiling, every lost glass.

    The KPIs are the registry's ``review`` view, with its labels and formats (:mod:`glasstwin.metrics.registry`);
    one the run has no figure for (a lead time where nothing was delivered) is left out.
    """
    k = summary.get("kpis", {})
    lines = [
        f"# {summary['recipe']} · {summary['policy']} · seed {summary.get('seed', 0)}",
        "",
        f"{summary['sim_s'] / 3600.0:.2f} simulated hours, {len(summary['chambers'])} stations, {summary['hands']} hand(s).",
        "",
        "| figure | value |",
        "|---|---|",
    ]
    figures = {**k, "bound_per_h": summary.get("bound_per_h")}  # the ceiling the run was recorded against
    for kpi in kpis_for("review"):
        v = figures.get(kpi.name)
        if v is None:
            continue
        if kpi.pair:
            value = f"{kpi.format(v)} / {KPIS[kpi.pair].format(figures.get(kpi.pair))}"
            lines.append(f"| {pair_heading(kpi)} | {value} |")
        else:
            lines.append(f"| {kpi.heading} | {kpi.format(v)} |")
    lost = summary.get("lost_glass", [])
    lines += ["", f"## Lost glass ({len(lost)})", ""]
    lines += [f"- {g['t']:.1f} s: glass {g['glass']} {g['cause']} ({g.get('chamber') or 'on hand'})" for g in lost] or ["none"]
    return "\n".join(lines) + "\n"


def recording_summary(scene: CompiledScene, policy: str, cell: CellModel, kpis: dict, bound_per_h: float | None) -> dict:
    """What ``meta/summary`` holds: enough to review the run without the recipe or the twin."""
    c = 0
    lost = [
        {"t": e["t"], "glass": e["glass"], "cause": e["event"], "chamber": e.get("chamber"), "hand": e.get("hand")}
        for e in cell.events[c]
        if e["event"] in LOST_EVENTS
    ]
    return {
        "format": FORMAT,
        "recipe": scene.recipe.name,
        "policy": policy,
        "sim_s": float(cell.time[c]),
        "chambers": [ch.name for ch in scene.recipe.chambers],
        "hands": cell.H,
        "bound_per_h": bound_per_h,
        "kpis": kpis,
        "lost_glass": lost,
    }
