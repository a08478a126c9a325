"""The bending model against its flex reference on a layout's fork and stages, and what each costs.

For each support layout of the recipe (``glasstwin.bending.on_supports``): the plate model on its own grid
through the supports, then the model and the MuJoCo flex on one even grid (the flex is only right on an even
mesh), the ratio of their largest sags, the rms difference of the two sheets and the CPU seconds of each, measured
in the same run. The flex is the one that stretches (``elastic2d="both"``), or with ``--bend`` the bending flex
with inextensible edges.

    python bench/bench_bending.py layouts/gen85.yaml [--spacing-mm 100] [--bend] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

from glasstwin.bending.on_supports import grid_for, reference_check, sheet_of, supports_of
from glasstwin.scene.loading import load_recipe


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recipe")
    parser.add_argument("--spacing-mm", type=float, default=100.0)
    parser.add_argument("--bend", action="store_true", help="the bending flex (inextensible edges) instead of the stretching one")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    recipe = load_recipe(args.recipe)
    sheet = sheet_of(recipe)
    rows = []
    for name, places in supports_of(recipe).items():
        start = time.process_time()
        grid = grid_for(sheet, places, args.spacing_mm)
        rest = grid.static(resting=grid.points(places))
        model_s = time.process_time() - start
        start = time.process_time()
        ref = reference_check(sheet, places, grid.nx, grid.ny, stretch=not args.bend)
        rows.append(
            {
                "support": name,
                "grid": [grid.nx, grid.ny],
                "model_sag_mm": 1e3 * rest.max_sag_m,
                "model_cpu_s": model_s,
                **{f"even_{k}": v for k, v in ref.items()},
                "even_check_cpu_s": time.process_time() - start,
            }
        )
    if args.json:
        print(json.dumps({"recipe": recipe.name, "rows": rows}, indent=1))
        return
    for r in rows:
        print(
            f"{recipe.name} {r['support']}: model {r['model_sag_mm']:.2f} mm on {r['grid'][0]} x {r['grid'][1]} "
            f"({r['model_cpu_s']:.1f} s); on the even grid model {r['even_model_max_sag_mm']:.2f} mm, flex "
            f"{r['even_max_sag_mm']:.2f} mm: model / flex {r['even_model_over_reference']:.3f}, rms difference "
            f"{r['even_rms_difference_mm']:.2f} mm ({r['even_reference']}, {r['even_cpu_s']:.0f} s)"
        )


if __name__ == "__main__":
    main()
