"""The bending model (glasstwin.bending.plate) and its reference (the MuJoCo flex of glasstwin.bending.reference)
checked against Kirchhoff plate theory: sag, stress and frequency of an overhang and of a clamped span, and how
sag scales with thickness and modulus."""

import numpy as np
import pytest

from glasstwin.bending import theory as th
from glasstwin.bending.about_rest import modes, modes_and_reactions
from glasstwin.bending.plate import PlateGrid, Sheet
from glasstwin.bending.reference import run_flex

E_PA, NU, RHO = 73.6e9, 0.23, 2380.0  # an alkali-free display glass


def _sheet(width_m: float, length_m: float, thickness_m: float = 0.5e-3, e_pa: float = E_PA) -> Sheet:
    return Sheet(width_m, length_m, thickness_m, e_pa, NU, RHO)


def _even(sheet: Sheet, nx: int, ny: int) -> tuple[Sheet, np.ndarray, np.ndarray]:
    """The sheet and an even grid of nx x ny nodes over it."""
    return sheet, np.linspace(-sheet.width_m / 2, sheet.width_m / 2, nx), np.linspace(-sheet.length_m / 2, sheet.length_m / 2, ny)


def _strip_theory(length_m: float, thickness_m: float = 0.5e-3, e_pa: float = E_PA) -> tuple[float, float, float]:
    """(tip sag m, root stress Pa, first frequency Hz) of an overhang in cylindrical bending."""
    q, d = th.self_weight_pa(RHO, thickness_m), th.bending_stiffness_nm(e_pa, thickness_m, NU)
    sag = th.cantilever_sag_m(q, length_m, d)
    stress = th.cantilever_root_stress_pa(q, length_m, thickness_m)
    return sag, stress, th.cantilever_first_frequency_hz(length_m, d, RHO, thickness_m)


def test_the_worked_numbers_of_the_reference_sheet():
    """The theory module gives the figures of glass-physics.md (0.5 mm, 300 mm overhang: 14.6 mm, 12.6 MPa, 5.1 Hz)."""
    sag, stress, f1 = _strip_theory(0.3)
    assert sag == pytest.approx(14.6e-3, rel=0.01)
    assert stress == pytest.approx(12.6e6, rel=0.01)
    assert f1 == pytest.approx(5.1, rel=0.01)
    assert th.bending_stiffness_nm(E_PA, 0.5e-3, NU) == pytest.approx(0.809, rel=0.001)
    assert th.flaw_strength_pa(0.7e6, 20e-6) == pytest.approx(79e6, rel=0.01)


def test_an_overhang_on_the_model_sags_rings_and_is_stressed_as_theory_says():
    """A 1 m wide sheet clamped along one edge with 300 mm free: its middle is a strip in cylindrical bending."""
    grid = PlateGrid(_sheet(1.0, 0.3), 21, 25)
    rest = grid.static(clamped=("y0",))
    f1, _ = modes(grid, rest, k=1)
    sag, stress, freq = _strip_theory(0.3)
    mid = grid.nx // 2
    assert -rest.w_m[mid, -1] == pytest.approx(sag, rel=0.10)
    assert rest.stress_pa[mid].max() == pytest.approx(stress, rel=0.10)
    assert f1[0] == pytest.approx(freq, rel=0.10)


def test_two_builds_of_the_modes_agree_bit_for_bit_with_a_sign_convention():
    """A fixed start vector and each mode's first deflection above half its largest made positive: a mode and its
    negative are the same mode, and without the convention two builds (and so two caches) differed in sign."""
    grid = PlateGrid(_sheet(1.0, 0.3), 15, 13)
    rest = grid.static(clamped=("y0",))
    first, again = modes_and_reactions(grid, rest, k=3), modes_and_reactions(grid, rest, k=3)
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a, b)
    for shape in first[1]:
        flat = shape.ravel()
        assert flat[np.argmax(np.abs(flat) > 0.5 * np.abs(flat).max())] > 0


