"""The three environments over one cell logic: dm_control, batched, Gymnasium."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from glasstwin.envs.batched import BatchedCells
from glasstwin.envs.dm import make_env
from glasstwin.envs.gym_env import GlassTwinGymEnv
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe
from tests.conftest import ROOT


def _recipe(name="extension", **update):
    r = load_recipe(ROOT / "layouts" / f"{name}.yaml")
    return r.model_copy(update=update) if update else r


def _rollout(env, seed, steps=25):
    rng = np.random.default_rng(seed)
    ts = env.reset()
    traj = [ts.observation["state"].copy()]
    rewards = []
    for _ in range(steps):
        spec = env.observation_spec()
        for name, value in ts.observation.items():
            assert value.shape == spec[name].shape and value.dtype == spec[name].dtype
            assert np.isfinite(value).all()
        a = int(rng.choice(np.flatnonzero(ts.observation["action_mask"])))
        ts = env.step(a)
        assert sum(env.task.last_terms.values()) == pytest.approx(ts.reward)
        assert env.task.last_duration_s > 0
        traj.append(ts.observation["state"].copy())
        rewards.append(ts.reward)
        if ts.last():
            break
    return np.array(traj), rewards, list(env.physics.cell.events[0])


@pytest.mark.parametrize("observation", ["compact", "full"])
@pytest.mark.parametrize("layout", ["basic", "extension", "inline"])
def test_dm_env_spec_determinism_and_reward_terms(layout, observation):
    r = _recipe(layout, observation=observation)
    a = _rollout(make_env(r, episode_hours=0.2), seed=5)
    b = _rollout(make_env(r, episode_hours=0.2), seed=5)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]
    env = make_env(r)
    assert env.action_spec().num_values == len(r.chambers) + 2 * r.robot.arms + 1


def test_dm_env_truncates_at_episode_end():
    env = make_env(_recipe(), episode_hours=0.01)
    ts = env.reset()
    while not ts.last():
        ts = env.step(env.physics.cell.actions.wait)
    assert ts.discount == 1.0
    assert env.physics.data.time >= 36.0


def test_dm_env_named_accessors_see_the_glass():
    env = make_env(_recipe())
    env.reset()
    ld = env.physics.cell.loader
    assert 0 <= env.physics.chamber_presence()[ld] < 0.1  # the first glass is on the loader
    env.step(env.physics.cell.actions.get(0))
    assert 0 <= env.physics.hand_presence()[0] < 0.1


def test_out_of_range_action_is_a_clear_error():
    env = make_env(_recipe())
    env.reset()
    with pytest.raises(ValueError, match="out of range"):
        env.step(99)


@pytest.mark.parametrize("observation", ["compact", "full"])
def test_gymnasium_check_env(observation):
    env = GlassTwinGymEnv(_recipe(observation=observation), episode_hours=0.02)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert info["action_mask"].shape == (env.action_space.n,)
    assert env.action_masks().dtype == bool and env.action_masks().any()


def test_batched_cells_reset_inside_step_and_conserve_glass():
    cells = BatchedCells(compile_recipe(_recipe()), 3, episode_hours=0.02, nthread=2)
    obs, mask = cells.observe()
    rng = np.random.default_rng(1)
    truncations = 0
    for _ in range(40):
        out = cells.step([int(rng.choice(np.flatnonzero(m))) for m in mask])
        mask = out["mask"]
        truncations += int(out["truncated"].sum())
        assert out["obs"].shape == (3, cells.obs_size) and np.isfinite(out["obs"]).all()
        cells.cell.check_conservation()
    assert truncations > 0


def test_random_starts_begin_mid_run_and_count_from_there():
    cells = BatchedCells(compile_recipe(_recipe()), 4, episode_hours=0.01, nthread=1, random_start_decisions=12)
    assert (cells.start_s > 0).any(), "some cells start after a random prefix"
    assert (cells.cell.inside_count() > 0).all(), "a new arrival at least is inside every cell"
    np.testing.assert_array_equal(cells.start_delivered, cells.cell.counters.delivered)
    first_start = cells.start_s.copy()
    finished = []
    mask = cells.observe()[1]
    for _ in range(200):
        out = cells.step([int(np.flatnonzero(m)[-1]) for m in mask])  # wait whenever possible
        mask = out["mask"]
        cells.cell.check_conservation()
        if out["truncated"].any():
            finished.append(out["finished"])
            break
    assert finished, "an episode ended"
    # The episode's length is measured from the end of its prefix, not from the reset.
    assert (finished[0]["sim_s"] >= 0.01 * 3600 - 1e-6).all()
    assert (finished[0]["sim_s"] < 0.01 * 3600 + 60).all()
    assert not np.array_equal(cells.start_s, first_start)


def test_headless_import_prints_no_gl_errors():
    """On a machine with no display, importing glasstwin (and dm_control through it) is silent."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    code = "import glasstwin, glasstwin.envs.dm, gymnasium; print(glasstwin.os.environ['MUJOCO_GL'])"
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "egl"
    assert "GLFW" not in res.stderr and "error" not in res.stderr.lower(), res.stderr


def test_randomised_process_times_scale_each_cell_for_its_episode():
    """Training's process_time_scale: each cell's process times are the recipe's times its episode's factor."""
    scene = compile_recipe(load_recipe(ROOT / "layouts/extension.yaml"))
    nominal = scene.recipe.chambers[1].process_time_s
    cells = BatchedCells(scene, 4, episode_hours=1.0, engine="timed", log_events=True, process_time_scale=(0.8, 1.2))
    scale = cells.cell.process_scale.copy()
    assert ((scale >= 0.8) & (scale <= 1.2)).all() and len(set(scale)) == 4
    from glasstwin.policies import get_policy

    swap = get_policy("swap")
    for _ in range(60):
        cells.step([swap(cells.cell, c) for c in range(4)])
    for c in range(4):
        times = {e["process_s"] for e in cells.cell.events[c] if e["event"] == "process_start"}
        assert times and all(t == pytest.approx(nominal * scale[c]) for t in times)
    plain = BatchedCells(scene, 2, episode_hours=0.05, engine="timed")
    assert (plain.cell.process_scale == 1.0).all()
