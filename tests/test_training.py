"""Training: the masked distribution, the semi-Markov returns, a short run that learns, resume, export."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import yaml

from glasstwin.errors import GlasstwinError
from glasstwin.training.distribution import MaskedCategorical
from glasstwin.training.model import apply_mask
from tests.conftest import ROOT

SMALL = {
    "env": {"n_cells": 16, "episode_hours": 0.25, "nthread": 2},
    "runner": {"num_steps_per_env": 32, "save_interval": 1, "eval_interval": 2, "eval_hours": 0.1, "eval_cells": 1},
    "algorithm": {"discount_unit_s": 10.0, "entropy_coef": 0.005, "learning_rate": 3e-4},
    "imitation": {"teacher": None},
}


@pytest.fixture
def small_config(tmp_path):
    p = tmp_path / "small.yaml"
    p.write_text(yaml.safe_dump(SMALL))
    return p


def test_masked_categorical_never_samples_an_invalid_action():
    dist = MaskedCategorical(1, 5)
    logits = torch.randn(2000, 5)
    mask = torch.tensor([1, 0, 1, 0, 1], dtype=torch.float32).expand(2000, 5)
    dist.update(apply_mask(logits, mask))
    a = dist.sample()
    assert a.shape == (2000, 1)
    assert set(a.squeeze(-1).long().tolist()) <= {0, 2, 4}
    assert torch.isfinite(dist.log_prob(a)).all() and torch.isfinite(dist.entropy).all()
    assert float(dist.entropy.max()) <= np.log(3) + 1e-5  # only three actions carry probability
    kl = dist.kl_divergence(dist.params, dist.params)
    assert torch.allclose(kl, torch.zeros_like(kl), atol=1e-6)


def test_brain_choice_prefers_fewer_stalls_then_fewer_avoidable_losses_then_throughput_and_keeps_the_earlier_on_a_tie():
    from glasstwin.training.trainer import better_evaluation

    best = {"lost": 0, "throughput_per_h": 86.33958260743461}
    assert better_evaluation(best, None) and not better_evaluation(None, best)
    assert not better_evaluation({"lost": 0, "throughput_per_h": 86.33958260743343}, best)  # float rounding
    assert not better_evaluation(dict(best), best)
    assert better_evaluation({"lost": 0, "throughput_per_h": 86.34}, best)
    assert better_evaluation({"lost": 0, "throughput_per_h": 50.0}, {"lost": 1, "throughput_per_h": 90.0})
    assert not better_evaluation({"lost": 2, "throughput_per_h": 90.0}, {"lost": 1, "throughput_per_h": 50.0})
    # A fault's scrap is not the dispatcher's: the fuller cell wins (fab_mix: 54 % with one, against 25 %).
    faulted = {"lost": 1, "fault_scrapped": 1, "throughput_per_h": 54.0}
    assert better_evaluation(faulted, {"lost": 0, "fault_scrapped": 0, "throughput_per_h": 25.0})
    assert not better_evaluation(
        {"lost": 1, "fault_scrapped": 0, "throughput_per_h": 54.0}, {"lost": 0, "throughput_per_h": 25.0}
    )
    # A stalled cell outranks losses and throughput: a brain that waits forever loses nothing.
    assert better_evaluation({"lost": 1, "throughput_per_h": 80.0}, {"lost": 0, "stalled_cells": 1, "throughput_per_h": 90.0})
    fewer = {"stalled_cells": 1, "lost": 0, "throughput_per_h": 1.0}
    assert better_evaluation(fewer, {"stalled_cells": 2, "lost": 0, "throughput_per_h": 90.0})


def test_entropy_bonus_decays_linearly_to_its_final_value_in_the_updates(tmp_path):
    from glasstwin.training.config import AlgorithmConfig
    from glasstwin.training.trainer import Trainer

    a = AlgorithmConfig(entropy_coef=0.2, entropy_coef_final=0.02, entropy_decay_iterations=4)
    assert [round(a.entropy_coef_at(i), 6) for i in (0, 2, 4, 9)] == [0.2, 0.11, 0.02, 0.02]
    assert AlgorithmConfig(entropy_coef=0.2).entropy_coef_at(1000) == 0.2  # no decay unless asked
    decay = {"entropy_coef": 0.2, "entropy_coef_final": 0.0, "entropy_decay_iterations": 2}
    cfg = tmp_path / "decay.yaml"
    cfg.write_text(yaml.safe_dump({**SMALL, "algorithm": {**SMALL["algorithm"], **decay}}))
    tr = Trainer(ROOT / "layouts/basic.yaml", tmp_path / "run", cfg)
    used = [tr.iterate(3)["entropy_coef"] for _ in range(3)]
    assert used == pytest.approx([0.2, 0.1, 0.0])


def test_semi_markov_discount_follows_step_durations(small_config):
    from glasstwin.training.trainer import Trainer

    tr = Trainer(ROOT / "layouts/basic.yaml", small_config.parent / "run", small_config)
    alg, st = tr.alg, tr.alg.storage
    T = st.num_transitions_per_env
    st.rewards.zero_()
    st.values.zero_()
    st.dones.zero_()
    st.rewards[-1] = 1.0  # one reward at the end of the rollout
    st.step = T
    durations = torch.linspace(1.0, 20.0, T)
    alg.step_discount[:] = (alg.gamma ** (durations / alg.discount_unit_s)).view(T, 1, 1)
    alg.lam = 1.0
    alg.critic = lambda obs: torch.zeros(st.num_envs, 1)  # noqa: E731  zero bootstrap
    alg.normalize_advantage_per_mini_batch = True  # keep raw advantages
    alg.compute_returns(None)
    # The return at step 0 is gamma ** (sum of the durations of steps 0..T-2 / unit).
    expected = alg.gamma ** (float(durations[:-1].sum()) / alg.discount_unit_s)
    assert float(st.returns[0, 0, 0]) == pytest.approx(expected, rel=1e-5)


def test_short_training_beats_random(small_config, tmp_path):
    from glasstwin.metrics.bound import compute_bound
    from glasstwin.policies import get_policy
    from glasstwin.runs.simulate import run_policy
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe
    from glasstwin.training.trainer import Trainer

    tr = Trainer(ROOT / "layouts/basic.yaml", tmp_path / "run", small_config, seed=1)
    summary = tr.train(iterations=4)
    assert summary["iterations"] == 4 and (tmp_path / "run/brain.onnx").exists()
    scene = compile_recipe(load_recipe(ROOT / "layouts/basic.yaml"))
    random_thr = run_policy(scene, get_policy("random", seed=0), hours=0.1)["kpis"]["throughput_per_h"]
    learned = summary["best"]
    assert learned["lost"] == 0
    assert learned["throughput_per_h"] > random_thr + 10.0
    assert learned["throughput_per_h"] <= compute_bound(scene)["bound_per_h"] * 1.01
    glass = summary["glass_in_training"]  # every glass of every training episode, accounted for
    assert glass["entered"] > 0 and glass["delivered"] > 0
    assert glass["entered"] == glass["delivered"] + glass["unprocessed"] + glass["lost"] + glass["inside"]
    assert glass["lost"] == glass["broken"] + glass["dropped"] + glass["overdue"] + glass["fault_scrapped"]


def test_resume_gives_same_parameters_and_actions(small_config, tmp_path):
    from glasstwin.training.trainer import Trainer, torch_chooser

    out = tmp_path / "run"
    first = Trainer(ROOT / "layouts/basic.yaml", out, small_config, seed=3)
    first.train(iterations=2)
    obs, mask = first.env._obs, first.env._mask
    params = {k: v.clone() for k, v in first.alg.actor.state_dict().items()}
    actions = torch_chooser(first.alg.actor)(obs, mask)
    with pytest.raises(GlasstwinError, match="--resume"):
        Trainer(ROOT / "layouts/basic.yaml", out, small_config)  # refuses to overwrite a run
    again = Trainer(ROOT / "layouts/basic.yaml", out, resume=True)
    assert again.iteration == 2 and again.seed == 3
    for k, v in again.alg.actor.state_dict().items():
        assert torch.equal(v, params[k]), k
    assert np.array_equal(torch_chooser(again.alg.actor)(obs, mask), actions)
    assert again.alg.learning_rate == first.alg.learning_rate
    before = first.env.cells.glass_counts()
    assert again.env.cells.glass_counts()["entered"] == before["entered"]  # the run's glass goes on from the checkpoint
    summary = again.train(iterations=3)
    assert again.iteration == 3 and summary["glass_in_training"]["entered"] > before["entered"]
    with pytest.raises(GlasstwinError, match="does not match this recipe"):
        Trainer(ROOT / "layouts/extension.yaml", out, resume=True)


def test_onnx_torchscript_and_pytorch_choose_the_same_actions(small_config, tmp_path):
    from glasstwin.policies.brain import load_brain
    from glasstwin.training.trainer import Trainer, torch_chooser

    tr = Trainer(ROOT / "layouts/extension.yaml", tmp_path / "run", small_config, seed=2)
    tr.train(iterations=1)
    tr.finish("test")
    rng = np.random.default_rng(0)
    obs_list, mask_list = [], []
    for _ in range(20):  # states along a random rollout
        obs_list.append(tr.env._obs.copy())
        mask_list.append(tr.env._mask.copy())
        m = tr.env._mask
        tr.env.step(torch.tensor([[rng.choice(np.flatnonzero(r))] for r in m], dtype=torch.float32))
    obs, mask = np.concatenate(obs_list), np.concatenate(mask_list).astype(np.float32)
    # The exported actor is the best checkpoint's; load it back to compare like with like.
    best = torch.load(tmp_path / "run/checkpoints/best.pt", weights_only=False)
    tr.alg.load(best["alg"], {"actor": True}, strict=True)
    torch_actions = torch_chooser(tr.alg.actor)(obs, mask)
    brain = load_brain(tmp_path / "run/brain.onnx")
    assert np.array_equal(brain.choose(obs, mask), torch_actions)
    scripted = torch.jit.load(str(tmp_path / "run/brain.pt"))
    a, logits = scripted(torch.from_numpy(obs), torch.from_numpy(mask))
    assert np.array_equal(a.numpy(), torch_actions)
    np.testing.assert_allclose(brain.logits(obs, mask), logits.detach().numpy(), rtol=1e-4, atol=1e-4)
    assert all(mask[np.arange(len(a)), a.numpy()] == 1)  # masked: always a valid action
    side = brain.sidecar
    assert side["inputs"]["obs"]["shape"][1] == obs.shape[1] and len(side["actions"]) == mask.shape[1]
    assert side["recipe"]["name"] == "extension"


def test_bad_training_config_names_the_field(tmp_path):
    from glasstwin.training.config import load_train_config

    p = tmp_path / "bad.yaml"
    p.write_text("env:\n  n_cels: 4\nalgorithm:\n  gamma: 2\n")
    with pytest.raises(GlasstwinError) as exc:
        load_train_config(p)
    text = "\n".join(exc.value.lines())
    assert "env.n_cels (line 2): unknown key 'n_cels'; did you mean 'n_cells'?" in text
    assert "algorithm.gamma (line 4)" in text


def test_shipped_training_configs_load_and_recommended_is_the_default():
    from glasstwin.training.config import TrainConfig, load_train_config

    for p in sorted((ROOT / "train").glob("*.yaml")):
        load_train_config(p)
    assert load_train_config(ROOT / "train/recommended.yaml").model_dump(exclude={"description"}) == TrainConfig().model_dump(
        exclude={"description"}
    )


def test_the_best_teacher_is_the_rule_that_delivers_most_on_the_recipe():
    """imitation.teacher: best clones fetch-ahead on stacked hands (its visit order leaves the lift where the
    chamber's get starts) and swap on the opposed hands of two_step_cluster (at the ceiling there)."""
    from glasstwin.runs.best_rule import best_scripted
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    for layout, rule, worse in (("extension", "fetch-ahead", "swap"), ("two_step_cluster", "swap", "fetch-ahead")):
        name, choice = best_scripted(compile_recipe(load_recipe(ROOT / "layouts" / f"{layout}.yaml")), 0.5, (0,))
        scores = choice["candidates"]
        assert name == rule and scores[rule]["throughput_per_h"] > scores[worse]["throughput_per_h"], (layout, scores)
        assert set(scores) == {"fab-rule", "backward", "swap", "fetch-ahead", "least-slack"}


def test_the_best_teacher_is_the_searched_cycle_where_it_runs_ahead_of_every_rule():
    """On robot_bound the best schedule's cycle is no rule's: the warm start's teacher follows it."""
    from glasstwin.engines.calibration import Calibration
    from glasstwin.runs.best_rule import CYCLE_POLICY, best_scripted
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    scene = compile_recipe(load_recipe(ROOT / "layouts" / "examples" / "robot_bound.yaml"))
    name, choice = best_scripted(scene, 0.5, (0,), Calibration.from_planner(scene), with_cycle=True)
    scores = choice["candidates"]
    assert name == CYCLE_POLICY and scores[name]["throughput_per_h"] > scores["fab-rule"]["throughput_per_h"], scores


def test_warm_start_clones_the_teacher(tmp_path):
    """Behaviour cloning from the swap sequence gives a greedy policy that moves glass like its teacher."""
    from glasstwin.training.trainer import Trainer

    cfg = dict(SMALL, imitation={"teacher": "swap", "decisions": 1024, "epochs": 30, "dagger_rounds": 0})
    p = tmp_path / "bc.yaml"
    p.write_text(yaml.safe_dump(cfg))
    tr = Trainer(ROOT / "layouts/extension.yaml", tmp_path / "run", p)
    tr.warm_start()
    assert tr.imitation["demonstrations"] == 1024 and tr.imitation["teacher_agreement"] > 0.9
    ev = tr.history[-1]
    assert ev["iteration"] == 0 and ev["lost"] == 0 and ev["fraction_of_bound"] > 0.5


def test_population_warm_starts_only_its_warm_members(tmp_path):
    """imitation.warm_members: 1 of 2: member 0 is cloned from swap, member 1 learns from random weights,
    and the run's sidecar and summary say which member started how; a count the population cannot hold is
    an error naming the field."""
    from glasstwin.training.config import load_train_config
    from glasstwin.training.population import make_trainer

    cfg = dict(SMALL, env={"n_cells": 4, "episode_hours": 0.1}, imitation={"teacher": "swap", "warm_members": 1})
    cfg["imitation"] |= {"steps_per_cell": 64, "decisions": 256, "epochs": 2, "dagger_rounds": 0}
    cfg["runner"] = dict(SMALL["runner"], population=2, eval_hours=0.05)
    path = tmp_path / "mixed.yaml"
    path.write_text(yaml.safe_dump(cfg))
    tr = make_trainer(ROOT / "layouts/extension.yaml", tmp_path / "run", path, seed=1)
    summary = tr.train(iterations=1)
    warm, scratch = tr.members
    assert warm.imitation is not None and warm.imitation["demonstrations"] == 2 * 64 and scratch.imitation is None
    assert summary["population"]["member_teachers"] == ["swap", None]
    sidecar = yaml.safe_load((tmp_path / "run/brain.json").read_text())
    assert sidecar["trained"]["population"]["member_teachers"] == ["swap", None]
    member_sidecar = yaml.safe_load((tmp_path / "run/members/m1/brain.json").read_text())
    assert member_sidecar["trained"]["trained_on"]["from_random_weights"] is True
    path.write_text(yaml.safe_dump(dict(cfg, imitation=cfg["imitation"] | {"warm_members": 3})))
    with pytest.raises(GlasstwinError, match="imitation.warm_members: 3 is more than the 2 members"):
        load_train_config(path)


@pytest.mark.slow  # a training run of about 2 min
def test_warm_start_record_reaches_the_steady_state_of_a_slow_cell(tmp_path):
    """The teacher's record covers each cell well past its start: on two_step_cluster (60 s depositions in two
    chambers) 32 decisions per cell saw only the filling of an empty cell and the clone of swap deadlocked
    (0 % of the ceiling); 256 decisions per cell give a clone at swap's level."""
    from glasstwin.training.trainer import Trainer

    cfg = {
        "env": {"n_cells": 32, "episode_hours": 0.25, "engine": "timed"},
        "imitation": {"teacher": "swap", "steps_per_cell": 256, "decisions": 8192, "dagger_rounds": 0},
        "runner": {"population": 1, "eval_hours": 0.5, "eval_cells": 1, "eval_engine": "timed"},
    }
    p = tmp_path / "bc.yaml"
    p.write_text(yaml.safe_dump(cfg))
    tr = Trainer(ROOT / "layouts/two_step_cluster.yaml", tmp_path / "run", p, seed=1)
    tr.warm_start()
    assert tr.imitation["recorded"] == 32 * 256 and tr.imitation["demonstrations"] == 8192
    ev = tr.history[-1]
    assert ev["lost"] == 0 and ev["fraction_of_bound"] > 0.85  # swap: 89 %


def test_a_dagger_round_records_the_teachers_answers_in_the_states_the_clone_reaches(tmp_path):
    """In a DAgger round the clone drives and the teacher labels: ``act`` is the teacher's action in the
    driver's state, ``took`` the driver's; the critic learns only from the teacher's own record; the
    warm start refits on every record and reports how often the clone agreed in its own states."""
    from glasstwin.training.imitation import _value_targets, collect_demonstrations
    from glasstwin.training.trainer import Trainer

    cfg = dict(SMALL, env=dict(SMALL["env"], n_cells=4), imitation={"teacher": "swap", "steps_per_cell": 64})
    cfg["imitation"] |= {"decisions": 128, "epochs": 2, "dagger_rounds": 1}
    p = tmp_path / "dagger.yaml"
    p.write_text(yaml.safe_dump(cfg))
    tr = Trainer(ROOT / "layouts/extension.yaml", tmp_path / "run", p)
    wait = tr.env.cells.cell.actions.wait
    demo = collect_demonstrations(tr.env, "swap", 8, driver=lambda obs, mask: np.full(len(obs), wait))
    assert (demo["took"] == wait).all() and (demo["act"] != wait).any()  # swap would have moved
    assert not bool(demo["teacher_drove"]) and not _value_targets(demo, 0.99, 1.0)[1].any()
    tr.warm_start()
    im = tr.imitation
    assert im["dagger_rounds"] == 1 and im["recorded"] == 2 * 4 * 64 and im["demonstrations"] == 2 * 128
    assert len(im["clone_agreement_in_its_own_states"]) == 1 and 0.0 <= im["clone_agreement_in_its_own_states"][0] <= 1.0


def test_unmasked_actor_leaves_invalid_actions_to_the_penalty(tmp_path):
    """env.masked: false is the paper's set-up: every action keeps a probability; the twin charges invalid ones."""
    from glasstwin.training.trainer import Trainer

    cfg = dict(SMALL, env=dict(SMALL["env"], masked=False, n_cells=4))
    p = tmp_path / "unmasked.yaml"
    p.write_text(yaml.safe_dump(cfg))
    tr = Trainer(ROOT / "layouts/basic.yaml", tmp_path / "run", p)
    logits = tr.alg.actor.logits(tr.env.get_observations())
    assert (tr.env._mask == 0).any() and bool((logits > -1e6).all())
    obs, rew, dones, extras = tr.env.step(torch.tensor([[float(tr.env._mask[c].argmin())] for c in range(4)]))
    assert (extras["terms"]["invalid"] < 0).all()  # an invalid action costs rewards.invalid_action


@pytest.mark.slow
def test_from_scratch_learner_leaves_the_backward_schedule_on_extension(tmp_path):
    """One learner of the shipped from-scratch configuration, seed 3: with entropy 0.01 it settled for good at
    the backward sequence's 75 % of the ceiling within 20 iterations; with the shipped bonus it is past 90 % of
    the ceiling within 60 (bench/bench_exploration.py measures every setting)."""
    from glasstwin.training.config import load_train_config
    from glasstwin.training.population import make_trainer

    cfg = load_train_config(ROOT / "train/from_scratch.yaml").model_dump()
    cfg["env"]["n_cells"] = 256
    cfg["runner"].update(population=1, eval_interval=20)
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(cfg))
    summary = make_trainer(ROOT / "layouts/extension.yaml", tmp_path / "run", path, seed=3).train(iterations=60)
    assert summary["best"]["lost"] == 0 and summary["best"]["fraction_of_bound"] > 0.9, summary["best"]


