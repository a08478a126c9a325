"""Review tools: a Rerun recording written and read back, and the equipment timetable."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from glasstwin.review.read import read_recording, review
from glasstwin.review.recorder import RerunRecorder
from glasstwin.review.report import recording_summary
from glasstwin.review.timetable import plot_timetable, timetable_rows
from glasstwin.runs.simulate import run_spec
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe
from tests.conftest import ROOT


def _rerun_binary() -> str | None:
    here = Path(sys.executable).parent / "rerun"
    return str(here) if here.exists() else shutil.which("rerun")


def test_recording_round_trip_keeps_the_events(tmp_path):
    scene = compile_recipe(load_recipe(ROOT / "layouts/extension.yaml"))
    path = tmp_path / "run.rrd"
    rec = RerunRecorder(path, scene, "swap")
    res = run_spec(scene, "swap", hours=0.05, recorder=rec)
    rec.close(recording_summary(scene, "swap", res["cell"], res["kpis"], 86.3))
    back = read_recording(path)
    assert back["events"] == sorted(res["events"], key=lambda e: e["t"])
    r = review(path)
    assert r["layout"] == "extension" and r["policy"] == "swap"
    assert r["kpis"]["delivered"] == res["kpis"]["delivered"] > 0
    assert r["kpis"]["entered"] == res["kpis"]["entered"]
    assert r["lost_glass"] == [] and "name: extension" in back["recipe_yaml"]
    binary = _rerun_binary()
    if binary:  # the viewer binary ships in the rerun-sdk wheel
        done = subprocess.run([binary, "rrd", "verify", str(path)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr


def test_recording_lists_lost_glass(tmp_path):
    """An overspeed robot drops or breaks glass; the review names each loss with time and cause."""
    recipe = load_recipe(ROOT / "layouts/basic.yaml")
    fast = recipe.model_copy(
        update={"robot": recipe.robot.model_copy(update={"rotation_speed_dps": 400, "rotation_accel_dps2": 2000})}
    )
    scene = compile_recipe(fast)
    path = tmp_path / "fast.rrd"
    rec = RerunRecorder(path, scene, "backward")
    res = run_spec(scene, "backward", hours=0.02, recorder=rec)
    rec.close(recording_summary(scene, "backward", res["cell"], res["kpis"], None))
    r = review(path)
    assert res["kpis"]["lost"] > 0
    assert len(r["lost_glass"]) == res["kpis"]["lost"]
    assert all(g["cause"] in ("broken", "dropped") and g["t"] > 0 for g in r["lost_glass"])


def test_timetable_has_a_row_per_chamber_and_hand(tmp_path):
    scene = compile_recipe(load_recipe(ROOT / "layouts/extension.yaml"))
    res = run_spec(scene, "swap", hours=0.05)
    names = [c.name for c in scene.recipe.chambers]
    rows = timetable_rows(res["events"], names, 2, 180.0)
    assert list(rows) == [*names, "hand 0", "hand 1"]
    kinds = {k for r in rows.values() for _, _, k in r}
    assert {"processing", "get", "put", "move"} <= kinds
    for t0, t1, _ in (iv for r in rows.values() for iv in r):
        assert t1 >= t0
    out = tmp_path / "tt.png"
    info = plot_timetable(res["events"], names, 2, out, 0.0, 180.0)
    assert out.stat().st_size > 10_000 and info["rows"] == list(rows)
    assert all(info["intervals"][n] > 0 for n in info["rows"])


def _chunks(path):
    from rerun.chunk import RrdReader

    return list(RrdReader(path).stream())


def _record(scene, policy, path, hours=0.05, seed=0):
    rec = RerunRecorder(path, scene, policy, seed=seed, bound_per_h=90.3)
    res = run_spec(scene, policy, hours=hours, seed=seed, recorder=rec)
    rec.close(recording_summary(scene, policy, res["cell"], res["kpis"], 90.3))
    return res


def test_recording_shows_state_over_time_levels_and_its_own_id(tmp_path):
    """What the viewer shows, read back through rerun's API: colours that change, levels, plots, ids."""
    scene = compile_recipe(load_recipe(ROOT / "layouts/extension.yaml"))
    a, b = tmp_path / "a.rrd", tmp_path / "b.rrd"
    _record(scene, "swap", a)
    _record(scene, "swap", b)
    chunks = _chunks(a)
    glass_colors: dict[str, set] = {}
    static_colored = set()
    for ch in chunks:
        rb = ch.to_record_batch()
        if "Boxes3D:colors" not in rb.schema.names:
            continue
        if ch.is_static:
            static_colored.add(ch.entity_path)
        elif ch.entity_path.startswith("/cell/bodies/glass"):
            for x in rb.column("Boxes3D:colors").to_pylist():
                glass_colors.setdefault(ch.entity_path, set()).update(x or [])
    # Every glass that entered took on several colours over time, and no colour of a glass is static.
    moved = [p for p, colors in glass_colors.items() if len(colors) >= 3]
    assert len(moved) >= 3, glass_colors
    assert not [p for p in static_colored if p.startswith(("/cell/bodies/glass", "/cell/status"))]
    # Chamber tiles change colour too (idle, processing, done waiting).
    tiles = [ch for ch in chunks if ch.entity_path.startswith("/cell/status/PC") and not ch.is_static]
    tile_colors = {c for ch in tiles for x in ch.to_record_batch().column("Boxes3D:colors").to_pylist() for c in x or []}
    assert len(tile_colors) >= 3
    # Readable events with structured columns; separate KPI plots; the timetable as an image; occupancy.
    events = [ch.to_record_batch() for ch in chunks if ch.entity_path == "/events"]
    lines = [t for rb in events for t in rb.column("TextLog:text").to_pylist()]
    assert any(" put glass " in (x[0] if isinstance(x, list) else x) for x in lines)
    assert all({"event", "t", "record", "TextLog:level"} <= set(rb.schema.names) for rb in events)
    paths = {ch.entity_path for ch in chunks}
    assert {"/kpi/throughput/glass_per_h", "/kpi/throughput/ceiling_per_h", "/kpi/glass/work_in_process"} <= paths
    assert {"/kpi/reward/cumulative", "/timetable", "/occupancy/PC1", "/occupancy/hand_0", "/meta/report"} <= paths
    # The equipment is drawn from the models' meshes; primitives hidden under them (group 3) are not.
    assert {"/cell/bodies/turret/meshes/turret_shell", "/cell/bodies/PC1/meshes/PC1_housing"} <= paths
    assert "/cell/bodies/turret/cylinders" not in paths
    # Two runs of the same layout and policy are two recordings.
    from rerun.chunk import RrdReader

    ids = {e.recording_id for p in (a, b) for e in RrdReader(p).recordings()}
    assert len(ids) == 2
    assert review(a)["recording_id"] in ids


