"""Review tools: a Rerun recording written and read back, and the equipment timetable."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from glasstwin.recipe.loading import load_recipe
from glasstwin.review.read import read_recording, review
from glasstwin.review.recorder import RerunRecorder, recording_summary
from glasstwin.review.timetable import plot_timetable, timetable_rows
from glasstwin.runs.simulate import run_spec
from glasstwin.scene.compiler import compile_recipe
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
