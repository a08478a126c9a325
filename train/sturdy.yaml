# train/recommended.yaml with randomised process times: every training episode multiplies the recipe's
# process times by its own factor from [0.8, 1.2], and the teacher's demonstrations are drawn on the same
# cells, so the clone and the learners meet a range of times, not one. The brain is still picked on the
# recipe's own times. Why: the recommended brain on two_step_cluster (the clone of swap) delivers nothing
# with every process time at 0.8x or 1.2x (docs/benchmarks.md, "A brain that holds up").
description: Sturdy - recommended.yaml trained on process times scaled by 0.8 to 1.2 (each episode its own factor), so the brain holds up when the recipe's times change.
env:
  n_cells: 768         # three learners of 256 cells (runner.population)
  episode_hours: 0.25
  nthread: 0
  engine: timed        # physics: contact physics in training too (about 200 times fewer decisions per second)
  masked: true
  random_start_decisions: 0
  observation: compact
  process_time_scale: [0.8, 1.2]   # each training episode (and the teacher's demonstrations) on its own factor; evaluations on the recipe
algorithm:
  learning_rate: 3.0e-4
  num_learning_epochs: 4
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  discount_unit_s: 1.0
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.2     # as from_scratch.yaml; on cleaning 97.0 % of the ceiling against 95.5 % with 0.01 (docs/benchmarks.md)
  max_grad_norm: 1.0
  schedule: fixed
  desired_kl: 0.01
actor: {hidden_dims: [128, 128], activation: tanh, obs_normalization: true}
critic: {hidden_dims: [128, 128], activation: tanh, obs_normalization: true}
imitation:
  teacher: best
  steps_per_cell: 256  # each cell runs 256 teacher decisions: the clone must see the steady state, not only the start
  decisions: 8192      # fitted on 8192 of them, drawn at random
  warm_members: 1      # the first learner starts from the clone, the other two from random weights
  dagger_rounds: 2     # then the clone drives twice more and the teacher labels its states (faults: 60 -> 95 %)
  epochs: 20
  batch_size: 512
  learning_rate: 1.0e-3
runner:
  iterations: 3000
  population: 3        # three learners of 256 cells (one warm-started); the brain is the best one
  num_steps_per_env: 32
  save_interval: 20
  eval_interval: 10
  eval_hours: 1.0
  eval_cells: 16       # 4 (from_scratch.yaml) picked a faults checkpoint that overfitted its 4 cells (docs/benchmarks.md)
  record_evals: false
  eval_engine: timed   # picks the brain; the figures that count come from `glasstwin eval` on physics
