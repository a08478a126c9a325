"""Commands that read a run back: ``review`` (a recording's summary) and ``timetable`` (the Gantt chart)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from glasstwin.cli.common import JsonOpt, PolicyOpt, compile_scene, emit_json, err, out, warn
from glasstwin.errors import GlasstwinError


def review(
    recording: Annotated[Path, typer.Argument(help="A .rrd file written with --rrd.", show_default=False)],
    json_out: JsonOpt = False,
) -> None:
    """Summarise a Rerun recording: layout, policy, duration, KPIs and every lost glass."""
    from glasstwin.metrics.kpis import fraction_of_bound
    from glasstwin.review.read import review as do_review

    r = do_review(recording)
    if json_out:
        emit_json(r)
        return
    k = r["kpis"]
    out.print(f"[bold]{r['file']}[/bold]: layout {r['layout']}, policy {r['policy']}, {r['sim_hours']:.2f} simulated h")
    frac = (
        f" = {100 * fraction_of_bound(k['throughput_per_h'], r['bound_per_h']):.1f} % of the bound"
        if r.get("bound_per_h")
        else ""
    )
    out.print(
        f"throughput {k['throughput_per_h']:.2f} glass/h{frac}; entered {k['entered']}, delivered {k['delivered']}, "
        f"unprocessed {k['unprocessed_at_unloader']}, broken {k['broken']}, dropped {k['dropped']}, scrapped "
        f"{k['scrapped']} (overdue {k['overdue']}), slipped {k['slipped']}, inside {k['inside']}; {r['events']} events"
    )
    if r["chamber_incidents"]:
        table = Table(title="chamber faults and cleanings")
        for col in ("t (s)", "chamber", "event"):
            table.add_column(col)
        for e in r["chamber_incidents"]:
            note = f" (repair in {e['repair_s']:.0f} s)" if "repair_s" in e else ""
            table.add_row(f"{e['t']:.2f}", str(e["chamber"]), e["event"] + note)
        out.print(table)
    if r["lost_glass"]:
        table = Table(title="lost glass")
        for col in ("t (s)", "glass", "cause", "where"):
            table.add_column(col)
        for g in r["lost_glass"]:
            where = g.get("chamber") or (f"hand {g['hand']}" if g.get("hand") is not None else "")
            table.add_row(f"{g['t']:.2f}", str(g["glass"]), g["cause"], where)
        out.print(table)
    else:
        out.print("no glass lost")
    for d in r["divergences"]:
        err.print(f"[red]divergence at {d['t']:.2f} s: {d.get('message')}[/red]")


def timetable(
    source: Annotated[Path, typer.Argument(help="A recipe YAML (with --policy) or a .rrd recording.", show_default=False)],
    policy: PolicyOpt = "swap",
    output: Annotated[Path, typer.Option("-o", "--output", help="PNG to write.")] = Path("timetable.png"),
    start_s: Annotated[float, typer.Option(help="Start of the window, simulated s.", min=0)] = 0.0,
    span_s: Annotated[float, typer.Option(help="Width of the window, simulated s.", min=1)] = 600.0,
    json_out: JsonOpt = False,
) -> None:
    """Draw the equipment timetable (Gantt chart): a row per chamber and per hand, time across."""
    from glasstwin.review.timetable import plot_timetable

    if source.suffix == ".rrd":
        from glasstwin.review.read import read_recording

        rec = read_recording(source)
        s = rec["summary"]
        events, chambers, hands, title = rec["events"], s["chambers"], s["hands"], f"{s['recipe']} / {s['policy']}"
    else:
        from glasstwin.runs.simulate import run_spec

        scene = compile_scene(source)
        res = run_spec(scene, policy, (start_s + span_s) / 3600.0)
        for w in res["warnings"]:
            warn(w)
        events, chambers, hands = res["events"], [c.name for c in scene.recipe.chambers], res["cell"].H
        title = f"{scene.recipe.name} / {Path(policy).name}"
    try:
        info = plot_timetable(events, chambers, hands, output, start_s, span_s, title=title)
    except OSError as exc:
        raise GlasstwinError(f"-o: cannot write {output}: {exc}") from None
    if json_out:
        emit_json(info)
        return
    out.print(f"wrote {output}: rows {', '.join(info['rows'])}, {start_s:g} to {start_s + span_s:g} s")
