"""The stress where a bending sheet is pushed at a point: a pad of the fork, a pin of a stage, a valve's lip.

A plate pushed by a force ``F`` over a small circle has, near it, the point load's stress field of Kirchhoff
theory, whose radial and tangential stresses both grow as ``3 F (1 + nu) / (2 pi t^2) ln(1 / r)`` towards the
load (Timoshenko and Woinowsky-Krieger, *Theory of Plates and Shells*, sections 19 and 35). A grid resolves that
field only down to about its spacing: a unit force on a node of :class:`~glasstwin.bending.plate.PlateGrid`
gives the stress the theory gives at ``GRID_REACH * h`` from the load (``h`` the node's spacing;
``tests/test_contact.py`` measures 0.30 to 0.32 on a clamped disc from 50 to 12.5 mm spacing). What lies
between that radius and the contact's is added here:

    contact stress = the grid's stress at the node + 3 F (1 + nu) / (2 pi t^2) ln(GRID_REACH h / r0)

with ``r0`` the contact's equivalent radius (:func:`~glasstwin.bending.theory.equivalent_radius_m`: the contact
radius, or the thick-plate correction of Timoshenko's section 19 where it is under 1.724 thicknesses). The sum
does not grow as the grid is refined, where the grid's own stress at a support does (docs/physics.md, "Contact
stress").

A support's force comes from its reaction (:class:`~glasstwin.bending.modal.SupportModes`); a push that is not a
support (a valve's lip, a cassette's neighbour) moves the sheet, so :class:`PointPush` also holds how far the
sheet gives there per newton.

Assumptions: a flat contact of the pad's or pin's radius (a rounded tip concentrates more); linear bending near
the contact (its stretching is a far-field effect); the stress of the far field and the local one add.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from glasstwin.bending.about_rest import point_response
from glasstwin.bending.plate import PlateGrid, Static
from glasstwin.bending.theory import equivalent_radius_m, point_load_coefficient_pa_per_n

GRID_REACH = 0.31  # the radius, in node spacings, at which a grid's nodal stress meets a point load's (measured)


def node_spacing_m(grid: PlateGrid, i: int, j: int) -> float:
    """The spacing at node (i, j): the geometric mean of its mean intervals across and along."""

    def mean_interval(axis: np.ndarray, k: int) -> float:
        gaps = [axis[k] - axis[k - 1]] if k > 0 else []
        gaps += [axis[k + 1] - axis[k]] if k + 1 < len(axis) else []
        return float(np.mean(gaps))

    return math.sqrt(mean_interval(grid.x_m, i) * mean_interval(grid.y_m, j))


def local_stress_pa_per_n(grid: PlateGrid, i: int, j: int, contact_radius_m: float) -> float:
    """The stress a newton at node (i, j) adds beyond the grid's own: ``3 (1 + nu) / (2 pi t^2)
    ln(GRID_REACH h / r0)`` (negative where the grid is finer than the contact)."""
    r0 = equivalent_radius_m(contact_radius_m, grid.sheet.thickness_m)
    reach = GRID_REACH * node_spacing_m(grid, i, j)
    return point_load_coefficient_pa_per_n(grid.sheet.thickness_m, grid.sheet.poisson) * math.log(reach / r0)


def contact_stresses_pa(node_stress_pa: np.ndarray, local_pa_per_n: np.ndarray, force_n: np.ndarray) -> np.ndarray:
    """Each support's contact stress: its node's stress plus its push's local stress (a support only pushes, so a
    force below zero adds none). The one rule for ``glasstwin sag`` and a run."""
    return np.asarray(node_stress_pa) + np.asarray(local_pa_per_n) * np.maximum(np.asarray(force_n), 0.0)


def rest_contact_stress_pa(
    grid: PlateGrid, stress_pa: np.ndarray, supported: np.ndarray, reaction_n: np.ndarray, contact_radius_m: float
) -> float:
    """The largest contact stress over the supports of a rest (:func:`contact_stresses_pa`); 0 where nothing is
    supported."""
    nodes = np.argwhere(supported)
    local = [local_stress_pa_per_n(grid, int(i), int(j), contact_radius_m) for i, j in nodes]
    stresses = contact_stresses_pa(stress_pa[supported], local, reaction_n[supported])
    return float(stresses.max(initial=0.0))


@dataclass
class PointPush:
    """A sheet pushed at one node about its rest (SI units): how far it gives there per newton and the stress a
    newton adds (the grid's field, and the point load's own under the contact, :func:`local_stress_pa_per_n`)."""

    node_ij: list[int]  # (across, along)
    compliance_m_per_n: float
    stress_pa_per_n: list[list[float]]  # (nx, ny)
    local_pa_per_n: float

    def __post_init__(self) -> None:
        self._field = np.asarray(self.stress_pa_per_n)

    def stress(self, base_pa: np.ndarray, force_n: float) -> tuple[float, tuple[int, int]]:
        """The largest stress of the field ``base_pa`` (nx, ny) with ``force_n`` pushing here (the fields added: an
        upper bound), and its node."""
        field = base_pa + force_n * self._field
        i, j = self.node_ij
        under = float(field[i, j]) + self.local_pa_per_n * force_n
        a, b = (int(v) for v in np.unravel_index(int(np.argmax(field)), field.shape))
        return (under, (i, j)) if under >= field[a, b] else (float(field[a, b]), (a, b))


def point_push(grid: PlateGrid, rest: Static, i: int, j: int, contact_radius_m: float) -> PointPush:
    """:class:`PointPush` at node (i, j) of ``rest`` (one solve of the tangent stiffness)."""
    w, stress = point_response(grid, rest, i, j)
    return PointPush([i, j], float(w[i, j]), stress.tolist(), local_stress_pa_per_n(grid, i, j, contact_radius_m))
