"""The scripted rule that does best on a recipe, measured: the warm start's teacher (``imitation.teacher: best``)
and a rule the look-ahead always follows.

No rule is best everywhere. fetch-ahead's visit order is worth 4.6 points on the stacked hands of ``extension`` and
costs 2.8 on the opposed hands of ``two_step_cluster``, where swap is at the ceiling; on ``fab_mix`` only
least-slack keeps its glass; on ``layouts/examples/robot_bound.yaml`` (three parallel 30 s chambers, glass every
10 s) fab-rule, the one-glass rule, is 7 % ahead of every other (docs/benchmarks.md).
"""

from __future__ import annotations

import numpy as np

from glasstwin.engines import make_cell
from glasstwin.engines.calibration import Calibration
from glasstwin.policies import get_policy, scripted_for
from glasstwin.scene.compiler import CompiledScene


def best_scripted(
    scene: CompiledScene, hours: float = 1.0, seeds: tuple[int, ...] = (0, 1), calibration: Calibration | None = None
) -> tuple[str, dict]:
    """The rule that loses the least glass and then delivers the most over ``hours`` of the timed engine per seed
    (each rule that fits the robot, :func:`scripted_for`), at ``calibration``'s durations (by default the recipe's,
    measured on the physics engine once and cached); its name and each candidate's figures."""
    from glasstwin.runs.simulate import run_policy  # simulate resolves the look-ahead, which reads this module

    scores: dict[str, dict] = {}
    for name in scripted_for(scene.recipe.robot.arms):
        runs = []
        for s in seeds:
            cell = make_cell(scene, 1, engine="timed", calibration=calibration)
            cell.reset(seed=s)
            runs.append(run_policy(scene, get_policy(name), hours, seed=s, cell=cell)["kpis"])
        scores[name] = {
            "throughput_per_h": float(np.mean([k["throughput_per_h"] for k in runs])),
            "lost": int(sum(k["lost"] for k in runs)),
        }
    best = max(scores, key=lambda n: (-scores[n]["lost"], scores[n]["throughput_per_h"]))
    return best, {"hours": hours, "seeds": list(seeds), "engine": "timed", "candidates": scores}
