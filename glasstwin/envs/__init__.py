"""Environments over the one cell logic in :mod:`glasstwin.cell`.

* :func:`glasstwin.envs.dm.make_env`: a dm_control environment (``dm_env`` API), one cell.
* :class:`glasstwin.envs.batched.BatchedCells`: N cells for training, finished cells reset inside ``step``.
* :class:`glasstwin.envs.gym_env.GlassTwinGymEnv`: a Gymnasium adapter over the dm_control one.
"""
