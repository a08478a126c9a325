"""The in-plane stretching of a sagging sheet (von Karman): why a thin sheet on a few pins sags far less than
linear plate theory says.

Once a sheet's deflection passes its own thickness on supports that curve it both ways, its mid-plane must
stretch to take the shape, and the membrane forces carry much of the load. With the in-plane displacements
``u``, ``v`` and the deflection ``w`` at the nodes, the mid-plane strains are

    e_xx = u_x + w_x^2 / 2,   e_yy = v_y + w_y^2 / 2,   g_xy = u_y + v_x + w_x w_y

and the membrane energy ``C / 2 * integral of (e_xx^2 + e_yy^2 + 2 nu e_xx e_yy + (1 - nu) / 2 g_xy^2) dA``
with ``C = E t / (1 - nu^2)``. Gradients come from bilinear shape functions on each grid cell, evaluated at the
cell's 2 x 2 Gauss points (so the in-plane field has no zero-energy checkerboard). This module gives the
energy, its gradient and its Hessian (the material part plus the geometric stiffness of the membrane forces)
as sparse matrices over the ``3 N`` unknowns ``[u, v, w]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

GAUSS = (0.5 - 0.5 / np.sqrt(3.0), 0.5 + 0.5 / np.sqrt(3.0))  # on the unit cell


@dataclass(frozen=True)
class MembraneOperators:
    """``gx``, ``gy``: (P, N) the x and y gradients at every Gauss point P of nodal values; ``area``: (P,) weights."""

    gx: sp.csr_matrix
    gy: sp.csr_matrix
    area: np.ndarray
    cells: np.ndarray  # (P,) the cell of each Gauss point (row-major over the (nx - 1) x (ny - 1) cells)


def operators(dx: np.ndarray, dy: np.ndarray) -> MembraneOperators:
    """The gradients at the 2 x 2 Gauss points of every cell of a grid with intervals ``dx`` across and ``dy``
    along (nodes row-major: node (i, j) is i * ny + j)."""
    nx, ny = len(dx) + 1, len(dy) + 1
    ci, cj = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    ci, cj = ci.ravel(), cj.ravel()
    hx, hy = dx[ci], dy[cj]
    corners = [(0, 0), (1, 0), (0, 1), (1, 1)]
    rows, cols, vx, vy, cells, areas = [], [], [], [], [], []
    p = 0
    for a in GAUSS:  # x within the cell
        for b in GAUSS:  # y within the cell
            idx = np.arange(len(ci)) + p
            for di, dj in corners:
                node = (ci + di) * ny + (cj + dj)
                # Bilinear shape N = X(a) Y(b) with X = a or 1 - a: dN/dx = dX/da Y / hx, dN/dy = X dY/db / hy.
                x_val, dx_val = (a, 1.0) if di else (1.0 - a, -1.0)
                y_val, dy_val = (b, 1.0) if dj else (1.0 - b, -1.0)
                rows.append(idx)
                cols.append(node)
                vx.append(dx_val * y_val / hx)
                vy.append(x_val * dy_val / hy)
            cells.append(np.arange(len(ci)))
            areas.append(hx * hy / 4.0)
            p += len(ci)
    n, r, c = nx * ny, np.concatenate(rows), np.concatenate(cols)
    gx = sp.csr_matrix((np.concatenate(vx), (r, c)), shape=(p, n))
    gy = sp.csr_matrix((np.concatenate(vy), (r, c)), shape=(p, n))
    return MembraneOperators(gx, gy, np.concatenate(areas), np.concatenate(cells))


@dataclass(frozen=True)
class MembraneState:
    """The strains and forces per unit width (N/m) at every Gauss point for one ``[u, v, w]``."""

    wx: np.ndarray
    wy: np.ndarray
    n_xx: np.ndarray
    n_yy: np.ndarray
    n_xy: np.ndarray
    energy_j: float


def state(ops: MembraneOperators, q: np.ndarray, c_n_m: float, poisson: float) -> MembraneState:
    n = ops.gx.shape[1]
    u, v, w = q[:n], q[n : 2 * n], q[2 * n :]
    wx, wy = ops.gx @ w, ops.gy @ w
    exx = ops.gx @ u + 0.5 * wx**2
    eyy = ops.gy @ v + 0.5 * wy**2
    gxy = ops.gy @ u + ops.gx @ v + wx * wy
    n_xx = c_n_m * (exx + poisson * eyy)
    n_yy = c_n_m * (eyy + poisson * exx)
    n_xy = c_n_m * 0.5 * (1.0 - poisson) * gxy
    energy = 0.5 * float(np.sum(ops.area * (n_xx * exx + n_yy * eyy + n_xy * gxy)))
    return MembraneState(wx, wy, n_xx, n_yy, n_xy, energy)


def gradient(ops: MembraneOperators, s: MembraneState) -> np.ndarray:
    a = ops.area
    gu = ops.gx.T @ (a * s.n_xx) + ops.gy.T @ (a * s.n_xy)
    gv = ops.gy.T @ (a * s.n_yy) + ops.gx.T @ (a * s.n_xy)
    gw = ops.gx.T @ (a * (s.n_xx * s.wx + s.n_xy * s.wy)) + ops.gy.T @ (a * (s.n_yy * s.wy + s.n_xy * s.wx))
    return np.concatenate([gu, gv, gw])


def hessian(ops: MembraneOperators, s: MembraneState, c_n_m: float, poisson: float) -> sp.csr_matrix:
    """The membrane's tangent stiffness: B^T C B (strain sensitivities through the material) plus the geometric
    stiffness of the forces in the deflection."""
    gx, gy, a = ops.gx, ops.gy, ops.area
    zero = sp.csr_matrix(gx.shape)
    dwx, dwy = sp.diags(s.wx) @ gx, sp.diags(s.wy) @ gy
    b_xx = sp.hstack([gx, zero, dwx])
    b_yy = sp.hstack([zero, gy, dwy])
    b_xy = sp.hstack([gy, gx, sp.diags(s.wy) @ gx + sp.diags(s.wx) @ gy])
    ca = sp.diags(c_n_m * a)
    material = (
        b_xx.T @ ca @ b_xx
        + b_yy.T @ ca @ b_yy
        + poisson * (b_xx.T @ ca @ b_yy + b_yy.T @ ca @ b_xx)
        + 0.5 * (1.0 - poisson) * (b_xy.T @ ca @ b_xy)
    )
    geo = gx.T @ sp.diags(a * s.n_xx) @ gx + gy.T @ sp.diags(a * s.n_yy) @ gy
    geo = geo + gx.T @ sp.diags(a * s.n_xy) @ gy + gy.T @ sp.diags(a * s.n_xy) @ gx
    n = gx.shape[1]
    return (material + sp.block_diag([sp.csr_matrix((n, n)), sp.csr_matrix((n, n)), geo])).tocsr()
