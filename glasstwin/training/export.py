"""Writing the brain: ONNX and TorchScript files of the greedy policy, and a JSON sidecar.

The sidecar is the I/O contract: input and output names, shapes and dtypes, the observation layout
segment by segment, the meaning of each action index, and the recipe (with its SHA-256) the brain
was trained for, so ``glasstwin eval`` can refuse a brain that does not fit a recipe.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import torch

from glasstwin.io import atomic_write, atomic_write_bytes
from glasstwin.policies.brain import BRAIN_FORMAT, recipe_fingerprint
from glasstwin.scene.compiler import CompiledScene
from glasstwin.training.model import BrainModule, MaskedMLPModel
from glasstwin.twin.model import CellModel
from glasstwin.twin.observations import observation_layout


def export_brain(actor: MaskedMLPModel, scene: CompiledScene, observation: str, out_dir: Path, info: dict) -> dict:
    """Write brain.onnx, brain.pt (TorchScript) and brain.json into ``out_dir``; return the sidecar."""
    out_dir.mkdir(parents=True, exist_ok=True)
    cell = CellModel(scene, 1, log_events=False)
    layout = observation_layout(cell, observation)
    obs_size = layout[-1]["start"] + layout[-1]["size"]
    n_actions = cell.actions.n
    module = BrainModule(actor).cpu().eval()
    dummy = (torch.zeros(1, obs_size), torch.ones(1, n_actions))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tmp = out_dir / "brain.onnx.tmp"
        torch.onnx.export(
            module,
            dummy,
            str(tmp),
            input_names=["obs", "action_mask"],
            output_names=["action", "logits"],
            dynamic_axes={n: {0: "batch"} for n in ("obs", "action_mask", "action", "logits")},
            opset_version=18,
            dynamo=False,
        )
        os.replace(tmp, out_dir / "brain.onnx")
        scripted = torch.jit.script(module)
        atomic_write(out_dir / "brain.pt", lambda p: scripted.save(str(p)))
    sidecar = {
        "format": BRAIN_FORMAT,
        "files": {"onnx": "brain.onnx", "torchscript": "brain.pt"},
        "inputs": {
            "obs": {"dtype": "float32", "shape": ["batch", obs_size], "layout": layout},
            "action_mask": {"dtype": "float32", "shape": ["batch", n_actions], "meaning": "1 valid, 0 invalid"},
        },
        "outputs": {
            "action": {"dtype": "int64", "shape": ["batch"], "meaning": "index into 'actions' (greedy)"},
            "logits": {"dtype": "float32", "shape": ["batch", n_actions], "meaning": "masked logits (-1e9 invalid)"},
        },
        "actions": cell.actions.names([c.name for c in scene.recipe.chambers]),
        "observation": observation,
        "masked": bool(actor.masked),
        "recipe": recipe_fingerprint(scene.recipe),
        "trained": info,
    }
    atomic_write_bytes(out_dir / "brain.json", json.dumps(sidecar, indent=2).encode())
    return sidecar
