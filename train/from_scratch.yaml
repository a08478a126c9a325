# PPO from random weights: no teacher, no demonstrations. Most samples on the timed engine.
# Three settings differ from a textbook PPO, each measured on extension (docs/training.md):
#   - reward_rate_baseline with gamma 0.999 per simulated second: each step is charged the recent reward per
#     second times its duration (an average-reward return), so schedules rank by their throughput. At 0.99 per
#     second the return ranks fetch-ahead's schedule (99.4 % of the ceiling) 3.4 % below swap's (94.4 %), since it
#     delivers each glass later in its cycle (bench/bench_discount.py), and every learner settled at 95.6 %;
#     0.998 without the baseline settled there too. A rate below zero (nothing delivered yet) is not charged,
#     so the time penalty keeps its urgency: on a three-step cell (layouts/examples/three_step.yaml) that is the
#     difference between no delivery in 5 minutes and 82 % of the ceiling (docs/training.md).
#   - entropy_coef 0.2: advantages are normalised to unit spread, so 0.01-0.05 is too little to matter; with it
#     a learner settled for good in the backward schedule (75 % of the ceiling) within 20 iterations on some
#     seeds. With 0.2 every learner tried left it and found a schedule ahead of the swap sequence.
#   - eval_hours 1.0: a quarter hour cannot tell the swap-like schedule (94.5 %) from the better one (95.6 %).
description: From scratch - masked PPO from random weights on the timed engine, an average-reward return per simulated second.
env:
  n_cells: 768          # three learners of 256 cells (runner.population)
  episode_hours: 0.25
  nthread: 0
  engine: timed
  masked: true
  observation: compact
algorithm:
  learning_rate: 3.0e-4
  num_learning_epochs: 4
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.999
  reward_rate_baseline: true  # docs/training.md: the learners reach the best schedule, not swap's
  discount_unit_s: 1.0
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.2     # 0.01-0.05: some seeds settle at 75 % (docs/training.md)
  max_grad_norm: 1.0
  schedule: fixed
actor: {hidden_dims: [128, 128], activation: tanh, obs_normalization: true}
critic: {hidden_dims: [128, 128], activation: tanh, obs_normalization: true}
imitation: {teacher: null}
runner:
  iterations: 100000
  population: 3         # three learners of 256 cells; the brain is the best one (a learner can settle early)
  num_steps_per_env: 32
  save_interval: 20
  eval_interval: 10
  eval_hours: 1.0
  eval_cells: 4
  record_evals: false
  eval_engine: timed
