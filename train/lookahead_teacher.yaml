# train/recommended.yaml with the look-ahead dispatcher as the teacher of the warm start (docs/lookahead.md):
# the look-ahead labels each decision of the warm learner's cells (first as it drives them, then in one DAgger
# round where the clone drives), the clone is fitted on those labels, then PPO runs as in recommended.yaml.
# Labels cost what the look-ahead costs (tens to hundreds of ms where its rules disagree), so the warm learner
# has 32 cells, not 256. The brain runs at a brain's cost (onnxruntime), not the look-ahead's.
# Measured in docs/benchmarks.md ("A brain distilled from the look-ahead").
description: Distilled from the look-ahead - the recommended PPO, one learner of three warm-started from a clone of the look-ahead dispatcher (docs/lookahead.md).
env:
  n_cells: 96          # three learners of 32 cells: the look-ahead labels every decision of the warm learner's cells
  episode_hours: 0.25
  nthread: 0
  engine: timed        # physics: contact physics in training too (about 200 times fewer decisions per second)
  masked: true
  random_start_decisions: 0
  observation: compact
  process_time_scale: null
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
  teacher: lookahead   # tens to hundreds of ms per decision it labels where its rules disagree
  steps_per_cell: 128  # 32 cells x 128 decisions per record: about 4,000 labels
  decisions: 4096      # fitted on 4096 of them, drawn at random
  warm_members: 1      # the first learner starts from the clone, the other two from random weights
  dagger_rounds: 1     # then the clone drives once more and the look-ahead labels its states
  epochs: 20
  batch_size: 512
  learning_rate: 1.0e-3
runner:
  iterations: 3000
  population: 3        # three learners of 32 cells (one warm-started); the brain is the best one
  num_steps_per_env: 32
  save_interval: 20
  eval_interval: 10
  eval_hours: 1.0
  eval_cells: 16       # 4 (from_scratch.yaml) picked a faults checkpoint that overfitted its 4 cells (docs/benchmarks.md)
  record_evals: false
  eval_engine: timed   # picks the brain; the figures that count come from `glasstwin eval` on physics
