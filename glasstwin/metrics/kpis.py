"""KPIs computed from the event log alone, so that tables, timetables and reviews cannot disagree."""

from __future__ import annotations

import bisect
from collections.abc import Sequence

import numpy as np

from glasstwin.twin.chambers import BEHAVIOURS
from glasstwin.twin.events import BREAK_CAUSES, EXITS, SCRAPPED_EVENTS, count_lost
from glasstwin.twin.intervals import ROBOT_KINDS, intervals, total_s


def steady_throughput_per_h(delivery_times_s: Sequence[float], sim_s: float) -> float:
    """Deliveries per hour over the window from the first delivery (the end of the warm-up) to the run's end.

    The deliveries after the first all fall inside that window, so a cell that cannot deliver more
    than one glass per c seconds never shows more than 3600 / c (the first-to-last estimator could:
    180.3/h on a cell fed one glass per 20 s). It reads low by at most one cycle over the window.
    """
    t0 = steady_window_start_s(delivery_times_s, sim_s)
    if t0 is None or len(delivery_times_s) < 2:
        return 0.0
    return 3600.0 * (len(delivery_times_s) - 1) / (sim_s - t0)


def steady_window_start_s(delivery_times_s: Sequence[float], sim_s: float) -> float | None:
    """Where the window the throughput counts begins: the first delivery (None: none before the run's end)."""
    t0 = min(delivery_times_s, default=None)
    return t0 if t0 is not None and t0 < sim_s else None


def down_time_s(events: Sequence[dict], sim_s: float, since_s: float = 0.0) -> dict[str, float]:
    """Each failed chamber's time down within [since_s, sim_s] (a fault not repaired by the end counts to sim_s)."""
    return {ch: t for ch, t in total_s(intervals(events, sim_s), "failed", since_s).items() if ch is not None}


def steady_availability(events: Sequence[dict], sim_s: float, chamber_names: Sequence[str]) -> dict[str, float]:
    """Each chamber's up fraction over the window :func:`steady_throughput_per_h` counts (first delivery to end).

    The throughput of a run is measured over that window, so the ceiling it is held to must count the
    up time in the same window: a long fault in the warm-up would otherwise lower the run's ceiling by
    time the throughput never counted. Before the first delivery (or with none) the whole run is used.
    """
    t0 = steady_window_start_s([e["t"] for e in events if e["event"] == "delivered"], sim_s) or 0.0
    down = down_time_s(events, sim_s, t0)
    span = sim_s - t0
    return {name: 1.0 - down.get(name, 0.0) / span if span > 0 else 1.0 for name in chamber_names}


def steady_process_s(events: Sequence[dict], sim_s: float) -> dict[str, float]:
    """Each chamber's mean drawn process time over the processes started in the window :func:`steady_availability`
    counts (a chamber that started none there is left out).

    A chamber's k-th process takes the k-th draw of its own stream whatever the schedule (``twin/variability.py``),
    so these are the draws every policy on the seed meets, as many as it started.
    """
    t0 = steady_window_start_s([e["t"] for e in events if e["event"] == "delivered"], sim_s) or 0.0
    drawn: dict[str, list[float]] = {}
    for e in events:
        if e["event"] == "process_start" and e["t"] >= t0 and "process_s" in e:
            drawn.setdefault(e["chamber"], []).append(float(e["process_s"]))
    return {name: sum(p) / len(p) for name, p in drawn.items()}


TRANSFER_EVENTS = ("get_end", "put_end")  # a glass changed place: the robot made progress


TURNS_WHILE_WAITING = 2  # rotates a robot may start while it waits out a repair: to another chamber, and once more


def longest_stall_s(events: Sequence[dict], sim_s: float) -> float:
    """The longest span of simulated time without a transfer (a get or a put): a robot locked in a loop.

    A cell whose dispatcher has locked itself into a loop (turning between stations without a get or a
    put, or waiting forever) shows it here as a span that runs to the end of the run. A cell that waits
    for a failed chamber's repair is not stalled, so time while any chamber is down does not count,
    unless the robot keeps turning while it is: more than ``TURNS_WHILE_WAITING`` rotates started
    while a chamber is down, with no transfer, is a loop, and then the whole span counts. Why: a brain
    that turns between chambers while one is down for a repair is in a loop that an up-time-only count
    reads as a short stall.
    """
    down: set[str] = set()
    up_span = span = 0.0
    turns = 0
    longest = 0.0
    last_t = 0.0

    def stall() -> float:
        return span if turns > TURNS_WHILE_WAITING else up_span

    for e in sorted(events, key=lambda e: e["t"]):
        t = float(e["t"])
        if not down:
            up_span += t - last_t
        span += t - last_t
        last_t = t
        ev = e["event"]
        if ev in TRANSFER_EVENTS:
            longest = max(longest, stall())
            up_span = span = 0.0
            turns = 0
        elif ev == "rotate_start" and down:
            turns += 1
        elif ev == "fault":
            down.add(e["chamber"])
        elif ev == "repair":
            down.discard(e["chamber"])
    rest = max(0.0, sim_s - last_t)
    span += rest
    if not down:
        up_span += rest
    return max(longest, stall())


