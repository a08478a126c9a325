"""A glass sheet as a thin plate on a grid: its sag on the supports that hold it, its stress and its modes.

The sheet's deflection ``w`` and its in-plane displacements ``u``, ``v`` are unknown at the nodes of a regular
``nx x ny`` grid over the sheet (x across its width, y along its length, both centred). Its energy is

- bending (Kirchhoff): ``D / 2 * integral of (w_xx^2 + w_yy^2 + 2 nu w_xx w_yy + 2 (1 - nu) w_xy^2) dA``, from
  finite differences: ``w_xx`` and ``w_yy`` at the nodes where the three-point stencil fits (so an edge carries
  no moment across it: a free edge), ``w_xy`` at the cell centres;
- stretching (von Karman, :mod:`glasstwin.bending.membrane`): a thin sheet that sags past its own thickness
  on supports that curve it both ways must stretch, which stiffens it; without it (``membrane=False``) this is
  linear plate theory;
- the work of its weight ``q`` per area, lumped on the nodes with their share of the area (as is the mass).

The sheet rests on supports at some nodes (the pins of a stage, the pads of a fork): a support holds its node's
height, pushes only (a node whose support would have to pull the sheet down is let go and the sheet solved
again: an active set, as a sheet lifts off a pin) and lets the sheet slide in its plane. A clamp (the checks
against theory) holds an edge level and in place. docs/physics.md gives the checks against theory and against
the MuJoCo flex reference (:mod:`glasstwin.bending.reference`), and the limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from glasstwin.bending import membrane as mem
from glasstwin.bending.theory import G_M_S2, bending_stiffness_nm

MAX_NEWTON = 40
CYLINDER_STIFFENING = 1e3  # on the curvature across a cylinder start: it bends one way only


@dataclass(frozen=True)
class Sheet:
    """A rectangular sheet: ``width_m`` across the hand (x), ``length_m`` along it (y), and its material."""

    width_m: float
    length_m: float
    thickness_m: float
    youngs_modulus_pa: float
    poisson: float
    density_kg_m3: float

    @property
    def d_nm(self) -> float:
        return bending_stiffness_nm(self.youngs_modulus_pa, self.thickness_m, self.poisson)

    @property
    def mass_per_area_kg_m2(self) -> float:
        return self.density_kg_m3 * self.thickness_m


@dataclass(frozen=True)
class Static:
    """A sheet at rest on its supports: deflection (m, up positive) and surface stress (Pa) per node."""

    w_m: np.ndarray  # (nx, ny)
    stress_pa: np.ndarray  # (nx, ny) the largest principal stress at either surface (bending and stretching), in magnitude
    supported: np.ndarray  # (nx, ny) the supports that carry the sheet (those it lifted off removed)
    reaction_n: np.ndarray  # (nx, ny) each support's force on the sheet, up positive
    q: np.ndarray  # (3 N,) the in-plane and out-of-plane displacements [u, v, w] (u = v = 0 without stretching)
    clamped: tuple[str, ...] = ()
    membrane: bool = True
    held: np.ndarray | None = None  # (nx, ny) the nodes held in place (clamps)

    @property
    def max_sag_m(self) -> float:
        return float(max(0.0, -self.w_m.min()))

    @property
    def max_stress_pa(self) -> float:
        return float(self.stress_pa.max())


class PlateGrid:
    """The sheet's grid and its matrices: stiffness ``K`` (N/m per node pair), lumped mass and nodal areas."""

    def __init__(self, sheet: Sheet, nx: int, ny: int, x_m: np.ndarray | None = None, y_m: np.ndarray | None = None) -> None:
        """An even ``nx x ny`` grid, or one through the given node coordinates (``x_m`` across, ``y_m`` along,
        ascending, from edge to edge), so that supports can lie on nodes."""
        half_w, half_l = sheet.width_m / 2, sheet.length_m / 2
        self.x_m = np.linspace(-half_w, half_w, nx) if x_m is None else np.asarray(x_m, dtype=float)
        self.y_m = np.linspace(-half_l, half_l, ny) if y_m is None else np.asarray(y_m, dtype=float)
        self.nx, self.ny = len(self.x_m), len(self.y_m)
        if self.nx < 3 or self.ny < 3:
            raise ValueError(f"plate grid {self.nx} x {self.ny}: at least 3 x 3 nodes")
        for name, c, half in (("x_m", self.x_m, half_w), ("y_m", self.y_m, half_l)):
            if not (np.all(np.diff(c) > 0) and np.isclose(c[0], -half) and np.isclose(c[-1], half)):
                raise ValueError(f"plate grid {name}: ascending coordinates from edge to edge ({-half:g} to {half:g} m)")
        self.sheet = sheet
        self.dx, self.dy = np.diff(self.x_m), np.diff(self.y_m)  # the intervals between nodes
        wx = np.concatenate([[0.0], self.dx]) / 2 + np.concatenate([self.dx, [0.0]]) / 2
        wy = np.concatenate([[0.0], self.dy]) / 2 + np.concatenate([self.dy, [0.0]]) / 2
        self.width_of_node_m, self.length_of_node_m = wx, wy
        self.area_m2 = np.outer(wx, wy)  # each node's share of the sheet
        self.dxx, self.dyy, self.dxy = self._operators()
        D, nu = sheet.d_nm, sheet.poisson
        a = sp.diags(self.area_m2.ravel())
        cells = sp.diags(np.outer(self.dx, self.dy).ravel())
        both = sp.diags((self._has_xx & self._has_yy).ravel() * self.area_m2.ravel())
        k = self.dxx.T @ a @ self.dxx + self.dyy.T @ a @ self.dyy
        k = k + nu * (self.dxx.T @ both @ self.dyy + self.dyy.T @ both @ self.dxx)
        k = k + 2.0 * (1.0 - nu) * (self.dxy.T @ cells @ self.dxy)
        self.K = (D * k).tocsc()
        self.mass_kg = sheet.mass_per_area_kg_m2 * self.area_m2.ravel()
        self.ops = mem.operators(self.dx, self.dy)
        self.c_n_m = sheet.youngs_modulus_pa * sheet.thickness_m / (1.0 - sheet.poisson**2)  # membrane stiffness
        self._plane_lu: dict[bytes, spla.SuperLU] = {}

    @property
    def spacing_m(self) -> tuple[float, float]:
        """The largest interval between nodes across and along."""
        return float(self.dx.max()), float(self.dy.max())

    def _operators(self) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
        """Second differences at the nodes (zero rows where the stencil does not fit; three-point stencils of
        uneven intervals) and the mixed one per cell."""
        nx, ny, n = self.nx, self.ny, self.nx * self.ny
        ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        self._has_xx = (ii > 0) & (ii < nx - 1)
        self._has_yy = (jj > 0) & (jj < ny - 1)

        def second(has: np.ndarray, step: int, h: np.ndarray, along: np.ndarray) -> sp.csr_matrix:
            rows = np.flatnonzero(has.ravel())
            k = along.ravel()[rows]  # the node's index along the axis
            before, after = h[k - 1], h[k]
            lo, hi = 2.0 / (before * (before + after)), 2.0 / (after * (before + after))
            r = np.repeat(rows, 3)
            c = np.stack([rows - step, rows, rows + step], axis=1).ravel()
            v = np.stack([lo, -(lo + hi), hi], axis=1).ravel()
            return sp.csr_matrix((v, (r, c)), shape=(n, n))

        dxx = second(self._has_xx, ny, self.dx, ii)
        dyy = second(self._has_yy, 1, self.dy, jj)
        ci, cj = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
        base = (ci * ny + cj).ravel()
        m = len(base)
        r = np.repeat(np.arange(m), 4)
        c = np.stack([base, base + 1, base + ny, base + ny + 1], axis=1).ravel()
        area = (self.dx[ci] * self.dy[cj]).ravel()
        v = (np.array([1.0, -1.0, -1.0, 1.0])[None, :] / area[:, None]).ravel()
        dxy = sp.csr_matrix((v, (r, c)), shape=(m, n))
        return dxx, dyy, dxy

    # -- supports ------------------------------------------------------------------------------------
    def nearest(self, x_m: float, y_m: float) -> tuple[int, int]:
        return int(np.abs(self.x_m - x_m).argmin()), int(np.abs(self.y_m - y_m).argmin())

    def points(self, xy_m: list[tuple[float, float]]) -> np.ndarray:
        """Supports at the nodes nearest each point (pins)."""
        mask = np.zeros((self.nx, self.ny), dtype=bool)
        for x, y in xy_m:
            mask[self.nearest(x, y)] = True
        return mask

    def lines_along_y(self, xs_m: list[float], y_from_m: float, y_to_m: float) -> np.ndarray:
        """Supports along lines of constant x from ``y_from_m`` to ``y_to_m`` (the tines of a fork)."""
        mask = np.zeros((self.nx, self.ny), dtype=bool)
        rows = (self.y_m >= y_from_m - 1e-9) & (self.y_m <= y_to_m + 1e-9)
        for x in xs_m:
            mask[int(np.abs(self.x_m - x).argmin()), rows] = True
        return mask

    def edge(self, side: str) -> np.ndarray:
        """The nodes of one edge: ``y0`` (smallest y), ``y1``, ``x0`` or ``x1``."""
        mask = np.zeros((self.nx, self.ny), dtype=bool)
        index = {"y0": (slice(None), 0), "y1": (slice(None), -1), "x0": (0, slice(None)), "x1": (-1, slice(None))}
        if side not in index:
            raise ValueError(f"edge {side!r}: one of {sorted(index)}")
        mask[index[side]] = True
        return mask

    def _clamp_curvatures(self, clamped: tuple[str, ...]) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """The curvatures a clamp adds at its edge nodes, across the edge (``w_xx`` rows, ``w_yy`` rows): the edge is
        held level, so the node beyond it mirrors the first inside it and the curvature there is 2 w_1 / h^2. The
        stiffness (:meth:`_clamp_stiffness`) and the stress read these rows, so the clamp is one rule."""
        n = self.nx * self.ny
        rows = {"xx": ([], [], []), "yy": ([], [], [])}
        for side in clamped:
            edge = np.flatnonzero(self.edge(side).ravel())
            if side in ("y0", "y1"):
                step, h, key = (1 if side == "y0" else -1), self.dy[0 if side == "y0" else -1], "yy"
            else:
                step, h, key = (self.ny if side == "x0" else -self.ny), self.dx[0 if side == "x0" else -1], "xx"
            r, c, v = rows[key]
            r.append(edge)
            c.append(edge + step)
            v.append(np.full(len(edge), 2.0 / h**2))

        def matrix(key: str) -> sp.csr_matrix:
            r, c, v = rows[key]
            if not r:
                return sp.csr_matrix((n, n))
            return sp.csr_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=(n, n))

        return matrix("xx"), matrix("yy")

    def _clamp_stiffness(self, clamped: tuple[str, ...]) -> sp.csr_matrix:
        """The bending energy of the clamps' curvatures, each over its edge node's area (half a row)."""
        cxx, cyy = self._clamp_curvatures(clamped)
        a = sp.diags(self.area_m2.ravel())
        return (self.sheet.d_nm * (cxx.T @ a @ cxx + cyy.T @ a @ cyy)).tocsr()

    # -- solutions -------------------------------------------------------------------------------------
    def static(
        self,
        resting: np.ndarray | None = None,
        clamped: tuple[str, ...] = (),
        accel_m_s2: float = G_M_S2,
        membrane: bool = True,
        held: np.ndarray | None = None,
        load_n: np.ndarray | None = None,
    ) -> Static:
        """The sheet at rest under ``accel_m_s2`` of downward acceleration (its weight: g).

        ``resting``: an (nx, ny) mask of the supports the sheet lies on, which only push and let it slide in its
        plane (pins, pads); ``clamped``: edges held level and in place (:meth:`edge` names them); ``held``: an
        (nx, ny) mask of nodes held in place (a band of them two deep clamps any outline), for the checks against
        theory. ``membrane``: with the mid-plane's stretching (:mod:`glasstwin.bending.membrane`), else linear
        plate theory. ``load_n``: (nx, ny) forces on the nodes beyond the weight (N, up positive): a point load.
        """
        shape, n = (self.nx, self.ny), self.nx * self.ny
        rest = (np.zeros(shape, dtype=bool) if resting is None else resting).ravel().copy()
        hold = np.zeros(shape, dtype=bool) if held is None else held.copy()
        for side in clamped:
            hold |= self.edge(side)
        hold = hold.ravel()
        kb = (self.K + self._clamp_stiffness(clamped)).tocsr()
        f = -self.sheet.mass_per_area_kg_m2 * accel_m_s2 * self.area_m2.ravel()
        if load_n is not None:
            f = f + np.asarray(load_n, dtype=float).ravel()
        scale = np.abs(f).sum()
        q = np.zeros(3 * n)
        while True:
            fixed = rest | hold
            if fixed.all():
                raise ValueError("every node of the sheet is supported")
            q = self._equilibrium(kb, f, fixed, self._in_plane_held(fixed, hold), q, membrane)
            reaction = self._internal_force(kb, q, membrane)[2 * n :] - f  # the supports' force on the sheet
            pulling = rest & ~hold & (reaction < -1e-9 * scale)
            if not pulling.any():
                break
            # A support may only push: let go the one pulling hardest (others may push once it is gone).
            rest[np.flatnonzero(pulling)[np.argmin(reaction[pulling])]] = False
        reaction = np.where(fixed, reaction, 0.0)
        w = q[2 * n :]
        return Static(
            w.reshape(shape),
            self.surface_stress_pa(q, clamped, membrane),
            fixed.reshape(shape),
            reaction.reshape(shape),
            q,
            tuple(clamped),
            membrane,
            hold.reshape(shape),
        )

    def _internal_force(self, kb: sp.csr_matrix, q: np.ndarray, membrane: bool) -> np.ndarray:
        n = self.nx * self.ny
        g = np.zeros(3 * n)
        g[2 * n :] = kb @ q[2 * n :]
        if membrane:
            g += mem.gradient(self.ops, mem.state(self.ops, q, self.c_n_m, self.sheet.poisson))
        return g

    def _tangent(self, kb: sp.csr_matrix, q: np.ndarray, membrane: bool) -> sp.csr_matrix:
        n = self.nx * self.ny
        h = sp.block_diag([sp.csr_matrix((n, n)), sp.csr_matrix((n, n)), kb]).tocsr()
        if membrane:
            h = h + mem.hessian(self.ops, mem.state(self.ops, q, self.c_n_m, self.sheet.poisson), self.c_n_m, self.sheet.poisson)
        return h

    def _in_plane_held(self, fixed: np.ndarray, hold: np.ndarray) -> np.ndarray:
        """(2 N,) the in-plane unknowns held: all of a clamped edge's; elsewhere only enough to stop the sheet
        sliding or turning as a whole (u and v at one support, u at the support farthest from it).

        A sheet slides on pins and pads: the friction a pin can give (its share of the weight times the
        friction coefficient, about 2 N for a 1 m sheet on four pins) is a thousandth of the membrane forces
        that holding it there would take, so supports carry the weight and let the sheet draw in.
        """
        n = self.nx * self.ny
        held = np.concatenate([hold, hold])
        if hold.any():
            return held
        supports = np.flatnonzero(fixed)
        xy = np.stack(np.meshgrid(self.x_m, self.y_m, indexing="ij"), axis=-1).reshape(n, 2)
        first = supports[np.argmin(np.linalg.norm(xy[supports], axis=1))]
        far = supports[np.argmax(np.linalg.norm(xy[supports] - xy[first], axis=1))]
        held[[first, n + first]] = True
        held[far if abs(xy[far, 1] - xy[first, 1]) > abs(xy[far, 0] - xy[first, 0]) else n + far] = True
        return held

    def _equilibrium(
        self, kb: sp.csr_matrix, f: np.ndarray, fixed: np.ndarray, plane_held: np.ndarray, q0: np.ndarray, membrane: bool
    ) -> np.ndarray:
        """The rest under the load ``f``: one solve where the sheet does not stretch; with stretching, Newton's
        method (the fixed nodes put back on their supports).

        A thin sheet on a few supports has more than one rest: a dish, which must stretch, and near-cylinders
        that mostly bend (a sheet on four pins droops across one pair of them, as a strip would). Newton's method
        keeps to the branch it starts on, so a first solve starts from a cylinder along each axis (the linear
        rest of a sheet that cannot curve the other way) and keeps the rest of least energy, and from the flat
        sheet under a load raised in steps only where neither converges; a solve after a support was let go
        starts from the rest before it. (Starting from the linear rest instead finds rests of higher energy on
        the stages of gen85.yaml and gen105.yaml, and more slowly.)
        """
        n = self.nx * self.ny
        free = np.concatenate([~plane_held if membrane else np.zeros(2 * n, bool), ~fixed])
        q = np.where(free, q0, 0.0)
        if not membrane:
            return self._linear(kb, f, free, q)
        if np.any(q):
            starts = [q]
        else:
            d_a = self.sheet.d_nm * sp.diags(self.area_m2.ravel())
            stiff_x = (kb + CYLINDER_STIFFENING * self.dxx.T @ d_a @ self.dxx).tocsr()  # bends along y only
            stiff_y = (kb + CYLINDER_STIFFENING * self.dyy.T @ d_a @ self.dyy).tocsr()  # bends along x only
            starts = [self._linear(stiff_x, f, free, q), self._linear(stiff_y, f, free, q)]
        rests = [r for r in (self._newton(kb, f, free, s, 1) for s in starts) if r is not None]
        if not rests:  # from the flat sheet, the load raised in steps
            rests = [r for r in (self._newton(kb, f, free, q, parts) for parts in (4, 16)) if r is not None][:1]
        if not rests:
            raise ArithmeticError(f"the sheet found no rest in {MAX_NEWTON} Newton steps (grid {self.nx} x {self.ny})")
        return min(rests, key=lambda r: self._energy_j(kb, f, r))

    def _energy_j(self, kb: sp.csr_matrix, f: np.ndarray, q: np.ndarray) -> float:
        """The total potential energy with stretching: bending plus membrane minus the work of the load."""
        w = q[2 * self.nx * self.ny :]
        return 0.5 * float(w @ (kb @ w)) - float(f @ w) + mem.state(self.ops, q, self.c_n_m, self.sheet.poisson).energy_j

    def _linear(self, kb: sp.csr_matrix, f: np.ndarray, free: np.ndarray, q: np.ndarray) -> np.ndarray:
        n = self.nx * self.ny
        fw = free[2 * n :]
        out = q.copy()
        out[2 * n :][fw] = spla.spsolve(kb[fw][:, fw].tocsc(), f[fw])
        return out

    def _relax_in_plane(self, kb: sp.csr_matrix, q: np.ndarray, free: np.ndarray) -> np.ndarray:
        """``q`` with the in-plane displacements at their rest for its deflection: the strains are linear in
        ``u`` and ``v`` with coefficients that do not depend on the shape, so one solve with one factorisation
        (kept per set of held unknowns) finds it."""
        n = self.nx * self.ny
        plane = free[: 2 * n]
        if not plane.any():
            return q
        key = plane.tobytes()
        if key not in self._plane_lu:
            h = mem.hessian(
                self.ops, mem.state(self.ops, np.zeros(3 * n), self.c_n_m, self.sheet.poisson), self.c_n_m, self.sheet.poisson
            )
            self._plane_lu[key] = spla.splu(h[: 2 * n, : 2 * n][plane][:, plane].tocsc())
        g = mem.gradient(self.ops, mem.state(self.ops, q, self.c_n_m, self.sheet.poisson))[: 2 * n]
        out = q.copy()
        out[: 2 * n][plane] -= self._plane_lu[key].solve(g[plane])
        return out

    def _newton(self, kb: sp.csr_matrix, f: np.ndarray, free: np.ndarray, q: np.ndarray, parts: int) -> np.ndarray | None:
        """Newton's method under the load raised in ``parts`` equal steps, each trial's in-plane displacements
        relaxed and its step shortened until the energy falls; None where a load step does not converge."""
        n = self.nx * self.ny
        tol = 1e-8 * max(np.abs(f).sum(), 1e-30)
        q = self._relax_in_plane(kb, q, free)
        for part in range(1, parts + 1):
            fp = f * part / parts
            load = np.concatenate([np.zeros(2 * n), fp])
            for _ in range(MAX_NEWTON):
                g = self._internal_force(kb, q, True) - load
                if np.abs(g[free]).max() < tol:
                    break
                step = np.zeros(3 * n)
                step[free] = spla.spsolve(self._tangent(kb, q, True)[free][:, free].tocsc(), -g[free])
                e0, alpha = self._energy_j(kb, fp, q), 1.0
                while True:
                    trial = self._relax_in_plane(kb, q + alpha * step, free)
                    if self._energy_j(kb, fp, trial) <= e0 or alpha < 1e-4:
                        break
                    alpha /= 4
                if not np.isfinite(trial).all():
                    return None
                q = trial
            else:
                return None
        return q

    def surface_stress_pa(self, q: np.ndarray, clamped: tuple[str, ...] = (), membrane: bool = True) -> np.ndarray:
        """(nx, ny) the largest principal stress at either surface: the membrane force over the thickness plus or
        minus the bending stress 6 M / t^2 (at a clamped edge the curvature across it comes from the mirrored node:
        2 w_1 / h^2)."""
        s, n = self.sheet, self.nx * self.ny
        w = q[2 * n :]
        cxx, cyy = self._clamp_curvatures(clamped)
        wxx = ((self.dxx + cxx) @ w).reshape(self.nx, self.ny)
        wyy = ((self.dyy + cyy) @ w).reshape(self.nx, self.ny)
        wxy = self._cells_to_nodes((self.dxy @ w).reshape(self.nx - 1, self.ny - 1))
        mx = -s.d_nm * (wxx + s.poisson * wyy)
        my = -s.d_nm * (wyy + s.poisson * wxx)
        mxy = -s.d_nm * (1.0 - s.poisson) * wxy
        if membrane:
            ms = mem.state(self.ops, q, self.c_n_m, s.poisson)
            cells = (self.nx - 1, self.ny - 1)
            per_cell = lambda v: np.bincount(self.ops.cells, v, minlength=cells[0] * cells[1]).reshape(cells) / 4  # noqa: E731
            nxx, nyy, nxy = (self._cells_to_nodes(per_cell(v)) for v in (ms.n_xx, ms.n_yy, ms.n_xy))
        else:
            nxx = nyy = nxy = np.zeros_like(mx)
        out = np.zeros_like(mx)
        for sign in (1.0, -1.0):  # the bottom and the top surface
            sx = nxx / s.thickness_m + sign * 6.0 * mx / s.thickness_m**2
            sy = nyy / s.thickness_m + sign * 6.0 * my / s.thickness_m**2
            sxy = nxy / s.thickness_m + sign * 6.0 * mxy / s.thickness_m**2
            centre, radius = (sx + sy) / 2, np.sqrt(((sx - sy) / 2) ** 2 + sxy**2)
            out = np.maximum(out, np.maximum(np.abs(centre + radius), np.abs(centre - radius)))
        return out

    def _cells_to_nodes(self, cells: np.ndarray) -> np.ndarray:
        """(nx, ny) each node's mean of the (up to four) cells around it."""
        padded = np.zeros((self.nx + 1, self.ny + 1))
        padded[1:-1, 1:-1] = cells
        count = np.zeros_like(padded)
        count[1:-1, 1:-1] = 1.0
        around = lambda a: a[:-1, :-1] + a[1:, :-1] + a[:-1, 1:] + a[1:, 1:]  # noqa: E731
        return around(padded) / np.maximum(around(count), 1.0)

    def linearised(self, rest: Static) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
        """The sheet about its rest: the tangent stiffness (3 N x 3 N: u, v, w), the unknowns free to move there
        (3 N,) and the supports that carry it (N,), held both ways (a sheet that rings about its rest stays on them).
        :mod:`glasstwin.bending.about_rest` finds its modes and its response to a point load from these."""
        n = self.nx * self.ny
        kb = (self.K + self._clamp_stiffness(rest.clamped)).tocsr()
        h = self._tangent(kb, rest.q, rest.membrane)
        fixed = rest.supported.ravel()
        hold = np.zeros(n, dtype=bool) if rest.held is None else rest.held.ravel()
        plane = ~self._in_plane_held(fixed, hold) if rest.membrane else np.zeros(2 * n, dtype=bool)
        return h, np.concatenate([plane, ~fixed]), fixed & ~hold
