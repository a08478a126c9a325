"""Every KPI a command reports, declared once: its label, unit, format, how it aggregates over seeds and where it shows.

The figures themselves come from :func:`glasstwin.metrics.kpis.kpis_from_events` (and the keys
:func:`~glasstwin.metrics.kpis.against_bound` and ``runs/simulate.py: against_realised_bound`` add);
this module only names their keys. Tables, ``--json`` aggregations over seeds, the sweep's tables and
plots, the trainer's TensorBoard scalars and the recording's report read :data:`KPIS` (or
:func:`kpis_for` a view), so a new KPI is one entry here.

Views: ``run`` (the single-run table of ``glasstwin run``), ``eval`` (the policy table of
``glasstwin eval``), ``sweep`` (the sweep's CSV, Markdown and plots), ``train`` (the trainer's
greedy-evaluation scalars), ``review`` (the recording's report).

``aggregate`` is how ``eval --seeds`` and a greedy evaluation over N cells make one row of several runs. A
sweep's point reports every KPI of its view as the mean per seed with its spread and 95 % interval instead
(``runs/sweep_report.py``), so that points with different numbers of finished seeds compare, plus the worst
seed's losses (``lost_max``).
"""

from __future__ import annotations

from dataclasses import dataclass

AGGREGATES = ("mean", "sum", "max")
VIEWS = ("run", "eval", "sweep", "train", "review")

# A column may show a figure in another unit than its own: how many of the KPI's unit make one of the column's.
_CONVERSIONS = {("s", "min"): 60.0, ("s", "h"): 3600.0}


@dataclass(frozen=True)
class KPI:
    """One reported figure.

    ``name`` is its key in a run's KPI dict. Over seeds it is summed (counters: a glass lost on any seed
    shows), averaged, or the worst seed's (``max``: a stall, an offset); ``interval`` adds the half-width
    of the mean's 95 % interval as ``name + "_ci95"``, ``per_seed`` each seed's value as
    ``name + "_per_seed"``. ``fmt`` is a format spec; a ``%`` unit shows 100 x the fraction with `` %``,
    and a count (``d``) that is a mean over seeds shows one decimal.
    """

    name: str
    label: str
    unit: str
    aggregate: str
    interval: bool
    fmt: str
    views: frozenset[str]
    column: str = ""  # the heading in a narrow table (eval, sweep); "" means the label
    column_fmt: str = ""  # the format there; "" means fmt
    column_unit: str = ""  # the unit there, shown beside the value (e.g. "min" for a figure in s); "" means unit
    note: str = ""  # what the figure counts, shown beside the label in the single-run table
    per_seed: bool = False
    pair: str = ""  # another KPI shown in the same row, as "this / that" (lead time p50 / p95)
    hide_zero: bool = False  # a count only some recipes have (a chamber behaviour's): its row shows where it is not 0

    def __post_init__(self) -> None:
        if self.aggregate not in AGGREGATES:
            raise ValueError(f"KPI {self.name}: aggregate {self.aggregate!r} is not one of {AGGREGATES}")
        unknown = set(self.views) - set(VIEWS)
        if unknown:
            raise ValueError(f"KPI {self.name}: unknown views {sorted(unknown)} (known: {VIEWS})")

    @property
    def heading(self) -> str:
        """The row label of the single-run table: the label with its note or its unit (a % is on the value)."""
        if self.note:
            return f"{self.label} ({self.note})"
        return f"{self.label} ({self.unit})" if self.unit not in ("", "%") else self.label

    @property
    def column_heading(self) -> str:
        return self.column or self.label

    def format(self, value, column: bool = False) -> str:
        """``value`` as the tables show it ("-" for None); ``column``: as a narrow table's column shows it."""
        if value is None:
            return "-"
        fmt = (self.column_fmt or self.fmt) if column else self.fmt
        if self.unit == "%":
            return f"{100.0 * value:{fmt}} %"
        unit = self.column_unit if column else ""
        if unit and unit != self.unit:
            value = value / _CONVERSIONS[self.unit, unit]
        if fmt.endswith("d") and isinstance(value, float):
            fmt = ".1f"  # a count averaged over seeds
        text = f"{value:{fmt}}"
        return f"{text} {unit}" if unit else text


def _kpi(name: str, label: str, unit: str, aggregate: str, fmt: str, views: str = "", interval: bool = False, **kw) -> KPI:
    return KPI(name, label, unit, aggregate, interval, fmt, frozenset(views.split()), **kw)