def test_loss_events_are_logged_as_errors(tmp_path):
    recipe = load_recipe(ROOT / "layouts/basic.yaml")
    fast = recipe.model_copy(
        update={"robot": recipe.robot.model_copy(update={"rotation_speed_dps": 400, "rotation_accel_dps2": 2000})}
    )
    path = tmp_path / "fast.rrd"
    res = _record(compile_recipe(fast), "backward", path, hours=0.02)
    assert res["kpis"]["lost"] > 0
    levels = {}
    for ch in _chunks(path):
        if ch.entity_path != "/events":
            continue
        rb = ch.to_record_batch()
        for ev, lv in zip(rb.column("event").to_pylist(), rb.column("TextLog:level").to_pylist(), strict=True):
            levels.setdefault(ev[0], set()).add(lv[0])
    lost = [name for name in ("broken", "dropped") if name in levels]
    assert lost and all(levels[name] == {"ERROR"} for name in lost)
    assert levels["get_start"] == {"INFO"}
    marks = [ch for ch in _chunks(path) if ch.entity_path.startswith("/cell/lost/")]
    assert len({ch.entity_path for ch in marks}) == res["kpis"]["lost"]


def test_brain_choices_read_back_at_any_instant(tmp_path):
    """Choice times are nanosecond durations; one that no timedelta can hold still reads back (make demo hit it)."""
    import numpy as np

    scene = compile_recipe(load_recipe(ROOT / "layouts/basic.yaml"))
    path = tmp_path / "choices.rrd"
    rec = RerunRecorder(path, scene, "brain")
    res = run_spec(scene, "backward", hours=0.01, recorder=rec)
    cell = res["cell"]
    cell.time[0] = 697.149999999
    probs = np.zeros(cell.actions.n)
    probs[[0, 1]] = [0.25, 0.75]
    rec.on_choice(cell, 0, 1, probs)
    rec.close(recording_summary(scene, "brain", cell, res["kpis"], None))
    (choice,) = read_recording(path)["brain_choices"]
    assert choice["action"] == cell.action_names[1] and choice["probability"] == 0.75
    assert abs(choice["t"] - 697.149999999) < 1e-6
