# The defaults we recommend (also what `glasstwin train` uses without --config; a test keeps the two equal).
# What differs from the paper, and why (each measured; see docs/benchmarks.md and docs/training.md):
#   - Masked actions: invalid actions get zero probability instead of a penalty, so no experience is
#     spent learning what the twin already knows is impossible.
#   - Semi-Markov discount: gamma 0.99 per 10 s of simulated time (discount_unit_s), not per decision.
#     Decisions last from a few milliseconds to tens of seconds; per-decision discounting makes long
#     waits look cheap, so the return stops measuring throughput.
#   - Warm start by behaviour cloning from the swap sequence (the one-hand backward sequence on a
#     one-hand robot), as ML-Agents offers, then PPO with a small step and little entropy so it refines
#     rather than forgets. Plain PPO from random weights reaches the bound on the basic layout within
#     minutes but plateaus near 77-80 % on the two-hand extension layout (measured).
#   - The brain is the checkpoint with the best greedy evaluation (fewest glass lost, then throughput).
description: Recommended - masked PPO, discount per simulated second, warm start from the swap sequence.
env:
  n_cells: 32
  episode_hours: 0.25
  nthread: 0
  engine: physics      # or timed: actions take the durations measured on physics (fast; loses no glass)
  masked: true
  observation: null
algorithm:
  learning_rate: 1.0e-4
  num_learning_epochs: 5
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  discount_unit_s: 10.0
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.002
  max_grad_norm: 1.0
  schedule: adaptive
  desired_kl: 0.01
actor: {hidden_dims: [128, 128], activation: elu, obs_normalization: true}
critic: {hidden_dims: [128, 128], activation: elu, obs_normalization: true}
imitation:
  teacher: swap
  decisions: 8192
  epochs: 20
  batch_size: 512
  learning_rate: 1.0e-3
runner:
  iterations: 60
  num_steps_per_env: 32
  save_interval: 5
  eval_interval: 5
  eval_hours: 0.25
  eval_cells: 2
  record_evals: false
  eval_engine: physics  # the figures that count come from the physics engine
