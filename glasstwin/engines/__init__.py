"""The engines that carry out a cell's macro actions, above the cell model and its dispatchers.

``make_cell(scene, n, engine="physics")`` gives N cells on contact physics (the default and the truth);
``engine="timed"`` gives the same model with each action timed by a calibration measured on the
physics engine (microseconds per decision, no glass ever lost); ``engine="warp"`` is the physics engine
on MuJoCo Warp (:mod:`.warp`).

The engines sit above :mod:`glasstwin.policies`: a calibration (:mod:`.calibration`) is measured by running
the scripted dispatchers on the physics engine, and the dispatchers read only the cell model.
"""

from __future__ import annotations

from typing import Literal, get_args

from glasstwin.errors import GlasstwinError
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.model import CellModel

# The engines, once: a type for configurations (pydantic Literal) and the tuple the checks and CLI read.
EngineName = Literal["physics", "timed", "warp"]
ENGINES: tuple[str, ...] = get_args(EngineName)
# The engines that simulate the bodies (contact physics): the same PhysicsCell on CPU MuJoCo or on MuJoCo Warp.
CONTACT_ENGINES = ("physics", "warp")

__all__ = ["CONTACT_ENGINES", "ENGINES", "EngineName", "check_engine", "make_cell"]


def check_engine(engine: str) -> str:
    if engine not in ENGINES:
        raise GlasstwinError(f"engine: unknown engine '{engine}'; choose one of: {', '.join(ENGINES)}")
    return engine


def make_cell(
    scene: CompiledScene,
    n_cells: int = 1,
    engine: str = "physics",
    nthread: int = 0,
    skip_idle: bool = True,
    log_events: bool = True,
    calibration=None,
) -> CellModel:
    """N cells of the scene's recipe on the named engine (``physics``, ``timed`` or ``warp``).

    ``warp`` is the physics engine on MuJoCo Warp (a GPU where Warp sees one, else Warp's CPU device).

    ``calibration`` (timed only): the table of action durations; by default measured on the physics
    engine once per recipe and cached (:func:`glasstwin.engines.calibration.load_or_measure`).
    """
    check_engine(engine)
    if engine == "timed":
        from glasstwin.engines.timed import TimedCell

        return TimedCell(scene, n_cells, calibration=calibration, log_events=log_events)
    if engine == "warp":
        from glasstwin.engines.warp import WarpCell

        return WarpCell(scene, n_cells, skip_idle=skip_idle, log_events=log_events)
    from glasstwin.engines.physics import PhysicsCell

    return PhysicsCell(scene, n_cells, nthread=nthread, skip_idle=skip_idle, log_events=log_events)
