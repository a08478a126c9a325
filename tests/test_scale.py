"""Past one machine: split tests as Ray tasks, and the physics engine on MuJoCo Warp (docs/scale.md).

The Warp tests run on Warp's CPU device (no GPU here): the same cell on CPU MuJoCo and on Warp gives
the same events and glass positions within a millimetre. They share one xdist group so the kernels
are compiled once (about a minute on a fresh machine, then cached under ~/.cache/warp).
The Ray test starts its own head bound to 127.0.0.1 and stops it.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.errors import GlasstwinError
from glasstwin.policies import get_policy
from glasstwin.recipe.loading import load_recipe
from glasstwin.runs.sweep import plan_sweep, run_sweep
from glasstwin.scene.compiler import compile_recipe
from glasstwin.twin import make_cell
from glasstwin.twin.actions import GET, PUT, ROTATE
from tests.conftest import ROOT

_SCENES: dict = {}


def _scene(name: str):
    if name not in _SCENES:
        _SCENES[name] = compile_recipe(load_recipe(ROOT / "layouts" / f"{name}.yaml"))
    return _SCENES[name]


def _glass_xyz(cell) -> np.ndarray:
    return cell.qpos[0, cell.glass_qadr[:, None] + np.arange(3)]


def _same_event(a: dict, b: dict) -> bool:
    """Equal events: the same kind, glass, chamber and hand at the same time; measured figures within 0.05 (mm, s)."""
    if a.keys() != b.keys():
        return False
    for k, va in a.items():
        vb = b[k]
        if isinstance(va, float) or isinstance(vb, float):
            if vb is None or va is None or abs(float(va) - float(vb)) > (1e-6 if k == "t" else 0.05):
                return False
        elif va != vb:
            return False
    return True


# -- MuJoCo Warp -------------------------------------------------------------------------------
@pytest.mark.xdist_group("warp")
@pytest.mark.parametrize(("name", "actions"), [("basic", 3), ("extension", 8)])
def test_warp_gives_the_cpu_engines_events_and_glass_positions(name, actions):
    """The swap sequence's first actions (a get, a turn, a put and, on extension, the next glass): after every
    action the two engines have logged the same events and every glass is within 1 mm."""
    scene = _scene(name)
    cpu, gpu = make_cell(scene, 1, "physics", nthread=1), make_cell(scene, 1, "warp")
    assert gpu.engine == "warp" and gpu.batch.device == "cpu"
    for cell in (cpu, gpu):
        cell.reset(seed=0)
    choose = get_policy("swap")
    kinds = set()
    for _ in range(actions):
        a = choose(cpu, 0)
        assert choose(gpu, 0) == a  # the same state, so the same choice
        kinds.add(int(cpu.actions.decode_many(np.array([a]))[0][0]))
        cpu.step([a])
        gpu.step([a])
        assert len(cpu.events[0]) == len(gpu.events[0])
        assert all(_same_event(x, y) for x, y in zip(cpu.events[0], gpu.events[0], strict=True)), (cpu.events[0], gpu.events[0])
        assert np.abs(_glass_xyz(cpu) - _glass_xyz(gpu)).max() < 1e-3
        gpu.check_conservation()
    assert {GET, PUT, ROTATE} <= kinds
    assert gpu.time[0] == pytest.approx(cpu.time[0], abs=1e-9)


@pytest.mark.xdist_group("warp")
def test_run_on_the_warp_engine_through_the_cli():
    res = CliRunner().invoke(app, ["run", str(ROOT / "layouts/basic.yaml"), "--engine", "warp", "--hours", "0.004", "--json"])
    assert res.exit_code == 0, res.output
    k = json.loads(res.stdout)
    assert k["engine"] == "warp" and k["delivered"] + k["inside"] == k["entered"] and k["lost"] == 0


@pytest.mark.xdist_group("warp")
def test_warp_reports_divergence_it_cannot_autoreset():
    """Warp rejects the scene's disabled-autoreset flag, so the engine clears it on a copy and checks every
    substep itself: a non-finite velocity in one world is a divergence event there, the other world runs on."""
    import mujoco
    import mujoco_warp

    scene = _scene("basic")
    assert scene.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    with pytest.raises(NotImplementedError, match="AUTORESET"):
        mujoco_warp.put_model(scene.model)
    cell = make_cell(scene, 2, "warp")
    assert not cell.batch._mjm.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    assert scene.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET  # the scene's own model unchanged
    cell.reset(seed=0)
    cell.qvel[1, cell.glass_vadr[0]] = np.nan
    cell.step([cell.actions.wait, cell.actions.get(0)])
    assert cell.fault.tolist() == [False, True]
    events = [[e["event"] for e in ev] for ev in cell.events]
    assert events[1].count("divergence") == 1 and "divergence" not in events[0]
    assert "BADQVEL" in next(e for e in cell.events[1] if e["event"] == "divergence")["message"]
    assert cell.batch.warning[0].sum() == 0
    cell.check_conservation()


def test_warp_engine_without_mujoco_warp_is_a_clear_error(monkeypatch):
    import glasstwin.twin.engines.warp as warp_engine

    def missing():
        raise GlasstwinError(f"engine warp: MuJoCo Warp is not installed (mujoco_warp); {warp_engine.WARP_INSTALL_HINT}")

    monkeypatch.setattr(warp_engine, "import_warp", missing)
    res = CliRunner().invoke(app, ["run", str(ROOT / "layouts/basic.yaml"), "--engine", "warp"])
    assert res.exit_code == 2 and "glasstwin[warp]" in res.output and "Traceback" not in res.output


# -- Ray ---------------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def local_ray():
    """A Ray head on 127.0.0.1 (loopback only: RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0), stopped after the test."""
    ray_bin = Path(sys.executable).with_name("ray")
    port = _free_port()
    temp = Path(tempfile.gettempdir()) / f"gt-ray-{port}"
    env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
    start = [
        str(ray_bin),
        "start",
        "--head",
        "--node-ip-address=127.0.0.1",
        f"--port={port}",
        "--num-cpus=2",
        "--include-dashboard=false",
        "--disable-usage-stats",
        "--object-store-memory=100000000",
        f"--temp-dir={temp}",  # short: Ray's socket paths must fit in 107 characters
    ]
    started = subprocess.run(start, env=env, capture_output=True, text=True, timeout=120)
    assert started.returncode == 0, started.stderr[-2000:]
    old = {k: os.environ.get(k) for k in ("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "RAY_USAGE_STATS_ENABLED")}
    os.environ.update({k: env[k] for k in old})
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([str(ray_bin), "stop", "--force"], env=env, capture_output=True, timeout=120)
        for k, v in old.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.xdist_group("ray")
def test_ray_sweep_matches_the_process_pool_and_resumes(local_ray, tmp_path):
    recipe = ROOT / "layouts/basic.yaml"
    sets = ["robot.rotation_speed_dps=120,180"]
    plan = plan_sweep(recipe, sets, "swap", 0.02, 2)
    pool = run_sweep(plan, tmp_path / "pool")
    # Killed after one point on Ray, then run again: the finished point is not run twice.
    first = run_sweep(plan, tmp_path / "ray", use_ray=True, ray_address=local_ray, max_new=1)
    assert first["ran"] == 1 and not first["complete"] and first["runner"] == "ray"
    args = ["sweep", str(recipe), "--set", sets[0], "--hours", "0.02", "--seeds", "2", "--out", str(tmp_path / "ray")]
    res = CliRunner().invoke(app, [*args, "--ray-address", local_ray, "--best", "--json"])
    assert res.exit_code == 0, res.output
    again = json.loads(res.stdout)
    assert again["ran"] == 3 and again["complete"] and again["failed"] == []
    assert again["rows"] == pool["rows"]
    assert (tmp_path / "ray/results.csv").read_text() == (tmp_path / "pool/results.csv").read_text()
    assert Path(again["best_yaml"]).exists()


def test_a_failed_point_is_reported_and_the_sweep_goes_on(tmp_path):
    """A point whose run raises (here: the brain file gone after planning, as on a worker without it)."""
    brain = tmp_path / "brain.onnx"
    brain.write_bytes(b"not a brain")
    plan = plan_sweep(ROOT / "layouts/basic.yaml", ["robot.rotation_speed_dps=120,180"], str(brain), 0.01, 1)
    brain.unlink()
    res = run_sweep(plan, tmp_path / "sweep", workers=1)
    assert res["ran"] == 0 and not res["complete"] and len(res["failed"]) == 2
    assert all("brain" in f["reason"] for f in res["failed"]), res["failed"]
    cli = CliRunner().invoke(
        app,
        ["sweep", str(ROOT / "layouts/basic.yaml"), "--set", "robot.rotation_speed_dps=120,180", "--hours", "0.01"]
        + ["--policy", str(tmp_path / "gone.onnx"), "--out", str(tmp_path / "s2")],
    )
    assert cli.exit_code == 2 and "brain not found" in cli.output


def test_training_configuration_accepts_the_warp_engine_and_refuses_torchrun(tmp_path, monkeypatch):
    """env.engine: warp is a valid configuration; under torchrun (WORLD_SIZE > 1) train refuses with exit 2, since
    multi-GPU training is not wired and each rank would write the same --out (docs/scale.md)."""
    from glasstwin.training.config import TrainConfig

    cfg = TrainConfig.model_validate({"env": {"engine": "warp"}, "runner": {"eval_engine": "warp", "record_evals": True}})
    assert cfg.env.engine == "warp"
    monkeypatch.setenv("WORLD_SIZE", "4")
    res = CliRunner().invoke(
        app, ["train", str(ROOT / "layouts/basic.yaml"), "--out", str(tmp_path / "run"), "--iterations", "1"]
    )
    assert res.exit_code == 2 and "WORLD_SIZE=4" in res.output and "docs/scale.md" in res.output
    assert not (tmp_path / "run").exists()
