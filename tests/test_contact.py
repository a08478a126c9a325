"""The contact stress at a point support (glasstwin.bending.contact): the grid's reach against plate theory, its
convergence on the supports of gen85.yaml, the supports' reactions in the modes, and a break by it in a run."""

import numpy as np
import pytest

from glasstwin.bending.contact import GRID_REACH, local_stress_pa_per_n, rest_contact_stress_pa
from glasstwin.bending.modal import cached_bending_model
from glasstwin.bending.on_supports import grid_for, sag_report, sheet_of, supports_of
from glasstwin.bending.plate import PlateGrid, Sheet
from glasstwin.bending.theory import clamped_disc_centre_stress_pa, equivalent_radius_m
from glasstwin.scene.geometry import PAD_RADIUS_M
from glasstwin.scene.loading import load_recipe
from tests.test_ringing import accounted, bend, run

GLASS = Sheet(1.0, 1.0, 0.5e-3, 73.6e9, 0.23, 2380.0)


@pytest.mark.parametrize("nodes", [21, 41, 81])
def test_a_point_load_on_a_clamped_disc_gives_timoshenkos_stress_at_any_spacing(nodes):
    """A newton at the centre of a clamped disc of 400 mm radius (a band of held nodes): the grid's stress there
    plus the local term is Timoshenko's ``3 F (1 + nu) / (2 pi t^2) ln(a / r0)`` within 3 %, on grids of 50 to
    12.5 mm, where the grid's stress alone grows by 40 %."""
    grid = PlateGrid(GLASS, nodes, nodes)
    xx, yy = np.meshgrid(grid.x_m, grid.y_m, indexing="ij")
    load = np.zeros((nodes, nodes))
    c = nodes // 2
    load[c, c] = 1.0
    rest = grid.static(accel_m_s2=0.0, membrane=False, held=np.hypot(xx, yy) >= 0.4, load_n=load)
    ours = rest.stress_pa[c, c] + local_stress_pa_per_n(grid, c, c, PAD_RADIUS_M)
    theory = clamped_disc_centre_stress_pa(1.0, 0.4, PAD_RADIUS_M, GLASS.thickness_m, GLASS.poisson)
    assert ours == pytest.approx(theory, rel=0.03)


def test_the_thick_plate_radius_is_timoshenkos():
    assert equivalent_radius_m(0.01, 0.5e-3) == 0.01  # a pad wider than 1.724 thicknesses: its own radius
    assert equivalent_radius_m(0.0, 0.5e-3) == pytest.approx(0.325 * 0.5e-3)  # a point: 0.325 t
    assert GRID_REACH == pytest.approx(0.31)


@pytest.fixture(scope="module")
def gen85():
    return load_recipe("layouts/gen85.yaml")


def test_the_contact_stress_on_the_gen85_fork_converges_where_the_grids_does_not(gen85):
    """Linear plate theory on the fork's 30 pads: the largest contact stress moves under 3 % from 100 to 50 mm
    spacing; the grid's own stress at the pads grows by over 25 % (a point load's stress is unbounded)."""
    sheet, places = sheet_of(gen85), supports_of(gen85)["fork"]
    contact, at_pads = [], []
    for spacing_mm in (100, 65, 50):
        grid = grid_for(sheet, places, spacing_mm)
        rest = grid.static(resting=grid.points(places), membrane=False)
        contact.append(rest_contact_stress_pa(grid, rest.stress_pa, rest.supported, rest.reaction_n, PAD_RADIUS_M))
        at_pads.append(float(rest.stress_pa[rest.supported].max()))
    assert max(contact) / min(contact) < 1.03
    assert at_pads[-1] / at_pads[0] > 1.25


def test_the_supports_reactions_carry_the_weight_and_each_modes_inertia(gen85):
    """At rest the pads carry the sheet's weight; per unit coordinate of a mode they carry ``-omega^2 sum m phi``."""
    fork = cached_bending_model(gen85).fork
    g = gen85.glass
    weight_n = g.density_kg_m3 * g.thickness_mm * 1e-3 * g.size_mm[0] * g.size_mm[1] * 1e-6 * 9.81
    assert sum(fork.rest_reaction_n) == pytest.approx(weight_n, rel=1e-6)
    per_mode = np.asarray(fork.mode_reaction_n).sum(axis=1)
    np.testing.assert_allclose(per_mode, -(fork.omega**2) * fork.gamma, rtol=1e-6)
    assert len(fork.support_ij) == 30


def test_the_run_and_glasstwin_sag_report_the_same_contact_stress(gen85):
    """At rest (no ringing) the run's contact stress on the fork is the one `glasstwin sag` prints."""
    model = cached_bending_model(gen85)
    report = {row["support"]: row for row in sag_report(gen85)["supports"]}
    stress, (x, y), force = model.fork.contact_stress(np.zeros(6))
    assert 1e-6 * stress == pytest.approx(report["fork"]["contact_stress_mpa"], rel=1e-9)
    at = [(model.fork.x_m[i], model.fork.y_m[j]) for i, j in model.fork.support_ij].index((x, y))
    assert force == pytest.approx(model.fork.rest_reaction_n[at], rel=1e-9)  # the force at that pad
    ringing = np.full(6, 1e-3)  # any ringing raises the bound on each support's force
    assert model.fork.contact_stress(ringing)[0] > stress
    assert np.all(model.fork.support_forces_n(ringing) >= np.asarray(model.fork.rest_reaction_n))


def test_a_sheet_weaker_than_its_contact_stress_breaks_at_a_support_and_the_event_says_where():
    """A Gen 4.5 sheet on three tines of three pads whose strength lies under the contact stress a get's hand-over
    gives on the fork's pads, yet over its bending stress there (15.7 and 14.1 MPa), breaks by contact stress
    (cause support) at a pad, with its force."""
    robot = ", tines: 3, pads_per_tine: 3"
    model = cached_bending_model(bend(robot=robot))
    fork, q = model.fork, np.abs(np.asarray(model.get[0].q))
    contact, bending = fork.contact_stress(q)[0], fork.stress(q)[0]
    assert contact > bending > fork.contact_stress(np.zeros(6))[0]
    strength = 1e-6 * (contact + bending) / 2
    res = run(bend(glass=f", strength_mpa: {strength:.3f}", robot=robot), hours=0.02)
    k, events = res["kpis"], res["events"]
    (first, *_) = [e for e in events if e["event"] == "broken"]
    assert first["cause"] == "support" and first["stress_mpa"] > strength and first["force_n"] > 0
    pads = {(round(1e3 * fork.x_m[i]), round(1e3 * fork.y_m[j])) for i, j in fork.support_ij}
    assert tuple(first["where_mm"]) in pads
    assert k["broken_support"] >= 1 and accounted(k)
    assert k["max_contact_stress_mpa"] >= first["stress_mpa"]
