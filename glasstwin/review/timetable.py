"""The equipment timetable: a Gantt chart of the run, one row per chamber and per robot hand.

The rows are built from the event log only (see :func:`timetable_rows`), like the paper's figure
of a real fab timetable:

* a chamber row shows the robot getting and putting there, processing, and the glass waiting
  for the robot (a processed glass, or an arrival at the loader); blank is idle (empty);
* a hand row shows robot moves, the hand's gets and puts, and the time it holds a glass while
  the robot stands still; blank is idle.
"""

from __future__ import annotations

from pathlib import Path

from glasstwin.twin.chambers import BEHAVIOURS
from glasstwin.twin.intervals import intervals

KIND_COLORS = {
    "processing": "#f0962a",
    "waiting": "#d9534f",
    "get": "#2f7ed8",
    "put": "#3cbf5a",
    "move": "#9b9b9b",
    "holding": "#a4c8f0",
    "ringing": "#d62fb4",
    "robot wait": "#e8e8e8",
} | {label: colour for B in BEHAVIOURS for label, colour in B.shown.values()}
# The interval kinds (glasstwin.twin.intervals) a row shows, with their label there.
_LABELS = {
    "waiting": "waiting",
    "process": "processing",
    "get": "get",
    "put": "put",
    "move": "move",
    "holding": "holding",
    "ringing": "ringing",
} | {kind: label for B in BEHAVIOURS for kind, (label, _) in B.shown.items()}

# Handling incidents drawn as markers (matplotlib line styles): slips and scrapes (a slot valve's lip, a cassette's
# neighbour) are defects, breaks and drops losses.
INCIDENT_MARKERS = {
    "slipped": {"marker": "^", "color": "#e6a400", "markersize": 9},
    "slot_touch": {"marker": "<", "color": "#e67e22", "markersize": 8},
    "cassette_touch": {"marker": ">", "color": "#d35400", "markersize": 8},
    "broken": {"marker": "X", "color": "#c0392b", "markersize": 10},
    "dropped": {"marker": "v", "color": "#7b241c", "markersize": 10},
    "overdue": {"marker": "D", "color": "#8e44ad", "markersize": 8},
    "fault_scrapped": {"marker": "s", "color": "#2b2b2b", "markersize": 8},
}

Interval = tuple[float, float, str]


def timetable_rows(events: list[dict], chambers: list[str], n_hands: int, end_s: float) -> dict[str, list[Interval]]:
    """The rows of the chart from the log's intervals (:func:`glasstwin.twin.intervals.intervals`)."""
    rows: dict[str, list[Interval]] = {name: [] for name in chambers}
    rows |= {f"hand {h}": [] for h in range(n_hands)}
    for iv in intervals(events, end_s):
        label = _LABELS.get(iv.kind)
        if label is None:
            continue
        span = (iv.start_s, iv.end_s, label)
        if iv.kind == "move":
            for h in range(n_hands):
                rows[f"hand {h}"].append(span)
            continue
        if iv.chamber in rows and iv.kind != "holding":
            rows[iv.chamber].append(span)
        if iv.hand is not None and iv.kind in ("get", "put", "holding", "ringing"):
            rows[f"hand {iv.hand}"].append(span)
    # "holding" spans under the moves and actions, a get's or put's hold for its sheet's ringing (the bending
    # model) over them: drawn in that order so that each stays visible.
    layer = {"holding": 0, "ringing": 2}
    for name in rows:
        rows[name].sort(key=lambda iv: (layer.get(iv[2], 1), iv[0]))
    return rows


def plot_timetable(
    events: list[dict],
    chambers: list[str],
    n_hands: int,
    out: str | Path,
    start_s: float = 0.0,
    span_s: float = 600.0,
    title: str = "",
) -> dict:
    """Render the Gantt chart for [start_s, start_s + span_s] to a PNG; return the rows drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    end_s = start_s + span_s
    rows = timetable_rows(events, chambers, n_hands, end_s)
    names = list(rows)
    fig, ax = plt.subplots(figsize=(14, 0.55 * len(names) + 1.6))
    for i, name in enumerate(names):
        y = len(names) - 1 - i
        for t0, t1, kind in rows[name]:
            a, b = max(t0, start_s), min(t1, end_s)
            if b <= a:
                continue
            h = 0.5 if kind == "holding" else 0.8
            ax.broken_barh([(a, b - a)], (y - h / 2, h), facecolors=KIND_COLORS[kind], edgecolor="none")
    # Handling incidents as markers on the row where they happened: slips, scrapes, breaks and drops.
    incidents = 0
    for e in events:
        style = INCIDENT_MARKERS.get(e["event"])
        if style is None or not start_s <= e["t"] <= end_s:
            continue
        row = f"hand {e['hand']}" if e.get("hand") is not None else e.get("chamber")
        if row not in names:
            continue
        ax.plot([e["t"]], [len(names) - 1 - names.index(row)], linestyle="none", **style)
        incidents += 1
    ax.set_yticks(range(len(names)))
    ax.set_yticklabels(list(reversed(names)))
    ax.set_xlim(start_s, end_s)
    ax.set_xlabel("simulated time (s)")
    ax.set_title(title or "equipment timetable")
    ax.grid(axis="x", alpha=0.3)
    used = sorted({k for r in rows.values() for _, _, k in r}, key=list(KIND_COLORS).index)
    handles = [Patch(color=KIND_COLORS[k], label=k) for k in used]
    seen = {e["event"] for e in events if e["event"] in INCIDENT_MARKERS and start_s <= e["t"] <= end_s}
    handles += [Line2D([], [], linestyle="none", label=k, **INCIDENT_MARKERS[k]) for k in INCIDENT_MARKERS if k in seen]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=len(handles), frameon=False)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return {
        "png": str(out),
        "rows": names,
        "start_s": start_s,
        "span_s": span_s,
        "intervals": {n: sum(1 for t0, t1, _ in r if t1 > start_s and t0 < end_s) for n, r in rows.items()},
        "incidents": incidents,
    }
