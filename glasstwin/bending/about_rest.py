"""A sheet about its rest on its supports: its lowest modes, the supports' share of each, and its response to a
point load (the linear algebra on :meth:`glasstwin.bending.plate.PlateGrid.linearised`).

About a sagged rest the stretching stiffens the sheet (the tangent includes it), so a sheet that sags many
thicknesses rings faster and gives less under a push than linear plate theory says.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.interpolate import RegularGridInterpolator

from glasstwin.bending.plate import PlateGrid, Static


class RestShape(NamedTuple):
    """A rest's deflection on its grid (m, up positive), read elsewhere: on another support's grid (a hand-over, a
    cassette's neighbour) or along a line (a fork's tines)."""

    x_m: np.ndarray  # the grid's nodes across
    y_m: np.ndarray  # and along
    w_m: np.ndarray  # (nx, ny)

    def at(self, xs, ys) -> np.ndarray:
        """The deflection at ``xs``, ``ys`` (broadcast together): linear between nodes, extended past the edges."""
        xs, ys = np.broadcast_arrays(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float))
        axes = (np.asarray(self.x_m), np.asarray(self.y_m))
        read = RegularGridInterpolator(axes, np.asarray(self.w_m), bounds_error=False, fill_value=None)
        return read(np.stack([xs.ravel(), ys.ravel()], axis=1)).reshape(xs.shape)

    def on(self, other: RestShape) -> np.ndarray:
        """(other's nx, ny) this deflection at the nodes of ``other``'s grid."""
        return self.at(np.asarray(other.x_m)[:, None], np.asarray(other.y_m)[None, :])


def modes(grid: PlateGrid, rest: Static, k: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` lowest natural frequencies (Hz) of the sheet ringing about ``rest`` and their deflection shapes
    (k, nx, ny), each scaled to unit modal mass."""
    freqs, shapes, _ = modes_and_reactions(grid, rest, k)
    return freqs, shapes


def modes_and_reactions(grid: PlateGrid, rest: Static, k: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`modes`, and (k, nx, ny) each support's force on the sheet per unit modal coordinate (N, up positive;
    0 off the supports): the mode's internal force on the held nodes. Per mode they add up to
    ``-omega^2 sum of m phi``, the inertia the supports bear."""
    n = grid.nx * grid.ny
    h, free, supports = grid.linearised(rest)
    mass = np.tile(grid.mass_kg, 3)[free]
    k = min(k, int(free.sum()) - 1)
    # A fixed start vector and a sign convention: eigsh starts from a random vector, and a mode and its negative are
    # the same mode, so two builds would otherwise differ in sign. Each mode's first deflection above half its
    # largest is made positive (not the largest itself: a symmetric mode has near-equal ones of either sign).
    start = np.ones(int(free.sum()))
    vals, vecs = spla.eigsh(h[free][:, free].tocsc(), k=k, M=sp.diags(mass).tocsc(), sigma=0.0, which="LM", v0=start)
    order = np.argsort(vals)
    shapes = np.zeros((k, 3 * n))
    shapes[:, free] = vecs[:, order].T
    w = shapes[:, 2 * n :]
    first_large = np.argmax(np.abs(w) > 0.5 * np.abs(w).max(axis=1, keepdims=True), axis=1)  # not the largest: a near-tie
    shapes *= np.where(w[np.arange(k), first_large] < 0, -1.0, 1.0)[:, None]
    reactions = np.where(supports, (h @ shapes.T).T[:, 2 * n :], 0.0)
    freqs = np.sqrt(np.maximum(vals[order], 0.0)) / (2 * np.pi)
    return freqs, shapes[:, 2 * n :].reshape(k, grid.nx, grid.ny), reactions.reshape(k, grid.nx, grid.ny)


def point_response(grid: PlateGrid, rest: Static, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """A newton pushing node (i, j) up, about ``rest``: the deflection it adds (nx, ny; m per N) and the bending
    stress it adds (nx, ny; Pa per N, the grid's: the point load's own below the grid's reach is
    :func:`glasstwin.bending.contact.local_stress_pa_per_n`)."""
    n = grid.nx * grid.ny
    h, free, _ = grid.linearised(rest)
    load = np.zeros(3 * n)
    load[2 * n + i * grid.ny + j] = 1.0
    x = np.zeros(3 * n)
    x[free] = spla.spsolve(h[free][:, free].tocsc(), load[free])
    return x[2 * n :].reshape(grid.nx, grid.ny), grid.surface_stress_pa(x, rest.clamped, membrane=False)
