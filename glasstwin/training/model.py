"""The actor: rsl-rl's MLP with its logits masked by the cell's valid-action mask.

The mask travels as its own observation group (``action_mask``, 1 valid, 0 invalid), so the
distribution never sees an invalid action with nonzero probability. With ``masked=False`` the
model is the paper's set-up: every action may be chosen and the twin charges invalid ones with a
penalty (a no-op of one substep).
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np
import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from glasstwin.training.distribution import MASKED_LOGIT

MASK_GROUP = "action_mask"


def masked_logits(logits: torch.Tensor, mask: torch.Tensor, fill: float = MASKED_LOGIT) -> torch.Tensor:
    """Invalid actions (mask 0) get the logit ``fill``: zero probability, never the argmax.

    ``fill`` is an argument rather than a global so that TorchScript can compile the exported brain.
    """
    return torch.where(mask > 0.5, logits, torch.full_like(logits, fill))


def apply_mask(logits: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    return logits if mask is None else masked_logits(logits, mask)


class MaskedMLPModel(MLPModel):
    def __init__(self, obs: TensorDict, obs_groups: dict, obs_set: str, output_dim: int, masked: bool = True, **kw) -> None:
        super().__init__(obs, obs_groups, obs_set, output_dim, **kw)
        self.masked = masked

    def logits(self, obs: TensorDict) -> torch.Tensor:
        out = self.mlp(self.get_latent(obs))
        return apply_mask(out, obs[MASK_GROUP] if self.masked else None)

    def forward(self, obs: TensorDict, masks=None, hidden_state=None, stochastic_output: bool = False) -> torch.Tensor:
        logits = self.logits(obs)
        if stochastic_output:
            self.distribution.update(logits)
            return self.distribution.sample()
        return self.distribution.deterministic_output(logits)


class BrainModule(nn.Module):
    """The exported brain: ``(obs, action_mask) -> (action, logits)``, greedy, torch only.

    Inputs: ``obs`` float32 (N, obs_size), ``action_mask`` float32 (N, n_actions), 1 valid.
    Outputs: ``action`` int64 (N,), the chosen action index; ``logits`` float32 (N, n_actions),
    the masked logits (invalid actions at -1e9 when the brain was trained masked).
    """

    def __init__(self, model: MaskedMLPModel) -> None:
        super().__init__()
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        self.mlp = copy.deepcopy(model.mlp)
        self.masked = bool(model.masked)

    def forward(self, obs: torch.Tensor, action_mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logits = self.mlp(self.obs_normalizer(obs))
        if self.masked:
            logits = masked_logits(logits, action_mask)
        return torch.argmax(logits, dim=-1), logits


def torch_chooser(actor) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Greedy actions of a torch actor, as a chooser for :func:`glasstwin.runs.evaluate.run_chooser`."""

    def choose(obs: np.ndarray, mask: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            td = TensorDict(
                {"policy": torch.from_numpy(obs), MASK_GROUP: torch.from_numpy(mask.astype(np.float32))},
                batch_size=[len(obs)],
            )
            return actor.logits(td).argmax(-1).numpy()

    return choose
