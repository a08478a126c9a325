"""The brain file outside training: an ONNX policy run through onnxruntime, without torch.

``load_brain`` reads ``brain.onnx`` and its ``brain.json`` sidecar (see
:mod:`glasstwin.training.export`) and checks that the brain fits the recipe it is asked to run:
the same number of observations and actions, and, if the recipe's SHA-256 differs from the one it
was trained on, a warning naming both, since a brain generalises only so far.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glasstwin.errors import GlasstwinError
from glasstwin.recipe import Recipe

BRAIN_FORMAT = "glasstwin-brain/1"


def recipe_fingerprint(recipe: Recipe) -> dict:
    """The recipe a brain was trained for. The hash leaves out the observation set: that is the brain's own
    input (recorded in its sidecar and used whatever the recipe says), not a property of the cell."""
    cell = recipe.model_dump_json(exclude={"observation"})
    text = recipe.model_dump_json()
    return {"name": recipe.name, "sha256": hashlib.sha256(cell.encode()).hexdigest(), "recipe": json.loads(text)}


@dataclass
class Brain:
    path: Path
    sidecar: dict
    session: object

    @property
    def obs_size(self) -> int:
        return int(self.sidecar["inputs"]["obs"]["shape"][1])

    @property
    def n_actions(self) -> int:
        return len(self.sidecar["actions"])

    @property
    def observation(self) -> str:
        return self.sidecar["observation"]

    def choose(self, obs: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Greedy action indices for a batch of observations and masks."""
        action, _ = self.session.run(
            ["action", "logits"], {"obs": obs.astype(np.float32), "action_mask": mask.astype(np.float32)}
        )
        return action.astype(np.int64)

    def decide(self, obs: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Greedy actions and the policy's probabilities over the valid actions (0 on the masked ones)."""
        action, logits = self.session.run(
            ["action", "logits"], {"obs": obs.astype(np.float32), "action_mask": mask.astype(np.float32)}
        )
        valid = mask > 0
        z = np.where(valid, logits, -np.inf)
        z = z - z.max(axis=1, keepdims=True)
        p = np.where(valid, np.exp(z), 0.0)
        return action.astype(np.int64), p / p.sum(axis=1, keepdims=True)

    def logits(self, obs: np.ndarray, mask: np.ndarray) -> np.ndarray:
        return self.session.run(["logits"], {"obs": obs.astype(np.float32), "action_mask": mask.astype(np.float32)})[0]

    def check(self, recipe: Recipe, obs_size: int, n_actions: int) -> list[str]:
        """Raise if the brain cannot drive this recipe's cell; return warnings if it may not fit it well."""
        problems = []
        if n_actions != self.n_actions:
            problems.append(f"the brain has {self.n_actions} actions, recipe '{recipe.name}' has {n_actions}")
        if obs_size != self.obs_size:
            problems.append(
                f"the brain reads {self.obs_size} observations ({self.observation}), recipe '{recipe.name}' gives {obs_size}"
            )
        if problems:
            trained = self.sidecar["recipe"]["name"]
            raise GlasstwinError([p + f" (it was trained for '{trained}')" for p in problems], str(self.path))
        fp = recipe_fingerprint(recipe)
        if fp["sha256"] != self.sidecar["recipe"]["sha256"]:
            return [
                f"the brain was trained for recipe '{self.sidecar['recipe']['name']}' "
                f"({self.sidecar['recipe']['sha256'][:12]}), not this one ({fp['sha256'][:12]}): results may differ"
            ]
        return []


def load_brain(path: str | Path) -> Brain:
    """Load ``brain.onnx`` (or a run folder, or the ``.json``) with onnxruntime."""
    p = Path(path)
    if p.is_dir():
        p = p / "brain.onnx"
    if p.suffix == ".json":
        p = p.with_suffix(".onnx")
    side = p.with_suffix(".json")
    for f, what in ((p, "brain ONNX file"), (side, "brain sidecar (JSON)")):
        if not f.exists():
            raise GlasstwinError(f"{what} not found: {f}")
    try:
        sidecar = json.loads(side.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise GlasstwinError(f"cannot read the brain sidecar: {exc}", str(side)) from None
    if sidecar.get("format") != BRAIN_FORMAT:
        raise GlasstwinError(f"not a glasstwin brain sidecar (format {sidecar.get('format')!r})", str(side))
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.log_severity_level = 3
    try:
        session = ort.InferenceSession(str(p), sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types
        raise GlasstwinError(f"onnxruntime cannot load the brain: {exc}", str(p)) from None
    return Brain(p, sidecar, session)
