# The seed paper's basic experiment (Table "Hyper parameters in PPO algorithm (Basic experiment)"):
#   batch size 5120, buffer size 102400, epsilon 0.2, gamma 0.99, lambda 0.95, learning rate 3.0e-4,
#   beta 500 (ML-Agents' entropy strength; read as 5.0e-3, ML-Agents' default, since 500 would drown the
#   objective), max steps 5.0e7, memory size 256 (an LSTM).
# Where we differ, and why:
#   - Rollout 32 cells x 32 decisions = 1024 (paper: 102400). Our decisions are macro actions lasting
#     seconds of physics; 102400 of them would take about ten minutes of twin time per update on two cores,
#     the whole budget. We keep the paper's minibatch-to-rollout ratio only roughly (4 minibatches of 256).
#   - No LSTM: with macro actions and the full observation (positions and distances of every glass) the
#     state is Markov, so memory buys nothing and costs time.
#   - Invalid actions are masked (zero probability). The paper let the agent pick them and penalised them;
#     set env.masked: false to reproduce that (rewards.invalid_action in the recipe is the penalty).
#   - Discount per decision, as in the paper (algorithm.discount_unit_s: null).
# Measured (bench/bench_paper_training.py, docs/benchmarks.md): from random weights on physics, 99.6 % of the
# ceiling on basic.yaml after 11 iterations (3 minutes on 2 cores), none lost; 1.1 % on extension.yaml.
description: The paper's basic-experiment PPO hyperparameters (full observation, per-decision discount).
env:
  engine: physics      # the paper trained in its physics (Unity); so do these
  n_cells: 32
  episode_hours: 0.25
  masked: true
  observation: full
algorithm:
  learning_rate: 3.0e-4
  num_learning_epochs: 3
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  discount_unit_s: null
  lam: 0.95
  entropy_coef: 5.0e-3
  schedule: fixed
actor: {hidden_dims: [128, 128], activation: elu, obs_normalization: true}
critic: {hidden_dims: [128, 128], activation: elu, obs_normalization: true}
imitation: {teacher: null}
runner:
  eval_engine: physics
  iterations: 40
  num_steps_per_env: 32
  save_interval: 5
  eval_interval: 2
  eval_hours: 0.25
  eval_cells: 2
