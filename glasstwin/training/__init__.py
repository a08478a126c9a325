"""Training the dispatching policy with rsl-rl PPO over the batched twin.

The pieces plug into rsl-rl through its ``class_name`` configuration, without forking it:

* :mod:`.vecenv`: the rsl-rl ``VecEnv`` over :class:`~glasstwin.envs.batched.BatchedCells`.
* :mod:`.distribution`: a categorical distribution over the macro actions.
* :mod:`.model`: an MLP whose logits are masked by the valid-action mask (an observation group).
* :mod:`.ppo`: PPO with semi-Markov discounting (gamma per simulated second, not per decision).
* :mod:`.config`: the training configuration (YAML in ``train/``) and its rsl-rl dictionary.
* :mod:`.imitation`: the optional warm start from a scripted dispatcher.
* :mod:`.trainer`: the loop (one learner); :mod:`.population`: several learners, the best kept.
* :mod:`.selection`: the greedy evaluations and the ranking that picks the brain.
* :mod:`.checkpoint`: reading and writing checkpoints, the brain of any checkpoint.
* :mod:`.logs`: the TensorBoard scalars and the training curve; :mod:`.run_info`: what the brain was trained on.
* :mod:`.export`: the brain files (ONNX, TorchScript, JSON sidecar).
"""
