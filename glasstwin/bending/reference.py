"""The reference a bending model is checked against: the same sheet as a MuJoCo flex shell, right and slow.

A ``flexcomp`` through the plate model's own nodes (``dim="2"``) with the sheet's mass, thickness and Poisson's
ratio, in one of two forms (docs/physics.md gives the measurements):

* the bending flex (``elastic2d="bend"``, inextensible edges held by soft equality constraints): for sheets that
  bend without having to stretch. On a strip a few vertices wide MuJoCo's shell with the bare modulus is too
  soft (1.78 x theory on 5 x 31 vertices, 1.11 x on 21 x 31), so Young's modulus is scaled by 4 / (3 (1 - nu))
  (:func:`modulus_correction`), which brings the 5 x 31 strip to 1.03 x: a fit to that mesh;
* the stretching flex (``stretch=True``: ``elastic2d="both"`` with glass's own E, nu and t): its membrane
  stiffness is E t / (1 - nu^2), so it is the reference for a sheet that sags past its thickness between point
  supports; its bending is not Kirchhoff's (too stiff in twist), so it does not check bending.

A support the sheet rests on holds a vertex at its height and lets it slide (held both ways vertically: a sheet
resting under its weight pushes on all of them, which the plate model's reactions confirm); a clamp is two
rows of pinned vertices, acting at the second. The sheet never touches anything else (no contacts), so this
runs in tests, in ``glasstwin sag --reference`` and in ``bench/``, never in a cell: a Gen 8.5 sheet alone runs
about 9 CPU s per simulated second (stretching flex), against some 70 simulated seconds per CPU second for the
whole cell.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from glasstwin.bending.plate import Sheet
from glasstwin.bending.theory import G_M_S2

TIMESTEP_S = 0.002  # the flex's explicit bending needs a small step (docs/physics.md)
STRETCH_TIMESTEP_S = 0.005  # the stretching flex settles the same at 2 and 5 ms


def modulus_correction(poisson: float) -> float:
    """The factor on Young's modulus of the bending flex, 4 / (3 (1 - nu)): fitted on a 5 x 31 strip (module docstring)."""
    return 4.0 / (3.0 * (1.0 - poisson))


