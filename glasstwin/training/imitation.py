"""Warm start by behaviour cloning: the scripted dispatcher's decisions, learned before PPO.

ML-Agents offers the same (behavioural cloning from demonstrations). The teacher drives the
training cells in the twin; every decision is recorded with its observation and mask; the actor
is fitted by cross-entropy on the masked logits, and the critic by regression on the teacher's
semi-Markov discounted returns (the last part of each cell's record, whose return would be cut
short, is left out of the critic's targets). PPO then starts from a policy that already moves glass
and a critic that already knows what that is worth, instead of from uniform random dispatching.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from tensordict import TensorDict

from glasstwin.policies import get_policy
from glasstwin.training.config import ImitationConfig
from glasstwin.training.model import MASK_GROUP
from glasstwin.training.vecenv import CellVecEnv


def collect_demonstrations(
    env: CellVecEnv, teacher: str, steps: int, progress: Callable[[int], None] | None = None
) -> dict[str, np.ndarray]:
    """The teacher drives every training cell for ``steps`` decisions: arrays of shape (steps, cells, ...)."""
    policy = get_policy(teacher)
    cells = env.cells.cell
    obs, mask, act, rew, dur, done = [], [], [], [], [], []
    o, m = env._obs, env._mask
    for i in range(steps):
        a = np.array([policy(cells, c) for c in range(env.num_envs)], dtype=np.int64)
        obs.append(o)
        mask.append(m.astype(np.float32))
        act.append(a)
        out = env.cells.step(a)
        o, m = out["obs"], out["mask"]
        rew.append(out["reward"].astype(np.float32))
        dur.append(out["duration_s"].astype(np.float32))
        done.append(out["terminated"] | out["truncated"])
        env.sim_s_total += float(out["duration_s"].sum())
        env.decisions_total += env.num_envs
        if progress is not None:
            progress((i + 1) * env.num_envs)
    env._obs, env._mask = o, m
    return {k: np.stack(v) for k, v in dict(obs=obs, mask=mask, act=act, rew=rew, dur=dur, done=done).items()}


def discounted_returns(demo: dict[str, np.ndarray], gamma: float, unit_s: float | None) -> np.ndarray:
    T = demo["rew"].shape[0]
    disc = gamma ** (demo["dur"] / unit_s) if unit_s else np.full_like(demo["rew"], gamma)
    ret = np.zeros_like(demo["rew"])
    acc = np.zeros(demo["rew"].shape[1], dtype=np.float32)
    for t in reversed(range(T)):
        acc = demo["rew"][t] + disc[t] * acc * (~demo["done"][t])
        ret[t] = acc
    return ret


def clone(alg, demo: dict[str, np.ndarray], cfg: ImitationConfig, gamma: float, unit_s: float | None, seed: int) -> dict:
    """Fit actor (cross-entropy) and critic (returns) to ``cfg.decisions`` of the demonstrations, drawn at random
    from the whole record (its returns computed on the whole record); return the final losses."""
    T, N = demo["act"].shape
    ret = discounted_returns(demo, gamma, unit_s)
    # Critic targets only where at least ~one effective horizon of record follows.
    mean_dur_s = max(1e-3, float(demo["dur"].mean()))
    horizon_s = (unit_s or mean_dur_s) / max(1e-6, 1.0 - gamma)
    horizon = int(min(T // 2, max(1, np.ceil(horizon_s / mean_dur_s))))
    value_ok = np.zeros((T, N), dtype=bool)
    value_ok[: T - horizon] = True
    flat = lambda x: torch.from_numpy(np.ascontiguousarray(x.reshape(T * N, *x.shape[2:])))  # noqa: E731
    obs, mask, act = flat(demo["obs"]), flat(demo["mask"]), flat(demo["act"]).long()
    ret_t, ok = flat(ret).float(), flat(value_ok)
    actor, critic = alg.actor, alg.critic
    td_all = TensorDict({"policy": obs, MASK_GROUP: mask}, batch_size=[T * N])
    actor.update_normalization(td_all)
    critic.update_normalization(td_all)
    params = list(actor.parameters()) + list(critic.parameters())
    opt = torch.optim.Adam(params, lr=cfg.learning_rate)
    gen = torch.Generator().manual_seed(seed)
    fit = torch.randperm(T * N, generator=gen)[: cfg.decisions]  # spread over every cell's whole record
    ce_loss = v_loss = float("nan")
    scale = float(ret_t[ok].std().clamp(min=1e-3)) if ok.any() else 1.0
    for _ in range(cfg.epochs):
        perm = fit[torch.randperm(len(fit), generator=gen)]
        for start in range(0, len(fit), cfg.batch_size):
            idx = perm[start : start + cfg.batch_size]
            td = TensorDict({"policy": obs[idx], MASK_GROUP: mask[idx]}, batch_size=[len(idx)])
            logits = actor.logits(td)
            ce = torch.nn.functional.cross_entropy(logits, act[idx])
            v = critic(td).squeeze(-1)
            sel = ok[idx]
            vl = (((v - ret_t[idx]) / scale) ** 2)[sel].mean() if sel.any() else torch.zeros(())
            loss = ce + vl
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            opt.step()
            ce_loss, v_loss = ce.item(), vl.item()
    with torch.no_grad():
        agree = float((actor.logits(td_all).argmax(-1) == act).float().mean())
    return {
        "cross_entropy": ce_loss,
        "value_loss": v_loss,
        "teacher_agreement": agree,  # over the whole record, fitted or not
        "demonstrations": len(fit),
        "recorded": T * N,
    }