def bending_kpis(events: Sequence[dict], ivs: Sequence) -> dict:
    """The bending model's figures (physics; None without it): the largest sag on a fork and on a stage, the
    largest bending stress (a valve's lip included) and contact stress (at a pad or pin), the scrapes on slot
    valves and the touches of a cassette's neighbours, and each get's and put's mean hold for its sheet's ringing
    to settle (s per motion)."""
    carried = [e for e in events if e["event"] == "carried" and e.get("max_sag_mm") is not None]
    broken = [e for e in events if e["event"] == "broken" and e.get("stress_mpa") is not None]
    names = ("max_sag_mm_hand", "max_sag_mm_stage", "max_stress_mpa", "max_contact_stress_mpa", "settle_s_get", "settle_s_put")
    out: dict = dict.fromkeys((*names, "slot_touches", "cassette_touches"))
    touches = [e for e in events if e["event"] == "slot_touch"]
    pressed = [e for e in events if e["event"] == "cassette_touch"]
    if not carried and not broken and not touches and not pressed:
        return out
    out["slot_touches"], out["cassette_touches"] = len(touches), len(pressed)
    out["max_sag_mm_hand"] = max((e["max_sag_mm"] for e in carried), default=None)
    out["max_sag_mm_stage"] = max((e["stage_sag_mm"] for e in carried), default=None)
    causes = ("bending", "support", "slot_valve", "cassette")
    by_cause = {cause: [e["stress_mpa"] for e in broken if e["cause"] == cause] for cause in causes}
    # A valve lip's or a cassette neighbour's push is bending too.
    pushes = by_cause["slot_valve"] + by_cause["cassette"] + [e["stress_mpa"] for e in touches + pressed]
    out["max_stress_mpa"] = max([e["max_stress_mpa"] for e in carried] + by_cause["bending"] + pushes, default=None)
    out["max_contact_stress_mpa"] = max([e["contact_stress_mpa"] for e in carried] + by_cause["support"], default=None)
    # Each ringing hold belongs to the get or the put it happened in (the robot interval around its start).
    robot = sorted((iv for iv in ivs if iv.kind in ("get", "put")), key=lambda iv: iv.start_s)
    starts = [iv.start_s for iv in robot]
    held = {"get": 0.0, "put": 0.0}
    for iv in ivs:
        if iv.kind == "ringing" and iv.closed:  # one left open ended with its sheet (lost mid-hold) or the run
            i = bisect.bisect_right(starts, iv.start_s) - 1
            if i >= 0:
                held[robot[i].kind] += iv.duration_s
    for kind in held:
        n = sum(1 for iv in robot if iv.kind == kind)
        out[f"settle_s_{kind}"] = held[kind] / n if n else 0.0
    return out