@dataclass(frozen=True)
class FlexRun:
    """A flex sheet's vertex heights over time (relative to where it started), sampled every step."""

    dz_m: np.ndarray  # (steps, nx, ny)
    timestep_s: float
    cpu_s: float
    # Steps at which MuJoCo's solve of the stiff sheet (its stiffness folded into the inertia) stopped short of its
    # tolerance (mjWARN_INERTIA): the stretching flex on a Gen 8.5 grid has them every step, at a relative residual
    # of about 1e-5, and still settles to a rest whose leftover force is a few thousandths of a vertex's weight.
    solver_warnings: int = 0

    @property
    def sag_m(self) -> np.ndarray:
        """(nx, ny) the sag at rest: the mean over the last 10 % of the run, down positive."""
        tail = max(1, len(self.dz_m) // 10)
        return -self.dz_m[-tail:].mean(axis=0)

    def frequency_hz(self, i: int, j: int) -> float:
        """The ringing frequency of vertex (i, j) from its upward zero crossings about its rest height."""
        x = self.dz_m[:, i, j] + self.sag_m[i, j]
        up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
        if len(up) < 3:
            return float("nan")
        return 1.0 / (float(np.diff(up).mean()) * self.timestep_s)


def flex_xml(
    sheet: Sheet,
    x_m: np.ndarray,
    y_m: np.ndarray,
    pinned: np.ndarray,
    damping: float,
    gravity_m_s2: float = G_M_S2,
    stretch: bool = False,
) -> str:
    """MJCF of the sheet as a flex through the grid nodes ``x_m`` x ``y_m`` (vertex i * ny + j at (x_i, y_j), as
    :class:`~glasstwin.bending.plate.PlateGrid` numbers its nodes), each cell two triangles split along the same
    diagonal as MuJoCo's own ``type="grid"`` (the discrete shell depends on its mesh: with alternating diagonals a
    1 m sheet on four pins sags 98 mm, with these 76 mm, as the plate model); ``pinned`` an (nx, ny) mask.

    ``stretch``: the sheet that stretches (:func:`run_flex`): ``elastic2d="both"`` with glass's own modulus, no
    edge constraints, Newton's solver to 1e-8."""
    nx, ny = len(x_m), len(y_m)
    points = " ".join(f"{x:.9g} {y:.9g} 0" for x in x_m for y in y_m)
    elements = []
    for i in range(nx - 1):
        for j in range(ny - 1):
            a, b, c, d = i * ny + j, i * ny + j + 1, (i + 1) * ny + j, (i + 1) * ny + j + 1
            elements += [a, c, d, a, d, b]
    mass = sheet.mass_per_area_kg_m2 * sheet.width_m * sheet.length_m
    young = sheet.youngs_modulus_pa * (1.0 if stretch else modulus_correction(sheet.poisson))
    ids = " ".join(str(int(k)) for k in np.flatnonzero(pinned.ravel()))
    solver = ' solver="Newton" tolerance="1e-8" iterations="100"' if stretch else ""
    return f"""<mujoco model="sheet">
  <option timestep="{STRETCH_TIMESTEP_S if stretch else TIMESTEP_S}" integrator="discrete"{solver}
          gravity="0 0 {-gravity_m_s2}"/>
  <worldbody>
    <flexcomp name="sheet" type="direct" dim="2" point="{points}" element="{" ".join(map(str, elements))}"
              mass="{mass}" radius="{sheet.thickness_m / 2}">
      <contact contype="0" conaffinity="0"/>
      {"" if stretch else '<edge equality="true"/>'}
      <elasticity young="{young}" poisson="{sheet.poisson}" thickness="{sheet.thickness_m}"
                  elastic2d="{"both" if stretch else "bend"}"
                  damping="{damping}"/>
      {f'<pin id="{ids}"/>' if ids else ""}
    </flexcomp>
  </worldbody>
</mujoco>"""


def run_flex(
    sheet: Sheet,
    x_m: np.ndarray,
    y_m: np.ndarray,
    pinned: np.ndarray | None = None,
    seconds: float = 2.0,
    damping: float = 0.002,
    resting: np.ndarray | None = None,
    stretch: bool = False,
    gravity_m_s2: float = G_M_S2,
) -> FlexRun:
    """Let the flat sheet settle under gravity and record every vertex's height for ``seconds``.

    ``stretch`` False: the bending flex (inextensible edges, the modulus corrected); True: the flex that also
    stretches (``elastic2d="both"``, glass's own E, nu and t: its membrane stiffness is E t / (1 - nu^2), its
    shear G t; docs/physics.md says what each is right for).

    ``pinned``: vertices held in place (a clamp is two rows of them); ``resting``: vertices held at their height
    only, free to slide in the plane (a pin or pad the sheet lies on: its friction is far too weak to hold the
    sheet's membrane forces, :meth:`glasstwin.bending.plate.PlateGrid.static`). Both (nx, ny) masks.
    """
    nx, ny = len(x_m), len(y_m)
    none = np.zeros((nx, ny), dtype=bool)
    pinned = none if pinned is None else pinned
    resting = none if resting is None else resting & ~pinned
    spec = mujoco.MjSpec.from_string(flex_xml(sheet, np.asarray(x_m), np.asarray(y_m), pinned, damping, gravity_m_s2, stretch))
    for k in np.flatnonzero(resting.ravel()):  # vertex k is body sheet_k with slides along x, y and z
        body = spec.body(f"sheet_{k}")
        for joint in list(body.joints):
            if abs(joint.axis[2]) > 0.5:
                spec.delete(joint)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    z0 = data.flexvert_xpos[:, 2].copy()
    dt = float(model.opt.timestep)
    steps = int(round(seconds / dt))
    out = np.empty((steps, nx * ny))
    start = time.process_time()
    for s in range(steps):
        mujoco.mj_step(model, data)
        out[s] = data.flexvert_xpos[:, 2] - z0
    if not np.isfinite(out).all():
        raise FloatingPointError("the flex reference diverged: use a smaller timestep or more damping")
    cpu_s = time.process_time() - start
    warned = int(data.warning[int(mujoco.mjtWarning.mjWARN_INERTIA)].number)
    return FlexRun(out.reshape(steps, nx, ny), dt, cpu_s, warned)
