"""The bending model in a run (glass.model: bending): its modes and oscillators, hand-overs, settling and breakage,
and the KPIs and events that report them (the slot valve: tests/test_valve.py)."""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from glasstwin.bending.modal import ModalOscillator, bending_model, cached_bending_model, model_hash
from glasstwin.bending.on_supports import sag_report
from glasstwin.cli import app
from glasstwin.metrics.bound import measure_motion
from glasstwin.policies import get_policy
from glasstwin.recipe.glass import Glass
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.compiler import compile_recipe
from tests.conftest import recipe_text

# A Gen 4.5 sheet (730 x 920 x 0.5 mm) on the paper's four pads and pins: it hangs 40 to 60 mm, rings at a few
# hertz and builds in a second; a stiff lift (3 m/s^2) makes it ring.
BEND = """name: bend
glass: {{generation: 4.5, model: bending{glass}}}
robot: {{arms: 2, hands: stacked, hand_size_mm: [800, 1000], lift_accel_mm_s2: 3000{robot}}}
chambers:
  - {{name: LD, role: loader}}
  - {{name: PC1, role: process, process_time_s: 20{pc1}}}
  - {{name: ULD, role: unloader}}
"""


def bend(glass: str = "", pc1: str = "", robot: str = ""):
    return recipe_text(BEND.format(glass=glass, pc1=pc1, robot=robot))


def run(recipe, hours: float = 0.05) -> dict:
    return run_policy(compile_recipe(recipe), get_policy("swap"), hours)


def accounted(k: dict) -> bool:
    return k["entered"] == k["delivered"] + k["unprocessed_at_unloader"] + k["lost"] + k["inside"]


@pytest.fixture(scope="module")
def model():
    return cached_bending_model(bend())


def test_bending_is_the_default_from_generation_8_5():
    assert Glass(generation=8.5).model == Glass(generation=10.5).model == "bending"
    assert Glass(generation=6).model == Glass().model == "rigid"
    assert Glass(generation=10.5, model="rigid").model == "rigid"
    assert bending_model(recipe_text("name: a\n")) is None


def test_the_run_and_glasstwin_sag_report_the_same_rest(model):
    """One model: the run's rest on the fork and the stages is the one `glasstwin sag` prints."""
    report = {row["support"]: row for row in sag_report(bend())["supports"]}
    assert 1e3 * model.fork.sag_m == pytest.approx(report["fork"]["max_sag_mm"], rel=1e-9)
    assert model.fork.freq_hz[0] == pytest.approx(report["fork"]["modes_hz"][0], rel=1e-6)
    (name,) = model.stages
    assert 1e3 * model.stages[name].sag_m == pytest.approx(report[name]["max_sag_mm"], rel=1e-9)


def test_a_held_acceleration_deflects_each_mode_by_participation_over_omega_squared(model):
    """The zero-order-hold oscillator is exact: held long enough, a constant acceleration leaves the static
    deflection -participation a / omega^2 (and a free decay falls as exp(-zeta omega t))."""
    osc = ModalOscillator(model.fork, 0.2, 0.002)
    x = np.zeros((len(model.fork.freq_hz), 2))
    osc.run(x, np.full(20000, 2.0))
    np.testing.assert_allclose(x[:, 0], -model.fork.gamma * 2.0 / model.fork.omega**2, rtol=1e-6)
    one = ModalOscillator(model.fork, 0.05, 0.002)
    x = np.zeros((len(model.fork.freq_hz), 2))
    x[0, 0] = 1e-3
    t = 2.0
    one.run(x, np.zeros(int(t / 0.002)))
    w = model.fork.omega[0]
    expected = 1e-3 * math.exp(-0.05 * w * t) * model.fork.peak[0]
    assert one.envelope_m(x) == pytest.approx(expected, rel=0.06)  # the envelope of a damped sine, within its ripple


def test_a_hand_over_rings_less_the_slower_the_lift(model):
    """The ringing a hand-over leaves falls as min(1, 2 / (omega T)) with the time T the load takes to pass."""
    slow = cached_bending_model(bend(robot=", lift_speed_mm_s: 30"))
    fast = model.get[1]
    assert slow.get[1].ramp_s == pytest.approx(fast.ramp_s * 150 / 30, rel=1e-9)
    ratio = np.abs(np.asarray(slow.get[1].q)) / np.maximum(np.abs(np.asarray(fast.q)), 1e-30)
    w = model.fork.omega
    expected = np.minimum(1.0, 2.0 / (w * slow.get[1].ramp_s)) / np.minimum(1.0, 2.0 / (w * fast.ramp_s))
    big = np.abs(np.asarray(fast.q)) > 1e-6
    np.testing.assert_allclose(ratio[big], expected[big], rtol=1e-6)


