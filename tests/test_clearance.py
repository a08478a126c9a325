"""Clearances around a moving sheet beyond the slot valve (tests/test_valve.py): a cassette's neighbours
(glasstwin.bending.cassette: the three gaps, the warning that names the field, the field's place, a carried sheet
that rings into the sheet above) and a chamber's walls."""

import pytest
from typer.testing import CliRunner

from glasstwin.bending.cassette import TINE_DEPTH_M, cassette_gaps, station_gaps
from glasstwin.bending.modal import cached_bending_model
from glasstwin.cli import app
from glasstwin.scene.geometry import LIFT_CLEARANCE_M, fork_tines_y_m
from glasstwin.scene.loading import load_recipe
from tests.conftest import ROOT, recipe_text
from tests.test_ringing import BEND, accounted, run

GEN85 = (ROOT / "layouts" / "gen85.yaml").read_text()


def with_cassette(text: str, pitch_mm: float, station: str = "LD") -> str:
    line = f"{{name: {station}, role: loader"
    assert line in text
    return text.replace(line, f"{line}, cassette_pitch_mm: {pitch_mm}")


@pytest.fixture(scope="module")
def gen85():
    r = load_recipe(ROOT / "layouts" / "gen85.yaml")
    return r, cached_bending_model(r)


def test_sheets_of_one_shape_leave_the_pitch_less_the_lift_and_the_thickness(gen85):
    """Two sheets of the same rest shape: the carried one's top lies the lift above the shape's place, so the gap
    above is the pitch less the lift and a thickness, the gap below the pitch plus the lift less a thickness."""
    r, model = gen85
    t, pitch = 0.5e-3, 0.05
    same = cassette_gaps(model.fork.shape, model.fork.shape, pitch, t, fork_tines_y_m(r))
    assert same.above_m == pytest.approx(pitch - LIFT_CLEARANCE_M - t)
    assert same.below_m == pytest.approx(pitch + LIFT_CLEARANCE_M - t)
    assert same.tines_m < pitch - LIFT_CLEARANCE_M - TINE_DEPTH_M  # the sheet below is no lower than its pins


def test_each_gap_grows_with_the_pitch_one_for_one(gen85):
    r, model = gen85
    a, b = (cassette_gaps(model.fork.shape, model.stage(0).shape, p, 0.5e-3, fork_tines_y_m(r)) for p in (0.03, 0.05))
    for name in ("above_m", "below_m", "tines_m"):
        assert getattr(b, name) - getattr(a, name) == pytest.approx(0.02)
    assert a.tightest()[0] == "tines"  # the empty fork's tines hang 21 mm under its pads


def test_validate_names_the_cassette_a_fork_does_not_fit(tmp_path):
    """gen85's loader as a cassette: at a 40 mm pitch the empty fork's tines meet the sheet below (a warning, exit
    0); at 60 mm all clears."""
    tight, loose = tmp_path / "tight.yaml", tmp_path / "loose.yaml"
    tight.write_text(with_cassette(GEN85, 40))
    loose.write_text(with_cassette(GEN85, 60))
    result = CliRunner().invoke(app, ["validate", str(tight)])
    assert result.exit_code == 0 and "chambers.LD.cassette_pitch_mm = 40" in result.output and "tines" in result.output
    result = CliRunner().invoke(app, ["validate", str(loose)])
    assert result.exit_code == 0 and "cassette_pitch_mm" not in result.output


