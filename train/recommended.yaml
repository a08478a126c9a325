# The defaults we recommend (also what `glasstwin train` uses without --config; a test keeps the two equal).
# train/from_scratch.yaml with a warm start and the plain discount (0.99 per second, no reward-rate baseline, as
# its figures were measured): the same masked PPO on the timed engine, after a clone of the
# best scripted dispatcher on the recipe (imitation.teacher: best; fetch-ahead on stacked hands, swap on most
# opposed ones, backward on one hand; on a deterministic cell whose searched best cycle delivers more than every
# rule, that cycle: docs/lookahead.md). What differs from the paper, and why
# (each measured; see docs/benchmarks.md and docs/training.md):
#   - Samples first: PPO runs on the timed engine (each action takes the duration measured for it on the
#     physics engine), about 20,000 decisions per second on 2 cores instead of about 100 on physics. The
#     same PPO on physics was sample-starved and settled at the fab rule's level (80 % of the ceiling).
#     Evaluate the brain on physics afterwards: `glasstwin eval RECIPE --policy RUN/brain.onnx`.
#   - Masked actions: invalid actions get zero probability instead of a penalty.
#   - Semi-Markov discount: gamma 0.99 per simulated second (discount_unit_s), not per decision, so the
#     return measures time, not decisions.
#   - Warm start by behaviour cloning from the best scripted rule, as ML-Agents offers, then two DAgger rounds (the clone
#     drives, the teacher labels the states it reaches: a clone that agreed on 99.7 % of the teacher's own
#     decisions still drifted into states the teacher never visits, 60 % of the ceiling on faults), for one learner of three.
#     The best rule depends on the robot: fetch-ahead on stacked hands (99.0 % of the ceiling on extension against
#     swap's 94.4 %), swap on opposed ones, where a rotate brings the acting hand (99.2 % on two_step_cluster
#     against fetch-ahead's 96.4 %); at this discount no learner from random weights finds either rule's visit order.
#     PPO then explores from there with the from-scratch step size and entropy. The other two learn from
#     random weights (imitation.warm_members): a clone held its learner at swap's schedule where learners from
#     random weights found better ones (extension_variable, cleaning). Report warm-started results apart
#     from scratch.
#   - Three learners side by side (runner.population), each on 256 cells with its own seed; the brain is the
#     checkpoint with the best greedy evaluation over all of them (fewest stalled cells, then fewest glass lost
#     but to faults, then throughput), on 16 cells x 1 simulated hour of the timed engine.
description: Recommended - masked PPO on the timed engine, discount per simulated second, one learner of three warm-started from the best scripted rule.
env:
  n_cells: 768         # three learners of 256 cells (runner.population)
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
