"""The cell: one model of the rules (:mod:`.model`, :mod:`.rules`, :mod:`.events`, :mod:`.chambers`).

The engines that carry it out (contact physics, timed, Warp) are :mod:`glasstwin.engines`.
"""

from __future__ import annotations

from glasstwin.twin.actions import ActionSpace
from glasstwin.twin.model import CellModel, StepResult
from glasstwin.twin.rules import EMPTY, PROCESSED, PROCESSING, UNPROCESSED

__all__ = ["EMPTY", "PROCESSED", "PROCESSING", "UNPROCESSED", "ActionSpace", "CellModel", "StepResult"]
