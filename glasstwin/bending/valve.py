"""A sagging sheet passing a slot valve: the lip's push, its force and stress, and the edge that meets it head-on.

A station's ``slot_mm`` is its valve's opening, centred on the plane the sheet is carried in, so each lip lies
half of it away. While the hand carries a sheet through the opening:

* **Head-on.** The two edges across the hand lead through the opening. One that lies below the lower lip or
  above the upper one (its rest plus the ringing's bound) meets the lip's face at the hand's speed: an in-plane
  edge impact, which chips the edge (cause ``slot_valve``, ``edge: true``). This model gives no stress for it.
* **Riding over.** Where the edges clear but the sheet's lowest point hangs ``delta`` below the lower lip, the
  sheet rides onto the lip, which pushes that point up by ``delta``. About its rest the sheet gives
  ``compliance`` m per newton there (:class:`~glasstwin.bending.contact.PointPush`), so the lip bears
  ``F = k_dyn delta / compliance``, and the sheet's stress is the rest's and the ringing's plus ``F`` times the
  push's field, with the point load's own stress under the lip (:mod:`glasstwin.bending.contact`, a lip of
  :data:`LIP_RADIUS_M`). ``k_dyn = 1 + min(1, 2 / (omega_1 T))`` is the most a push that grows over ``T`` can
  overshoot its static value (the ramp's residual, as a hand-over's): ``T`` is the time the hand takes to carry the
  sheet from where its sag first passes the lip to its lowest point. Above ``glass.strength_mpa`` it breaks
  (cause ``slot_valve``, with ``force_n`` and ``stress_mpa``); below, the sheet scrapes the lip and goes on: a
  ``slot_touch`` event (a scratch or particle risk a fab counts).

The lip's friction on the sheet is not applied to the rigid plate of the contact physics: a scrape does not make
the sheet slip on its fork here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glasstwin.bending.contact import PointPush, point_push
from glasstwin.bending.plate import PlateGrid, Static

LIP_RADIUS_M = 0.005  # the rounded lip of a valve's opening, as a flat contact of this radius


@dataclass
class LipResponse:
    """The sheet on its fork against a valve's lip (SI units): what :func:`touch` needs beyond the fork's modes."""

    push: PointPush  # at the rest's lowest node, under a lip of LIP_RADIUS_M
    edge_low_m: float  # the lowest point of the two edges that lead through an opening (up positive)
    edge_high_m: float  # and their highest
    column_y_m: list[float]  # the nodes along the hand through the lowest point
    column_sag_m: list[float]  # and the rest's sag there (down positive)

    def __post_init__(self) -> None:
        if isinstance(self.push, dict):  # read back from the cache's JSON
            self.push = PointPush(**self.push)

    def rise_m(self, half_opening_m: float) -> float:
        """How far the hand carries the sheet from where its sag first passes the lip to its lowest point (the
        shorter way: the sheet may go either way through the opening)."""
        y, sag = np.asarray(self.column_y_m), np.asarray(self.column_sag_m)
        j = self.push.node_ij[1]
        before, after = np.flatnonzero(sag[: j + 1] < half_opening_m), np.flatnonzero(sag[j:] < half_opening_m)
        ways = [y[j] - y[before[-1]]] if len(before) else []
        ways += [y[j + after[0]] - y[j]] if len(after) else []
        return float(min(ways, default=0.0))


@dataclass(frozen=True)
class Touch:
    """A sheet against a lip: head-on at an edge, or riding over it with a force and a stress."""

    edge: bool
    sag_m: float  # the sheet's lowest point below the plane (rest and ringing)
    force_n: float = 0.0
    stress_pa: float = 0.0
    where_m: tuple[float, float] = (0.0, 0.0)  # (across, along) from the sheet's centre


def leading_edges(rest_w_m: np.ndarray) -> np.ndarray:
    """(nx, 2) the rest's deflection along the two edges across the hand, which lead through an opening."""
    return np.asarray(rest_w_m)[:, [0, -1]]


def min_opening_m(rest_w_m: np.ndarray) -> float:
    """The smallest valve opening a sheet of this rest on its fork passes without a touch, still (its ringing
    needs more): twice the farthest its lowest point or a leading edge reaches from the plane it is carried in."""
    w, edges = np.asarray(rest_w_m), leading_edges(rest_w_m)
    return 2.0 * max(-float(w.min()), float(edges.max()), -float(edges.min()))


def lip_response(grid: PlateGrid, rest: Static) -> LipResponse:
    """The push at the rest's lowest node and the edges' reach (a few solves of the fork's grid)."""
    i, j = (int(v) for v in np.unravel_index(int(np.argmin(rest.w_m)), rest.w_m.shape))
    edges = leading_edges(rest.w_m)
    return LipResponse(
        push=point_push(grid, rest, i, j, LIP_RADIUS_M),
        edge_low_m=float(edges.min()),
        edge_high_m=float(edges.max()),
        column_y_m=grid.y_m.tolist(),
        column_sag_m=(-rest.w_m[i]).tolist(),
    )


def touch(fork, lip: LipResponse, q: np.ndarray, half_opening_m: float, speed_m_s: float) -> Touch | None:
    """The sheet on ``fork`` (its :class:`~glasstwin.bending.modal.SupportModes`) at modal coordinates ``q`` (each
    mode's largest ``|q|``), carried at ``speed_m_s`` through an opening whose lips lie ``half_opening_m`` above
    and below its plane: None where it clears both."""
    ringing_m = fork.deflection_m(q)
    sag_m = fork.sag_m + ringing_m
    if -lip.edge_low_m + ringing_m > half_opening_m or lip.edge_high_m + ringing_m > half_opening_m:
        return Touch(edge=True, sag_m=sag_m)
    overlap_m = sag_m - half_opening_m
    if overlap_m <= 0.0:
        return None
    rise_s = lip.rise_m(half_opening_m) / max(speed_m_s, 1e-6)
    dynamic = 1.0 + min(1.0, 2.0 / (float(fork.omega[0]) * rise_s)) if rise_s > 0 else 2.0
    force_n = dynamic * overlap_m / lip.push.compliance_m_per_n
    stress, (a, b) = lip.push.stress(fork.stress_field_pa(q), force_n)
    return Touch(edge=False, sag_m=sag_m, force_n=force_n, stress_pa=stress, where_m=(fork.x_m[a], fork.y_m[b]))
