"""PPO for decisions of unequal duration (a semi-Markov decision process).

A macro action lasts from a fraction of a second (an invalid action) to tens of seconds (a wait
for a process to end). Discounting per decision, as plain PPO does, makes a long wait look cheap
and a string of short moves look expensive, so the return stops measuring throughput. With
``discount_unit_s`` set, the discount of a step is ``gamma ** (duration_s / discount_unit_s)``:
``gamma`` is then the discount per ``discount_unit_s`` of simulated time, and the return is a
time-discounted sum of deliveries and time penalties, whatever the decisions' lengths. The step
durations reach the algorithm through ``extras["duration_s"]``. With ``discount_unit_s: null``
this is rsl-rl's PPO unchanged.

With ``reward_rate_baseline`` each step's reward is charged ``rho * duration_s``, ``rho`` the reward per
simulated second of the recent rollouts (a moving average; an average-reward, or differential, return). A
throughput objective ranks schedules by their long-run rate, which a discount ranks only when it is long: at 0.99
per second the return prefers a schedule that delivers each glass sooner in a slower cycle to one that delivers
later in a faster one (``bench/bench_discount.py``). Charged for its time at the going rate, a step's return
measures how much it beats that rate, which stays bounded as ``gamma`` goes to 1. A rate below zero is not
charged: before anything is delivered the rate is the time penalty's, and charging it would cancel the penalty,
so a learner on a cell where the first delivery is far off (three steps) would feel no hurry to find it.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO


class SemiMarkovPPO(PPO):
    def __init__(self, *args, discount_unit_s: float | None = None, reward_rate_baseline: bool = False, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.discount_unit_s = discount_unit_s
        self.reward_rate_baseline = reward_rate_baseline
        self.reward_rate = 0.0  # reward per simulated second of the recent rollouts (with reward_rate_baseline)
        self._rollouts = 0
        self._reward_sum = 0.0
        self._time_sum = 0.0
        st = self.storage
        self.step_discount = torch.full((st.num_transitions_per_env, st.num_envs, 1), self.gamma, device=self.device)

    def save(self) -> dict:
        """rsl-rl's saved models, and the reward rate a resumed run goes on charging."""
        return {**super().save(), "reward_rate": self.reward_rate, "reward_rate_rollouts": self._rollouts}

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        if load_cfg is None or load_cfg.get("iteration"):  # a resume, not an actor copied in
            self.reward_rate = float(loaded_dict.get("reward_rate", 0.0))
            self._rollouts = int(loaded_dict.get("reward_rate_rollouts", 0))
        return super().load(loaded_dict, load_cfg, strict)

    def _discount(self, dt: torch.Tensor | None) -> torch.Tensor:
        """Each cell's discount of this step, from its duration (s, one per cell) where the cell reports it."""
        if self.discount_unit_s is None or dt is None:
            return torch.full((self.storage.num_envs, 1), self.gamma, device=self.device)
        return torch.pow(torch.tensor(self.gamma, device=self.device), dt.reshape(-1, 1) / self.discount_unit_s)

    def process_env_step(self, obs, rewards, dones, extras) -> None:
        dt = extras["duration_s"].to(self.device).float() if "duration_s" in extras else None
        discount = self._discount(dt)
        self.step_discount[self.storage.step] = discount
        self.transition.rewards = rewards.clone()
        if self.reward_rate_baseline and dt is not None:
            dt = dt.reshape(rewards.shape)
            self._reward_sum += float(rewards.sum())
            self._time_sum += float(dt.sum())
            self.transition.rewards -= max(self.reward_rate, 0.0) * dt
        self.transition.dones = dones
        if "time_outs" in extras:
            # Bootstrap a truncated episode with the value of the state it was cut in.
            self.transition.rewards += torch.squeeze(
                discount * self.transition.values * extras["time_outs"].unsqueeze(1).to(self.device), 1
            )
        self.storage.add_transition(self.transition)
        self.transition.clear()
        self.actor.reset(dones)
        self.critic.reset(dones)

    def compute_returns(self, obs) -> None:
        if self.reward_rate_baseline and self._time_sum > 0:  # the next rollout is charged at the recent rate
            rate = self._reward_sum / self._time_sum
            self.reward_rate = rate if self._rollouts == 0 else 0.8 * self.reward_rate + 0.2 * rate
            self._rollouts += 1
            self._reward_sum = self._time_sum = 0.0
        st = self.storage
        last_values = self.critic(obs).detach()
        advantage = 0
        for step in reversed(range(st.num_transitions_per_env)):
            next_values = last_values if step == st.num_transitions_per_env - 1 else st.values[step + 1]
            not_terminal = 1.0 - st.dones[step].float()
            g = self.step_discount[step]
            delta = st.rewards[step] + not_terminal * g * next_values - st.values[step]
            advantage = delta + not_terminal * g * self.lam * advantage
            st.returns[step] = advantage + st.values[step]
        st.advantages = st.returns - st.values
        if not self.normalize_advantage_per_mini_batch:
            st.advantages = (st.advantages - st.advantages.mean()) / (st.advantages.std() + 1e-8)