def kpis_from_events(events: Sequence[dict], sim_s: float, chamber_names: Sequence[str], n_hands: int) -> dict:
    """Throughput, losses, cycle time, utilisation and work in process of one cell's log."""
    deliveries = [e["t"] for e in events if e["event"] == "delivered"]
    count = lambda name: sum(1 for e in events if e["event"] == name)  # noqa: E731
    entered = count("arrive")
    lost = count_lost(events)
    thr = steady_throughput_per_h(deliveries, sim_s)
    ivs = intervals(events, sim_s)
    # Robot utilisation: the share of the throughput's window (first delivery to end; the whole run where
    # nothing was delivered) spent in motion actions (a rotate, a get, a put), so that the two read together.
    t0 = steady_window_start_s(deliveries, sim_s) or 0.0
    busy = sum(max(0.0, iv.end_s - max(iv.start_s, t0)) for iv in ivs if iv.kind in ROBOT_KINDS and iv.closed)
    # Chamber utilisation: time spent processing (a fault's hold excluded); down time; each behaviour's timed KPIs.
    util = total_s(ivs, "process", closed_only=True)
    down = total_s(ivs, "failed")
    # Flow time (lead time of a glass): arrival to delivery.
    arrive = {e["glass"]: e["t"] for e in events if e["event"] == "arrive"}
    flow = [e["t"] - arrive[e["glass"]] for e in events if e["event"] == "delivered" and e["glass"] in arrive]
    finished = sum(count(name) for name in EXITS)
    behaviour_times = {key: total_s(ivs, kind) for B in BEHAVIOURS for key, kind in B.timed_kpis}
    behaviour_counts = {key: event for B in BEHAVIOURS for key, event in B.counted_kpis}
    frac = lambda d, name: d.get(name, 0.0) / sim_s if sim_s > 0 else 0.0  # noqa: E731
    return {
        "sim_hours": sim_s / 3600.0,
        "throughput_per_h": thr,
        "cycle_time_s": 3600.0 / thr if thr > 0 else float("inf"),
        "entered": entered,
        "delivered": count("delivered"),
        "unprocessed_at_unloader": count("unprocessed"),
        "broken": count("broken"),
        **{
            f"broken_{cause}": sum(1 for e in events if e["event"] == "broken" and e.get("cause") == cause)
            for cause in BREAK_CAUSES
        },
        "dropped": count("dropped"),
        "overdue": count("overdue"),
        "fault_scrapped": count("fault_scrapped"),
        "scrapped": sum(count(name) for name in SCRAPPED_EVENTS),
        "residency_violations": count("overdue"),
        "slipped": count("slipped"),
        "lost": lost,
        "inside": entered - finished,
        "invalid_actions": count("invalid_action"),
        "missed_gets": count("get_missed"),
        "divergences": count("divergence"),
        "mean_flow_time_s": sum(flow) / len(flow) if flow else 0.0,
        "lead_time_p50_s": float(np.percentile(flow, 50)) if flow else None,
        "lead_time_p95_s": float(np.percentile(flow, 95)) if flow else None,
        # The largest distance any glass moved on its hand between its get and its put (physics only).
        "max_glass_offset_mm": max(
            (e["max_offset_mm"] for e in events if e["event"] == "carried" and e.get("max_offset_mm") is not None), default=None
        ),
        "robot_utilisation": busy / (sim_s - t0) if sim_s > t0 else 0.0,
        "chamber_utilisation": {name: frac(util, name) for name in chamber_names},
        "chamber_availability": {name: 1.0 - frac(down, name) for name in chamber_names},
        **{key: {name: frac(timed, name) for name in chamber_names} for key, timed in behaviour_times.items()},
        **{key: count(event) for key, event in behaviour_counts.items()},
        "work_in_process": (sum(flow) / sim_s) if sim_s > 0 else 0.0,
        "longest_stall_s": longest_stall_s(events, sim_s),
        **bending_kpis(events, ivs),
    }


def fraction_of_bound(throughput_per_h: float, bound_per_h: float | None) -> float:
    """Throughput as a fraction of the bound (0 where there is no bound)."""
    return throughput_per_h / bound_per_h if bound_per_h else 0.0


def against_bound(kpis: dict, bound: dict) -> dict:
    """The KPIs with the bound and the fraction of it added (in place; also returned)."""
    kpis.update(
        bound_per_h=bound["bound_per_h"],
        fraction_of_bound=fraction_of_bound(kpis["throughput_per_h"], bound["bound_per_h"]),
        bound_cycle_time_s=bound["cycle_time_s"],
    )
    return kpis


SAME_TIME_S = 1e-6  # two event times this close are one instant (sums of durations carry rounding)


def against_hindsight(kpis: dict, optimum: dict, events: list[dict]) -> dict:
    """A run held to its seed's hindsight optimum (``runs/optimum.py: best_schedule(seed=...)``), in place.

    Over the time the optimum is exact for (``exact_until_s``): ``hindsight_delivered`` (the optimum's
    deliveries), ``fraction_of_hindsight`` (the run's deliveries over them; 1 where no schedule delivers any
    by then) and ``pace_of_hindsight`` (the earliest any schedule delivers as many glasses as the run did,
    over the time its last took; 0 where it delivered none).
    """
    until = optimum["exact_until_s"]
    times = [e["t"] for e in events if e["event"] == "delivered" and e["t"] <= until + SAME_TIME_S]
    best, d = optimum["delivered"], len(times)
    kpis.update(
        hindsight_delivered=best,
        hindsight_run_delivered=d,
        fraction_of_hindsight=d / best if best else 1.0,
        pace_of_hindsight=optimum["delivery_s"][d - 1] / times[-1] if d else 0.0,
    )
    return kpis
