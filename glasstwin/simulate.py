"""Running a policy in the twin for a span of simulated time, and summarising it against the bound."""

from __future__ import annotations

from collections.abc import Callable

from glasstwin.cell import CellBatch
from glasstwin.compiler import CompiledScene
from glasstwin.kpis import kpis_from_events
from glasstwin.policies import Policy


def run_policy(
    scene: CompiledScene,
    policy: Policy,
    hours: float,
    seed: int = 0,
    skip_idle: bool = True,
    progress: Callable[[float], None] | None = None,
    max_decisions: int | None = None,
) -> dict:
    """Run one cell for ``hours`` of simulated time; return its KPIs, event log and decision count."""
    cell = CellBatch(scene, 1, nthread=1, skip_idle=skip_idle)
    cell.reset(seed=seed)
    horizon_s = hours * 3600.0
    decisions = 0
    last = 0.0
    while float(cell.time[0]) < horizon_s and not cell.fault[0]:
        cell.step([policy(cell, 0)])
        cell.check_conservation()
        decisions += 1
        if progress is not None and float(cell.time[0]) - last >= 60.0:
            progress(min(float(cell.time[0]), horizon_s))
            last = float(cell.time[0])
        if max_decisions is not None and decisions >= max_decisions:
            break
    sim_s = float(cell.time[0])
    k = kpis_from_events(cell.events[0], sim_s, [c.name for c in scene.recipe.chambers], cell.H)
    k["decisions"] = decisions
    k["fault"] = bool(cell.fault[0])
    return {"kpis": k, "events": cell.events[0], "cell": cell}