def test_a_clamped_span_on_the_model_sags_as_theory_says():
    """150 mm between clamps: the sag (0.02 mm) stays far below the thickness, where plate theory holds."""
    grid = PlateGrid(_sheet(0.5, 0.15), 11, 25)
    rest = grid.static(clamped=("y0", "y1"))
    q, d = th.self_weight_pa(RHO, 0.5e-3), th.bending_stiffness_nm(E_PA, 0.5e-3, NU)
    mid = grid.nx // 2
    assert -rest.w_m[mid, grid.ny // 2] == pytest.approx(th.clamped_span_sag_m(q, 0.15, d), rel=0.10)
    assert rest.stress_pa[mid].max() == pytest.approx(th.clamped_span_end_stress_pa(q, 0.15, 0.5e-3), rel=0.10)


def test_a_clamped_span_that_sags_past_its_thickness_stretches_and_sags_less():
    """500 mm between clamps: linear theory says 2.35 mm, five times the thickness; the clamps hold the sheet in
    its plane, so it must stretch to sag and the membrane carries much of the load. Linear plate theory stays
    the model's limit without stretching."""
    grid = PlateGrid(_sheet(1.0, 0.5), 21, 25)
    q, d = th.self_weight_pa(RHO, 0.5e-3), th.bending_stiffness_nm(E_PA, 0.5e-3, NU)
    linear = -grid.static(clamped=("y0", "y1"), membrane=False).w_m[grid.nx // 2, grid.ny // 2]
    stretched = -grid.static(clamped=("y0", "y1")).w_m[grid.nx // 2, grid.ny // 2]
    assert linear == pytest.approx(th.clamped_span_sag_m(q, 0.5, d), rel=0.10)
    assert stretched < 0.5 * linear


def test_a_span_resting_on_two_lines_sags_as_a_simply_supported_one():
    grid = PlateGrid(_sheet(1.0, 0.5), 21, 25)
    rest = grid.static(resting=grid.edge("y0") | grid.edge("y1"))
    q, d = th.self_weight_pa(RHO, 0.5e-3), th.bending_stiffness_nm(E_PA, 0.5e-3, NU)
    assert -rest.w_m[grid.nx // 2, grid.ny // 2] == pytest.approx(th.simple_span_sag_m(q, 0.5, d), rel=0.10)
    assert (rest.reaction_n[rest.supported] > 0).all()  # every support pushes
    assert rest.reaction_n.sum() == pytest.approx(RHO * 0.5e-3 * 0.5 * 9.81, rel=1e-6)  # they carry its weight


def test_a_sheet_lifts_off_a_support_that_would_have_to_pull_it_down():
    """Lines across a 1 m sheet at y = -0.5, -0.25 and +0.5 m: as a continuous beam the end support at -0.5 would
    pull (its reaction is -0.09 q per width), so the sheet leaves it; its end then rises above it."""
    grid = PlateGrid(_sheet(0.2, 1.0), 3, 41)
    end, near, far = (grid.lines_along_y(list(grid.x_m), y, y) for y in (-0.5, -0.25, 0.5))
    rest = grid.static(resting=end | near | far)
    assert not rest.supported[end].any()
    assert rest.supported[near].all() and rest.supported[far].all()
    assert (rest.reaction_n[rest.supported] > 0).all()
    assert (rest.w_m[end] > 0).all()


@pytest.mark.parametrize("what", ["thickness", "modulus"])
def test_sag_scales_as_one_over_thickness_squared_and_one_over_modulus(what):
    base = PlateGrid(_sheet(1.0, 0.3), 11, 17).static(clamped=("y0",)).max_sag_m
    if what == "thickness":
        other = PlateGrid(_sheet(1.0, 0.3, thickness_m=0.7e-3), 11, 17).static(clamped=("y0",)).max_sag_m
        assert other / base == pytest.approx((0.5 / 0.7) ** 2, rel=0.05)
    else:
        other = PlateGrid(_sheet(1.0, 0.3, e_pa=2 * E_PA), 11, 17).static(clamped=("y0",)).max_sag_m
        assert other / base == pytest.approx(0.5, rel=0.05)


def test_the_flex_reference_overhang_sags_and_rings_as_theory_says():
    """The reference: a 100 mm strip on 5 x 31 vertices, its first two rows pinned (the clamp acts at the second)."""
    nx, ny, length = 5, 31, 0.3
    pinned = np.zeros((nx, ny), dtype=bool)
    pinned[:, :2] = True
    run = run_flex(*_even(_sheet(0.1, length), nx, ny), pinned, seconds=2.5)
    sag, _, freq = _strip_theory(length - length / (ny - 1))
    assert run.sag_m[nx // 2, -1] == pytest.approx(sag, rel=0.10)
    assert run.frequency_hz(nx // 2, ny - 1) == pytest.approx(freq, rel=0.10)


def test_the_flex_reference_without_the_modulus_correction_is_too_soft(monkeypatch):
    """Why the bending flex scales Young's modulus: on a strip three vertices wide MuJoCo's shell with the bare
    modulus sags 1.7 x theory (it approaches theory as the vertices across grow: 1.11 x on 21 x 31)."""
    import glasstwin.bending.reference as ref

    monkeypatch.setattr(ref, "modulus_correction", lambda nu: 1.0)
    nx, ny, length = 3, 16, 0.3
    pinned = np.zeros((nx, ny), dtype=bool)
    pinned[:, :2] = True
    run = ref.run_flex(*_even(_sheet(0.1, length), nx, ny), pinned, seconds=2.0, damping=0.02)
    sag, _, _ = _strip_theory(length - length / (ny - 1))
    assert run.sag_m[nx // 2, -1] / sag > 1.5


def test_a_clamped_circle_stretches_as_ways_large_deflection_relation_says():
    """A plate clamped on a circle of radius a, with its edge held in place, sags past its thickness: Way's relation
    (Timoshenko and Woinowsky-Krieger, large deflections of clamped circular plates, nu = 0.3) is
    w/t + 0.488 (w/t)^3 = q a^4 / (64 D t). Both figures are taken over the linear ones of the same grid, which
    cancels the staircase outline of a circle on a square grid (+15 % on the linear sag). The model comes out
    the stiffer, by 17 % on this grid (14 % on 49 x 49 nodes)."""
    sheet = Sheet(0.24, 0.24, 0.5e-3, E_PA, 0.3, RHO)
    grid = PlateGrid(sheet, 33, 33)
    x, y = np.meshgrid(grid.x_m, grid.y_m, indexing="ij")
    held = np.hypot(x, y) >= 0.1
    centre = (grid.nx // 2, grid.ny // 2)
    accel = 200 * 9.81  # a load that bends it to about 2.3 t
    linear = -grid.static(held=held, accel_m_s2=accel, membrane=False).w_m[centre]
    stretched = -grid.static(held=held, accel_m_s2=accel).w_m[centre]
    rhs = RHO * 0.5e-3 * accel * 0.1**4 / (64 * th.bending_stiffness_nm(E_PA, 0.5e-3, 0.3) * 0.5e-3)
    way = max(r.real for r in np.roots([0.488, 0.0, 1.0, -rhs]) if abs(r.imag) < 1e-9)
    assert stretched / linear == pytest.approx(way / rhs, rel=0.20)
    assert stretched / linear < 0.35  # far from linear: the membrane carries most of the load


def test_a_sheet_on_four_pins_drapes_across_one_pair_and_stays_straight_the_other_way():
    """A 1 m, 0.5 mm sheet on four pins (the paper's stage): it drapes like a strip across one pair (plate theory
    for a 760 mm simple span: 63 mm) instead of stretching into a dish, and is nearly straight the other way."""
    grid = PlateGrid(_sheet(1.0, 1.0), 21, 21)
    pins = grid.points([(sx * 0.4, sy * 0.4) for sx in (-1, 1) for sy in (-1, 1)])
    rest = grid.static(resting=pins)
    sag = -rest.w_m
    q, d = th.self_weight_pa(RHO, 0.5e-3), th.bending_stiffness_nm(E_PA, 0.5e-3, NU)
    assert sag.max() == pytest.approx(th.simple_span_sag_m(q, 0.8, d), rel=0.25)
    along_x, along_y = np.ptp(sag[:, grid.ny // 2]), np.ptp(sag[grid.nx // 2, :])
    assert min(along_x, along_y) < 0.25 * max(along_x, along_y)  # a cylinder, not a dish


@pytest.mark.slow
def test_the_model_and_the_flex_reference_agree_on_four_pins():
    """The same 1 m sheet on four pins as a flex (21 x 21 vertices, 4 s): both drape, within 10 %."""
    grid = PlateGrid(_sheet(1.0, 1.0), 21, 21)
    pins = grid.points([(sx * 0.4, sy * 0.4) for sx in (-1, 1) for sy in (-1, 1)])
    rest = grid.static(resting=pins)
    flex = run_flex(grid.sheet, grid.x_m, grid.y_m, resting=rest.supported, seconds=4.0, damping=0.01)
    assert rest.max_sag_m == pytest.approx(float(flex.sag_m.max()), rel=0.10)


def test_the_stretching_flex_reference_stretches_as_ways_relation_says():
    """The flex that stretches (elastic2d="both", glass's own E, nu and t) on the clamped circle of Way's relation,
    loaded to sag 2.35 thicknesses (200 g; nu 0.3 as in Way's coefficient): within 10 % of Way's deflection."""
    nu, t = 0.3, 0.5e-3
    sheet = Sheet(0.24, 0.24, t, E_PA, nu, RHO)
    grid = PlateGrid(sheet, 33, 33)
    xx, yy = np.meshgrid(grid.x_m, grid.y_m, indexing="ij")
    held = np.hypot(xx, yy) >= 0.1
    accel = 200 * th.G_M_S2
    rhs = RHO * t * accel * 0.1**4 / (64 * th.bending_stiffness_nm(E_PA, t, nu) * t)
    way_m = t * max(r.real for r in np.roots([0.488, 0.0, 1.0, -rhs]) if abs(r.imag) < 1e-9)
    flex = run_flex(sheet, grid.x_m, grid.y_m, held, seconds=0.6, damping=0.01, stretch=True, gravity_m_s2=accel)
    assert float(flex.sag_m[16, 16]) == pytest.approx(way_m, rel=0.10)


def test_the_model_and_the_stretching_flex_agree_on_the_gen85_fork_and_stage():
    """On the 30 pads of the Gen 8.5 fork and its 5 x 5 pins the sheet sags 20 to 25 thicknesses between supports:
    the model's largest sag within 10 % of the stretching flex's on one even 23 x 27 grid (docs/physics.md)."""
    from glasstwin.bending.on_supports import reference_check, sheet_of, supports_of
    from glasstwin.scene.loading import load_recipe
    from tests.conftest import ROOT

    recipe = load_recipe(ROOT / "layouts/gen85.yaml")
    for name, places in supports_of(recipe).items():
        check = reference_check(sheet_of(recipe), places, 23, 27)
        assert check["model_over_reference"] == pytest.approx(1.0, abs=0.10), name
        assert check["rms_difference_mm"] < 0.1 * check["max_sag_mm"], name
