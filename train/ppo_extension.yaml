# The seed paper's extension experiment (Table "Hyper parameters in PPO algorithm (Extension experiment)"):
#   batch size 32, buffer size 63, epsilon 1.0, gamma 0.01, lambda 0.95, learning rate 3.0e-4, beta 500
#   (read as 5.0e-3), max steps 5.0e7, memory size 1536 (an LSTM). The paper cut the observation down to
#   each chamber's glass state and the robot's heading (our "compact" set) because it could not learn
#   this layout with the full one, and found that a smaller gamma gave better schedules.
# Where we differ, and why:
#   - Rollout 8 cells x 8 decisions = 64 (the paper's buffer of 63, rounded to our batch of cells),
#     minibatches of 32 as in the paper.
#   - gamma 0.01 per decision makes the agent nearly myopic: the +4 for a delivered glass reaches only
#     the last decision before it. We keep it here to reproduce the paper; train/recommended.yaml shows
#     what we use instead (a discount per simulated second and a warm start).
#   - No LSTM (the compact observation carries the timers that make the state Markov).
#   - Invalid actions masked; env.masked: false restores the paper's penalties.
# Measured (bench/bench_paper_training.py, docs/benchmarks.md): in 3 minutes on physics the brain delivers nothing
# (gamma 0.01 to 0.9 per decision); gamma 0.99 per decision 58.9 %, 0.998 per simulated second 79.6 % of the ceiling.
description: The paper's extension-experiment PPO hyperparameters (compact observation, gamma 0.01).
env:
  engine: physics      # the paper trained in its physics (Unity); so do these
  n_cells: 8
  episode_hours: 0.25
  masked: true
  observation: compact
algorithm:
  learning_rate: 3.0e-4
  num_learning_epochs: 3
  num_mini_batches: 2
  clip_param: 1.0
  gamma: 0.01
  discount_unit_s: null
  lam: 0.95
  entropy_coef: 5.0e-3
  schedule: fixed
actor: {hidden_dims: [128, 128], activation: elu, obs_normalization: true}
critic: {hidden_dims: [128, 128], activation: elu, obs_normalization: true}
imitation: {teacher: null}
runner:
  eval_engine: physics
  iterations: 2000
  num_steps_per_env: 8
  save_interval: 50
  eval_interval: 50
  eval_hours: 0.25
  eval_cells: 2
