"""Which brain a run keeps: the greedy evaluations, the cells they run on, and how two evaluations rank.

Every ``runner.eval_interval`` iterations the greedy policy runs in ``runner.eval_cells`` fresh
cells; the checkpoint whose evaluation ranks first (:func:`better_evaluation`) becomes
``best.pt`` and the brain, and a population keeps the member whose best evaluation ranks first.
"""

from __future__ import annotations

from pathlib import Path

from glasstwin.metrics.kpis import against_bound, fraction_of_bound
from glasstwin.metrics.registry import kpis_for
from glasstwin.runs.evaluate import run_chooser
from glasstwin.scene.compiler import CompiledScene
from glasstwin.training.config import RunnerConfig
from glasstwin.training.model import MaskedMLPModel, torch_chooser

SELECTION_SEED_OFFSET = 1_000_000
"""The greedy evaluations that pick the brain run on seed ``training seed + SELECTION_SEED_OFFSET``. The
benchmarks test brains on seeds 1000, 1001, ...; with an offset this large no cell that picks a brain is
also a cell that tests one, and no figure in the docs or the benchmarks uses a seed this large."""


def selection_seed(training_seed: int) -> int:
    """The seed of the evaluation cells that pick the brain of a run with ``training_seed``."""
    return training_seed + SELECTION_SEED_OFFSET


THROUGHPUT_TIE_PER_H = 1e-6
"""Throughputs closer than this are a tie: a later checkpoint whose greedy schedule is the same one (its
figure differs only in float rounding, 86.33958260743461 against ...343) does not replace the brain."""


def avoidable_lost(ev: dict) -> float:
    """The glass an evaluation lost that its dispatcher could have kept: all lost glass but the glass a chamber
    fault scrapped (``on_fault: scrap``), which a fault takes whatever the dispatcher does. Ranking brains by
    every loss made the emptiest cell win: on ``fab_mix`` a learner at 25 % of the ceiling that lost nothing
    beat one at 54 % that lost one glass to a coater fault, and delivered 31 % on physics instead of 66 %."""
    return ev["lost"] - ev.get("fault_scrapped", 0)


def better_evaluation(a: dict | None, b: dict | None) -> bool:
    """Greedy evaluation ``a`` beats ``b`` (how a brain is picked): fewer stalled cells, then fewer avoidable
    losses (:func:`avoidable_lost`), then higher throughput. A tie within :data:`THROUGHPUT_TIE_PER_H` keeps
    ``b``, the earlier checkpoint.

    Stalls come first because a stalled cell stops the line until someone steps in, and because a brain
    that does nothing loses nothing: ranked by losses first, a greedy brain that waits forever beat every
    brain that lost one glass. An evaluation without a count of stalled cells has none.
    """
    if a is None:
        return False
    if b is None:
        return True
    for key in (lambda e: e.get("stalled_cells", 0), avoidable_lost):
        if key(a) != key(b):
            return key(a) < key(b)
    return a["throughput_per_h"] > b["throughput_per_h"] + THROUGHPUT_TIE_PER_H


def greedy_evaluation(
    scene: CompiledScene,
    actor: MaskedMLPModel,
    runner: RunnerConfig,
    seed: int,
    observation: str,
    bound: dict,
    recording: Path | None = None,
    policy: str = "greedy",
) -> dict:
    """The greedy policy of ``actor`` in ``runner.eval_cells`` fresh cells from ``seed``: the figures that rank it
    (:func:`better_evaluation`), and every KPI of the registry's ``train`` view (its TensorBoard scalars).

    With ``recording``, the first cell is recorded there (Rerun) under the name ``policy``.
    """
    recorder = None
    if recording is not None:
        from glasstwin.review.recorder import RerunRecorder

        recorder = RerunRecorder(recording, scene, policy, seed=seed, bound_per_h=bound["bound_per_h"])
    res = run_chooser(
        scene,
        torch_chooser(actor),
        runner.eval_hours,
        n_cells=runner.eval_cells,
        seed=seed,
        observation=observation,
        recorder=recorder,
        engine=runner.eval_engine,
    )
    m = res["mean"]
    if recorder is not None:
        from glasstwin.review.report import recording_summary

        k0 = against_bound(dict(res["per_cell"][0]), bound)
        recorder.close(recording_summary(scene, recorder.policy, res["cell"], k0, bound["bound_per_h"]))
    ev = {
        "throughput_per_h": m["throughput_per_h"],
        "fraction_of_bound": fraction_of_bound(m["throughput_per_h"], bound["bound_per_h"]),
        "lost": m["lost"],
        "fault_scrapped": m["fault_scrapped"],
        "stalled_cells": sum(p["longest_stall_s"] >= runner.stall_after_s for p in res["per_cell"]),
        "longest_stall_s": m["longest_stall_s"],
        "invalid_actions": m["invalid_actions"],
        "engine": runner.eval_engine,
    }
    for kpi in kpis_for("train"):  # every KPI the run logs (training.logs), as the evaluation cells' mean
        if kpi.name not in ev:
            ev[kpi.name] = m[kpi.name]
    return ev
