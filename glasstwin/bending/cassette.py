"""A cassette's neighbours: the sheets above and below the slot the robot serves, and the fork between them.

A loader or unloader with ``cassette_pitch_mm`` is a cassette: its slots lie that far apart, each sheet resting
on the station's pins (the same layout at every slot), and the robot serves the slot at the stage's height with
the slots above and below it full, the tightest a cassette gets. Heights are from the pin tops of the slot
served; each sheet's shape is its rest on its support (:mod:`glasstwin.bending.modal`), 0 at the supports, up
positive. The hand passes between the neighbours in two ways:

* **carrying a sheet** (a put reaching in, a get drawing out) on its pads ``LIFT_CLEARANCE_M`` above the pin
  tops: its top must clear the underside of the sheet above, ``above = pitch - lift - t + min(w_stage -
  w_fork)``, and its underside the top of the sheet below, ``below = lift + pitch - t + min(w_fork - w_stage)``;
* **empty** (a get reaching in under the slot's sheet, a put drawing out) with its pads ``LIFT_CLEARANCE_M`` under
  the pin tops: the tines' undersides, two pad radii and a tine's thickness under the pads, must clear the sheet
  below along the tines' lines, ``tines = pitch - lift - depth - t - max(w_stage along the tines)``.

``validate``, ``run`` and ``sweep`` warn where a gap is not positive. In a run with the bending model a carried
sheet rings: where its ringing's bound passes ``above`` or ``below`` by ``delta`` while the hand moves through
the cassette, the two sheets press on each other where that gap is least, by ``F = delta / (c_1 + c_2)`` (each
sheet's give there about its rest, :class:`NeighbourPushes`), which adds to each sheet's stress as a valve's lip
does (:class:`~glasstwin.bending.contact.PointPush`). Above its strength the carried sheet breaks (cause
``cassette``); below, a ``cassette_touch`` event (glass on glass: a scratch on both, which a fab counts). The
neighbour is the cassette's, not a glass of the cell: its stress is reported, not booked. The empty fork's tines
are checked at rest only: a run does not collide them with the sheet below.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glasstwin.bending.about_rest import RestShape
from glasstwin.bending.contact import PointPush, point_push
from glasstwin.bending.plate import PlateGrid, Static
from glasstwin.bending.valve import LIP_RADIUS_M
from glasstwin.recipe import Recipe
from glasstwin.scene.geometry import LIFT_CLEARANCE_M, PAD_RADIUS_M, TINE_HALF_THICKNESS_M, fork_tines_y_m

TINE_DEPTH_M = 2 * PAD_RADIUS_M + TINE_HALF_THICKNESS_M  # from the pad tops to a tine's underside


@dataclass(frozen=True)
class CassetteGaps:
    """The three clearances of :mod:`this module <glasstwin.bending.cassette>` at rest (m; not positive: a touch)."""

    above_m: float  # the carried sheet's top to the underside of the sheet above
    below_m: float  # the carried sheet's underside to the top of the sheet below
    tines_m: float  # the empty fork's tines to the top of the sheet below

    def tightest(self) -> tuple[str, float]:
        """The smallest gap and its name ('above', 'below' or 'tines')."""
        return min((("above", self.above_m), ("below", self.below_m), ("tines", self.tines_m)), key=lambda kv: kv[1])


def cassette_gaps(fork: RestShape, stage: RestShape, pitch_m: float, thickness_m: float, tines_x_m: list[float]) -> CassetteGaps:
    """The gaps for the sheet at rest on its fork (``fork``) between neighbours at rest on their pins (``stage``),
    slots ``pitch_m`` apart. Each gap grows one for one with the pitch, so ``-tightest()`` at a pitch of 0 is the
    least pitch at which the fork fits."""
    w_stage, w_fork = stage.on(fork), np.asarray(fork.w_m)
    along_tines = stage.at(np.asarray(tines_x_m, dtype=float)[:, None], np.asarray(stage.y_m)[None, :])
    lift = LIFT_CLEARANCE_M
    return CassetteGaps(
        above_m=pitch_m - lift - thickness_m + float((w_stage - w_fork).min()),
        below_m=lift + pitch_m - thickness_m + float((w_fork - w_stage).min()),
        tines_m=pitch_m - lift - TINE_DEPTH_M - thickness_m - float(along_tines.max()),
    )


@dataclass
class NeighbourPushes:
    """Where a sheet on its fork meets a cassette's neighbour on a pin layout first, above and below (the nodes of
    the tightest gap on the fork's grid and the nearest on the neighbour's), and each sheet's give there."""

    above_fork: PointPush
    above_stage: PointPush
    below_fork: PointPush
    below_stage: PointPush

    def __post_init__(self) -> None:
        for name in ("above_fork", "above_stage", "below_fork", "below_stage"):
            if isinstance(getattr(self, name), dict):  # read back from the cache's JSON
                setattr(self, name, PointPush(**getattr(self, name)))

    def pair(self, side: str) -> tuple[PointPush, PointPush]:
        """The carried sheet's push and the neighbour's on ``side`` ('above' or 'below')."""
        return (self.above_fork, self.above_stage) if side == "above" else (self.below_fork, self.below_stage)