def test_a_process_chamber_holds_no_cassette(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(GEN85.replace("{name: PC1, role: process", "{name: PC1, role: process, cassette_pitch_mm: 50"))
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2 and "cassette_pitch_mm" in result.output and "Traceback" not in result.output


def test_a_carried_sheet_that_rings_into_the_sheet_above_touches_it():
    """The Gen 4.5 sheet on a stiff lift, its loader a cassette whose gap above is 0.5 mm at rest: drawn out of the
    cassette while it still rings, it touches the sheet above (cassette_touch), and no glass is lost to it."""
    plain = BEND.format(glass="", pc1="", robot="")
    cassette = lambda pitch_mm: plain.replace(
        "{name: LD, role: loader}", f"{{name: LD, role: loader, cassette_pitch_mm: {pitch_mm:.4f}}}"
    )  # noqa: E731
    probe = recipe_text(cassette(50.0))
    (gaps,) = station_gaps(probe, cached_bending_model(probe)).values()
    text = cassette(50.0 - 1e3 * gaps.above_m + 0.5)
    res = run(recipe_text(text), hours=0.02)
    touches = [e for e in res["events"] if e["event"] == "cassette_touch"]
    assert touches and all(e["side"] == "above" and e["chamber"] == "LD" for e in touches)
    first = touches[0]
    assert first["gap_mm"] == pytest.approx(0.5, abs=0.01) and first["ringing_mm"] >= 0.5
    assert 0 < first["force_n"] < 1 and 0 < first["stress_mpa"] < 80 and 0 < first["neighbour_stress_mpa"] < 80
    assert res["kpis"]["cassette_touches"] == len(touches) and res["kpis"]["lost"] == 0 and accounted(res["kpis"])


def test_glasstwin_sag_gives_the_least_pitch_the_fork_fits(gen85):
    """At the least pitch `glasstwin sag` names, the tightest gap is nil."""
    from glasstwin.bending.on_supports import sag_report

    r, model = gen85
    (stage_row,) = [row for row in sag_report(r)["supports"] if row["support"] != "fork"]
    pitch_m = 1e-3 * stage_row["min_cassette_pitch_mm"]
    gaps = cassette_gaps(model.fork.shape, model.stage(0).shape, pitch_m, r.glass.thickness_mm * 1e-3, fork_tines_y_m(r))
    assert gaps.tightest()[1] == pytest.approx(0.0, abs=1e-9)
    assert stage_row["min_cassette_pitch_mm"] == pytest.approx(44.1, abs=0.1)


def test_guide_pins_that_let_a_sheet_reach_a_chambers_walls_are_warned_about():
    """The walls (a housing, drawn) stand 150 mm outside a stage and a default stage 100 mm outside the glass: the
    default 8 mm guide pins keep a sheet far off them; 300 mm pins would let it reach them, and validate says so."""
    from glasstwin.runs.warnings import recipe_warnings
    from glasstwin.scene.geometry import compute_geometry

    caged = recipe_text("name: a\n")
    assert recipe_warnings(caged, compute_geometry(caged)) == []
    loose = recipe_text("name: a\nrobot: {guide_pin_clearance_mm: 300}\n")
    lines = recipe_warnings(loose, compute_geometry(loose))
    assert lines and all("robot.guide_pin_clearance_mm = 300" in line and "250 mm" in line for line in lines)


def test_a_sheet_pressed_on_a_neighbour_past_its_strength_breaks():
    """The loader's cassette 30 mm too tight above (warned): each sheet drawn out presses on the sheet above by the
    overlap over the two sheets' gives (0.8 N, 28 MPa); a 20 MPa sheet breaks there (cause cassette), with the
    force and both stresses, before any other stress of its carry (at most 17.9 MPa) reaches its strength."""
    plain = BEND.format(glass=", strength_mpa: 20", pc1="", robot="").replace(", lift_accel_mm_s2: 3000", "")
    cassette = lambda pitch_mm: plain.replace(
        "{name: LD, role: loader}", f"{{name: LD, role: loader, cassette_pitch_mm: {pitch_mm:.4f}}}"
    )  # noqa: E731
    probe = recipe_text(cassette(50.0))
    (gaps,) = station_gaps(probe, cached_bending_model(probe)).values()
    res = run(recipe_text(cassette(50.0 - 1e3 * gaps.above_m - 30.0)), hours=0.01)
    (first, *_) = [e for e in res["events"] if e["event"] == "broken"]
    assert first["cause"] == "cassette" and first["cassette"] == "LD" and first["side"] == "above"
    assert first["stress_mpa"] > 20 and first["force_n"] > 0 and first["neighbour_stress_mpa"] > 0
    assert first["gap_mm"] == pytest.approx(-30.0, abs=0.01)
    assert res["kpis"]["broken_cassette"] >= 1 and accounted(res["kpis"])
