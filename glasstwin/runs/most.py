"""The most glasses any lossless schedule delivers within a horizon, proven, on cells too big to search whole.

``glasstwin bound --search-s S --most``. :func:`glasstwin.runs.optimum.best_schedule` finds the earliest time of
every delivery by searching every schedule, which on cells with parallel chambers or three steps runs to millions
of states. Asked only for the count, the same search can drop every state that cannot beat the best count known
(:class:`~glasstwin.runs.reach.DeliveryBound`), starting from the best scripted rule's; where it still stops at its
state limit it brackets the optimum (docs/bound.md, "The most deliveries").
"""

from __future__ import annotations

from collections.abc import Callable

from glasstwin.engines.calibration import Calibration, load_or_measure
from glasstwin.engines.timed import TimedCell
from glasstwin.policies import get_policy, scripted_for
from glasstwin.runs.optimum import SAME_CLOCK_S, earliest_deliveries, refuse_randomness, schedule_figures, search_states
from glasstwin.runs.rollout import rollout, scripted
from glasstwin.scene.compiler import CompiledScene


def rule_schedule(scene: CompiledScene, name: str, cal: Calibration, horizon_s: float) -> tuple[list[int], int, int]:
    """A scripted rule's actions on the timed cell up to the horizon, the glasses it delivers by then and those it
    loses by then."""
    policy = get_policy(name)
    cell = TimedCell(scene, 1, calibration=cal, log_events=False)
    cell.reset(seed=0)
    actions: list[int] = []
    counts = [0, 0]  # delivered and lost by the horizon

    def recorded(cell: TimedCell, c: int) -> int:
        actions.append(int(policy(cell, c)))
        return actions[-1]

    def count(cell: TimedCell, _result) -> None:
        if cell.time[0] <= horizon_s + SAME_CLOCK_S:
            counts[:] = [int(cell.counters.delivered[0]), int(cell.lost()[0])]

    rollout(cell, scripted(recorded), horizon_s / 3600.0, on_step=count)
    return actions, counts[0], counts[1]


def most_deliveries(
    scene: CompiledScene,
    horizon_s: float,
    calibration: Calibration | None = None,
    batch: int = 512,
    progress: Callable[[float], None] | None = None,
    max_states: int = 2_000_000,
) -> dict:
    """The most glasses any lossless schedule delivers by ``horizon_s`` on a deterministic cell, proven, for cells
    whose every schedule is too many to search (:func:`best_schedule` finds each delivery's earliest time).

    The best count of a scripted rule that loses no glass is the one to beat; the search drops every state from
    which no schedule can deliver more than the best known by the horizon
    (:class:`~glasstwin.runs.reach.DeliveryBound`), which rises as it finds more. Where it stops at ``max_states``,
    ``upper_delivered`` is the most any state left open could still deliver: the optimum lies between
    ``delivered`` and it (``gap``). ``schedule_from`` names what delivers ``delivered``: "search" or the rule.
    The earliest time of each delivery is not searched (a state dropped here
    may make an early delivery sooner), so there is no ``delivery_s``.
    """
    refuse_randomness(scene, "the most-deliveries search")
    cal = calibration if calibration is not None else load_or_measure(scene)
    rules = {name: rule_schedule(scene, name, cal, horizon_s) for name in scripted_for(scene.recipe.robot.arms)}
    lossless = [n for n in rules if rules[n][2] == 0]  # the search's schedules lose nothing: so must the one to beat
    best_rule = max(lossless, key=lambda n: rules[n][1]) if lossless else None
    to_beat = rules[best_rule][1] if best_rule else 0
    found = search_states(scene, horizon_s, cal, batch, progress, max_states, None, to_beat=to_beat)
    last = max(found.earliest, default=0)
    if last > to_beat or best_rule is None:
        _, actions = earliest_deliveries(found.earliest, found.parent, found.action_of)
        source, delivered = "search", last
    else:
        actions, source, delivered = rules[best_rule][0], best_rule, to_beat
    upper = max(found.upper_delivered, delivered)
    return {
        "horizon_s": horizon_s,
        "delivered": delivered,
        "upper_delivered": upper,
        "exact_until_s": found.exact_until_s,
        "ceiling_delivered": found.first_reach,
        "gap": upper - delivered,
        "exact": upper == delivered,
        "schedule_from": source,
        "rules_delivered": {name: d for name, (_, d, _) in rules.items()},
        "rules_lost": {name: lost for name, (_, _, lost) in rules.items() if lost},
        **schedule_figures(scene, actions, cal, horizon_s),
        "states": len(found.parent),
        "expanded": found.expanded,
    }