def _fraction_of_the_above(name: str, column: str) -> KPI:
    """A run's fraction of the bound declared just before it (shown as "fraction of it" under that bound's row)."""
    return _kpi(name, "fraction of it", "%", "mean", ".2f", "run eval", interval=True, column=column, column_fmt=".1f")


_ALL = (
    _kpi(
        "throughput_per_h",
        "throughput",
        "glass/h",
        "mean",
        ".2f",
        "run eval sweep train review",
        interval=True,
        column="glass/h",
        per_seed=True,
    ),
    _kpi("bound_per_h", "bound", "glass/h", "mean", ".2f", "run review"),
    _kpi(
        "fraction_of_bound",
        "fraction of bound",
        "%",
        "mean",
        ".2f",
        "run eval sweep train review",
        interval=True,
        column="of bound",
        column_fmt=".1f",
    ),
    _kpi("realised_bound_per_h", "bound with this run's own draws", "glass/h", "mean", ".2f", "run", per_seed=True),
    _fraction_of_the_above("fraction_of_realised_bound", "of own draws' bound"),
    _kpi("draws_most_delivered", "at most, with this seed's draws", "", "sum", "d", "run", per_seed=True),
    _fraction_of_the_above("fraction_of_draws_bound", "of the draws' count"),
    _kpi(
        "fraction_of_hindsight",
        "fraction of the seed's hindsight optimum",
        "%",
        "mean",
        ".2f",
        "eval",
        interval=True,
        column="of hindsight",
        column_fmt=".1f",
        per_seed=True,
        note="deliveries within the time the optimum is exact for (eval --hindsight-s; docs/bound.md)",
    ),
    _kpi("pace_of_hindsight", "pace against the hindsight optimum", "%", "mean", ".2f", "eval", column="pace", column_fmt=".1f"),
    _kpi("hindsight_delivered", "the hindsight optimum's deliveries", "", "sum", "d"),
    _kpi("hindsight_run_delivered", "deliveries within the optimum's exact time", "", "sum", "d"),
    _kpi("bound_cycle_time_s", "bound cycle time", "s", "mean", ".2f"),
    _kpi("cycle_time_s", "cycle time", "s", "mean", ".2f", "run sweep", column="cycle s"),
    _kpi("entered", "entered", "", "sum", "d", "run"),
    _kpi("delivered", "delivered", "", "sum", "d", "run eval sweep review"),
    _kpi("unprocessed_at_unloader", "unprocessed at unloader", "", "sum", "d", "run"),
    _kpi("broken", "broken", "", "sum", "d", "run sweep review"),
    _kpi("broken_contact", "broken by a contact force", "", "sum", "d", "run", hide_zero=True),
    _kpi(
        "broken_support",
        "broken by contact stress at a pad or pin",
        "",
        "sum",
        "d",
        "run sweep",
        hide_zero=True,
        column="broken: support",
    ),
    _kpi("broken_bending", "broken by bending stress", "", "sum", "d", "run sweep", hide_zero=True, column="broken: bending"),
    _kpi(
        "broken_cassette",
        "broken against a cassette's neighbour",
        "",
        "sum",
        "d",
        "run sweep",
        hide_zero=True,
        column="broken: cassette",
    ),
    _kpi("broken_slot_valve", "broken on a slot valve", "", "sum", "d", "run sweep", hide_zero=True, column="broken: slot"),
    _kpi("dropped", "dropped", "", "sum", "d", "run sweep review"),
    _kpi("overdue", "scrapped: overdue (residency)", "", "sum", "d", "run"),
    _kpi("fault_scrapped", "scrapped: in a failed chamber", "", "sum", "d", "run"),
    _kpi("scrapped", "scrapped", "", "sum", "d", "sweep review"),
    _kpi("lost", "lost", "", "sum", "d", "eval sweep train review"),
    _kpi("slipped", "slipped", "", "sum", "d", "run eval sweep review"),
    _kpi("inside", "inside at end", "", "sum", "d", "run"),
    _kpi("invalid_actions", "invalid actions", "", "sum", "d", "eval", column="invalid"),
    _kpi("robot_utilisation", "robot utilisation", "%", "mean", ".1f", "run eval sweep train review", column="robot util."),
    _kpi(
        "longest_stall_s",
        "longest stall",
        "s",
        "max",
        ".0f",
        "run eval",
        column_fmt=".1f",
        column_unit="min",
        note="no get or put; a repair's wait counts only if the robot kept turning",
        per_seed=True,
    ),
    _kpi("mean_flow_time_s", "mean flow time", "s", "mean", ".1f", "run"),
    _kpi("lead_time_p50_s", "lead time p50", "s", "mean", ".1f", "run review", pair="lead_time_p95_s"),
    _kpi("lead_time_p95_s", "lead time p95", "s", "mean", ".1f"),
    _kpi("work_in_process", "work in process", "", "mean", ".2f", "run"),
    _kpi("max_glass_offset_mm", "largest glass offset on its hand", "mm", "max", ".1f"),
    # The bending model's (glass.model: bending, physics): None without it, so their rows show only with it.
    _kpi(
        "max_sag_mm_hand", "largest sag on a fork", "mm", "max", ".1f", "run sweep review", hide_zero=True, column="sag fork mm"
    ),
    _kpi(
        "max_sag_mm_stage",
        "largest sag on a stage",
        "mm",
        "max",
        ".1f",
        "run sweep review",
        hide_zero=True,
        column="sag stage mm",
    ),
    _kpi(
        "max_stress_mpa", "largest bending stress", "MPa", "max", ".1f", "run sweep review", hide_zero=True, column="stress MPa"
    ),
    _kpi(
        "max_contact_stress_mpa",
        "largest contact stress at a pad or pin",
        "MPa",
        "max",
        ".1f",
        "run sweep review",
        hide_zero=True,
        column="contact MPa",
    ),
    _kpi("slot_touches", "scrapes on a slot valve", "", "sum", "d", "run sweep", hide_zero=True, column="scrapes"),
    _kpi(
        "cassette_touches", "touches of a cassette's neighbours", "", "sum", "d", "run sweep", hide_zero=True, column="cassette"
    ),
    _kpi("settle_s_get", "ringing hold per get", "s", "mean", ".2f", "run sweep review", hide_zero=True, column="settle get s"),
    _kpi("settle_s_put", "ringing hold per put", "s", "mean", ".2f", "run sweep review", hide_zero=True, column="settle put s"),
    _kpi("sim_hours", "simulated time", "h", "mean", ".2f"),
    _kpi("residency_violations", "residency violations", "", "sum", "d"),  # the same count as overdue
    _kpi("faults", "chamber faults", "", "sum", "d", "run", hide_zero=True),
    _kpi("cleanings", "chamber cleanings", "", "sum", "d", "run", hide_zero=True),
    _kpi("preheats", "chamber pre-heats", "", "sum", "d", "run", hide_zero=True),
    _kpi("missed_gets", "missed gets", "", "sum", "d"),
    _kpi("divergences", "divergences", "", "sum", "d"),
    _kpi("decisions", "decisions", "", "sum", "d"),
    _kpi(
        "dispatch_ms_per_decision",
        "dispatcher time per decision",
        "ms",
        "mean",
        ".3f",
        "run eval",
        column="ms/decision",
        column_fmt=".2f",
        note="wall time on this machine: the rule, the brain's onnxruntime call or the look-ahead's futures",
    ),
    _kpi(
        "dispatch_setup_s",
        "dispatcher set-up",
        "s",
        "mean",
        ".1f",
        "run",
        hide_zero=True,
        column="setup s",
        note="wall time on this machine, once before the first decision: the look-ahead's best rule and searched cycle",
    ),
)

KPIS: dict[str, KPI] = {k.name: k for k in _ALL}
"""Every KPI, in display order (the order tables show them)."""


def kpis_for(view: str) -> list[KPI]:
    """The KPIs a view shows, in display order."""
    if view not in VIEWS:
        raise ValueError(f"unknown KPI view {view!r} (known: {VIEWS})")
    return [k for k in KPIS.values() if view in k.views]


def pair_heading(kpi: KPI) -> str:
    """The row label of a KPI shown with its pair: "lead time p50 / p95 (s)" (the shared words said once)."""
    a, b = kpi.label.split(), KPIS[kpi.pair].label.split()
    n = 0
    while n < min(len(a), len(b)) and a[n] == b[n]:
        n += 1
    label = f"{kpi.label} / {' '.join(b[n:])}"
    return f"{label} ({kpi.unit})" if kpi.unit not in ("", "%") else label
