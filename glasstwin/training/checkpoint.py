"""Training checkpoints: reading one (missing, truncated or foreign files named), writing one atomically, and
the brain of any checkpoint (``glasstwin export-brain``).

A checkpoint is a dict with ``format`` :data:`CHECKPOINT_FORMAT`: the algorithm's state, the iteration,
the seed, the recipe fingerprint, the configuration, the counters, the evaluations, the curve, the best
evaluation, the warm start's record and the torch random state (:meth:`Trainer._state
<glasstwin.training.trainer.Trainer._state>`).
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import torch
import yaml

from glasstwin.errors import GlasstwinError
from glasstwin.io import atomic_write
from glasstwin.scene.compiler import compile_recipe
from glasstwin.training.config import TrainConfig, rsl_rl_config
from glasstwin.training.export import export_brain
from glasstwin.training.ppo import SemiMarkovPPO
from glasstwin.training.vecenv import CellVecEnv

CHECKPOINT_FORMAT = "glasstwin-checkpoint/1"


def read_checkpoint(path: Path) -> dict:
    """A glasstwin checkpoint, or a GlasstwinError naming the file (missing, truncated or foreign)."""
    if not path.exists():
        raise GlasstwinError(f"checkpoint not found: {path}")
    try:
        ck = torch.load(path, weights_only=False, map_location="cpu")
    except Exception as exc:  # torch raises several types for a truncated or foreign file
        raise GlasstwinError(f"cannot read the checkpoint (truncated, or not a checkpoint): {exc}", str(path)) from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise GlasstwinError("not a glasstwin checkpoint", str(path))
    return ck


def atomic_torch_save(obj: dict, path: Path) -> None:
    """``torch.save`` to a temporary file, then renamed: a run killed while saving keeps its previous file."""
    atomic_write(path, lambda tmp: torch.save(obj, tmp))


def export_from_checkpoint(checkpoint: str | Path, out_dir: str | Path | None = None) -> dict:
    """Rebuild the actor of any checkpoint of a run and write its brain (default: into the run folder)."""
    from glasstwin.recipe import Recipe
    from glasstwin.recipe.model import drop_overridden_fields

    ck_path = Path(checkpoint)
    ck = read_checkpoint(ck_path)
    run_dir = ck_path.parent.parent
    recipe_file = run_dir / "recipe.yaml"
    if not recipe_file.exists():
        raise GlasstwinError(f"the run's recipe.yaml is missing (expected {recipe_file})", str(ck_path))
    try:
        data = yaml.safe_load(recipe_file.read_text())
        if not isinstance(data, dict):
            raise ValueError("not a mapping of recipe fields")
        recipe = Recipe.model_validate(drop_overridden_fields(data))
    except (ValueError, yaml.YAMLError) as exc:  # pydantic's ValidationError is a ValueError
        raise GlasstwinError(f"the run's recipe.yaml does not load as a recipe: {exc}", str(recipe_file)) from None
    cfg = TrainConfig.model_validate(ck["config"])
    scene = compile_recipe(recipe)
    env = CellVecEnv(scene, 1, cfg.env.episode_hours, 1, 0)
    with contextlib.redirect_stdout(io.StringIO()):
        alg = SemiMarkovPPO.construct_algorithm(env.get_observations(), env, rsl_rl_config(cfg, env.n_choices), "cpu")
    alg.load(ck["alg"], {"actor": True}, strict=True)
    info = {
        "iteration": ck["iteration"],
        "selected_by": f"exported from {ck_path.name}",
        "evaluation": ck["history"][-1] if ck["history"] else None,
        "config": ck["config"],
        "imitation": ck["imitation"],
        "sim_hours_trained": ck["counters"]["sim_s"] / 3600.0,
        "wall_s": ck["counters"]["wall_s"],
    }
    dest = Path(out_dir) if out_dir is not None else run_dir
    sidecar = export_brain(alg.actor, scene, recipe.observation, dest, info)
    sidecar["out"] = str(dest)
    return sidecar
