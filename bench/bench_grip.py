"""Benchmark of how a hand holds its glass: friction contacts only against the stick-slip grip.

For each grip model (``physics.grip``) and friction coefficient, on a one-hand cell that picks a
glass up and turns it 180 degrees (accelerating to cruise in 0.5 s):

1. drift per turn: how far the glass moved on the hand (mm) with a demand of 0.5 and 0.8 mu g,
2. slip onset: the smallest demand, as a fraction of mu g, at which the turn slips (bisection to 1 %),

where the demand is the planned peak of sqrt((r alpha)^2 + (r w^2)^2 + ((I/m) alpha / r_pad)^2)
(tests/test_physics.py has the same formula). Then the cost: simulated seconds per wall second of
the swap sequence on ``extension`` for a quarter hour with each grip model, measured in the same run.

Usage: python bench/bench_grip.py [--frictions 0.3 0.6 0.9] [--hours 0.25] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from glasstwin.policies import get_policy  # noqa: E402
from glasstwin.runs.simulate import run_policy  # noqa: E402
from glasstwin.scene.compiler import compile_recipe  # noqa: E402
from glasstwin.scene.loading import load_recipe, parse_recipe_text  # noqa: E402
from tests.test_physics import BASIC, _slipped, _speed_for_demand_dps, _turn  # noqa: E402

GRIPS = ("contact", "stick_slip")


def onset_fraction(mu: float, grip: str, scene, lo: float = 0.3, hi: float = 2.0) -> float:
    """The demand (fraction of mu g) at which the turn first slips, by bisection; inf if not by ``hi``."""
    if not _slipped(_turn(mu, _speed_for_demand_dps(hi * mu * 9.81, scene), grip)):
        return math.inf
    if _slipped(_turn(mu, _speed_for_demand_dps(lo * mu * 9.81, scene), grip)):
        return lo
    while hi - lo > 0.01:
        mid = (lo + hi) / 2
        if _slipped(_turn(mu, _speed_for_demand_dps(mid * mu * 9.81, scene), grip)):
            hi = mid
        else:
            lo = mid
    return round(hi, 3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frictions", type=float, nargs="+", default=[0.3, 0.6, 0.9])
    ap.add_argument("--hours", type=float, default=0.25)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for grip in GRIPS:
        for mu in args.frictions:
            scene = compile_recipe(parse_recipe_text(BASIC.format(v=90, a=180, mu=mu))[0])
            drift = {
                f: round(1e3 * float(_turn(mu, _speed_for_demand_dps(f * mu * 9.81, scene), grip).carry_offset_m[0].max()), 3)
                for f in (0.5, 0.8)
            }
            rows.append(
                {
                    "grip": grip,
                    "friction": mu,
                    "drift_mm_at_0.5_mu_g": drift[0.5],
                    "drift_mm_at_0.8_mu_g": drift[0.8],
                    "slip_onset_fraction_of_mu_g": onset_fraction(mu, grip, scene),
                }
            )
    cost = {}
    for grip in GRIPS:
        recipe = load_recipe(ROOT / "layouts" / "extension.yaml").model_copy(deep=True)
        recipe.physics.grip = grip
        scene = compile_recipe(recipe)
        t0 = time.perf_counter()
        k = run_policy(scene, get_policy("swap"), hours=args.hours)["kpis"]
        wall = time.perf_counter() - t0
        cost[grip] = {
            "sim_s_per_wall_s": round(args.hours * 3600 / wall, 1),
            "throughput_per_h": round(k["throughput_per_h"], 2),
            "slipped": k["slipped"],
            "max_glass_offset_mm": k["max_glass_offset_mm"],
        }
    cost["stick_slip_vs_contact_speed"] = round(cost["stick_slip"]["sim_s_per_wall_s"] / cost["contact"]["sim_s_per_wall_s"], 3)
    out = {"turns": rows, "extension_swap": cost}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print("grip        mu    drift@0.5mu_g  drift@0.8mu_g  slip onset (x mu g)")
    for r in rows:
        print(
            f"{r['grip']:<11} {r['friction']:<5} {r['drift_mm_at_0.5_mu_g']:>10.3f} mm {r['drift_mm_at_0.8_mu_g']:>10.3f} mm"
            f"   {r['slip_onset_fraction_of_mu_g']}"
        )
    for grip in GRIPS:
        print(f"extension swap, {grip}: {cost[grip]}")
    print(f"stick_slip speed / contact speed: {cost['stick_slip_vs_contact_speed']}")


if __name__ == "__main__":
    main()