@pytest.mark.slow  # a from-scratch training run of about 2 min; test_short_training_beats_random covers learning
def test_from_scratch_config_learns_to_deliver_on_basic(tmp_path):
    """The shipped from-random-weights configuration, shortened: no teacher, the timed engine, and a brain
    whose greedy run delivers near the ceiling with nothing lost; curves.png and the phases' engines."""
    from glasstwin.training.config import load_train_config
    from glasstwin.training.population import make_trainer

    cfg = load_train_config(ROOT / "train/from_scratch.yaml")
    assert cfg.imitation.teacher is None and cfg.env.engine == "timed"
    assert cfg.runner.population > 1
    short = cfg.model_dump()
    short["env"]["n_cells"] = 64
    short["runner"].update(eval_interval=10, eval_cells=1, population=2)
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(short))
    tr = make_trainer(ROOT / "layouts/basic.yaml", tmp_path / "run", path, seed=1)
    summary = tr.train(iterations=20)
    best = summary["best"]
    assert best["lost"] == 0 and best["fraction_of_bound"] > 0.9, best
    assert summary["engines"] == {"imitation": None, "ppo": "timed", "evaluation": "timed"}
    assert summary["population"]["members"] == 2 and len(tr.members[0].env.cells.cell.time) == 32
    assert (tmp_path / "run/curves.png").stat().st_size > 10_000
    sidecar = yaml.safe_load((tmp_path / "run/brain.json").read_text())
    assert sidecar["trained"]["trained_on"]["from_random_weights"] is True
    assert sidecar["trained"]["population"]["chosen"] in (0, 1)
    # A killed population run resumes every member where it stopped.
    again = make_trainer(ROOT / "layouts/basic.yaml", tmp_path / "run", resume=True)
    assert [m.iteration for m in again.members] == [20, 20] and again.seed == 1
    assert again.train(iterations=21)["iterations"] == 21


