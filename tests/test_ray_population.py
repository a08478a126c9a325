"""``train --ray``: a population's members as Ray actors, the same run as the population in one process.

The fast test stands a stand-in for Ray in (actors that are objects of this process, called in the order the
process version calls its members), so the two runs must agree figure for figure: the actors' plumbing
(members made from plain specs, snapshots, rounds, the finish, resume) is what differs. The other runs two
members on a real Ray head on 127.0.0.1.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from glasstwin.errors import GlasstwinError
from glasstwin.training.population import make_trainer
from tests.conftest import ROOT
from tests.test_scale import local_ray  # noqa: F401 (a fixture)
from tests.test_training import SMALL

POPULATION = dict(SMALL, env={"n_cells": 4, "episode_hours": 0.1}, runner=dict(SMALL["runner"], population=2, eval_hours=0.05))


class _InProcessActor:
    def __init__(self, obj) -> None:
        self.obj = obj

    def __getattr__(self, name: str):
        method = getattr(self.obj, name)
        return SimpleNamespace(remote=lambda *args: method(*args))


class _InProcessRay:
    """What ray_population.py calls of Ray: remote classes, get, is_initialized."""

    @staticmethod
    def is_initialized() -> bool:
        return True

    @staticmethod
    def remote(num_cpus: int = 1):
        return lambda cls: SimpleNamespace(remote=lambda *args: _InProcessActor(cls(*args)))

    @staticmethod
    def get(refs):
        return refs


def _without_wall_time(value):
    """The figures with the wall times (which no two runs share) left out."""
    if isinstance(value, dict):
        return {k: _without_wall_time(v) for k, v in value.items() if k != "wall_s"}
    if isinstance(value, list):
        return [_without_wall_time(v) for v in value]
    return value


def _figures(summary: dict) -> dict:
    return _without_wall_time({k: summary[k] for k in ("iterations", "decisions", "sim_hours_trained", "best", "population")})


def test_ray_members_train_as_the_process_population_does_and_resume(tmp_path, monkeypatch):
    config = tmp_path / "population.yaml"
    config.write_text(yaml.safe_dump(POPULATION))
    recipe = ROOT / "layouts/extension.yaml"
    here = make_trainer(recipe, tmp_path / "process", config, seed=3).train(iterations=2)
    monkeypatch.setitem(sys.modules, "ray", _InProcessRay())
    trainer = make_trainer(recipe, tmp_path / "ray", config, seed=3, use_ray=True)
    remote = trainer.train(iterations=2)
    assert remote["runner"] == "ray" and _figures(remote) == _figures(here)
    for name in ("brain.onnx", "brain.json", "summary.json", "history.json", "members/m1/checkpoints/last.pt"):
        assert (tmp_path / "ray" / name).exists(), name
    history = [_without_wall_time(json.loads((tmp_path / run / "history.json").read_text())) for run in ("ray", "process")]
    assert history[0] == history[1] and len(history[0]) >= 2
    again = make_trainer(recipe, tmp_path / "ray", None, resume=True, use_ray=True)
    assert again.iteration == 2
    assert again.train(iterations=3)["iterations"] == 3
    single = tmp_path / "single.yaml"
    single.write_text(yaml.safe_dump(dict(SMALL, runner=dict(SMALL["runner"], population=1))))
    with pytest.raises(GlasstwinError, match="runner.population"):
        make_trainer(recipe, tmp_path / "one", single, use_ray=True)


@pytest.mark.xdist_group("ray")  # starts a Ray head (about 40 s in all on 2 cores)
def test_train_ray_runs_two_members_on_a_ray_head(local_ray, tmp_path):  # noqa: F811
    address, env = local_ray
    config = tmp_path / "population.yaml"
    config.write_text(yaml.safe_dump(POPULATION))
    glasstwin = Path(sys.executable).with_name("glasstwin")
    args = [str(glasstwin), "train", str(ROOT / "layouts/extension.yaml"), "--config", str(config), "--iterations", "2"]
    res = subprocess.run(
        [*args, "--out", str(tmp_path / "run"), "--ray-address", address, "--json"],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads(res.stdout)
    assert summary["runner"] == "ray" and summary["population"]["members"] == 2 and summary["iterations"] == 2
    assert (tmp_path / "run/brain.onnx").exists() and (tmp_path / "run/members/m0/brain.onnx").exists()
