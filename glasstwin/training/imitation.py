"""Warm start by behaviour cloning: the scripted dispatcher's decisions, learned before PPO.

ML-Agents offers the same (behavioural cloning from demonstrations). The teacher drives the
training cells in the twin; every decision is recorded with its observation and mask; the actor
is fitted by cross-entropy on the masked logits, and the critic by regression on the teacher's
semi-Markov discounted returns (the last part of each cell's record, whose return would be cut
short, is left out of the critic's targets). PPO then starts from a policy that already moves glass
and a critic that already knows what that is worth, instead of from uniform random dispatching.

A clone that agrees with its teacher on 99.7 % of the teacher's own decisions can still drift, one
disagreement at a time, into states the teacher never visits, and there it has learned nothing: the clone
of fetch-ahead on ``faults`` delivered 60 % of the ceiling where fetch-ahead delivers 92 %. So after the
first fit the clone drives the cells itself for ``dagger_rounds`` more records, the teacher (a function of
the cell's state, so it can answer in any state) labels every decision it meets, and the actor is fitted
again on everything recorded so far (DAgger, Ross, Gordon and Bagnell 2011). The critic is fitted on the
teacher's own record only: its returns are what the teacher's schedule is worth.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from tensordict import TensorDict

from glasstwin.runs.simulate import named_policy
from glasstwin.training.config import ImitationConfig
from glasstwin.training.model import MASK_GROUP
from glasstwin.training.vecenv import CellVecEnv

Chooser = Callable[[np.ndarray, np.ndarray], np.ndarray]
BEST = "best"  # imitation.teacher: the scripted dispatcher that does best on the recipe


def collect_demonstrations(
    env: CellVecEnv,
    teacher: str,
    steps: int,
    progress: Callable[[int], None] | None = None,
    driver: Chooser | None = None,
) -> dict[str, np.ndarray]:
    """Every training cell makes ``steps`` decisions and the teacher labels each: arrays of shape (steps,
    cells, ...). The teacher drives the cells, or ``driver`` (``choose(obs, mask) -> actions``, the clone in a
    DAgger round) does, and ``act`` is then what the teacher would have done in the state the driver reached
    (``took``: what the driver did)."""
    policy = named_policy(teacher)
    cells = env.cells.cell
    obs, mask, act, took, rew, dur, done = [], [], [], [], [], [], []
    o, m = env._obs, env._mask
    for i in range(steps):
        a = np.array([policy(cells, c) for c in range(env.num_envs)], dtype=np.int64)
        taken = a if driver is None else np.asarray(driver(o, m), dtype=np.int64)
        obs.append(o)
        mask.append(m.astype(np.float32))
        act.append(a)
        took.append(taken)
        out = env.cells.step(taken)
        o, m = out["obs"], out["mask"]
        rew.append(out["reward"].astype(np.float32))
        dur.append(out["duration_s"].astype(np.float32))
        done.append(out["terminated"] | out["truncated"])
        env.sim_s_total += float(out["duration_s"].sum())
        env.decisions_total += env.num_envs
        if progress is not None:
            progress((i + 1) * env.num_envs)
    env._obs, env._mask = o, m
    record = dict(obs=obs, mask=mask, act=act, took=took, rew=rew, dur=dur, done=done)
    demo = {k: np.stack(v) for k, v in record.items()}
    demo["teacher_drove"] = np.array(driver is None)
    return demo


def discounted_returns(demo: dict[str, np.ndarray], gamma: float, unit_s: float | None) -> np.ndarray:
    T = demo["rew"].shape[0]
    disc = gamma ** (demo["dur"] / unit_s) if unit_s else np.full_like(demo["rew"], gamma)
    ret = np.zeros_like(demo["rew"])
    acc = np.zeros(demo["rew"].shape[1], dtype=np.float32)
    for t in reversed(range(T)):
        acc = demo["rew"][t] + disc[t] * acc * (~demo["done"][t])
        ret[t] = acc
    return ret


def _flat(x: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(x.reshape(x.shape[0] * x.shape[1], *x.shape[2:])))


def _value_targets(demo: dict[str, np.ndarray], gamma: float, unit_s: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Returns of one record and where they are critic targets: where the teacher drove, and at least ~one
    effective horizon of record follows (a return cut short by the record's end would teach too little)."""
    T, N = demo["act"].shape
    ret = discounted_returns(demo, gamma, unit_s)
    mean_dur_s = max(1e-3, float(demo["dur"].mean()))
    horizon_s = (unit_s or mean_dur_s) / max(1e-6, 1.0 - gamma)
    horizon = int(min(T // 2, max(1, np.ceil(horizon_s / mean_dur_s))))
    value_ok = np.zeros((T, N), dtype=bool)
    if bool(demo.get("teacher_drove", True)):
        value_ok[: T - horizon] = True
    return ret, value_ok


def clone(alg, demos: list[dict[str, np.ndarray]], cfg: ImitationConfig, gamma: float, unit_s: float | None, seed: int) -> dict:
    """Fit actor (cross-entropy) and critic (returns) to ``cfg.decisions`` decisions of each record, drawn at
    random from the whole record (its returns computed on the whole record); return the final losses and the
    agreement with the teacher on the last record (for a DAgger round, in the states the clone reached)."""
    targets = [_value_targets(d, gamma, unit_s) for d in demos]
    obs = torch.cat([_flat(d["obs"]) for d in demos])
    mask = torch.cat([_flat(d["mask"]) for d in demos])
    act = torch.cat([_flat(d["act"]) for d in demos]).long()
    ret_t = torch.cat([_flat(r) for r, _ in targets]).float()
    ok = torch.cat([_flat(v) for _, v in targets])
    sizes = [d["act"].size for d in demos]
    actor, critic = alg.actor, alg.critic
    td_all = TensorDict({"policy": obs, MASK_GROUP: mask}, batch_size=[len(act)])
    actor.update_normalization(td_all)
    critic.update_normalization(td_all)
    params = list(actor.parameters()) + list(critic.parameters())
    opt = torch.optim.Adam(params, lr=cfg.learning_rate)
    gen = torch.Generator().manual_seed(seed)
    starts = np.cumsum([0, *sizes[:-1]])
    fit = torch.cat([int(s0) + torch.randperm(n, generator=gen)[: cfg.decisions] for s0, n in zip(starts, sizes, strict=True)])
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
    last = slice(int(starts[-1]), None)
    with torch.no_grad():
        agree = float((actor.logits(td_all[last]).argmax(-1) == act[last]).float().mean())
    return {
        "cross_entropy": ce_loss,
        "value_loss": v_loss,
        "teacher_agreement": agree,  # over the whole last record, fitted or not
        "demonstrations": len(fit),
        "recorded": len(act),
    }