def test_the_reward_rate_baseline_charges_each_step_the_recent_rate_and_a_resume_keeps_it(tmp_path):
    """algorithm.reward_rate_baseline: the stored reward of a step is its reward less the recent reward per second
    times its duration (a rate below zero, before anything is delivered, is not charged); after a rollout the rate
    is that rollout's (the first) or moves towards it, and a resumed run charges the rate it stopped at."""
    from glasstwin.training.population import make_trainer
    from glasstwin.training.trainer import Trainer

    cfg = dict(SMALL, algorithm=dict(SMALL["algorithm"], gamma=0.999, discount_unit_s=1.0, reward_rate_baseline=True))
    p = tmp_path / "rate.yaml"
    p.write_text(yaml.safe_dump(cfg))
    tr = Trainer(ROOT / "layouts/basic.yaml", tmp_path / "run", p)
    alg = tr.alg
    alg.reward_rate = 0.25
    obs = tr.env.get_observations()
    with torch.inference_mode():
        obs, rew, dones, extras = tr.env.step(alg.act(obs))
        alg.process_env_step(obs, rew, dones, extras)
    dt = extras["duration_s"].float().reshape(rew.shape)
    torch.testing.assert_close(alg.storage.rewards[0].reshape(rew.shape), rew - 0.25 * dt)
    alg.storage.clear()
    alg.reward_rate = -0.1  # only time penalties so far (nothing delivered): not charged, so they keep their urgency
    with torch.inference_mode():
        obs, rew, dones, extras = tr.env.step(alg.act(obs))
        alg.process_env_step(obs, rew, dones, extras)
    torch.testing.assert_close(alg.storage.rewards[0].reshape(rew.shape), rew)
    alg.storage.clear()
    tr.train(iterations=2)
    assert alg.reward_rate > 0 and alg._rollouts == 2  # basic delivers a glass every 20 s: 4 / 20 less the time penalty
    rate = alg.reward_rate
    again = make_trainer(ROOT / "layouts/basic.yaml", tmp_path / "run", resume=True)
    assert again.alg.reward_rate == pytest.approx(rate) and again.alg._rollouts == 2
