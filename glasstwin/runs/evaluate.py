"""Running a learned policy (any ``choose(obs, mask) -> actions``) in the twin over N cells.

The same loop serves the greedy evaluations during training (torch) and ``glasstwin eval``
(onnxruntime), so both measure the same thing. Cells act in lock step until each has run its
simulated hours; the glass count is checked after every step.
"""

from __future__ import annotations

from collections.abc import Callable

from glasstwin.metrics.kpis import kpis_from_events
from glasstwin.runs.rollout import Chooser, from_chooser, rollout
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin import make_cell
from glasstwin.twin.model import CellModel


def mean_kpis(per_cell: list[dict]) -> dict:
    """Averages of the per-cell KPIs (losses summed, the longest stall the worst cell's), for one line of a table."""
    n = len(per_cell)
    mean = {k: sum(p[k] for p in per_cell) / n for k in ("throughput_per_h", "robot_utilisation", "mean_flow_time_s")}
    summed = ("entered", "delivered", "broken", "dropped", "scrapped", "fault_scrapped", "lost", "slipped", "invalid_actions")
    for k in (*summed, "divergences", "inside"):
        mean[k] = sum(p[k] for p in per_cell)
    mean["longest_stall_s"] = max(p["longest_stall_s"] for p in per_cell)  # the worst cell's
    mean["sim_hours"] = sum(p["sim_hours"] for p in per_cell)
    mean["cells"] = n
    return mean


def run_chooser(
    scene: CompiledScene,
    choose: Chooser,
    hours: float,
    n_cells: int = 1,
    seed: int = 0,
    nthread: int = 0,
    observation: str | None = None,
    on_step: Callable[[CellModel], None] | None = None,
    progress: Callable[[float], None] | None = None,
    recorder=None,
    engine: str = "physics",
) -> dict:
    """Run ``choose`` greedily in ``n_cells`` cells; ``recorder`` (a RerunRecorder) records cell 0."""
    cell = make_cell(scene, n_cells, engine=engine, nthread=nthread)
    cell.reset(seed=seed)
    if recorder is not None:
        recorder.attach(cell)
    kind = observation or scene.recipe.observation

    def hook(cell: CellModel, res) -> None:
        if recorder is not None:
            recorder.on_step(cell, float(res.reward[recorder.c]))
        if on_step is not None:
            on_step(cell)

    decisions = rollout(cell, from_chooser(choose, kind), hours, on_step=hook, progress=progress)
    names = [c.name for c in scene.recipe.chambers]
    per_cell = []
    for c in range(n_cells):
        k = kpis_from_events(cell.events[c], float(cell.time[c]), names, cell.H)
        k["fault"] = bool(cell.fault[c])
        per_cell.append(k)
    return {"per_cell": per_cell, "mean": mean_kpis(per_cell), "decisions": decisions, "cell": cell}
