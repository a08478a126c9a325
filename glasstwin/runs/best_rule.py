"""The scripted rule that does best on a recipe, measured: the warm start's teacher (``imitation.teacher: best``)
and a rule the look-ahead always follows.

No rule is best everywhere. fetch-ahead's visit order is worth 4.6 points on the stacked hands of ``extension`` and
costs 2.8 on the opposed hands of ``two_step_cluster``, where swap is at the ceiling; on ``fab_mix`` only
least-slack keeps its glass; on ``layouts/examples/robot_bound.yaml`` (three parallel 30 s chambers, glass every
10 s) fab-rule, the one-glass rule, is 7 % ahead of every other (docs/benchmarks.md). And on a deterministic cell
the best schedule may be no rule's at all: there the warm start's teacher may be the searched cycle
(:data:`CYCLE_POLICY`), which on robot_bound runs 3 % ahead of fab-rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glasstwin.engines import make_cell
from glasstwin.engines.calibration import Calibration, load_or_measure
from glasstwin.errors import GlasstwinError
from glasstwin.policies import SCRIPTED, get_policy, scripted_for
from glasstwin.runs.cycle_plan import POLICY, SearchedCycle, searched_cycle
from glasstwin.scene.compiler import CompiledScene

CYCLE_POLICY = POLICY  # the searched best cycle, a candidate where it runs a schedule no rule does (runs/cycle_plan.py)


@dataclass
class Measured:
    """What :func:`measure` found on a recipe: the best rule, each candidate's figures, and the searched cycle (with
    its fallback, the best rule) or why there is none."""

    best_rule: str
    scores: dict[str, dict]  # candidate -> {"throughput_per_h", "lost"}; CYCLE_POLICY where there is a cycle
    cycle: SearchedCycle | None
    no_cycle: str  # why there is no cycle ("" where there is one, or where none was looked for)

    @property
    def best(self) -> str:
        """The best candidate, the cycle among them."""
        return _pick(self.scores)


_MEASURED: dict[tuple, Measured] = {}  # (calibration's recipe hash and physics hours, hours, seeds) -> once per process


def measure(
    scene: CompiledScene,
    hours: float = 1.0,
    seeds: tuple[int, ...] = (0, 1),
    calibration: Calibration | None = None,
    with_cycle: bool = True,
) -> Measured:
    """Each rule that fits the robot (:func:`scripted_for`) over ``hours`` of the timed engine per seed, at
    ``calibration``'s durations (by default the recipe's, measured on the physics engine once and cached); with
    ``with_cycle``, on a deterministic cell, the searched best cycle too, falling back on the best rule. Each once per
    recipe and process."""
    from glasstwin.runs.simulate import run_policy  # simulate resolves the look-ahead, which reads this module

    calibration = calibration or load_or_measure(scene)

    def score(policy) -> dict:
        runs = []
        for s in seeds:
            cell = make_cell(scene, 1, engine="timed", calibration=calibration)
            cell.reset(seed=s)
            runs.append(run_policy(scene, policy, hours, seed=s, cell=cell)["kpis"])
        throughput = float(np.mean([k["throughput_per_h"] for k in runs]))
        return {"throughput_per_h": throughput, "lost": int(sum(k["lost"] for k in runs))}

    key = (calibration.recipe_hash, calibration.physics_hours, hours, tuple(seeds))
    if key not in _MEASURED:
        scores = {name: score(get_policy(name)) for name in scripted_for(scene.recipe.robot.arms)}
        _MEASURED[key] = Measured(_pick(scores), scores, None, "")
    m = _MEASURED[key]
    if with_cycle and m.cycle is None and not m.no_cycle:
        try:
            m.cycle = searched_cycle(scene, calibration, SCRIPTED[m.best_rule])
        except GlasstwinError as e:
            m.no_cycle = str(e)
        else:
            m.scores[CYCLE_POLICY] = score(m.cycle)
    return m


def _pick(scores: dict[str, dict]) -> str:
    """The candidate that loses the least glass, then delivers the most."""
    return max(scores, key=lambda n: (-scores[n]["lost"], scores[n]["throughput_per_h"]))


def best_scripted(
    scene: CompiledScene,
    hours: float = 1.0,
    seeds: tuple[int, ...] = (0, 1),
    calibration: Calibration | None = None,
    with_cycle: bool = False,
) -> tuple[str, dict]:
    """The rule that loses the least glass and then delivers the most over ``hours`` of the timed engine per seed
    (:func:`measure`); its name and each candidate's figures. With ``with_cycle`` (the warm start's teacher), the
    searched cycle, :data:`CYCLE_POLICY`, is a candidate too on a cell that has one."""
    m = measure(scene, hours, seeds, calibration, with_cycle)
    scores = m.scores if with_cycle else {n: v for n, v in m.scores.items() if n != CYCLE_POLICY}
    choice = {"hours": hours, "seeds": list(seeds), "engine": "timed", "candidates": scores}
    if with_cycle and m.no_cycle:
        choice["no_cycle"] = m.no_cycle
    return _pick(scores), choice
