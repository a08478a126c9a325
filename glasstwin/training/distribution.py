"""A categorical distribution over the cell's macro actions, as an rsl-rl distribution module.

rsl-rl ships only continuous distributions. Its storage keeps actions as float tensors of width
``num_actions``, so the environment declares one action column and this distribution writes the
chosen index there as a float. The masking itself happens upstream, in the model, which sets the
logits of invalid actions to a large negative number before they reach :meth:`update`; a finite
number (not ``-inf``) keeps the KL divergence and the entropy free of ``0 * inf``.
"""

from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.modules.distribution import Distribution
from torch.distributions import Categorical

MASKED_LOGIT = -1e9


class ArgmaxOutput(nn.Module):
    """The greedy action of a vector of logits, as an (N, 1) float column (export-friendly)."""

    def forward(self, logits: torch.Tensor) -> torch.Tensor:
        return torch.argmax(logits, dim=-1, keepdim=True).to(logits.dtype)


class MaskedCategorical(Distribution):
    """Categorical over ``num_choices`` actions; ``output_dim`` must be 1 (one index column)."""

    def __init__(self, output_dim: int, num_choices: int, init_logit_scale: float = 0.01) -> None:
        super().__init__(output_dim)
        if output_dim != 1:
            raise ValueError(f"MaskedCategorical writes one action column, got output_dim={output_dim}")
        self.num_choices = int(num_choices)
        self.init_logit_scale = init_logit_scale
        self._dist: Categorical | None = None
        Categorical.set_default_validate_args(False)

    def update(self, mlp_output: torch.Tensor) -> None:
        self._dist = Categorical(logits=mlp_output)

    def sample(self) -> torch.Tensor:
        return self._dist.sample().unsqueeze(-1).float()

    def deterministic_output(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return torch.argmax(mlp_output, dim=-1, keepdim=True).float()

    def as_deterministic_output_module(self) -> nn.Module:
        return ArgmaxOutput()

    @property
    def input_dim(self) -> int:
        return self.num_choices

    @property
    def mean(self) -> torch.Tensor:
        return self._dist.probs.argmax(dim=-1, keepdim=True).float()

    @property
    def std(self) -> torch.Tensor:
        """Spread of the action index under the distribution (logged by rsl-rl as 'action std')."""
        p = self._dist.probs
        idx = torch.arange(self.num_choices, dtype=p.dtype, device=p.device)
        m = (p * idx).sum(-1, keepdim=True)
        return ((p * (idx - m) ** 2).sum(-1, keepdim=True)).sqrt()

    @property
    def entropy(self) -> torch.Tensor:
        return self._dist.entropy()

    @property
    def params(self) -> tuple[torch.Tensor, ...]:
        return (self._dist.logits,)

    def log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        return self._dist.log_prob(outputs.squeeze(-1).long())

    def kl_divergence(self, old_params: tuple[torch.Tensor, ...], new_params: tuple[torch.Tensor, ...]) -> torch.Tensor:
        old = torch.log_softmax(old_params[0], dim=-1)
        new = torch.log_softmax(new_params[0], dim=-1)
        return (old.exp() * (old - new)).sum(-1)

    def init_mlp_weights(self, mlp: nn.Module) -> None:
        """Small last-layer weights: a near-uniform first policy over the valid actions."""
        last = [m for m in mlp.modules() if isinstance(m, nn.Linear)][-1]
        nn.init.orthogonal_(last.weight, gain=self.init_logit_scale)
        nn.init.zeros_(last.bias)
