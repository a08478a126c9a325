"""Reading a recording back: the summary, the event log and the KPIs, from the ``.rrd`` alone.

Uses ``rerun.chunk.RrdReader`` (rerun 0.41). The summary document is the one the recorder wrote at
the end; the event log is re-read from its ``record`` column (the event as the twin logged it; a
recording of the first format kept it in the line's text), and the KPIs are recomputed from it with
:func:`glasstwin.metrics.kpis.kpis_from_events`, so a review cannot disagree with the run's own table.
"""

from __future__ import annotations

import json
from pathlib import Path

from glasstwin.errors import GlasstwinError
from glasstwin.metrics.kpis import kpis_from_events
from glasstwin.twin.chambers import CHAMBER_STATE_EVENTS
from glasstwin.twin.events import LOST_EVENTS


def _texts(rb, column: str) -> list[str]:
    col = rb.column(column).to_pylist()
    return [x[0] if isinstance(x, list) else x for x in col if x]


def read_recording(path: str | Path) -> dict:
    """{"summary": dict, "events": [dict], "recipe_yaml": str} from a glasstwin recording."""
    p = Path(path)
    if not p.exists():
        raise GlasstwinError(f"recording not found: {p}")
    from rerun.chunk import RrdReader

    try:
        chunks = list(RrdReader(p).stream())
    except Exception as exc:  # the reader raises its own error types for a damaged file
        raise GlasstwinError(f"cannot read the recording: {exc}", str(p)) from None
    summary, recipe_yaml, events, choices = None, "", [], []
    for ch in chunks:
        path_ = ch.entity_path
        if path_ not in ("/meta/summary", "/meta/recipe", "/events", "/brain/action"):
            continue
        rb = ch.to_record_batch()
        if path_ == "/events":
            if "record" in rb.schema.names:
                order = [x[0] if isinstance(x, list) else x for x in rb.column("index").to_pylist()]
                events += [(n, json.loads(t)) for n, t in zip(order, _texts(rb, "record"), strict=True)]
            else:
                events += [(0, json.loads(t)) for t in _texts(rb, "TextLog:text")]
        elif path_ == "/brain/action":
            import pyarrow as pa  # the durations are nanoseconds; timedelta cannot hold every one of them

            times = rb.column("sim_time").cast(pa.int64()).to_pylist()
            names, probs = _texts(rb, "action"), rb.column("probability").to_pylist()
            choices += [
                {"t": t * 1e-9, "action": a, "probability": p[0] if isinstance(p, list) else p}
                for t, a, p in zip(times, names, probs, strict=True)
            ]
        elif path_ == "/meta/summary":
            summary = json.loads(_texts(rb, "TextDocument:text")[-1])
        else:
            recipe_yaml = _texts(rb, "TextDocument:text")[-1]
    if summary is None:
        raise GlasstwinError("not a glasstwin recording (no meta/summary), or one whose run did not finish", str(p))
    events = [e for _, e in sorted(events, key=lambda ne: (ne[1]["t"], ne[0]))]
    choices.sort(key=lambda d: d["t"])
    return {"summary": summary, "events": events, "recipe_yaml": recipe_yaml, "brain_choices": choices}


def review(path: str | Path) -> dict:
    """The summary of a recording with KPIs recomputed from its event log and every lost glass."""
    rec = read_recording(path)
    s = rec["summary"]
    kpis = kpis_from_events(rec["events"], s["sim_s"], s["chambers"], s["hands"])
    lost = [
        {"t": e["t"], "glass": e["glass"], "cause": e["event"], "chamber": e.get("chamber"), "hand": e.get("hand")}
        | ({"force_n": e["force_n"]} if "force_n" in e else {})
        for e in rec["events"]
        if e["event"] in LOST_EVENTS
    ]
    return {
        "file": str(path),
        "layout": s["recipe"],
        "policy": s["policy"],
        "sim_hours": s["sim_s"] / 3600.0,
        "bound_per_h": s.get("bound_per_h"),
        "kpis": kpis,
        "lost_glass": lost,
        "seed": s.get("seed"),
        "recording_id": s.get("recording_id"),
        "events": len(rec["events"]),
        "brain_decisions": len(rec["brain_choices"]),
        "divergences": [e for e in rec["events"] if e["event"] == "divergence"],
        "chamber_incidents": [
            {"t": e["t"], "event": e["event"], "chamber": e.get("chamber")}
            | ({"repair_s": e["repair_s"]} if "repair_s" in e else {})
            for e in rec["events"]
            if e["event"] in CHAMBER_STATE_EVENTS
        ],
    }
