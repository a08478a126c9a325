"""PPO for decisions of unequal duration (a semi-Markov decision process).

A macro action lasts from a fraction of a second (an invalid action) to tens of seconds (a wait
for a process to end). Discounting per decision, as plain PPO does, makes a long wait look cheap
and a string of short moves look expensive, so the return stops measuring throughput. With
``discount_unit_s`` set, the discount of a step is ``gamma ** (duration_s / discount_unit_s)``:
``gamma`` is then the discount per ``discount_unit_s`` of simulated time, and the return is a
time-discounted sum of deliveries and time penalties, whatever the decisions' lengths. The step
durations reach the algorithm through ``extras["duration_s"]``. With ``discount_unit_s: null``
this is rsl-rl's PPO unchanged.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO


class SemiMarkovPPO(PPO):
    def __init__(self, *args, discount_unit_s: float | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.discount_unit_s = discount_unit_s
        st = self.storage
        self.step_discount = torch.full((st.num_transitions_per_env, st.num_envs, 1), self.gamma, device=self.device)

    def _discount(self, extras: dict) -> torch.Tensor:
        if self.discount_unit_s is None or "duration_s" not in extras:
            return torch.full((self.storage.num_envs, 1), self.gamma, device=self.device)
        dt = extras["duration_s"].to(self.device).float().reshape(-1, 1)
        return torch.pow(torch.tensor(self.gamma, device=self.device), dt / self.discount_unit_s)

    def process_env_step(self, obs, rewards, dones, extras) -> None:
        discount = self._discount(extras)
        self.step_discount[self.storage.step] = discount
        self.transition.rewards = rewards.clone()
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