def neighbour_pushes(fork_grid: PlateGrid, fork_rest: Static, stage_grid: PlateGrid, stage_rest: Static) -> NeighbourPushes:
    """:class:`NeighbourPushes` for a sheet on ``fork_rest`` between neighbours on ``stage_rest`` (four solves)."""
    w_stage = RestShape(stage_grid.x_m, stage_grid.y_m, stage_rest.w_m).on(RestShape(fork_grid.x_m, fork_grid.y_m, fork_rest.w_m))
    pushes = []
    for gap in (w_stage - fork_rest.w_m, fork_rest.w_m - w_stage):  # above, below: where each is least
        i, j = (int(v) for v in np.unravel_index(int(np.argmin(gap)), gap.shape))
        k, m = stage_grid.nearest(float(fork_grid.x_m[i]), float(fork_grid.y_m[j]))
        pushes += [point_push(fork_grid, fork_rest, i, j, LIP_RADIUS_M), point_push(stage_grid, stage_rest, k, m, LIP_RADIUS_M)]
    return NeighbourPushes(*pushes)


def station_gaps(recipe: Recipe, model) -> dict[int, CassetteGaps]:
    """Each cassette station's gaps (by station index) for the recipe's :class:`~glasstwin.bending.modal.BendingModel`."""
    tines = fork_tines_y_m(recipe)
    t = recipe.glass.thickness_mm * 1e-3
    return {
        k: cassette_gaps(model.fork.shape, model.stage(k).shape, c.cassette_pitch_mm * 1e-3, t, tines)
        for k, c in enumerate(recipe.chambers)
        if c.cassette_pitch_mm is not None
    }


GAP_PHRASES = {
    "above": "the sheet carried through it would touch the sheet above (its sag on its pins against the carried sheet's curl)",
    "below": "the sheet carried through it would touch the sheet below",
    "tines": "the empty fork's tines would touch the sheet below as they slide under the slot's sheet",
}


def cassette_warnings(recipe: Recipe) -> list[str]:
    """One line per cassette station whose pitch leaves a gap that is not positive (whatever ``glass.model``: the
    sheets sag whether or not a run follows it)."""
    if not any(c.cassette_pitch_mm is not None for c in recipe.chambers):
        return []
    from glasstwin.bending.modal import cached_bending_model
    from glasstwin.errors import GlasstwinError

    try:
        gaps = station_gaps(recipe, cached_bending_model(recipe))
    except GlasstwinError as exc:
        return [f"{exc}; so its fit in the cassettes cannot be checked"]
    lines = []
    for k, g in gaps.items():
        name, gap = g.tightest()
        if gap <= 0.0:
            c = recipe.chambers[k]
            lines.append(
                f"chambers.{c.name}.cassette_pitch_mm = {c.cassette_pitch_mm:g}: {GAP_PHRASES[name]} "
                f"({1e3 * gap:.1f} mm; glasstwin sag gives the sags)"
            )
    return lines
