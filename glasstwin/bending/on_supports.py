"""A recipe's glass on the supports of its cell: the fork's pads and each station's pins.

:func:`sag_report` gives, for the fork and for every different pin layout of the stations, the sheet at rest
(:class:`~glasstwin.bending.plate.PlateGrid` with stretching): its largest sag, what linear plate theory would
say, its largest stress beside the glass's strength, its first natural frequencies about that rest, the
supports it lifts off, the largest support force and its contact stress, whether it clears the pins on a put and
the tines on a get (:func:`clearance_m`), the least slot valve it passes on the fork without a touch and the
least cassette pitch the fork fits in on each pin layout (:mod:`glasstwin.bending.valve`,
:mod:`glasstwin.bending.cassette`). With ``reference`` the model and the stretching MuJoCo flex of the same
sheet (:mod:`glasstwin.bending.reference`) run on one even grid, the supports on its nearest nodes, and the ratio
of their sags is given (:func:`reference_check`; docs/physics.md says where the two agree and where not).

Each support layout gets its own grid, with a row and a column of nodes through every support (marks closer than
a quarter of the spacing merged) and no interval longer than ``spacing_mm`` (coarser where the grid would pass
:data:`MAX_NODES` a side); the report names both.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from glasstwin.bending import about_rest
from glasstwin.bending.cassette import cassette_gaps
from glasstwin.bending.contact import rest_contact_stress_pa
from glasstwin.bending.plate import PlateGrid, Sheet, Static
from glasstwin.bending.reference import run_flex
from glasstwin.bending.valve import min_opening_m
from glasstwin.recipe import Recipe
from glasstwin.scene.geometry import LIFT_CLEARANCE_M, PAD_RADIUS_M, PIN_RADIUS_M, fork_pads_xy_m, fork_tines_y_m, stage_pins_xy_m

MM = 1e-3
MAX_NODES = 61
DEFAULT_SPACING_MM = 80.0
MIN_INTERVALS = 20
REFERENCE_SECONDS = 4.0  # the bending flex settles from flat in about 3 s at its damping
REFERENCE_DAMPING = 0.01
STRETCH_REFERENCE_SECONDS = 1.0  # the stretching flex settles in 0.5 to 0.6 s (the same sag as after 1.5 s)
STRETCH_REFERENCE_DAMPING = 0.02


def sheet_of(recipe: Recipe) -> Sheet:
    g = recipe.glass
    return Sheet(
        g.size_mm[0] * MM, g.size_mm[1] * MM, g.thickness_mm * MM, g.youngs_modulus_gpa * 1e9, g.poisson, g.density_kg_m3
    )


def _axis(half_m: float, marks_m: list[float], spacing_m: float) -> np.ndarray:
    """Node coordinates from edge to edge through every mark (closer marks merged), no interval above the spacing."""
    fixed = sorted({-half_m, half_m, *(m for m in marks_m if -half_m < m < half_m)})
    merged = [fixed[0]]
    for m in fixed[1:]:
        if m - merged[-1] < spacing_m / 4 and m != fixed[-1]:
            continue  # a mark this close to the last keeps the last
        merged.append(m)
    out = [merged[0]]
    for a, b in zip(merged[:-1], merged[1:], strict=True):
        parts = max(1, math.ceil((b - a) / spacing_m - 1e-9))
        out += list(np.linspace(a, b, parts + 1)[1:])
    return np.array(out)


def default_spacing_mm(sheet: Sheet) -> float:
    """:data:`DEFAULT_SPACING_MM`, or finer on a small sheet: at least :data:`MIN_INTERVALS` intervals on its shorter
    side (a 1 m sheet on four pads sags 20 % more on a 14 x 14 grid than on a 21 x 21 one)."""
    return min(DEFAULT_SPACING_MM, 1e3 * min(sheet.width_m, sheet.length_m) / MIN_INTERVALS)


def grid_for(sheet: Sheet, places: list[tuple[float, float]], spacing_mm: float | None = None) -> PlateGrid:
    """A grid over the sheet with a node at every support (a support's row and column), intervals at most
    ``spacing_mm`` apart (:func:`default_spacing_mm` if None; coarser where that would pass :data:`MAX_NODES` a
    side)."""
    spacing = (default_spacing_mm(sheet) if spacing_mm is None else spacing_mm) * MM
    while True:
        x = _axis(sheet.width_m / 2, [p[0] for p in places], spacing)
        y = _axis(sheet.length_m / 2, [p[1] for p in places], spacing)
        if max(len(x), len(y)) <= MAX_NODES:
            return PlateGrid(sheet, len(x), len(y), x, y)
        spacing *= 1.25


def supports_of(recipe: Recipe) -> dict[str, list[tuple[float, float]]]:
    """Each support layout of the cell: 'fork' and one per different pin grid (named by its stations), as
    (across, along) places in m from the glass centre, the plate's (x, y)."""
    out = {"fork": [(y, x) for x, y in fork_pads_xy_m(recipe)]}
    by_grid: dict[tuple, list[str]] = {}
    for c in recipe.chambers:
        by_grid.setdefault((tuple(c.pins), c.pin_span_mm), []).append(c.name)
    for names in by_grid.values():
        k = [c.name for c in recipe.chambers].index(names[0])
        out["stage " + ", ".join(names)] = [(y, x) for x, y in stage_pins_xy_m(recipe, k)]
    return out


def _figures(grid: PlateGrid, rest: Static, linear: Static, strength_mpa: float, modes: int, contact_radius_m: float) -> dict:
    freqs, _ = about_rest.modes(grid, rest, k=modes)
    contact_pa = rest_contact_stress_pa(grid, rest.stress_pa, rest.supported, rest.reaction_n, contact_radius_m)
    return {
        "max_sag_mm": 1e3 * rest.max_sag_m,
        "linear_sag_mm": 1e3 * linear.max_sag_m,
        "max_stress_mpa": 1e-6 * rest.max_stress_pa,
        "strength_mpa": strength_mpa,
        "stress_of_strength": 1e-6 * rest.max_stress_pa / strength_mpa,
        "contact_stress_mpa": 1e-6 * contact_pa,
        "contact_of_strength": 1e-6 * contact_pa / strength_mpa,
        "modes_hz": [float(f) for f in freqs],
        "max_support_force_n": float(rest.reaction_n.max()),
    }


def reference_check(sheet: Sheet, places: list[tuple[float, float]], nx: int, ny: int, stretch: bool = True) -> dict:
    """The model against the flex reference on one even ``nx x ny`` grid, the supports on its nearest nodes.

    The reference's discrete shell is only right on an even mesh (on one with intervals of 7.5 and 21 mm an
    overhang sags 0.73 x plate theory, against 1.05 x on an even one), so both run on the same even grid, where
    a support may sit up to half an interval from its place; the model's figures above come from its own grid
    through the supports. ``stretch``: the flex that stretches (the reference for a sheet that sags past its
    thickness between point supports, docs/physics.md), else the bending flex with inextensible edges.
    """
    even = PlateGrid(sheet, nx, ny)
    mask = even.points(places)
    rest = even.static(resting=mask)
    seconds = STRETCH_REFERENCE_SECONDS if stretch else REFERENCE_SECONDS
    damping = STRETCH_REFERENCE_DAMPING if stretch else REFERENCE_DAMPING
    flex = run_flex(sheet, even.x_m, even.y_m, resting=rest.supported, seconds=seconds, damping=damping, stretch=stretch)
    sag = float(flex.sag_m.max())
    return {
        "reference": "stretching flex" if stretch else "bending flex",
        "max_sag_mm": 1e3 * sag,
        "model_max_sag_mm": 1e3 * rest.max_sag_m,
        "model_over_reference": rest.max_sag_m / sag,
        "rms_difference_mm": 1e3 * float(np.sqrt(np.mean((-rest.w_m - flex.sag_m) ** 2))),
        "cpu_s": flex.cpu_s,
        "solver_warnings": flex.solver_warnings,
    }


def contact_radius_m(support: str) -> float:
    """The flat contact radius of a support layout's points: a fork's pads or a stage's pins (docs/physics.md)."""
    return PAD_RADIUS_M if support == "fork" else PIN_RADIUS_M


def clearance_m(recipe: Recipe, grid: PlateGrid, rest: Static, on_fork: bool) -> float:
    """How far the sagging sheet clears what passes under or beside it (negative: it touches).

    A put carries the glass with its supports ``LIFT_CLEARANCE_M`` above the stage's pins, so the sheet's lowest
    point on the fork must clear that: ``LIFT_CLEARANCE_M - sag``. A get slides the tines in with their pads
    ``LIFT_CLEARANCE_M`` under the sheet on the pins, so the sheet's sag along the tines' lines must clear that.
    """
    sag = -rest.w_m
    if on_fork:
        return LIFT_CLEARANCE_M - float(sag.max())
    along_tines = [np.interp(y, grid.x_m, sag[:, j]) for y in fork_tines_y_m(recipe) for j in range(grid.ny)]
    return LIFT_CLEARANCE_M - float(max(along_tines))


def sag_report(
    recipe: Recipe,
    spacing_mm: float | None = None,
    reference: bool = False,
    modes: int = 3,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """The sheet at rest on each of the cell's support layouts (see the module docstring)."""
    sheet = sheet_of(recipe)
    out = {"recipe": recipe.name, "glass_mm": [*recipe.glass.size_mm, recipe.glass.thickness_mm], "supports": []}
    for name, places in supports_of(recipe).items():
        if progress is not None:
            progress(f"{name}: {len(places)} supports")
        grid = grid_for(sheet, places, spacing_mm)
        mask = grid.points(places)
        rest = grid.static(resting=mask)
        row = {
            "support": name,
            "points": len(places),
            "grid": [grid.nx, grid.ny],
            "spacing_mm": [1e3 * s for s in grid.spacing_m],
            "lifted_off": int((mask & ~rest.supported).sum()),
            **_figures(
                grid, rest, grid.static(resting=mask, membrane=False), recipe.glass.strength_mpa, modes, contact_radius_m(name)
            ),
            "clearance_mm": 1e3 * clearance_m(recipe, grid, rest, name == "fork"),
        }
        shape = about_rest.RestShape(grid.x_m, grid.y_m, rest.w_m)
        if name == "fork":
            fork = shape
            row["min_slot_mm"] = 1e3 * min_opening_m(rest.w_m)
        else:
            gaps = cassette_gaps(fork, shape, 0.0, sheet.thickness_m, fork_tines_y_m(recipe))
            row["min_cassette_pitch_mm"] = -1e3 * gaps.tightest()[1]
        if reference:
            if progress is not None:
                progress(f"{name}: the stretching flex ({STRETCH_REFERENCE_SECONDS:g} s of a {grid.nx} x {grid.ny} sheet)")
            row["reference"] = reference_check(sheet, places, grid.nx, grid.ny)
        out["supports"].append(row)
    return out
