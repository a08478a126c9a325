"""Past one machine: split tests as Ray tasks, and the physics engine on MuJoCo Warp (docs/scale.md).

The Warp tests run on Warp's CPU device (no GPU here): the same cell on CPU MuJoCo and on Warp gives
the same events and glass positions within a millimetre. They share one xdist group so the kernels
are compiled once (about a minute on a fresh machine, then cached under ~/.cache/warp).
The Ray test starts its own head bound to 127.0.0.1 and stops it.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.engines import make_cell
from glasstwin.errors import GlasstwinError
from glasstwin.policies import get_policy
from glasstwin.runs.sweep import plan_sweep, run_sweep
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe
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
# Under -m slow: on a machine with no GPU, Warp compiles its kernels for the CPU device (about 90 s on 2 cores
# with no ~/.cache/warp) before the first step, longer than the rest of a test of it (docs/scale.md, "Speed").
@pytest.mark.slow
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


@pytest.mark.slow  # Warp's CPU compile, as above
@pytest.mark.xdist_group("warp")
def test_run_on_the_warp_engine_through_the_cli():
    res = CliRunner().invoke(app, ["run", str(ROOT / "layouts/basic.yaml"), "--engine", "warp", "--hours", "0.004", "--json"])
    assert res.exit_code == 0, res.output
    k = json.loads(res.stdout)
    assert k["engine"] == "warp" and k["delivered"] + k["inside"] == k["entered"] and k["lost"] == 0


@pytest.mark.slow  # Warp's CPU compile, as above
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
    import glasstwin.engines.warp as warp_engine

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


RAY_ENV = {  # loopback only, no telemetry, no token (nothing else can reach a loopback head)
    "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_AUTH_MODE": "disabled",
}


@pytest.fixture
def local_ray():
    """A Ray head on 127.0.0.1, stopped after the test. Ray reads RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER when it is
    imported, so the sweeps that join it run in processes of their own (the glasstwin CLI), with this env."""
    ray_bin = Path(sys.executable).with_name("ray")
    port = _free_port()
    env = {**os.environ, **RAY_ENV}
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
    ]
    started = subprocess.run(start, env=env, capture_output=True, text=True, timeout=180)
    assert started.returncode == 0, started.stderr[-2000:]
    try:
        yield f"127.0.0.1:{port}", env
    finally:
        subprocess.run([str(ray_bin), "stop", "--force"], env=env, capture_output=True, timeout=180)


@pytest.mark.slow  # starts a Ray instance (about 2 min on 2 cores)
@pytest.mark.xdist_group("ray")
def test_ray_sweep_matches_the_process_pool_and_resumes(local_ray, tmp_path):
    address, env = local_ray
    recipe = ROOT / "layouts/basic.yaml"
    sets = ["robot.rotation_speed_dps=120,180"]
    plan = plan_sweep(recipe, sets, "swap", 0.02, 2)
    pool = run_sweep(plan, tmp_path / "pool")
    # A sweep killed after one point (run in local processes), continued on Ray: the finished point is kept.
    first = run_sweep(plan, tmp_path / "ray", max_new=1)
    assert first["ran"] == 1 and not first["complete"]
    glasstwin = Path(sys.executable).with_name("glasstwin")
    args = [
        str(glasstwin),
        "sweep",
        str(recipe),
        "--set",
        sets[0],
        "--hours",
        "0.02",
        "--seeds",
        "2",
        "--out",
        str(tmp_path / "ray"),
    ]
    res = subprocess.run(
        [*args, "--ray-address", address, "--best", "--json"], env=env, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr[-3000:]
    again = json.loads(res.stdout)
    assert again["runner"] == "ray" and again["ran"] == 3 and again["complete"] and again["failed"] == []
    assert again["rows"] == json.loads(json.dumps(pool["rows"]))
    assert (tmp_path / "ray/results.csv").read_text() == (tmp_path / "pool/results.csv").read_text()
    assert Path(again["best_yaml"]).exists()
    # A run that fails on a Ray worker (a brain whose sidecar is missing) is reported with its reason; the sweep
    # goes on, writes what it has and exits 1.
    brain = tmp_path / "brain.onnx"
    brain.write_bytes(b"not a brain")
    bad = [str(glasstwin), "sweep", str(recipe), "--set", sets[0], "--hours", "0.01", "--policy", str(brain)]
    res = subprocess.run([*bad, "--out", str(tmp_path / "bad"), "--ray-address", address, "--json"], env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 1, res.stderr[-2000:]
    failed = json.loads(res.stdout)["failed"]
    assert len(failed) == 2 and all("sidecar" in f["reason"] for f in failed), failed
    assert "failed: robot.rotation_speed_dps=120, seed 0" in res.stderr


def test_a_failed_point_is_reported_and_the_sweep_goes_on(tmp_path):
    """A run that raises in its worker process (here: a brain file without its sidecar) is reported with its
    reason, the others go on, and the CLI exits 1; a brain path that does not exist is refused before any run."""
    brain = tmp_path / "brain.onnx"
    brain.write_bytes(b"not a brain")
    plan = plan_sweep(ROOT / "layouts/basic.yaml", ["robot.rotation_speed_dps=120,180"], str(brain), 0.01, 1)
    res = run_sweep(plan, tmp_path / "sweep", workers=1)
    assert res["ran"] == 0 and not res["complete"] and len(res["failed"]) == 2
    assert all("sidecar" in f["reason"] for f in res["failed"]), res["failed"]
    args = ["sweep", str(ROOT / "layouts/basic.yaml"), "--set", "robot.rotation_speed_dps=120,180", "--hours", "0.01"]
    cli = CliRunner().invoke(app, [*args, "--policy", str(brain), "--out", str(tmp_path / "s1"), "--best"])
    assert cli.exit_code == 1 and "2 run(s) failed" in cli.output and "no best.yaml" in cli.output
    gone = CliRunner().invoke(app, [*args, "--policy", str(tmp_path / "gone.onnx"), "--out", str(tmp_path / "s2")])
    assert gone.exit_code == 2 and "brain not found" in gone.output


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


def test_a_ray_address_where_nothing_listens_is_a_clear_error(tmp_path):
    """Ray retries a wrong address for minutes; the sweep says at once that no head answers there (exit 2)."""
    args = ["sweep", str(ROOT / "layouts/basic.yaml"), "--set", "robot.rotation_speed_dps=90", "--hours", "0.01"]
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "s"), "--ray-address", f"127.0.0.1:{_free_port()}"])
    assert res.exit_code == 2 and "no Ray head answers there" in res.output and "Traceback" not in res.output