def test_a_get_holds_until_the_sheet_has_settled_and_the_figures_are_reported():
    """A stiff lift leaves the sheet ringing: the get holds its pose (a ringing interval) until the ringing is below
    glass.settle_mm; the carried events and the KPIs give the sag on the fork and the stage, the stress and the hold;
    a timed motion measured on the physics includes the hold."""
    r = bend()
    res = run(r, hours=0.03)
    k, events = res["kpis"], res["events"]
    assert accounted(k) and k["lost"] == 0 and k["delivered"] >= 2
    rings = [e for e in events if e["event"] == "ringing"]
    settled = [e for e in events if e["event"] == "ring_settled"]
    assert rings and len(settled) >= len(rings) - 1 and not any(e.get("timeout") for e in settled)
    assert all(e["amplitude_mm"] > r.glass.settle_mm for e in rings)
    assert k["settle_s_get"] > 0.1
    model = res["cell"].bending
    carried = [e for e in events if e["event"] == "carried"]
    assert all(e["max_sag_mm"] > 1e3 * model.fork.sag_m for e in carried)  # the rest plus the ringing
    assert k["max_sag_mm_hand"] == max(e["max_sag_mm"] for e in carried)
    assert k["max_sag_mm_stage"] >= 1e3 * model.stage(2).sag_m
    assert k["max_stress_mpa"] >= 1e-6 * model.fork.rest_stress_max_pa
    rigid = recipe_text(BEND.format(glass="", pc1="", robot="").replace("model: bending", "model: rigid"))
    k_rigid = run(rigid, hours=0.01)["kpis"]
    assert k_rigid["max_sag_mm_hand"] is None and k_rigid["settle_s_get"] is None
    held = measure_motion(compile_recipe(r))["w_get_s"] - measure_motion(compile_recipe(rigid))["w_get_s"]
    assert held > 0.1


def test_a_sheet_weaker_than_its_ringing_breaks_by_bending_and_the_event_says_where(model):
    strength = 1e-6 * model.fork.rest_stress_max_pa * 1.02  # it holds its own weight, not the ringing on top
    res = run(bend(glass=f", strength_mpa: {strength:.3f}"), hours=0.02)
    k, events = res["kpis"], res["events"]
    (first, *_) = [e for e in events if e["event"] == "broken"]
    assert first["cause"] == "bending" and first["stress_mpa"] > strength
    w, length = 730, 920
    assert abs(first["where_mm"][0]) <= w / 2 and abs(first["where_mm"][1]) <= length / 2
    assert k["broken_bending"] == k["broken"] >= 1 and accounted(k)


@pytest.mark.slow  # Newton's method takes 9 s to give up on this sheet
def test_a_sheet_with_no_rest_is_a_clear_error(tmp_path):
    """A Gen 6 sheet on the paper's two tines hangs off them: one line naming the fields, exit code 2."""
    path = tmp_path / "hang.yaml"  # Gen 6 on two tines 600 mm apart: 450 mm hang off each side
    path.write_text(
        "name: hang\nglass: {generation: 6, model: bending}\n"
        "robot: {arms: 2, hands: stacked, hand_size_mm: [1600, 1950], reach_mm: 3200}\n"
        "chambers:\n  - {name: LD, role: loader}\n  - {name: PC1, role: process}\n  - {name: ULD, role: unloader}\n"
    )
    result = CliRunner().invoke(app, ["run", str(path), "--policy", "swap", "--hours", "0.01"])
    assert result.exit_code == 2
    assert "finds no rest" in result.output and "robot.tines" in result.output and "Traceback" not in result.output


def test_the_model_is_cached_by_what_it_depends_on(model):
    """The modes depend on the sheet, its supports and the lift speed; the damping, the settle amplitude and the
    strength are read from the recipe at every load, so changing them builds nothing."""
    assert model_hash(bend(glass=", thickness_mm: 0.7")) != model_hash(bend())
    assert model_hash(bend(robot=", lift_speed_mm_s: 100")) != model_hash(bend())
    assert model_hash(bend(glass=", damping_ratio: 0.1, settle_mm: 3, strength_mpa: 40")) == model_hash(bend())
    again = cached_bending_model(bend(glass=", damping_ratio: 0.1, strength_mpa: 40"))
    assert again.fork.sag_m == model.fork.sag_m and again.damping_ratio == 0.1 and again.strength_pa == 40e6


def test_the_recording_shows_each_sheet_bent_and_coloured_by_its_stress(tmp_path):
    """A recording of a bending run holds each sheet's mesh: sagging below its supports, coloured by stress."""
    from rerun.chunk import RrdReader

    from glasstwin.review.recorder import RerunRecorder, recording_summary
    from glasstwin.runs.simulate import run_spec

    scene = compile_recipe(bend())
    path = tmp_path / "bend.rrd"
    rec = RerunRecorder(path, scene, "swap", seed=0, bound_per_h=60.0)
    res = run_spec(scene, "swap", hours=0.005, seed=0, recorder=rec)
    rec.close(recording_summary(scene, "swap", res["cell"], res["kpis"], 60.0))
    meshes = [ch.to_record_batch() for ch in RrdReader(path).stream() if ch.entity_path.endswith("/sheet")]
    assert meshes
    names = {c for rb in meshes for c in rb.schema.names}
    assert "Mesh3D:vertex_colors" in names and "Mesh3D:triangle_indices" in names
    meshes = [
        m
        for rb in meshes
        if "Mesh3D:vertex_positions" in rb.schema.names
        for m in rb.column("Mesh3D:vertex_positions").to_pylist()
    ]
    lowest_m = min(p[2] for mesh in meshes if mesh for p in mesh)
    assert lowest_m < -0.02  # the Gen 4.5 sheet on four pads hangs tens of mm


def test_seeds_of_a_rigid_sheet_sum_no_bending_counts():
    """eval's row over seeds: a count the bending model keeps (scrapes) is None on each seed of a rigid sheet,
    and stays None in the row, where the counts every run has add up."""
    from glasstwin.runs.evaluate import over_seeds

    seeds = [{"fault": False, "seed": s, "delivered": 3, "slot_touches": None, "cassette_touches": None} for s in (0, 1)]
    row = over_seeds(seeds)
    assert row["delivered"] == 6 and row["slot_touches"] is None and row["cassette_touches"] is None
    bent = over_seeds([{**seeds[0], "slot_touches": 2}, {**seeds[1], "slot_touches": 1}])
    assert bent["slot_touches"] == 3
